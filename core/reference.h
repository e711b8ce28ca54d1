#pragma once
// The exact CPU voxelizer: every voxel that passes the triangle/box overlap test of some triangle
// (triangle_setup.h). Multithreaded with TBB over tiles; no Vulkan. The oracle every GPU mode is held to.
#include "core/triangle_setup.h"
#include "core/voxel_set.h"

namespace vox
{

// Throws CancelledError when a cancellation is requested (core/cancel.h), polled between tiles.
VoxelSet voxelizeReference(const std::vector<TriSetup>& tris, const GridSpec& grid);

// One triangle, brute force over its whole bounding box (for tests of the column enumeration).
void voxelizeTriangleBruteForce(const TriSetup& tri, std::vector<Vec3i>& out);

} // namespace vox
