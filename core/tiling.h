#pragma once
// Splitting a grid into tiles (boxes of whole 8^3 bricks) and binning triangle records to the tiles
// their voxel bounding boxes touch. The GPU path and the CPU reference share this, so a tiled run and a
// one-tile run visit the same (triangle, voxel) pairs.
#include "core/triangle_setup.h"
#include "core/voxel_set.h"

#include <cstdint>
#include <vector>

namespace vox
{

struct Tile
{
    Vec3i origin{0, 0, 0}; // first voxel, a multiple of 8 on each axis
    Vec3i dims{0, 0, 0};   // voxels, multiples of 8 (may run past the grid; voxels beyond it are never set)
    Vec3i brickDims() const { return {dims[0] / kBrickDim, dims[1] / kBrickDim, dims[2] / kBrickDim}; }
    uint64_t brickCount() const { auto b = brickDims(); return uint64_t(b[0]) * b[1] * b[2]; }
};

// Tiles of at most maxDims voxels per axis (each rounded down to a multiple of 8, at least 8), covering
// the grid, in x-major order.
std::vector<Tile> planTiles(const GridSpec& grid, const Vec3i& maxDims);

// For each tile, the indices of the records whose [lo, hi] box intersects it, in increasing order.
// `tiles` must come from planTiles.
std::vector<std::vector<uint32_t>> binTriangles(const std::vector<TriSetup>& tris, const std::vector<Tile>& tiles);

// Appends the non-empty bricks of a dense brick-major bit buffer (8 uint64 words a brick; brick (i,j,k)
// of the tile at index (i*BY + j)*BZ + k) to `out`, with brick coordinates offset by the tile's origin.
void appendBricks(const uint64_t* words, const Tile& tile, std::vector<Brick>& out);

} // namespace vox
