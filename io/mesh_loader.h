#pragma once
// Mesh loading: OBJ (tinyobjloader), glTF 2.0 .gltf/.glb (tinygltf). The only place those headers appear.
#include "core/mesh.h"

#include <string>

namespace vox::io
{

// Loads one file into world space (glTF node transforms applied). The format comes from the extension
// (.obj, .gltf, .glb; case-insensitive), else from the content. Loader warnings go to spdlog::warn, each
// naming the file. Skipped points/lines are counted in Mesh::skippedPrimitives.
// Throws IoError (missing, unreadable) or InputError (empty, truncated, malformed, indices out of range,
// missing buffers, node cycles, required extension not supported); the message starts with the path.
Mesh loadMesh(const std::string& path);

} // namespace vox::io
