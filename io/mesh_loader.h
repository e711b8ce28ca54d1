#pragma once
// Mesh loading: OBJ (io/obj_parser.cpp), glTF 2.0 .gltf/.glb (tinygltf), STL, PLY and OFF (readers of our own).
#include "core/budget.h"
#include "core/mesh.h"

#include <cstdint>
#include <string>
#include <vector>

namespace vox::io
{

// What a mesh file may make voxelize read and allocate. Meshes come from anywhere; these keep a file from reading
// outside its folder or costing far more than its size. The defaults suit real assets; each limit has a CLI
// option (named in the error) to raise it.
struct LoadOptions
{
    // Folders, besides the folder of the file that names them, from which the files a mesh names (glTF buffers,
    // OBJ material libraries) may be read (--allow-dir). Compared after symbolic links are resolved.
    std::vector<std::string> allowedDirs;
    // Bytes read for one input: the mesh file and every file it names, together (--max-input-bytes); with
    // attributes, the decoded RGBA of its textures counts as well (4 bytes a texel). 4 GiB is the most a .glb can
    // hold and the most tinygltf reads.
    uint64_t maxInputBytes = kDefaultMaxInputBytes;
    // Triangles one input may declare, counted before anything is allocated: OBJ faces as the triangles they
    // split into, glTF primitives once per node that places their mesh (--max-triangles). The vertices read may
    // be at most 3x this (a mesh without indices needs that many). 2^25 (33.5 million) takes ~16 GiB through the
    // whole run (a triangle's setup record alone is 256 bytes); a scan of tens of millions of triangles fits.
    uint64_t maxTriangles = kDefaultMaxTriangles;
    // Fill Mesh's surface attributes (materials, textures, corner UVs and colours); off, the loaders skip them and
    // read no texture. What each format gives: the comments at the top of io/obj_loader.cpp and io/gltf_loader.cpp.
    bool attributes = false;
    // With attributes: a texture that cannot be decoded is dropped with a warning (its material keeps its
    // factor) instead of an UnsupportedError (exit 5).
    bool ignoreBadTextures = false;
    // OBJ through tinyobjloader (the loader before issue 12) instead of io/obj_parser.cpp: the same mesh, warnings
    // and errors, 5-10x slower. The oracle of tests/io_obj_parser_test.cpp and the peer of scripts/bench.sh --load;
    // no CLI option.
    bool tinyobjloader = false;
};

// Loads one file into world space (glTF node transforms applied). The format comes from the extension
// (.obj, .gltf, .glb, .stl, .ply, .off; case-insensitive), else from the content. Loader warnings go to spdlog::warn, each
// naming the file. Skipped points/lines are counted in Mesh::skippedPrimitives.
// Files the mesh names are read only inside its folder or options.allowedDirs (README, "Inputs"): a glTF buffer
// elsewhere, or one that is not a regular file, is an InputError; such an OBJ material library is ignored with
// a warning (materials do not change the voxels). With options.attributes, texture files are read under the same
// rule (a missing or refused one is an InputError), and PNG and JPEG images are decoded.
// Throws IoError (missing, unreadable, not a regular file), InputError (empty, truncated, malformed, indices out
// of range, missing or refused buffers or textures, node cycles, required extension not supported) or
// UnsupportedError (over a limit of `options`, naming the limit's option; with attributes, a texture that cannot be
// decoded, unless options.ignoreBadTextures); the message starts with the path.
Mesh loadMesh(const std::string& path, const LoadOptions& options = {});

} // namespace vox::io
