#include "core/mesh.h"

#include <cmath>
#include <limits>

namespace vox
{

void Mesh::append(const Mesh& other)
{
    const auto base = static_cast<uint32_t>(positions.size());
    positions.insert(positions.end(), other.positions.begin(), other.positions.end());
    triangles.reserve(triangles.size() + other.triangles.size());
    for (const auto& t : other.triangles)
        triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
    skippedPrimitives += other.skippedPrimitives;
}

SanitizeStats sanitize(Mesh& mesh)
{
    SanitizeStats stats;
    stats.trianglesRead = mesh.triangles.size();
    size_t out = 0;
    for (const auto& t : mesh.triangles)
    {
        const Vec3f& a = mesh.positions[t[0]];
        const Vec3f& b = mesh.positions[t[1]];
        const Vec3f& c = mesh.positions[t[2]];
        bool finite = true;
        for (int i = 0; i < 3; ++i)
            finite = finite && std::isfinite(a[i]) && std::isfinite(b[i]) && std::isfinite(c[i]);
        if (!finite)
        {
            ++stats.nonFinite;
            continue;
        }
        // Exact zero test in double: products of two float differences are exact in double.
        const double e1[3] = {double(b[0]) - a[0], double(b[1]) - a[1], double(b[2]) - a[2]};
        const double e2[3] = {double(c[0]) - a[0], double(c[1]) - a[1], double(c[2]) - a[2]};
        const double nx = e1[1] * e2[2] - e1[2] * e2[1];
        const double ny = e1[2] * e2[0] - e1[0] * e2[2];
        const double nz = e1[0] * e2[1] - e1[1] * e2[0];
        if (nx == 0.0 && ny == 0.0 && nz == 0.0)
        {
            ++stats.degenerate;
            continue;
        }
        mesh.triangles[out++] = t;
    }
    mesh.triangles.resize(out);
    return stats;
}

Aabb bounds(const Mesh& mesh)
{
    constexpr double inf = std::numeric_limits<double>::infinity();
    Aabb box{{inf, inf, inf}, {-inf, -inf, -inf}};
    for (const auto& t : mesh.triangles)
        for (uint32_t v : t)
            for (int i = 0; i < 3; ++i)
            {
                box.min[i] = std::min(box.min[i], double(mesh.positions[v][i]));
                box.max[i] = std::max(box.max[i], double(mesh.positions[v][i]));
            }
    return box;
}

} // namespace vox
