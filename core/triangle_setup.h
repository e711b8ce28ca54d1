#pragma once
// Per-triangle setup of the exact triangle/voxel overlap test (Schwarz & Seidel 2010, "Fast parallel
// surface and solid voxelization on GPUs", sec. 3), computed once on the CPU in double precision and
// rounded to float. The CPU reference and the fragment shader read the same records and evaluate the same
// float expressions in the same order (no FMA contraction on either side: -ffp-contract=off here,
// 'precise' in GLSL), so the GPU modes and --reference agree bit for bit, ties included.
//
// Everything is in grid-local voxel units relative to the triangle's base voxel `lo` (the low corner of
// its voxel bounding box), so the per-voxel arithmetic works on small integers and keeps float precision
// far from the origin.
//
// Tie-breaking (documented in the README): the bounding-box test is half-open, as the grid convention
// (voxel i is [i, i+1)); the plane and edge tests are closed (a triangle touching a voxel's boundary on a
// non-axis-aligned separating plane counts as overlapping).
#include "core/grid.h"
#include "core/mesh.h"
#include "core/settings.h"
#include "shaders/interface.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace vox
{

// The record the CPU reference and the shaders read, defined once for both in shaders/interface.h (std430,
// 256 bytes; static_asserts there).
using TriSetup = shader::TriSetup;

struct SetupResult
{
    std::vector<TriSetup> tris;
    uint64_t outside = 0; // triangles entirely outside the grid (possible with --bounds)
    // Mesh triangle of each record, filled only when some triangle was outside (else record i is triangle i).
    std::vector<uint32_t> source;
};

// Builds the records for every triangle of a sanitized mesh.
SetupResult setupTriangles(const Mesh& mesh, const GridSpec& grid, Surface surface);

// The exact test of voxel (x,y,z) (absolute grid indices) against a record: bounding box, plane, and the
// three edge projections. Defined inline so the reference and unit tests share one definition.
inline bool overlaps(const TriSetup& t, int x, int y, int z)
{
    if (x < t.lo[0] || y < t.lo[1] || z < t.lo[2] || x > t.hi[0] || y > t.hi[1] || z > t.hi[2])
        return false;
    const float qx = float(x - t.lo[0]);
    const float qy = float(y - t.lo[1]);
    const float qz = float(z - t.lo[2]);
    const float np = t.normal[0] * qx + t.normal[1] * qy + t.normal[2] * qz;
    const float a = np + t.normal[3];
    const float b = np + t.plane[0];
    if (!((a <= 0.0f && b >= 0.0f) || (a >= 0.0f && b <= 0.0f)))
        return false;
    const float qa[3] = {qx, qy, qz}; // projection p uses axes (p, p+1 mod 3): xy, yz, zx
    const float qb[3] = {qy, qz, qx};
    for (int p = 0; p < 3; ++p)
        for (int i = 0; i < 3; ++i)
        {
            const auto& e = t.edge[p * 3 + i];
            if (e[0] * qa[p] + e[1] * qb[p] + e[2] < 0.0f)
                return false;
        }
    return true;
}

// Extremes [lo, hi] of the plane's depth along the dominant axis (voxel units relative to lo[w]) over the
// rectangle [pu0, pu1] x [pv0, pv1] of the dominant projection (relative to lo).
void planeDepthExtent(const TriSetup& t, double pu0, double pu1, double pv0, double pv1, double& lo, double& hi);

// The plane's depth range in the columns of one record along its dominant axis W (a template argument, as in
// forEachOverlap; U and V follow it): range() gives the depth voxels [k0, k1] (absolute, clamped to the record's box)
// that the triangle's plane can cross in the column of pixel (u, v), a superset (margin `slack` voxels) of the voxels
// that can pass overlaps(); false when empty. The depth at the pixel's four corners is (plane[1] - n_u u - n_v v) /
// n_w, and n_w is +-1 (setupTriangles scales n by 1 / |n_w|, exactly 1 once rounded to float): dividing by +-1 is
// multiplying by it, exactly, so the corners need no division (four a column had been the reference enumeration's
// largest cost). A record from elsewhere divides.
template <int W> struct ColumnDepths
{
    static constexpr int U = (W + 1) % 3, V = (W + 2) % 3; // projectionAxes(W)
    double nu, nv, nw, offset;
    bool unit;

    explicit ColumnDepths(const TriSetup& t)
        : nu(t.normal[U]), nv(t.normal[V]), nw(t.normal[W]), offset(t.plane[1]), unit(nw == 1.0 || nw == -1.0)
    {
    }

    bool range(const TriSetup& t, int u, int v, float slack, int& k0, int& k1) const
    {
        const double pu = double(u - t.lo[U]), pv = double(v - t.lo[V]);
        double lo = INFINITY, hi = -INFINITY;
        for (const double cu : {pu, pu + 1})
            for (const double cv : {pv, pv + 1})
            {
                const double e = offset - nu * cu - nv * cv;
                const double d = unit ? e * nw : e / nw;
                lo = std::min(lo, d);
                hi = std::max(hi, d);
            }
        lo -= slack;
        hi += slack;
        k0 = std::max(t.lo[W], t.lo[W] + int(std::floor(std::max(lo, -1.0))));
        k1 = std::min(t.hi[W], t.lo[W] + int(std::floor(std::min(hi, double(t.hi[W] - t.lo[W] + 1)))));
        return k0 <= k1;
    }
};

// Axis permutation of a dominant axis w: (u, v, w), so that (u, v) is the projection plane.
inline void projectionAxes(int w, int& u, int& v)
{
    u = (w + 1) % 3;
    v = (w + 2) % 3;
}

} // namespace vox
