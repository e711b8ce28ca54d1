#pragma once
// PNG writing for voxelize preview and compare --diff-image.
#include "core/preview.h"

#include <string>

namespace vox::io
{

// Writes `image` (8-bit RGB) as a PNG, atomically (io/atomic_file.h). Throws IoError or RuntimeError naming `path`.
void writePng(const std::string& path, const Image& image);

} // namespace vox::io
