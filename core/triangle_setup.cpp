#include "core/triangle_setup.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace vox
{

namespace
{
struct D3
{
    double x, y, z;
    double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
};
D3 sub(const D3& a, const D3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
D3 cross(const D3& a, const D3& b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
double dot(const D3& a, const D3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

// The record of one triangle; false when its box misses the grid (only possible with --bounds).
bool setupTriangle(const Mesh& mesh, const std::array<uint32_t, 3>& tri, const GridSpec& grid, Surface surface,
                   TriSetup& t)
{
    D3 v[3];
    for (int i = 0; i < 3; ++i)
    {
        const Vec3f& p = mesh.positions[tri[i]];
        v[i] = {grid.toVoxel(p[0], 0), grid.toVoxel(p[1], 1), grid.toVoxel(p[2], 2)};
    }
    for (int a = 0; a < 3; ++a)
    {
        const double mn = std::min({v[0][a], v[1][a], v[2][a]});
        const double mx = std::max({v[0][a], v[1][a], v[2][a]});
        // Half-open cells: voxel i is touched iff min < i + 1 and max >= i.
        const double lo = std::max(std::floor(mn), 0.0);
        const double hi = std::min(std::floor(mx), double(grid.dims[a] - 1));
        if (lo > hi)
            return false;
        t.lo[a] = int32_t(lo);
        t.hi[a] = int32_t(hi);
    }
    t.hi[3] = 0;
    const D3 base{double(t.lo[0]), double(t.lo[1]), double(t.lo[2])};
    const D3 r[3] = {sub(v[0], base), sub(v[1], base), sub(v[2], base)};
    D3 n = cross(sub(r[1], r[0]), sub(r[2], r[0]));
    const double an[3] = {std::fabs(n.x), std::fabs(n.y), std::fabs(n.z)};
    // Dominant axis: largest |n| component, ties to the lower axis.
    const int w = an[0] >= an[1] && an[0] >= an[2] ? 0 : (an[1] >= an[2] ? 1 : 2);
    const double scale = 1.0 / an[w]; // > 0: sanitize() removed zero-area triangles
    n = {n.x * scale, n.y * scale, n.z * scale};
    t.lo[3] = w;

    double d1, d2;
    if (surface == Surface::Conservative)
    {
        // Critical point c: the box corner furthest along n; d1, d2 place the plane's slab over the box.
        const D3 c{n.x > 0 ? 1.0 : 0.0, n.y > 0 ? 1.0 : 0.0, n.z > 0 ? 1.0 : 0.0};
        d1 = dot(n, sub(c, r[0]));
        d2 = dot(n, sub(D3{1 - c.x, 1 - c.y, 1 - c.z}, r[0]));
    }
    else
    {
        // 6-separating: the plane must pass within the voxel's inner diamond, |n.(centre - r0)| <= |n|_inf / 2.
        const double dc = dot(n, sub(D3{0.5, 0.5, 0.5}, r[0]));
        d1 = dc - 0.5;
        d2 = dc + 0.5;
    }
    for (int i = 0; i < 3; ++i)
    {
        t.normal[i] = float(i == 0 ? n.x : (i == 1 ? n.y : n.z));
        for (int a = 0; a < 3; ++a)
            t.vert[i][a] = float(r[i][a]);
    }
    t.normal[3] = float(d1);
    t.plane[0] = float(d2);
    t.plane[1] = float(dot(n, r[0]));

    for (int p = 0; p < 3; ++p)
    {
        const int ia = p, ib = (p + 1) % 3, ic = (p + 2) % 3; // projection onto (ia, ib) along ic
        const double orient = n[ic];
        for (int i = 0; i < 3; ++i)
        {
            auto& e = t.edge[p * 3 + i];
            if (orient == 0.0)
            {
                // The projection is a segment; its separating axes coincide with the plane normal,
                // which the plane test covers. The edge test passes.
                e[0] = e[1] = e[2] = e[3] = 0.0f;
                continue;
            }
            const D3& p0 = r[i];
            const D3& p1 = r[(i + 1) % 3];
            const double sgn = orient > 0 ? 1.0 : -1.0;
            double na = -(p1[ib] - p0[ib]) * sgn; // inward edge normal in the (a, b) plane
            double nb = (p1[ia] - p0[ia]) * sgn;
            const double len = std::max(std::fabs(na), std::fabs(nb));
            if (len > 0)
            {
                na /= len;
                nb /= len;
            }
            double de;
            if (surface == Surface::Conservative)
                de = -(na * p0[ia] + nb * p0[ib]) + std::max(0.0, na) + std::max(0.0, nb);
            else
                de = na * (0.5 - p0[ia]) + nb * (0.5 - p0[ib]) + 0.5 * std::max(std::fabs(na), std::fabs(nb));
            e[0] = float(na);
            e[1] = float(nb);
            e[2] = float(de);
            e[3] = 0.0f;
        }
    }
    return true;
}
} // namespace

SetupResult setupTriangles(const Mesh& mesh, const GridSpec& grid, Surface surface)
{
    // Each record depends on its triangle alone: set up in parallel straight into place, then, only if some
    // triangle missed the grid, close the gaps in order (the records keep the mesh's order either way).
    const size_t n = mesh.triangles.size();
    SetupResult result;
    result.tris.resize(n);
    std::vector<uint8_t> kept(n);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i)
            kept[i] = setupTriangle(mesh, mesh.triangles[i], grid, surface, result.tris[i]);
    });
    size_t out = 0;
    for (size_t i = 0; i < n; ++i)
        if (kept[i])
        {
            if (out != i)
            {
                if (result.source.empty()) // the first gap: records so far were their own triangles
                {
                    result.source.resize(out);
                    for (size_t j = 0; j < out; ++j)
                        result.source[j] = uint32_t(j);
                }
                result.tris[out] = result.tris[i];
            }
            if (out != i || !result.source.empty())
                result.source.push_back(uint32_t(i));
            ++out;
        }
    result.outside = n - out;
    result.tris.resize(out);
    return result;
}

void planeDepthExtent(const TriSetup& t, double pu0, double pu1, double pv0, double pv1, double& lo, double& hi)
{
    const int w = t.lo[3];
    int au, av;
    projectionAxes(w, au, av);
    const double nu = t.normal[au], nv = t.normal[av], nw = t.normal[w];
    lo = INFINITY;
    hi = -INFINITY;
    // Linear in (pu, pv): the extremes lie at the corners.
    for (double pu : {pu0, pu1})
        for (double pv : {pv0, pv1})
        {
            const double d = (t.plane[1] - nu * pu - nv * pv) / nw;
            lo = std::min(lo, d);
            hi = std::max(hi, d);
        }
}

} // namespace vox
