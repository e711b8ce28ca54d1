#include "core/tiling.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

namespace vox
{

namespace
{
int paddedDim(const GridSpec& grid, int a)
{
    return (grid.dims[a] + kBrickDim - 1) / kBrickDim * kBrickDim;
}
} // namespace

Tile TileLattice::tile(int i, int j, int k) const
{
    Tile t;
    const int idx[3] = {i, j, k};
    for (int a = 0; a < 3; ++a)
    {
        t.origin[a] = idx[a] * step[a];
        t.dims[a] = std::min(step[a], paddedDim(grid, a) - t.origin[a]);
    }
    return t;
}

TileLattice planTiles(const GridSpec& grid, const Vec3i& maxDims)
{
    TileLattice l;
    l.grid = grid;
    for (int a = 0; a < 3; ++a)
    {
        const int padded = paddedDim(grid, a);
        l.step[a] = std::max(kBrickDim, std::min(maxDims[a] / kBrickDim * kBrickDim, padded));
        l.count[a] = (padded + l.step[a] - 1) / l.step[a];
    }
    return l;
}

std::vector<BinnedTile> binTriangles(const std::vector<TriSetup>& tris, const TileLattice& lattice)
{
    const Vec3i& step = lattice.step;
    const Vec3i& count = lattice.count;
    auto key = [&](int64_t x, int64_t y, int64_t z) { return uint64_t((x * count[1] + y) * count[2] + z); };
    std::unordered_map<uint64_t, std::vector<uint32_t>> bins;
    for (uint32_t i = 0; i < tris.size(); ++i)
    {
        const TriSetup& t = tris[i];
        const int w = t.lo[3];
        int au, av;
        projectionAxes(w, au, av);
        const int u0 = t.lo[au] / step[au], u1 = t.hi[au] / step[au];
        const int v0 = t.lo[av] / step[av], v1 = t.hi[av] / step[av];
        const int w0 = t.lo[w] / step[w], w1 = t.hi[w] / step[w];
        for (int tu = u0; tu <= u1; ++tu)
            for (int tv = v0; tv <= v1; ++tv)
            {
                int k0 = w0, k1 = w1;
                if (w1 > w0)
                {
                    // Plane depth over the footprint clipped to the box; one voxel of slack covers rounding.
                    double lo, hi;
                    planeDepthExtent(t, std::max(tu * step[au], t.lo[au]) - t.lo[au],
                                     std::min((tu + 1) * step[au], t.hi[au] + 1) - t.lo[au],
                                     std::max(tv * step[av], t.lo[av]) - t.lo[av],
                                     std::min((tv + 1) * step[av], t.hi[av] + 1) - t.lo[av], lo, hi);
                    k0 = std::max(w0, int(std::floor((t.lo[w] + lo - 1.0) / step[w])));
                    k1 = std::min(w1, int(std::floor((t.lo[w] + hi + 1.0) / step[w])));
                }
                int c[3];
                c[au] = tu;
                c[av] = tv;
                for (int tw = k0; tw <= k1; ++tw)
                {
                    c[w] = tw;
                    bins[key(c[0], c[1], c[2])].push_back(i);
                }
            }
    }
    std::vector<uint64_t> keys;
    keys.reserve(bins.size());
    for (const auto& [k, v] : bins)
        keys.push_back(k);
    std::sort(keys.begin(), keys.end());
    std::vector<BinnedTile> out;
    out.reserve(keys.size());
    for (uint64_t k : keys)
    {
        const int z = int(k % uint64_t(count[2]));
        const int y = int(k / uint64_t(count[2]) % uint64_t(count[1]));
        const int x = int(k / (uint64_t(count[1]) * uint64_t(count[2])));
        out.push_back({lattice.tile(x, y, z), std::move(bins[k])});
    }
    return out;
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
