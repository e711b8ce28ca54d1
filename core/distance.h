#pragma once
// Narrow-band signed distance fields (--sdf HALF_WIDTH) on the CPU, multithreaded with TBB, tiled; no Vulkan, no
// I/O. The sign is the inside rule of core/solid.h.
#include "core/grid.h"
#include "core/mesh.h"
#include "core/voxel_set.h"

#include <cstdint>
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

// The exact Euclidean distance from every voxel centre within halfWidth voxels of a triangle (of the mesh's
// triangles, including those outside the grid) to the nearest triangle, times the voxel size, negative where
// insideVoxels says inside. Throws CancelledError.
DistanceField signedDistance(const Mesh& mesh, const GridSpec& grid, double halfWidth);

// Squared distance from point p to triangle (a, b, c), exact in double (Ericson, "Real-Time Collision Detection",
// 5.1.5, closest point by Voronoi regions); shared by signedDistance and the tests' brute force.
double pointTriangleDistance2(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c);

} // namespace vox
