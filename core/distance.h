#pragma once
// Narrow-band signed distance fields (--sdf HALF_WIDTH) on the CPU, multithreaded with TBB, tiled; no Vulkan, no
// I/O. The sign is the inside rule of core/solid.h.
#include "core/grid.h"
#include "core/mesh.h"
#include "core/voxel_set.h"

#include <cstdint>
#include <functional>
#include <vector>

namespace vox
{

// Largest --sdf half width accepted, in voxels.
constexpr double kMaxSdfHalfWidth = 64;
constexpr double kDefaultSdfHalfWidth = 3;

// Voxels of an 8^3 brick (an OpenVDB leaf's SIZE).
constexpr int kBrickVoxels = kBrickDim * kBrickDim * kBrickDim;

// One 8^3 brick of a narrow-band distance field, an OpenVDB FloatTree leaf (brickBit order) held compactly: only
// the band voxels' values are stored, in DistanceField::values; the other voxels are -background where the inside
// rule says inside and +background elsewhere, so `inside` and the background give them. A band brick is a third
// active at most on typical meshes (37% on the bunny at 1024^3), so this is ~150 bytes plus 4 an active voxel
// against 2124 bytes a brick: the first-touched pages of the pool are the stage's main memory cost.
struct DistanceBrick
{
    Vec3i coord{0, 0, 0};
    uint64_t active[8]{}; // the band voxels: exact distance < half width
    uint64_t inside[8]{}; // the inside rule's bits (insideVoxels) in this brick: the sign of its inactive voxels
    uint64_t offset = 0;  // its active voxels' values are values[offset, offset + popcount(active)), brickBit order
};

struct DistanceField
{
    GridSpec grid;
    double halfWidth = kDefaultSdfHalfWidth; // voxels
    float background = 0;                    // halfWidth * voxel size (world units)
    std::vector<DistanceBrick> bricks;       // canonical (x, y, z) brick order, each with at least one active voxel
    std::vector<float> values;               // the bricks' active values (world units, negative inside), in order
    VoxelSet inside;                         // insideVoxels: the sign of every voxel, band or not
    uint64_t activeCount() const;
    // The value at bit `bit` (brickBit order) of brick b: its band distance, else -background inside and +background
    // outside.
    float value(const DistanceBrick& b, uint32_t bit) const;
    // All kBrickVoxels values of brick b in brickBit order into out: the buffer of the OpenVDB leaf it stands for.
    void expand(const DistanceBrick& b, float* out) const;
    // The value a dense volume holds at voxel (x, y, z): the band's distance, else -background inside and
    // +background outside.
    float at(int x, int y, int z) const;
};

// Doubles of one triangle in BandDeviceInput::tris: its corners p0, p1, p2 (voxel units); its frame's origin a and
// axes e0, e1, n; the planar triangle's edges su[3], sv[3], du[3], dv[3], len[3] (core/distance.cpp, PlanarTri); its
// band box lo (3), hi (3) as exact integers; 1 where the frame is used (else 0: a sliver, Ericson's closest point).
constexpr int kBandTriDoubles = 44;
constexpr int kBandTriP = 0, kBandTriA = 9, kBandTriAxis = 12, kBandTriPlanar = 21, kBandTriLo = 36, kBandTriHi = 39,
              kBandTriFlat = 42;
// Side of the distance band's tiles, in voxels: a tile's 4^3 bricks are the bits of one word.
constexpr int kBandTile = 32;

// The distance band's work as a device pass (gpu/distance_pass.h) takes it: the triangles, the (tile, triangle)
// pairs of the tiles their band boxes meet, and the tiles with the bricks those boxes touch.
struct BandDeviceInput
{
    double halfWidth = 0;
    std::vector<double> tris;         // kBandTriDoubles a triangle
    std::vector<uint32_t> pairs;      // (triangle, tile) a pair, in tile order
    std::vector<size_t> tilePairs;    // tile g's pairs are [tilePairs[g], tilePairs[g + 1])
    std::vector<int32_t> tiles;       // 4 a tile: its origin (voxels) and its first brick among all touched ones
    std::vector<uint64_t> touched;    // a tile's touched bricks: bit (bx * 4 + by) * 4 + bz, brick (bx, by, bz)
    size_t bricks = 0;                // touched bricks of all tiles
};

// A device that computes the band's squared distances for signedDistance.
class BandDevice
{
public:
    virtual ~BandDevice() = default;
    // The band of a range of tiles: for each of their touched bricks (the tiles in order, a tile's bricks by bit) the
    // voxels whose squared distance (voxel units; the least over the tile's triangles) is below halfWidth^2, as 16
    // mask words in brickBit order, and those squared distances in brickBit order from values + offsets[brick].
    struct Window
    {
        size_t tileBegin, tileEnd;
        const uint32_t* masks;   // 16 a brick
        const uint32_t* offsets; // one a brick
        const double* values;
    };
    // Called for consecutive windows that cover every tile. run() is called once the band is planned, so a device
    // still starting has had that long.
    using Done = std::function<void(const Window&)>;
    virtual void run(const BandDeviceInput& in, const Done& done) = 0;
    // Set by signedDistance: how long the finished band waited for the inside rule (running on the CPU meanwhile).
    double insideWaitMs = 0;
};

// The exact Euclidean distance from every voxel centre within halfWidth voxels of a triangle (of the mesh's
// triangles, including those outside the grid) to the nearest triangle, times the voxel size, negative where
// insideVoxels says inside. With a device, the squared distances come from it (the inside rule runs on the CPU
// meanwhile) and the rest is the same. Throws CancelledError.
DistanceField signedDistance(const Mesh& mesh, const GridSpec& grid, double halfWidth, BandDevice* device = nullptr);

// Squared distance from point p to triangle (a, b, c), exact in double (Ericson, "Real-Time Collision Detection",
// 5.1.5, closest point by Voronoi regions); shared by signedDistance and the tests' brute force.
double pointTriangleDistance2(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c);

} // namespace vox
