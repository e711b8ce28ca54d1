#pragma once
// Voxel outputs: OpenVDB .vdb, raw 3D texture .raw + NRRD .nhdr, binary PLY point cloud; and readers for
// all three (voxelize info / compare).
#include "core/attributes.h"
#include "core/distance.h"
#include "core/settings.h"
#include "core/voxel_set.h"

#include <optional>
#include <string>

namespace vox::io
{

// Installs SIGINT/SIGTERM/SIGHUP/SIGPIPE handlers that remove every unfinished temporary output file and then
// die of the signal as before, so an interrupted run leaves nothing behind (io/atomic_file.cpp).
void removeTemporariesOnSignal();

// .vdb, .raw, .nhdr, .ply, .binvox, .vox, .nvdb (case-insensitive); nullopt for anything else.
std::optional<Format> formatFromPath(const std::string& path);

// Checks, before any voxelization, that a grid can be written in `format`: a .raw within maxRawBytes (all the data
// files of the output together, with the attributes of `attributeMask` (AttributeBits): rawBytes), a .vdb voxel
// size that OpenVDB's transform accepts (it rejects scales whose cube is under 1e-15, about 1e-5).
// Throws UsageError with the way out.
void checkWritable(const std::string& path, Format format, const GridSpec& grid, uint64_t maxRawBytes,
                   uint32_t attributeMask = 0);

// The bytes of the data files a .raw output of `grid` with the attributes of `attributeMask` has: 1 a voxel
// (occupancy) or 4 (RGBA8 with colour), plus 3 with normals, 4 with materials. Saturates instead of overflowing.
uint64_t rawBytes(const GridSpec& grid, uint32_t attributeMask);

// Writes `set` with its grid and metadata. Files are written under a temporary name in the same folder and
// renamed into place only when complete, so a failure never leaves a partial file or clobbers an existing
// one. For Format::Raw, `path` may end in .raw or .nhdr: both files are written (the header names the raw
// file relative to itself). Throws IoError, UsageError when a raw file would exceed maxRawBytes or a
// metadata key is reserved (grid_*, OpenVDB's own names) or unsafe in a header line, RuntimeError for a
// voxel outside the grid.
void writeVoxels(const std::string& path, Format format, const VoxelSet& set, const Metadata& meta,
                 uint64_t maxRawBytes = uint64_t(4) << 30);
// The same, consuming the set: the .vdb writer reorders its bricks in place instead of copying them (no OpenVDB
// tree is built either, so memory stays at the bricks). `set` is left empty, also when the write fails.
void writeVoxels(const std::string& path, Format format, VoxelSet&& set, const Metadata& meta,
                 uint64_t maxRawBytes = uint64_t(4) << 30);

// The same with per-voxel attributes (README "Attributes in the outputs"): each vector whose bit is in attrs.mask
// holds set.count() entries in the set's canonical order, the others are empty (RuntimeError otherwise, before any
// file is touched). Empty attributes write exactly the bytes of the overloads above. Per format:
//   .vdb  beside "density", a Vec3s grid "color" (linear RGB), a Vec3s grid "normal" and an Int32 grid "material"
//         (background -1), on the same transform and active voxels;
//   .raw  with colour the volume is RGBA8 (sRGB, alpha 255 on occupied voxels, 0 elsewhere; NRRD sizes 4 X Y Z);
//         normals go to NAME.normal.raw/.nhdr (3 x int8, value / 127), materials to NAME.material.raw/.nhdr
//         (int32 little-endian, -1 where empty or without a material); all files are replaced together;
//   .ply  vertex properties red green blue (uchar, sRGB), nx ny nz (float), material (int) after x y z.
// Colour alpha is stored by no format (the occupancy is the opacity) and reads back as 1.
void writeVoxels(const std::string& path, Format format, const VoxelSet& set, const VoxelAttributes& attrs,
                 const Metadata& meta, uint64_t maxRawBytes = uint64_t(4) << 30);
// Consuming the set and the attributes, as the .vdb writer reorders bricks in place; both are left empty.
void writeVoxels(const std::string& path, Format format, VoxelSet&& set, VoxelAttributes&& attrs, const Metadata& meta,
                 uint64_t maxRawBytes = uint64_t(4) << 30);

// --sdf outputs (README "Solid fill and distance fields"): a .vdb holds one OpenVDB level set (GRID_LEVEL_SET, grid
// "surface", FloatGrid, background halfWidth * voxel size, the band voxels active, inactive tiles signed by
// openvdb::tools::signedFloodFill); a .raw/.nhdr holds every voxel as float32 little-endian (NRRD type float), the
// band's distance and elsewhere -background inside, +background outside. A .ply cannot hold a distance field
// (UsageError). Same atomic-write rules as writeVoxels.
void writeDistance(const std::string& path, Format format, const DistanceField& field, const Metadata& meta,
                   uint64_t maxRawBytes = uint64_t(4) << 30);
// checkWritable for a distance field: 4 bytes a voxel in a .raw; UsageError for .ply.
void checkDistanceWritable(const std::string& path, Format format, const GridSpec& grid, uint64_t maxRawBytes);

struct VoxelFile
{
    Format format = Format::Vdb;
    VoxelSet set;
    VoxelAttributes attrs; // what the file stores of them, in set's canonical order (empty if none)
    Metadata meta;
};

// Reads any file writeVoxels produces, detecting the format from the content (a .raw is read through its
// .nhdr beside it). .vdb metadata comes back sorted by key (OpenVDB keeps a sorted map). Only regular files are
// read (a FIFO or device is an IoError, never waited on). Attributes come back as writeVoxels describes: .vdb colours
// and normals exactly, .raw and .ply colours through 8-bit sRGB, .raw normals through int8 (as value / 127: unit
// length within 1%; read and written again, a file keeps its bytes).
// Throws IoError or InputError naming the file.
VoxelFile readVoxels(const std::string& path);

} // namespace vox::io
