// OBJ through io::loadMesh, without and with attributes, with the .mtl and texture files it names as companion
// parts (#@file m.mtl). Differential too (issue 12): the parser (io/obj_parser.cpp) and the tinyobjloader path it
// replaced (LoadOptions::tinyobjloader) must give the same error, or the same geometry and attributes bit for bit.
#include "core/error.h"
#include "fuzz_support.h"
#include "io/mesh_loader.h"

#include <cstring>
#include <optional>

namespace
{

template <typename T> bool sameBytes(const std::vector<T>& a, const std::vector<T>& b)
{
    return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

void checkSameAsTinyobjloader(const std::string& path, bool attributes)
{
    std::optional<vox::Mesh> mesh[2];
    std::string error[2];
    for (int tinyobj = 0; tinyobj < 2; ++tinyobj)
    {
        vox::io::LoadOptions options;
        options.attributes = attributes;
        options.maxInputBytes = vox::fuzz::kAttributeInputBytes;
        options.tinyobjloader = tinyobj != 0;
        try
        {
            mesh[tinyobj] = vox::io::loadMesh(path, options);
        }
        catch (const vox::Error& e)
        {
            error[tinyobj] = e.what();
        }
    }
    if (error[0] != error[1])
        vox::fuzz::finding("parser and tinyobjloader disagree: '" + error[0] + "' vs '" + error[1] + "'");
    if (!mesh[0] || !mesh[1])
        return;
    const vox::Mesh& a = *mesh[0];
    const vox::Mesh& b = *mesh[1];
    if (!sameBytes(a.positions, b.positions) || !sameBytes(a.triangles, b.triangles) ||
        !sameBytes(a.cornerUv, b.cornerUv) || !sameBytes(a.cornerColor, b.cornerColor) ||
        a.triangleMaterial != b.triangleMaterial || a.materials.size() != b.materials.size() ||
        a.skippedPrimitives != b.skippedPrimitives)
        vox::fuzz::finding("parser and tinyobjloader give different meshes");
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const vox::fuzz::InputFiles files(data, size, "in.obj");
    vox::fuzz::checkMeshLoads(files.main());
    checkSameAsTinyobjloader(files.main(), false);
    checkSameAsTinyobjloader(files.main(), true);
    return 0;
}
