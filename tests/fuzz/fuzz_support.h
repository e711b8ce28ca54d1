#pragma once
// What every libFuzzer target of tests/fuzz/ shares: the input becomes real files in a private folder, the public
// reader runs on them, and anything but a vox::Error is a finding. See tests/fuzz/README.md.
#include "core/mesh.h"
#include "io/voxel_io.h"

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace vox::fuzz
{

// An input that is more than one file: the main file first, then each companion after a marker line
//     \n#@file NAME\n
// so "mtllib m.mtl\nv 0 0 0\n...\n#@file m.mtl\nnewmtl red\n" is an .obj and the m.mtl it names. The marker's
// newlines belong to the marker, so any bytes round-trip (a text part ending in a newline has two before the marker).
// NAME must be 1..64 of [A-Za-z0-9._-], not starting with '.', and not the main file's name; a part with another
// name is dropped.
inline constexpr std::string_view kFileMarker = "\n#@file ";

struct Part
{
    std::string name; // as the marker gives it; empty for the main file (the first part)
    std::string_view bytes;
};
std::vector<Part> splitParts(std::string_view input);
bool validPartName(std::string_view name);
// The inverse, for seeds: main bytes, then the companions in order.
std::string joinParts(std::string_view main, const std::vector<std::pair<std::string, std::string>>& companions);

// True if the input starts with `prefix`. readVoxels and loadMesh recognise formats by content, so a target returns
// -1 (libFuzzer: do not keep this input) for another target's format, and each fuzzes its own reader.
inline bool startsWith(const uint8_t* data, size_t size, std::string_view prefix)
{
    return size >= prefix.size() && std::string_view(reinterpret_cast<const char*>(data), prefix.size()) == prefix;
}

// The private folder (made once per process under $VOXELIZE_FUZZ_TMP, else /dev/shm, else $TMPDIR or /tmp,
// removed at exit) holding one input's files. The constructor empties the folder, then writes the main file
// under `mainName` and the companions beside it.
class InputFiles
{
public:
    InputFiles(const uint8_t* data, size_t size, const std::string& mainName);
    const std::string& main() const { return mMain; }
    std::string path(const std::string& name) const;

private:
    std::string mMain;
};

// Runs `body`; a vox::Error (what a reader throws on bad input) is the expected outcome. Any other exception is
// a finding: it is printed with its type and the process aborts, which libFuzzer reports as a crash.
void expectVoxError(const std::function<void()>& body);

// Prints `what` and aborts: a reader broke its own contract.
[[noreturn]] void finding(const std::string& what);

// What the CLI relies on after loadMesh(): every index inside positions. Then runs what a voxelize run does next
// with the triangles that have no device in it (sanitize, bounds).
void checkMesh(Mesh mesh);

// Loads the mesh at `path` twice, as a voxelize run without and with --attributes would (the second with a smaller
// byte budget, LoadOptions::maxInputBytes = kAttributeInputBytes, so that a 64 KiB input cannot ask stb_image for
// more than the fuzzer's malloc limit). A vox::Error from either is expected. Beyond checkMesh, a finding is: a load
// without attributes that fills an attribute; attributes that change the geometry; an attribute vector out of step
// with the triangles (before and after sanitize), or an index into materials or textures out of range, or a texture
// whose texels are not width x height x 4 bytes.
void checkMeshLoads(const std::string& path);
inline constexpr uint64_t kAttributeInputBytes = uint64_t(64) << 20;

// `voxelize info` on a file readVoxels returned: the set is canonical and inside its grid, then the digest
// (count, bounding box, hash, sorted metadata). When the set is small, it is also written back in its own format
// into the private folder and read again, which must give the same digest.
void checkVoxelFile(const io::VoxelFile& file);

} // namespace vox::fuzz

// Each target defines only LLVMFuzzerTestOneInput; this one, in fuzz_support.cpp, quiets the loaders' logging
// (set VOXELIZE_FUZZ_LOG=1 to keep their warnings).
extern "C" int LLVMFuzzerInitialize(int* argc, char*** argv);
