#include "core/voxel_set.h"

#include <algorithm>
#include <tuple>

namespace vox
{

namespace
{
bool brickLess(const Brick& a, const Brick& b)
{
    return std::tie(a.coord[0], a.coord[1], a.coord[2]) < std::tie(b.coord[0], b.coord[1], b.coord[2]);
}
} // namespace

void VoxelSet::canonicalize()
{
    std::sort(mBricks.begin(), mBricks.end(), brickLess);
    size_t out = 0;
    for (size_t i = 0; i < mBricks.size(); ++i)
    {
        if (out > 0 && mBricks[out - 1].coord == mBricks[i].coord)
        {
            for (int w = 0; w < 8; ++w)
                mBricks[out - 1].bits[w] |= mBricks[i].bits[w];
            continue;
        }
        mBricks[out++] = mBricks[i];
    }
    mBricks.resize(out);
    std::erase_if(mBricks, [](const Brick& b) { return b.empty(); });
}

uint64_t VoxelSet::count() const
{
    uint64_t n = 0;
    for (const Brick& b : mBricks)
        n += b.count();
    return n;
}

bool VoxelSet::contains(int x, int y, int z) const
{
    Brick key;
    key.coord = {x >> kBrickLog2, y >> kBrickLog2, z >> kBrickLog2};
    auto it = std::lower_bound(mBricks.begin(), mBricks.end(), key, brickLess);
    return it != mBricks.end() && it->coord == key.coord && it->test(x, y, z);
}

void VoxelSet::forEach(const std::function<void(int, int, int)>& visit) const
{
    for (const Brick& b : mBricks)
        for (int w = 0; w < 8; ++w)
        {
            uint64_t word = b.bits[w];
            while (word)
            {
                const int bit = std::countr_zero(word);
                word &= word - 1;
                visit(b.coord[0] * kBrickDim + w, b.coord[1] * kBrickDim + (bit >> 3), b.coord[2] * kBrickDim + (bit & 7));
            }
        }
}

bool VoxelSet::bbox(Vec3i& lo, Vec3i& hi) const
{
    if (mBricks.empty())
        return false;
    lo = {INT32_MAX, INT32_MAX, INT32_MAX};
    hi = {INT32_MIN, INT32_MIN, INT32_MIN};
    forEach([&](int x, int y, int z) {
        const int c[3] = {x, y, z};
        for (int i = 0; i < 3; ++i)
        {
            lo[i] = std::min(lo[i], c[i]);
            hi[i] = std::max(hi[i], c[i]);
        }
    });
    return true;
}

VoxelSet VoxelSet::fromVoxels(const GridSpec& grid, const std::vector<Vec3i>& voxels)
{
    VoxelSet set(grid);
    auto& bricks = set.mutableBricks();
    bricks.reserve(voxels.size());
    for (const Vec3i& v : voxels)
    {
        Brick b;
        b.coord = {v[0] >> kBrickLog2, v[1] >> kBrickLog2, v[2] >> kBrickLog2};
        b.set(v[0], v[1], v[2]);
        bricks.push_back(b);
    }
    set.canonicalize();
    return set;
}

uint64_t voxelHash(const VoxelSet& set)
{
    uint64_t h = 14695981039346656037ull;
    auto mix = [&h](int32_t v) {
        const auto u = uint32_t(v);
        for (int i = 0; i < 4; ++i)
        {
            h ^= (u >> (8 * i)) & 0xffu;
            h *= 1099511628211ull;
        }
    };
    set.forEach([&](int x, int y, int z) {
        mix(x);
        mix(y);
        mix(z);
    });
    return h;
}

SetDiff diff(const VoxelSet& a, const VoxelSet& b)
{
    SetDiff d;
    const auto& ba = a.bricks();
    const auto& bb = b.bricks();
    size_t i = 0, j = 0;
    while (i < ba.size() || j < bb.size())
    {
        if (j == bb.size() || (i < ba.size() && brickLess(ba[i], bb[j])))
        {
            d.onlyA += ba[i++].count();
        }
        else if (i == ba.size() || brickLess(bb[j], ba[i]))
        {
            d.onlyB += bb[j++].count();
        }
        else
        {
            for (int w = 0; w < 8; ++w)
            {
                d.both += uint64_t(std::popcount(ba[i].bits[w] & bb[j].bits[w]));
                d.onlyA += uint64_t(std::popcount(ba[i].bits[w] & ~bb[j].bits[w]));
                d.onlyB += uint64_t(std::popcount(~ba[i].bits[w] & bb[j].bits[w]));
            }
            ++i;
            ++j;
        }
    }
    d.countA = d.onlyA + d.both;
    d.countB = d.onlyB + d.both;
    return d;
}

std::vector<uint64_t> brickStarts(std::span<const Brick> bricks)
{
    std::vector<uint64_t> starts(bricks.size());
    uint64_t n = 0;
    for (size_t i = 0; i < bricks.size(); ++i)
    {
        starts[i] = n;
        n += bricks[i].count();
    }
    return starts;
}

} // namespace vox
