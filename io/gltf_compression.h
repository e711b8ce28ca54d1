#pragma once
// Internal to io/: glTF compressed geometry, KHR_draco_mesh_compression and EXT_meshopt_compression (also under its
// ratified name KHR_meshopt_compression), decoded into plain buffers before io/gltf_loader.cpp validates and reads
// the model as if it had never been compressed. Only io/gltf_loader.cpp and io/gltf_compression.cpp include this
// (and tinygltf).
//
// tinygltf 2.7.0 cannot load either extension's files itself: a meshopt fallback buffer has no uri (it fails the
// load: in a .glb it is read from the BIN chunk, in a .gltf as a file named ""), and a Draco primitive's index
// accessor has no bufferView (it fails "invalid bufferView"). Its own optional Draco decoder (TINYGLTF_ENABLE_DRACO)
// indexes bufferViews and buffers unchecked. So the JSON is patched first (patchCompressedJson), tinygltf loads the
// patched document, and decodeCompressed() decodes with the libraries themselves, every index and range checked.
//
// Fallbacks (both extensions let a file carry uncompressed data too, for readers that do not decode): when the
// extension is only in extensionsUsed, not extensionsRequired, and the uncompressed data is there (a meshopt
// bufferView whose buffer has data; a Draco primitive whose accessors have bufferViews), it is used and nothing is
// decoded. Otherwise the compressed data is decoded.
#include "io/loaders_internal.h"

#include <set>
#include <string>

namespace tinygltf
{
class Model;
}

namespace vox::io::detail
{

// What patchCompressedJson changed, for decodeCompressed.
struct CompressionPatch
{
    std::set<int> stubBuffers;    // meshopt fallback buffers without data, given a 1-byte data URI for tinygltf
    std::set<int> dracoAccessors; // Draco primitives' index accessors without a bufferView, given the Draco one
};

// Bytes of a glTF accessor component type (TINYGLTF_COMPONENT_TYPE_*); 0 for one glTF 2.0 does not have.
int componentSize(int componentType);

// `document` is the whole file (JSON, or the GLB container of `length` bytes). Returns true, with the patched
// document in `out`, when the file names either extension and something had to change; false leaves `out` alone
// (malformed JSON is left for tinygltf to report).
bool patchCompressedJson(const std::string& document, bool binary, size_t length, std::string& out,
                         CompressionPatch& patch);

// Decodes every compressed bufferView and Draco primitive whose data the model needs (see the file comment) into
// new buffers, and points the bufferViews and accessors at them. The decoded bytes count against the input's byte
// budget (context.bytesRead, options.maxInputBytes: UnsupportedError naming --max-input-bytes). Throws InputError
// for a malformed extension object, an index or range outside the file, data the library cannot decode, or decoded
// counts other than the accessors declare; UnsupportedError for a meshopt mode, filter or codec version that
// Debian's meshoptimizer does not decode.
void decodeCompressed(const std::string& path, tinygltf::Model& model, const CompressionPatch& patch,
                      LoadContext& context, Warnings& warnings);

} // namespace vox::io::detail
