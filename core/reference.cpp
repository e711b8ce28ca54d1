#include "core/reference.h"

#include "core/cancel.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>

namespace vox
{

namespace
{
void voxelizeTileTriangle(const TriSetup& t, const Tile& tile, const GridSpec& grid, uint64_t* words)
{
    const Vec3i bd = tile.brickDims();
    forEachOverlap(t, tile, grid, [&](int x, int y, int z) {
        const int lx = x - tile.origin[0], ly = y - tile.origin[1], lz = z - tile.origin[2];
        const size_t brick = (size_t(lx >> 3) * bd[1] + (ly >> 3)) * bd[2] + (lz >> 3);
        const uint32_t bit = brickBit(lx, ly, lz);
        words[brick * 8 + (bit >> 6)] |= uint64_t(1) << (bit & 63);
    });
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
