#include "core/reference.h"

#include "core/cancel.h"

#include "core/tiling.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>

namespace vox
{

namespace
{
// Small tiles keep the per-thread dense buffer in cache and give TBB enough independent work.
constexpr int kReferenceTile = 128;

// Wider than any float error of depthRange: the enumeration must be a superset of the exact set.
constexpr float kReferenceSlack = 1.0f;

void voxelizeTileTriangle(const TriSetup& t, const Tile& tile, const GridSpec& grid, uint64_t* words)
{
    const int w = t.lo[3];
    int au, av;
    projectionAxes(w, au, av);
    const Vec3i bd = tile.brickDims();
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
                if (!overlaps(t, p[0], p[1], p[2]))
                    continue;
                const int lx = p[0] - tile.origin[0], ly = p[1] - tile.origin[1], lz = p[2] - tile.origin[2];
                const size_t brick = (size_t(lx >> 3) * bd[1] + (ly >> 3)) * bd[2] + (lz >> 3);
                const uint32_t bit = brickBit(lx, ly, lz);
                words[brick * 8 + (bit >> 6)] |= uint64_t(1) << (bit & 63);
            }
        }
}
} // namespace

VoxelSet voxelizeReference(const std::vector<TriSetup>& tris, const GridSpec& grid)
{
    const auto bins = binTriangles(tris, planTiles(grid, {kReferenceTile, kReferenceTile, kReferenceTile}));
    tbb::enumerable_thread_specific<std::vector<uint64_t>> scratch;
    tbb::enumerable_thread_specific<std::vector<Brick>> found;
    tbb::parallel_for(size_t(0), bins.size(), [&](size_t i) {
        throwIfCancelled(); // TBB cancels the other tasks and rethrows in this thread
        const Tile& tile = bins[i].tile;
        auto& words = scratch.local();
        words.assign(tile.brickCount() * 8, 0);
        for (uint32_t t : bins[i].tris)
            voxelizeTileTriangle(tris[t], tile, grid, words.data());
        appendBricks(words.data(), tile, found.local());
    });
    VoxelSet set(grid);
    auto& bricks = set.mutableBricks();
    for (auto& part : found)
        bricks.insert(bricks.end(), part.begin(), part.end());
    set.canonicalize();
    return set;
}

void voxelizeTriangleBruteForce(const TriSetup& t, std::vector<Vec3i>& out)
{
    for (int x = t.lo[0]; x <= t.hi[0]; ++x)
        for (int y = t.lo[1]; y <= t.hi[1]; ++y)
            for (int z = t.lo[2]; z <= t.hi[2]; ++z)
                if (overlaps(t, x, y, z))
                    out.push_back({x, y, z});
}

} // namespace vox
