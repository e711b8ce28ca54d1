#pragma once
// Solid voxelization (--fill solid) on the CPU, multithreaded with TBB, tiled; no Vulkan, no I/O. The signed
// distance fields (--sdf) built on its inside rule are in core/distance.h.
//
// The inside rule (README "Solid fill and distance fields"). For a point p and a ray r from p, the signed crossing
// count c_r(p) adds +1 for each triangle the ray leaves through (facing along the ray) and -1 for each it enters
// through. For a closed mesh c_r(p) is the same for every ray and equals the winding number w(p); the generalized
// winding number (Jacobson, Kavan & Sorkine-Hornung 2013) is exactly the mean of c_r over all directions, so a
// mean over a few rays is a quadrature of it that is exact on closed meshes. We take the six axis rays (+-x, +-y,
// +-z) through each voxel centre, clamp each count to [-1, 1] and sum:
//   v(p) = sum over the 6 rays of clamp(c_r(p), -1, 1),   inside  <=>  |v(p)| >= 3.
// On a closed mesh every ray gives w(p), so inside <=> w(p) != 0 <=> |w| >= 1/2: exactly the parity interior of a
// watertight, consistently oriented mesh; an inverted mesh (w = -1) fills too; a cavity of opposite orientation
// (w = 0 inside it) stays empty; nested or overlapping shells of one orientation (w = 2) fill their union. On an open
// mesh a hole of a few voxels changes the rays through it only (at most one or two of the six), so the interior
// stays inside and the outside stays out; clamping keeps one ray through many stacked sheets from deciding alone.
//
// The counts come per column (Eisemann & Decoret 2008, "Single-pass GPU solid voxelization for real-time
// applications", with signed counts instead of XOR): a triangle projected along axis a covers the columns whose
// centre lies inside its projection, and its crossing at depth d counts for the voxel centres at or beyond d
// (k + 1/2 >= d). Ties, exactly: vertices are snapped to 2^-20 voxel in fixed point and the 2-D inside test is
// integer arithmetic with the top-left rule (a centre on an edge belongs to the triangle whose interior lies on
// its +u side, or +v side for an edge along u), so a column through a shared edge or vertex of a closed mesh is
// counted exactly once. A voxel centre exactly on a face counts that crossing on the down ray: the solid of an
// axis-aligned box [lo, hi] is the half-open [lo, hi) of the grid convention on every axis.
#include "core/grid.h"
#include "core/mesh.h"
#include "core/voxel_set.h"

namespace vox
{

// Voxels whose centre is inside the mesh by the rule above (the surface voxels are not added; fillSolid does).
// Every triangle counts, also those outside the grid (a crossing beyond the grid still decides the rays). Throws
// CancelledError when a cancellation is requested (core/cancel.h).
VoxelSet insideVoxels(const Mesh& mesh, const GridSpec& grid);

// --fill solid: the surface voxels of any mode together with insideVoxels.
VoxelSet fillSolid(const Mesh& mesh, const VoxelSet& surface);
// The same from insideVoxels computed already (a bake computes it beside the surface): their union, on one grid,
// in inside's storage (move it in).
VoxelSet fillSolid(VoxelSet inside, const VoxelSet& surface);

// The six clamped ray counts of one point (voxel units of `grid`), by brute force over every triangle with the same
// snapping and tie rules: the oracle of the tests. Returns v(p).
int insideVote(const Mesh& mesh, const GridSpec& grid, const Vec3i& voxel);

} // namespace vox
