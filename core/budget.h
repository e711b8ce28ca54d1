#pragma once
// The output's size, estimated before any voxelization: a 48-byte triangle at -r 100000 makes ~5 * 10^9 surface
// voxels, minutes of work and gigabytes of bricks before anything can fail. The estimate is a few floating-point
// operations per triangle, so the check costs milliseconds where the run it prevents costs minutes.
#include "core/grid.h"
#include "core/mesh.h"

#include <cstdint>

namespace vox
{

// Default limit of checkOutputBudget (--max-voxels): 2^32 occupied voxels. A plane-like surface costs about one
// byte of bricks per voxel (72-byte bricks of 512 voxels, ~64 of them on), so this is ~4-6 GiB of host memory
// for the voxel set at worst; the 16384^3 Stanford bunny (9.2 * 10^8 voxels) fits with room to spare.
constexpr uint64_t kDefaultMaxVoxels = uint64_t(1) << 32;
// Defaults of io::LoadOptions (--max-input-bytes, --max-triangles), defined here so Settings shares them; what they
// mean: io/mesh_loader.h.
constexpr uint64_t kDefaultMaxInputBytes = uint64_t(4) << 30;
constexpr uint64_t kDefaultMaxTriangles = uint64_t(1) << 25;

// An upper-ish estimate of the voxels the triangles occupy on `grid`, conservative surface (the thin surface has
// fewer). Per triangle, in voxel units: the volume of the triangle swept by a voxel-sized cube (Steiner's formula
// for a flat region, a polygon with area A, perimeter P and unit normal n, and the unit cube:
//   A * (|nx| + |ny| + |nz|) + P * sqrt(3) + 8,
// the first term the voxels its plane crosses, the second those along its edges, 8 a point's worst case), capped
// by the voxels of its bounding box clipped to the grid. Triangles sharing voxels are counted once each, so the sum
// overestimates meshes of small triangles (up to ~8x at a few triangles per voxel) and is close (within a few
// percent above) for large ones; the total is capped at the grid's voxel count. Non-finite triangles count 0.
uint64_t estimateSurfaceVoxels(const Mesh& mesh, const GridSpec& grid);

// Throws UnsupportedError (exit 5) when estimateSurfaceVoxels(mesh, grid) exceeds maxVoxels, with a message naming
// the estimate, the grid, the limit and --max-voxels. Call it after placeGrid and before voxelizing.
void checkOutputBudget(const Mesh& mesh, const GridSpec& grid, uint64_t maxVoxels = kDefaultMaxVoxels);

} // namespace vox
