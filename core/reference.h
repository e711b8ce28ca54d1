#pragma once
// The exact CPU voxelizer: every voxel that passes the triangle/box overlap test of some triangle
// (triangle_setup.h). Multithreaded with TBB over tiles; no Vulkan. The oracle every GPU mode is held to.
#include "core/tiling.h"
#include "core/triangle_setup.h"
#include "core/voxel_set.h"

#include <algorithm>

namespace vox
{

// Tile side of the reference's work items: small tiles keep the per-thread dense buffer in cache and give TBB
// enough independent work.
constexpr int kReferenceTile = 128;

// Wider than any float error of depthRange: the enumeration must be a superset of the exact set.
constexpr float kReferenceSlack = 1.0f;

// Calls visit(x, y, z) for every voxel of `tile` (absolute grid indices) that the record overlaps (overlaps()),
// column by column of its dominant projection: the reference's enumeration, shared by the attribute pass.
template <typename Visit>
void forEachOverlap(const TriSetup& t, const Tile& tile, const GridSpec& grid, Visit&& visit)
{
    const int w = t.lo[3];
    int au, av;
    projectionAxes(w, au, av);
    const int u0 = std::max(t.lo[au], tile.origin[au]);
    const int u1 = std::min({t.hi[au], tile.origin[au] + tile.dims[au] - 1, grid.dims[au] - 1});
    const int v0 = std::max(t.lo[av], tile.origin[av]);
    const int v1 = std::min({t.hi[av], tile.origin[av] + tile.dims[av] - 1, grid.dims[av] - 1});
    const int wLo = tile.origin[w];
    const int wHi = std::min(tile.origin[w] + tile.dims[w] - 1, grid.dims[w] - 1);
    int p[3];
    for (int u = u0; u <= u1; ++u)
        for (int v = v0; v <= v1; ++v)
        {
            int k0, k1;
            if (!depthRange(t, u, v, kReferenceSlack, k0, k1))
                continue;
            k0 = std::max(k0, wLo);
            k1 = std::min(k1, wHi);
            p[au] = u;
            p[av] = v;
            for (int k = k0; k <= k1; ++k)
            {
                p[w] = k;
                if (overlaps(t, p[0], p[1], p[2]))
                    visit(p[0], p[1], p[2]);
            }
        }
}

// Throws CancelledError when a cancellation is requested (core/cancel.h), polled between tiles.
VoxelSet voxelizeReference(const std::vector<TriSetup>& tris, const GridSpec& grid);

// One triangle, brute force over its whole bounding box (for tests of the column enumeration).
void voxelizeTriangleBruteForce(const TriSetup& tri, std::vector<Vec3i>& out);

} // namespace vox
