#include "core/mesh.h"

#include <cmath>
#include <limits>

namespace vox
{

namespace
{

// Appends `theirs` (one entry per `per` of their `theirCount` triangles' items) to `ours` (`ourCount` triangles), so
// that the result has one entry for each of the triangles of both. A side without the vector gets `fill`: the vector
// stays empty only when neither side has it. `map` rebases what is appended.
template <typename T, typename Map>
void appendInStep(std::vector<T>& ours, size_t ourCount, const std::vector<T>& theirs, size_t theirCount, size_t per,
                  const T& fill, Map map)
{
    if (ours.empty() && theirs.empty())
        return;
    if (ours.empty())
        ours.assign(ourCount * per, fill);
    if (theirs.empty())
    {
        ours.resize(ours.size() + theirCount * per, fill);
        return;
    }
    ours.reserve(ours.size() + theirs.size());
    for (const T& value : theirs)
        ours.push_back(map(value));
}

// Keeps entries of a per-triangle vector (`per` of them each) in step with sanitize()'s compaction.
template <typename T> void moveEntries(std::vector<T>& values, size_t per, size_t from, size_t to)
{
    for (size_t k = 0; k < per; ++k)
        values[to * per + k] = values[from * per + k];
}

} // namespace

void Mesh::append(const Mesh& other)
{
    const size_t ourTriangles = triangles.size();
    const auto base = static_cast<uint32_t>(positions.size());
    positions.insert(positions.end(), other.positions.begin(), other.positions.end());
    triangles.reserve(triangles.size() + other.triangles.size());
    for (const auto& t : other.triangles)
        triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
    skippedPrimitives += other.skippedPrimitives;

    const auto materialBase = static_cast<int32_t>(materials.size());
    const auto textureBase = static_cast<int32_t>(textures.size());
    textures.insert(textures.end(), other.textures.begin(), other.textures.end());
    materials.reserve(materials.size() + other.materials.size());
    for (const Material& m : other.materials)
    {
        materials.push_back(m);
        if (m.baseColorTexture.texture >= 0)
            materials.back().baseColorTexture.texture += textureBase;
    }
    const size_t theirTriangles = other.triangles.size();
    appendInStep(triangleMaterial, ourTriangles, other.triangleMaterial, theirTriangles, 1, int32_t(-1),
                 [&](int32_t m) { return m >= 0 ? m + materialBase : int32_t(-1); });
    auto same = [](const auto& v) { return v; };
    appendInStep(cornerUv, ourTriangles, other.cornerUv, theirTriangles, 3, std::array<float, 2>{0, 0}, same);
    appendInStep(cornerColor, ourTriangles, other.cornerColor, theirTriangles, 3, std::array<float, 4>{1, 1, 1, 1},
                 same);
}

SanitizeStats sanitize(Mesh& mesh)
{
    SanitizeStats stats;
    stats.trianglesRead = mesh.triangles.size();
    const size_t n = mesh.triangles.size();
    // Only vectors in step with the triangles are compacted (a mesh built by hand might break the rule).
    const bool materials = mesh.triangleMaterial.size() == n;
    const bool uvs = mesh.cornerUv.size() == 3 * n;
    const bool colors = mesh.cornerColor.size() == 3 * n;
    size_t out = 0;
    for (size_t i = 0; i < n; ++i)
    {
        const auto t = mesh.triangles[i];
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
        mesh.triangles[out] = t;
        if (materials)
            moveEntries(mesh.triangleMaterial, 1, i, out);
        if (uvs)
            moveEntries(mesh.cornerUv, 3, i, out);
        if (colors)
            moveEntries(mesh.cornerColor, 3, i, out);
        ++out;
    }
    mesh.triangles.resize(out);
    if (materials)
        mesh.triangleMaterial.resize(out);
    if (uvs)
        mesh.cornerUv.resize(3 * out);
    if (colors)
        mesh.cornerColor.resize(3 * out);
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
