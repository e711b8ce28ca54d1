#pragma once
// Grid placement. Convention (documented in the README): voxel (i,j,k) is the half-open world box
// [o + i*s, o + (i+1)*s) on each axis, so a face lying exactly on a grid plane marks the voxels on its
// positive side only. Voxel centres are o + (i + 0.5)*s.
#include "core/mesh.h"

#include <optional>

namespace vox
{

struct GridSpec
{
    Vec3d origin{0, 0, 0}; // world-space corner of voxel (0,0,0)
    double voxelSize = 1;  // world units, the same on every axis
    Vec3i dims{0, 0, 0};   // voxels per axis

    uint64_t voxelCount() const { return uint64_t(dims[0]) * uint64_t(dims[1]) * uint64_t(dims[2]); }
    // World position -> voxel units (continuous, grid-local).
    double toVoxel(double world, int axis) const { return (world - origin[axis]) / voxelSize; }
    bool operator==(const GridSpec&) const = default;
};

// Voxels along the longest axis when neither a resolution nor a voxel size is asked for.
constexpr int kDefaultResolution = 256;

struct GridRequest
{
    std::optional<int> resolution;  // voxels along the longest axis of the bounds (kDefaultResolution if neither)
    std::optional<double> voxelSize; // world units
    std::optional<Aabb> bounds;     // fixed world box; else the mesh bounds
    int pad = 0;                    // extra voxels on every side
};

// Largest grid dimension accepted before any device limit is considered (keeps index math in int32).
constexpr int kMaxGridDim = 1 << 20;

// Voxel boundaries o + i*s are computed in double: past 2^40 voxels from the world origin (|coordinate| / s), a
// double resolves less than 1/4096 of a voxel and voxels near the grid's far side would land in neighbours.
constexpr double kMaxCoordinateInVoxels = 1099511627776.0; // 2^40

// Places the grid. With mesh bounds, the closed box [min, max] always lies inside the grid: with
// --resolution N the voxel size is longest/N enlarged by one part in 2^20 (kMaxGridDim), so that faces on the far
// bounds fall inside voxel N-1 instead of a voxel N past the grid. With explicit --bounds the grid is
// the half-open box [min, max) itself. Throws UsageError (naming the options) for a zero, negative or non-finite
// size, a resolution < 1, inverted bounds or bounds whose extent overflows, a grid over kMaxGridDim, or a grid
// that checkGrid() refuses (an origin or far corner that is not finite, a voxel too small for its coordinates).
GridSpec placeGrid(const Aabb& meshBounds, const GridRequest& request);

// Throws UsageError unless `grid` is usable: dims in [1, kMaxGridDim], a finite voxel size > 0, a finite origin
// and far corner (origin + dims * size), and no coordinate of the grid more than kMaxCoordinateInVoxels voxels
// from the world origin. placeGrid's results always pass; planTiles checks the grids it is given.
void checkGrid(const GridSpec& grid);

} // namespace vox
