// Polygon triangulation for the OBJ loader's faces (see triangulatePolygon in loaders_internal.h).
#include "io/loaders_internal.h"

#include <cmath>
#include <numeric>

namespace vox::io::detail
{

bool triangulatePolygon(const Vec3f* points, uint32_t count, std::vector<std::array<uint32_t, 3>>& out)
{
    std::vector<uint32_t> ring(count);
    std::iota(ring.begin(), ring.end(), 0u);
    auto fan = [&]
    {
        for (size_t k = 1; k + 1 < ring.size(); ++k)
            out.push_back({ring[0], ring[k], ring[k + 1]});
    };
    if (count <= 3)
    {
        fan();
        return true;
    }

    // Newell's normal: the polygon's area vector, well defined for non-planar and concave polygons alike.
    double normal[3] = {0, 0, 0};
    for (uint32_t i = 0; i < count; ++i)
    {
        const Vec3f& a = points[i];
        const Vec3f& b = points[(i + 1) % count];
        normal[0] += (double(a[1]) - b[1]) * (double(a[2]) + b[2]);
        normal[1] += (double(a[2]) - b[2]) * (double(a[0]) + b[0]);
        normal[2] += (double(a[0]) - b[0]) * (double(a[1]) + b[1]);
    }
    int axis = 0;
    for (int k = 1; k < 3; ++k)
        if (std::fabs(normal[k]) > std::fabs(normal[axis]))
            axis = k;
    if (!std::isfinite(normal[0]) || !std::isfinite(normal[1]) || !std::isfinite(normal[2]) || normal[axis] == 0.0)
    {
        // No area (collinear corners) or non-finite coordinates: every split is as good, and core::sanitize drops
        // and counts the resulting triangles.
        fan();
        return true;
    }

    // Project along the dominant axis; with (u, v) = (axis + 1, axis + 2) the Newell component along `axis` is twice
    // the signed 2D area, so its sign says which way the polygon turns.
    const int u = (axis + 1) % 3;
    const int v = (axis + 2) % 3;
    const double turn = normal[axis] > 0 ? 1.0 : -1.0;
    auto orient = [&](uint32_t a, uint32_t b, uint32_t c)
    {
        const double abx = double(points[b][u]) - points[a][u];
        const double aby = double(points[b][v]) - points[a][v];
        const double acx = double(points[c][u]) - points[a][u];
        const double acy = double(points[c][v]) - points[a][v];
        return turn * (abx * acy - aby * acx);
    };
    auto samePoint = [&](uint32_t a, uint32_t b)
    { return points[a][u] == points[b][u] && points[a][v] == points[b][v]; };
    auto isEar = [&](size_t at)
    {
        const size_t m = ring.size();
        const uint32_t p = ring[(at + m - 1) % m];
        const uint32_t c = ring[at];
        const uint32_t n = ring[(at + 1) % m];
        if (orient(p, c, n) <= 0)
            return false; // reflex or straight corner
        for (uint32_t q : ring)
        {
            if (q == p || q == c || q == n || samePoint(q, p) || samePoint(q, c) || samePoint(q, n))
                continue;
            if (orient(p, c, q) >= 0 && orient(c, n, q) >= 0 && orient(n, p, q) >= 0)
                return false; // another corner inside or on the candidate triangle
        }
        return true;
    };

    // Clip at `at`, which then holds the next corner: a convex polygon comes out as the fan (0, i, i + 1).
    size_t at = 1;
    size_t misses = 0;
    while (ring.size() > 3)
    {
        const size_t m = ring.size();
        if (isEar(at))
        {
            out.push_back({ring[(at + m - 1) % m], ring[at], ring[(at + 1) % m]});
            ring.erase(ring.begin() + ptrdiff_t(at));
            if (at == ring.size())
                at = 0;
            misses = 0;
        }
        else
        {
            at = (at + 1) % m;
            if (++misses >= m)
            {
                fan(); // no ear left: self-intersecting or folded
                return false;
            }
        }
    }
    fan();
    return true;
}

} // namespace vox::io::detail
