#pragma once
// Splitting a grid into tiles (boxes of whole 8^3 bricks) and binning triangle records to the tiles they can
// touch. The GPU path and the CPU reference share this, so a tiled run and a one-tile run visit the same
// (triangle, voxel) pairs. Binning is sparse: only tiles some triangle reaches exist, so memory follows the
// surface even on grids of 10^15 voxels.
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

// The regular lattice of tiles covering a grid.
struct TileLattice
{
    GridSpec grid;
    Vec3i step{8, 8, 8};  // tile size in voxels (multiples of 8)
    Vec3i count{1, 1, 1}; // tiles per axis

    uint64_t total() const { return uint64_t(count[0]) * count[1] * count[2]; }
    // Tile (i, j, k) of the lattice; the last one on each axis is cut to the padded grid.
    Tile tile(int i, int j, int k) const;
};

// Tiles of at most maxDims voxels per axis (each rounded down to a multiple of 8, at least 8).
TileLattice planTiles(const GridSpec& grid, const Vec3i& maxDims);

struct BinnedTile
{
    Tile tile;
    std::vector<uint32_t> tris; // indices of the records that can touch the tile, increasing
};

// The tiles that some record can touch, in x-major lattice order. A record goes to the tiles its voxel box
// meets whose depth range (along its dominant axis, over the tile's footprint) its plane can cross: a large
// slanted triangle is not binned to every tile of its bounding box.
std::vector<BinnedTile> binTriangles(const std::vector<TriSetup>& tris, const TileLattice& lattice);

// Appends the non-empty bricks of a dense brick-major bit buffer (8 uint64 words a brick; brick (i,j,k)
// of the tile at index (i*BY + j)*BZ + k) to `out`, with brick coordinates offset by the tile's origin.
void appendBricks(const uint64_t* words, const Tile& tile, std::vector<Brick>& out);

} // namespace vox
