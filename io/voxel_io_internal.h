#pragma once
// Shared by the voxel writers and readers (voxel_io.cpp, vdb_io.cpp, raw_io.cpp, ply_io.cpp); not installed.
#include "core/error.h"
#include "core/printable.h"
#include "io/input_file.h"
#include "io/voxel_io.h"

#include <array>
#include <bit>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace vox::io::detail
{

// Every format stores the exact GridSpec under these keys (text, numbers in shortest round-trip form), so a
// reader recovers it bit for bit instead of re-deriving it from rounded centres. Readers strip them from the
// Metadata they return; writers refuse a Metadata entry using one.
inline constexpr std::string_view kGridOriginKey = "grid_origin";        // "x y z", world corner of voxel (0,0,0)
inline constexpr std::string_view kGridVoxelSizeKey = "grid_voxel_size"; // "s", world units
inline constexpr std::string_view kGridDimsKey = "grid_dims";            // "X Y Z", voxels

bool isGridKey(std::string_view key);

// Shortest text that parses back to the same double (std::to_chars: locale-independent, like "%.17g" in the C
// locale but without the noise digits: 0.1, not 0.10000000000000001).
std::string formatDouble(double v);
// Whole-string parses, locale-independent; false on junk, overflow or trailing characters.
bool parseDouble(std::string_view text, double& v);
bool parseInt64(std::string_view text, int64_t& v);

std::string gridOriginText(const GridSpec& grid);
std::string gridVoxelSizeText(const GridSpec& grid);
std::string gridDimsText(const GridSpec& grid);
// Parses the three grid_* values; throws InputError naming `path` when one is malformed or out of range.
GridSpec parseGridSpec(const std::string& path, const std::string& origin, const std::string& voxelSize,
                       const std::string& dims);
// Throws InputError naming `path` unless the grid is usable (finite origin, positive finite size, dims in
// [0, kMaxGridDim]).
void validateGrid(const std::string& path, const GridSpec& grid);

// Header-line escaping of metadata values (the NRRD key/value convention): backslash, newline and carriage
// return become \\, \n and \r.
std::string escapeValue(std::string_view value);
std::string unescapeValue(std::string_view value);

// Throws UsageError unless every key is non-empty printable ASCII without '=', ":=", ": ", a leading '#' or outer
// spaces (each would break a PLY comment or NRRD key/value line), and neither a grid_* key nor one of `reserved`
// (format-specific names such as OpenVDB's "name").
void checkMetadataKeys(const std::string& path, const Metadata& meta, std::span<const std::string_view> reserved = {});

// Throws RuntimeError naming `path` if a voxel lies outside [0, dims): formats with a dense extent cannot
// store it, and the file would not read back as the same set.
void checkInsideGrid(const std::string& path, const VoxelSet& set);

// Trims spaces and tabs at both ends.
std::string_view trim(std::string_view s);
bool endsWithNoCase(std::string_view s, std::string_view suffix);

// Splits on runs of spaces and tabs.
std::vector<std::string_view> splitWords(std::string_view s);

// Throws RuntimeError naming `path` unless every attribute vector whose bit is in attrs.mask has set.count() entries
// and the others are empty.
void checkAttributes(const std::string& path, const VoxelSet& set, const VoxelAttributes& attrs);

// The canonical position of voxel `v` in `set` (starts = brickStarts(set.bricks()), core/voxel_set.h); UINT64_MAX where
// it is not in the set.
uint64_t canonicalIndex(const VoxelSet& set, const std::vector<uint64_t>& starts, const Vec3i& v);

// The .raw normal encoding: int8 snorm (value / 127, as Vulkan's SNORM formats read them), and its decoding, which
// is not renormalized (unit length within 1%), so that decoding and encoding again gives the same bytes.
int8_t normalToSnorm8(float v);
std::array<float, 3> snorm8ToNormal(const int8_t (&q)[3]);

// Through the writer the build picked (vdbFastWriterEnabled()). Attribute grids, where attrs has any, are written
// by io::Archive in both builds, after the density grid.
void writeVdb(const std::string& path, const VoxelSet& set, const VoxelAttributes& attrs, const Metadata& meta);
// The same, consuming the set (the fast writer sorts the set's own bricks into OpenVDB's node order instead of a
// copy); the set is left empty, also when the write fails.
void writeVdb(const std::string& path, VoxelSet&& set, const VoxelAttributes& attrs, const Metadata& meta);
// The portable writer, compiled in every build: builds the OpenVDB FloatGrid and writes it through io::Archive as
// io::File does, on any OpenVDB version; the same grid as the fast writer (and on a verified OpenVDB the same
// bytes), at a FloatGrid's memory (~2.1 KiB a leaf). writeVdb uses it where the build has VOXELIZE_VDB_FAST_WRITER
// off; tests call it to compare the two. Same checks and errors as writeVdb.
void writeVdbPortable(const std::string& path, const VoxelSet& set, const Metadata& meta);
void writeVdbPortable(const std::string& path, const VoxelSet& set, const VoxelAttributes& attrs, const Metadata& meta);
// Whether writeVdb uses the tree-less writer (CMake option VOXELIZE_VDB_FAST_WRITER, on by default for the OpenVDB
// versions it was verified against).
bool vdbFastWriterEnabled();
VoxelFile readVdb(const std::string& path);
// The same on the file's bytes, already in memory (`path` only names the file in messages): what readVdb does after
// reading the file, for tests that try every truncation or corruption of a file without writing each to disk.
VoxelFile readVdbBytes(const std::string& path, std::string_view bytes);

void writeRaw(const std::string& path, const VoxelSet& set, const VoxelAttributes& attrs, const Metadata& meta,
              uint64_t maxRawBytes);
// `path` may be the .nhdr or the .raw beside it.
VoxelFile readRaw(const std::string& path);

// The --sdf writers (writeDistance).
// Through the writer the build picked (vdbFastWriterEnabled()), as writeVdb: the fast one writes, without building the
// tree, the bytes the portable one gets from io::Archive for the FloatGrid level set (signedFloodFill's tiles).
void writeVdbLevelSet(const std::string& path, const DistanceField& field, const Metadata& meta);
void writeVdbLevelSetPortable(const std::string& path, const DistanceField& field, const Metadata& meta);
void writeRawDistance(const std::string& path, const DistanceField& field, const Metadata& meta, uint64_t maxRawBytes);

void writePly(const std::string& path, const VoxelSet& set, const VoxelAttributes& attrs, const Metadata& meta);
VoxelFile readPly(const std::string& path);

// Occupancy only: the format has no attributes or metadata (io/binvox_io.cpp).
void writeBinvox(const std::string& path, const VoxelSet& set);
VoxelFile readBinvox(const std::string& path);

// Colour through a palette; normals and materials are not stored (io/vox_io.cpp).
void writeVox(const std::string& path, const VoxelSet& set, const VoxelAttributes& attrs, const Metadata& meta);
VoxelFile readVox(const std::string& path);

// Density and colour grids; normals, materials and metadata are not stored (io/nvdb_io.cpp).
void writeNvdb(const std::string& path, const VoxelSet& set, const VoxelAttributes& attrs);
VoxelFile readNvdb(const std::string& path);

} // namespace vox::io::detail
