#pragma once
// The exact CPU voxelizer: every voxel that passes the triangle/box overlap test of some triangle
// (triangle_setup.h). Multithreaded with TBB over tiles; no Vulkan. The oracle every GPU mode is held to.
#include "core/tiling.h"
#include "core/triangle_setup.h"
#include "core/voxel_set.h"

#include <algorithm>
#include <type_traits>

namespace vox
{

// Tile side of the reference's work items: small tiles keep the per-thread dense buffer in cache and give TBB
// enough independent work.
constexpr int kReferenceTile = 128;

// Wider than any float error of ColumnDepths: the enumeration must be a superset of the exact set.
constexpr float kReferenceSlack = 1.0f;

// Calls visit(x, y, z) for every voxel of `tile` (absolute grid indices) that the record overlaps (overlaps()),
// column by column of its dominant projection: the reference's enumeration, shared by the attribute pass.
template <typename Visit>
void forEachOverlap(const TriSetup& t, const Tile& tile, const GridSpec& grid, Visit&& visit)
{
    // The dominant axis as a template argument: the voxel's coordinates then stay in registers (p[w] = k at a run-time
    // index, read back as a whole, stalled every candidate on a failed store forwarding).
    const auto along = [&]<int W>(std::integral_constant<int, W>) {
        constexpr int au = (W + 1) % 3, av = (W + 2) % 3;
        const int u0 = std::max(t.lo[au], tile.origin[au]);
        const int u1 = std::min({t.hi[au], tile.origin[au] + tile.dims[au] - 1, grid.dims[au] - 1});
        const int v0 = std::max(t.lo[av], tile.origin[av]);
        const int v1 = std::min({t.hi[av], tile.origin[av] + tile.dims[av] - 1, grid.dims[av] - 1});
        const int wLo = tile.origin[W];
        const int wHi = std::min(tile.origin[W] + tile.dims[W] - 1, grid.dims[W] - 1);
        const ColumnDepths<W> depths(t);
        // overlaps()'s edge tests in the projection along W (its projection index au: axes (au, av)) read only u and
        // v, so a column that fails one of them holds no overlapping voxel: tested once a column, the same float
        // expressions as overlaps(), so the same voxels (most of a triangle's box is outside the triangle).
        const auto& e = t.edge;
        constexpr int p = au * 3;
        for (int u = u0; u <= u1; ++u)
            for (int v = v0; v <= v1; ++v)
            {
                const float qu = float(u - t.lo[au]), qv = float(v - t.lo[av]);
                const auto fails = [&](int i) { return e[p + i][0] * qu + e[p + i][1] * qv + e[p + i][2] < 0.0f; };
                if (fails(0) || fails(1) || fails(2))
                    continue;
                int k0, k1;
                if (!depths.range(t, u, v, kReferenceSlack, k0, k1))
                    continue;
                k0 = std::max(k0, wLo);
                k1 = std::min(k1, wHi);
                for (int k = k0; k <= k1; ++k)
                {
                    int p[3];
                    p[au] = u;
                    p[av] = v;
                    p[W] = k;
                    if (overlaps(t, p[0], p[1], p[2]))
                        visit(p[0], p[1], p[2]);
                }
            }
    };
    switch (t.lo[3])
    {
    case 0: return along(std::integral_constant<int, 0>{});
    case 1: return along(std::integral_constant<int, 1>{});
    default: return along(std::integral_constant<int, 2>{});
    }
}

// Throws CancelledError when a cancellation is requested (core/cancel.h), polled between tiles.
VoxelSet voxelizeReference(const std::vector<TriSetup>& tris, const GridSpec& grid);

// One triangle, brute force over its whole bounding box (for tests of the column enumeration).
void voxelizeTriangleBruteForce(const TriSetup& tri, std::vector<Vec3i>& out);

} // namespace vox
