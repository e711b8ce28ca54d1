// loadMesh(): reads the file once, picks the format and hands the bytes to the OBJ or glTF loader.
#include "io/mesh_loader.h"

#include "core/error.h"
#include "io/input_file.h"
#include "io/loaders_internal.h"

#include <filesystem>

namespace vox::io
{

namespace
{

enum class Format
{
    Obj,
    Gltf, // .gltf or .glb: the glTF loader tells JSON from binary by the magic
};

std::string lowerExtension(const std::string& path)
{
    std::string ext = std::filesystem::path(path).extension().string();
    for (char& c : ext)
        if (c >= 'A' && c <= 'Z')
            c = char(c - 'A' + 'a');
    return ext;
}

// Unknown extensions: a GLB starts with its magic, glTF JSON with '{' (after an optional UTF-8 byte order mark and
// white space); anything else is taken for OBJ, the one text format without a signature.
Format sniff(const std::string& bytes)
{
    if (bytes.compare(0, 4, "glTF") == 0)
        return Format::Gltf;
    size_t i = bytes.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;
    while (i < bytes.size() && (bytes[i] == ' ' || bytes[i] == '\t' || bytes[i] == '\r' || bytes[i] == '\n'))
        ++i;
    return i < bytes.size() && bytes[i] == '{' ? Format::Gltf : Format::Obj;
}

} // namespace

Mesh loadMesh(const std::string& path, const LoadOptions& options)
{
    std::string bytes = detail::readWholeFile(path, options.maxInputBytes, "--max-input-bytes");
    detail::LoadContext context{options, bytes.size()};
    if (bytes.empty())
        detail::throwInput(path, "empty file");

    const std::string ext = lowerExtension(path);
    Format format;
    if (ext == ".obj")
        format = Format::Obj;
    else if (ext == ".gltf" || ext == ".glb")
        format = Format::Gltf;
    else
        format = sniff(bytes);

    if (ext == ".glb" && sniff(bytes) != Format::Gltf)
        detail::throwInput(path, "not a binary glTF file: it does not start with the 'glTF' magic");

    if (format == Format::Obj)
        return detail::loadObj(path, std::move(bytes), context);
    return detail::loadGltf(path, bytes, context);
}

} // namespace vox::io
