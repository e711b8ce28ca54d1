#pragma once
// Voxel outputs: OpenVDB .vdb, raw 3D texture .raw + NRRD .nhdr, binary PLY point cloud; and readers for
// all three (voxelize info / compare).
#include "core/settings.h"
#include "core/voxel_set.h"

#include <optional>
#include <string>

namespace vox::io
{

// Installs SIGINT/SIGTERM/SIGHUP/SIGPIPE handlers that remove every unfinished temporary output file and then
// die of the signal as before, so an interrupted run leaves nothing behind (io/atomic_file.cpp).
void removeTemporariesOnSignal();

// .vdb, .raw, .nhdr, .ply (case-insensitive); nullopt for anything else.
std::optional<Format> formatFromPath(const std::string& path);

// Checks, before any voxelization, that a grid can be written in `format`: a .raw within maxRawBytes, a .vdb
// voxel size that OpenVDB's transform accepts (it rejects scales whose cube is under 1e-15, about 1e-5).
// Throws UsageError with the way out.
void checkWritable(const std::string& path, Format format, const GridSpec& grid, uint64_t maxRawBytes);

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

struct VoxelFile
{
    Format format = Format::Vdb;
    VoxelSet set;
    Metadata meta;
};

// Reads any file writeVoxels produces, detecting the format from the content (a .raw is read through its
// .nhdr beside it). .vdb metadata comes back sorted by key (OpenVDB keeps a sorted map). Only regular files are
// read (a FIFO or device is an IoError, never waited on). Throws IoError or InputError naming the file.
VoxelFile readVoxels(const std::string& path);

} // namespace vox::io
