#pragma once
// A sparse set of occupied voxels: 8x8x8 bricks, the layout of an OpenVDB leaf node, so writers can hand
// bricks to OpenVDB leaves directly and memory grows with the surface, not the volume.
#include "core/grid.h"
#include "shaders/interface.h"

#include <bit>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

namespace vox
{

// The shaders write bricks of the same size (shaders/interface.h).
constexpr int kBrickLog2 = VOX_BRICK_LOG2;
constexpr int kBrickDim = 1 << kBrickLog2;

// Bit offset of a voxel inside its brick; the same order as openvdb::LeafNode<T,3>::coordToOffset:
// x is the slowest, z the fastest.
inline uint32_t brickBit(int x, int y, int z)
{
    return uint32_t((x & 7) << 6 | (y & 7) << 3 | (z & 7));
}

// The position of bit `bit` among the set bits of an 8-word brick mask (Brick::bits, an OpenVDB leaf's value mask):
// how many set bits lie below it, i.e. its rank in canonical order inside the brick.
inline uint32_t rankInBrick(const uint64_t* bits, uint32_t bit)
{
    uint32_t n = 0;
    for (uint32_t w = 0; w < (bit >> 6); ++w)
        n += uint32_t(std::popcount(bits[w]));
    return n + uint32_t(std::popcount(bits[bit >> 6] & ((uint64_t(1) << (bit & 63)) - 1)));
}

struct Brick
{
    Vec3i coord{0, 0, 0}; // brick index: voxel (x,y,z) lies in brick (x>>3, y>>3, z>>3)
    uint64_t bits[VOX_BRICK_WORDS / 2]{}; // bit brickBit(x,y,z): word x&7, bit (y&7)*8 + (z&7)

    bool test(int x, int y, int z) const { uint32_t b = brickBit(x, y, z); return (bits[b >> 6] >> (b & 63)) & 1u; }
    void set(int x, int y, int z) { uint32_t b = brickBit(x, y, z); bits[b >> 6] |= uint64_t(1) << (b & 63); }
    bool empty() const
    {
        uint64_t any = 0;
        for (uint64_t w : bits)
            any |= w;
        return any == 0;
    }
    uint32_t count() const
    {
        uint32_t n = 0;
        for (uint64_t w : bits)
            n += uint32_t(std::popcount(w));
        return n;
    }
};

// Canonical order: bricks sorted by (x, y, z) brick coordinate, no empty brick, no duplicate.
// Voxels are visited in that brick order, then by brickBit (x, then y, then z inside the brick).
class VoxelSet
{
public:
    VoxelSet() = default;
    explicit VoxelSet(const GridSpec& grid) : mGrid(grid) {}

    const GridSpec& grid() const { return mGrid; }
    const std::vector<Brick>& bricks() const { return mBricks; }
    std::vector<Brick>& mutableBricks() { return mBricks; }

    // Sorts, merges duplicate bricks (OR) and drops empty ones; call after filling mutableBricks() freely.
    void canonicalize();
    uint64_t count() const;
    bool contains(int x, int y, int z) const;
    // Visits every occupied voxel in canonical order.
    void forEach(const std::function<void(int, int, int)>& visit) const;
    // Bounding box of the occupied voxels (inclusive); false if empty.
    bool bbox(Vec3i& lo, Vec3i& hi) const;

    // Builds a set from a list of voxel coordinates (any order, duplicates allowed).
    static VoxelSet fromVoxels(const GridSpec& grid, const std::vector<Vec3i>& voxels);

private:
    GridSpec mGrid;
    std::vector<Brick> mBricks;
};

// Where each brick's voxels start in canonical order (VoxelSet::forEach) when `bricks` are a set's canonical bricks:
// starts[i] = the voxels of bricks 0..i-1. A voxel's canonical index is starts[brick] + rankInBrick(bits, bit).
std::vector<uint64_t> brickStarts(std::span<const Brick> bricks);

// Canonical digest of a voxel set: FNV-1a 64 over the occupied coordinates (three little-endian int32 each)
// in canonical order. Independent of file format.
uint64_t voxelHash(const VoxelSet& set);

// Differences between two sets on the same grid.
struct SetDiff
{
    uint64_t countA = 0, countB = 0, onlyA = 0, onlyB = 0, both = 0;
    double iou() const { uint64_t u = both + onlyA + onlyB; return u ? double(both) / double(u) : 1.0; }
};
SetDiff diff(const VoxelSet& a, const VoxelSet& b);

} // namespace vox
