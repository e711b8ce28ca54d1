#pragma once
// A digest of input files' bytes, for a batch's --resume (bake/batch.h): an input changed since its output was
// made gets baked again.
#include <cstdint>
#include <string>
#include <vector>

namespace vox::io
{

// FNV-1a 64 over, for each path in order, its size (8 bytes little-endian) and its bytes. Only the files named:
// a glTF's buffers and an OBJ's material library are not read. Throws IoError as the loaders do (missing,
// unreadable, not a regular file).
uint64_t fileDigest(const std::vector<std::string>& paths);

} // namespace vox::io
