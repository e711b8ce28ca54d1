#include "core/tiling.h"

#include <algorithm>

namespace vox
{

std::vector<Tile> planTiles(const GridSpec& grid, const Vec3i& maxDims)
{
    Vec3i step, count;
    for (int a = 0; a < 3; ++a)
    {
        const int padded = (grid.dims[a] + kBrickDim - 1) / kBrickDim * kBrickDim;
        step[a] = std::max(kBrickDim, std::min(maxDims[a] / kBrickDim * kBrickDim, padded));
        count[a] = (padded + step[a] - 1) / step[a];
    }
    std::vector<Tile> tiles;
    tiles.reserve(size_t(count[0]) * count[1] * count[2]);
    for (int i = 0; i < count[0]; ++i)
        for (int j = 0; j < count[1]; ++j)
            for (int k = 0; k < count[2]; ++k)
            {
                Tile t;
                const int idx[3] = {i, j, k};
                for (int a = 0; a < 3; ++a)
                {
                    t.origin[a] = idx[a] * step[a];
                    const int padded = (grid.dims[a] + kBrickDim - 1) / kBrickDim * kBrickDim;
                    t.dims[a] = std::min(step[a], padded - t.origin[a]);
                }
                tiles.push_back(t);
            }
    return tiles;
}

std::vector<std::vector<uint32_t>> binTriangles(const std::vector<TriSetup>& tris, const std::vector<Tile>& tiles)
{
    std::vector<std::vector<uint32_t>> bins(tiles.size());
    if (tiles.empty())
        return bins;
    // Tiles form a regular lattice (planTiles) whose first tile has the full step: index ranges directly.
    const Vec3i step = tiles[0].dims;
    Vec3i count{1, 1, 1};
    for (const Tile& t : tiles)
        for (int a = 0; a < 3; ++a)
            count[a] = std::max(count[a], t.origin[a] / step[a] + 1);
    for (uint32_t i = 0; i < tris.size(); ++i)
    {
        const TriSetup& t = tris[i];
        int lo[3], hi[3];
        for (int a = 0; a < 3; ++a)
        {
            lo[a] = std::min(t.lo[a] / step[a], count[a] - 1);
            hi[a] = std::min(t.hi[a] / step[a], count[a] - 1);
        }
        for (int x = lo[0]; x <= hi[0]; ++x)
            for (int y = lo[1]; y <= hi[1]; ++y)
                for (int z = lo[2]; z <= hi[2]; ++z)
                    bins[(size_t(x) * count[1] + y) * count[2] + z].push_back(i);
    }
    return bins;
}

void appendBricks(const uint64_t* words, const Tile& tile, std::vector<Brick>& out)
{
    const Vec3i bd = tile.brickDims();
    const uint64_t* w = words;
    for (int i = 0; i < bd[0]; ++i)
        for (int j = 0; j < bd[1]; ++j)
            for (int k = 0; k < bd[2]; ++k, w += 8)
            {
                uint64_t any = 0;
                for (int q = 0; q < 8; ++q)
                    any |= w[q];
                if (!any)
                    continue;
                Brick b;
                b.coord = {tile.origin[0] / kBrickDim + i, tile.origin[1] / kBrickDim + j,
                           tile.origin[2] / kBrickDim + k};
                std::copy(w, w + 8, b.bits);
                out.push_back(b);
            }
}

} // namespace vox
