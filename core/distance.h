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

// One 8^3 brick of a narrow-band distance field, in the layout of an OpenVDB FloatTree leaf (brickBit order).
struct DistanceBrick
{
    Vec3i coord{0, 0, 0};
    uint64_t active[8]{}; // the band voxels: exact distance < half width
    float value[512]{};   // world units, negative inside; inactive voxels hold -background inside, +background outside
};

struct DistanceField
{
    GridSpec grid;
    double halfWidth = kDefaultSdfHalfWidth; // voxels
    float background = 0;                    // halfWidth * voxel size (world units)
    std::vector<DistanceBrick> bricks;       // canonical (x, y, z) brick order, each with at least one active voxel
    VoxelSet inside;                         // insideVoxels: the sign of every voxel, band or not
    uint64_t activeCount() const;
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
