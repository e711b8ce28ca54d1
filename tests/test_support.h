#pragma once
// Helpers shared by the test suites: scratch folders and small generated meshes.
#include "core/mesh.h"

#include <filesystem>
#include <string>

namespace vox::test
{

// A fresh, empty folder under the build tree, unique per test (named after the running test).
std::filesystem::path scratchDir();

// Writes `text` to `path` (binary, exact bytes) and returns the path.
std::filesystem::path writeFile(const std::filesystem::path& path, const std::string& text);

// Writes `mesh` as an OBJ file (1-based "v"/"f" lines) and returns the path.
std::filesystem::path writeObj(const std::filesystem::path& path, const Mesh& mesh);

// An axis-aligned box [lo, hi] as 12 triangles, outward-facing.
Mesh boxMesh(const Vec3f& lo, const Vec3f& hi);

// A UV sphere with `rings` latitude bands and 2*rings longitude segments.
Mesh sphereMesh(const Vec3f& centre, float radius, int rings);

// A torus around the z axis.
Mesh torusMesh(const Vec3f& centre, float major, float minor, int segments);

// Standard base64 (RFC 4648, with padding), for data: URIs.
std::string base64(const std::string& in);

// A binary glTF: the 12-byte header, the JSON chunk (padded with spaces) and, unless `bin` is empty, the BIN chunk
// (padded with zeros).
std::string glbContainer(std::string json, std::string bin, uint32_t version = 2);

} // namespace vox::test
