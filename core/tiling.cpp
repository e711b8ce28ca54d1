#include "core/tiling.h"

#include "core/grid.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

namespace vox
{

namespace
{
// In int64: dims is at most kMaxGridDim once checkGrid has passed, but the arithmetic must not overflow before that.
int64_t paddedDim(const GridSpec& grid, int a)
{
    return (int64_t(grid.dims[a]) + kBrickDim - 1) / kBrickDim * kBrickDim;
}

// floor(value) as an int clamped to [lo, hi]; NaN (a record whose plane could not be computed) gives `fallback`.
int clampedFloor(double value, int lo, int hi, int fallback)
{
    if (std::isnan(value))
        return fallback;
    return int(std::clamp(std::floor(value), double(lo), double(hi)));
}
} // namespace

Tile TileLattice::tile(int i, int j, int k) const
{
    Tile t;
    const int idx[3] = {i, j, k};
    for (int a = 0; a < 3; ++a)
    {
        const int64_t origin = int64_t(idx[a]) * step[a];
        t.origin[a] = int32_t(origin);
        t.dims[a] = int32_t(std::min<int64_t>(step[a], paddedDim(grid, a) - origin));
    }
    return t;
}

TileLattice planTiles(const GridSpec& grid, const Vec3i& maxDims)
{
    // A grid that placeGrid would refuse (non-finite, over kMaxGridDim) must not reach the int arithmetic below:
    // --bounds -1e308 .. 1e308 once overflowed it here (UBSan) and then asked for an impossible vector.
    checkGrid(grid);
    TileLattice l;
    l.grid = grid;
    for (int a = 0; a < 3; ++a)
    {
        const int padded = int(paddedDim(grid, a));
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
        // A record's box is clamped to the grid by setupTriangles; clamped again to the lattice here, so that a
        // record from elsewhere can only cost tiles that exist.
        auto tileOf = [&](int32_t voxel, int a) { return std::clamp(voxel / step[a], 0, count[a] - 1); };
        const int u0 = tileOf(t.lo[au], au), u1 = tileOf(t.hi[au], au);
        const int v0 = tileOf(t.lo[av], av), v1 = tileOf(t.hi[av], av);
        const int w0 = tileOf(t.lo[w], w), w1 = tileOf(t.hi[w], w);
        for (int tu = u0; tu <= u1; ++tu)
            for (int tv = v0; tv <= v1; ++tv)
            {
                int k0 = w0, k1 = w1;
                if (w1 > w0)
                {
                    // Plane depth over the footprint clipped to the box; one voxel of slack covers rounding.
                    double lo, hi;
                    planeDepthExtent(
                        t, double(std::max<int64_t>(int64_t(tu) * step[au], t.lo[au]) - t.lo[au]),
                        double(std::min<int64_t>(int64_t(tu + 1) * step[au], int64_t(t.hi[au]) + 1) - t.lo[au]),
                        double(std::max<int64_t>(int64_t(tv) * step[av], t.lo[av]) - t.lo[av]),
                        double(std::min<int64_t>(int64_t(tv + 1) * step[av], int64_t(t.hi[av]) + 1) - t.lo[av]), lo,
                        hi);
                    // Converted only after clamping (a NaN or huge depth made int() undefined); an unknown depth
                    // range keeps the whole box, which can only add tiles, never lose voxels.
                    if (lo <= hi) // else NaN: planeDepthExtent's min/max skip NaNs and leave lo > hi
                    {
                        k0 = clampedFloor((t.lo[w] + lo - 1.0) / step[w], w0, w1, w0);
                        k1 = clampedFloor((t.lo[w] + hi + 1.0) / step[w], w0, w1, w1);
                    }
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
