// loadMesh(): reads the file once, picks the format and hands the bytes to its loader.
#include "io/mesh_loader.h"

#include "core/error.h"
#include "io/input_file.h"
#include "io/loaders_internal.h"

#include <algorithm>
#include <filesystem>

namespace vox::io
{

namespace
{

enum class Format
{
    Obj,
    Gltf, // .gltf or .glb: the glTF loader tells JSON from binary by the magic
    Stl,  // binary or ASCII: the STL loader tells them apart
    Ply,
    Off,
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
// white space), PLY with "ply" on a line of its own, ASCII STL with "solid", OFF with its keyword ([ST][C][N]OFF),
// and a binary STL has exactly 84 + 50 x the count in its header bytes; anything else is taken for OBJ, the one
// text format without a signature.
Format sniff(const std::string& bytes)
{
    if (bytes.compare(0, 4, "glTF") == 0)
        return Format::Gltf;
    if (bytes.compare(0, 4, "ply\n") == 0 || bytes.compare(0, 5, "ply\r\n") == 0)
        return Format::Ply;
    if (bytes.size() >= 84)
    {
        const uint64_t count = uint64_t(uint8_t(bytes[80])) | uint64_t(uint8_t(bytes[81])) << 8 |
                               uint64_t(uint8_t(bytes[82])) << 16 | uint64_t(uint8_t(bytes[83])) << 24;
        if (bytes.size() == 84 + 50 * count)
            return Format::Stl;
    }
    size_t i = bytes.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;
    while (i < bytes.size() && (bytes[i] == ' ' || bytes[i] == '\t' || bytes[i] == '\r' || bytes[i] == '\n'))
        ++i;
    if (i < bytes.size() && bytes[i] == '{')
        return Format::Gltf;
    if (bytes.compare(i, 6, "solid ") == 0 || bytes.compare(i, 6, "solid\n") == 0 ||
        bytes.compare(i, 6, "solid\r") == 0)
        return Format::Stl;
    const size_t word = std::min(bytes.find_first_of(" \t\r\n#", i), bytes.size());
    const size_t off = std::string_view(bytes).substr(i, word - i).find("OFF");
    static const char* const kOffKeywords[] = {"", "C", "N", "CN", "ST", "STC", "STN", "STCN", "4", "n"};
    if (off != std::string_view::npos)
        for (const char* prefix : kOffKeywords)
            if (bytes.compare(i, off, prefix) == 0)
                return Format::Off;
    return Format::Obj;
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
    else if (ext == ".stl")
        format = Format::Stl;
    else if (ext == ".ply")
        format = Format::Ply;
    else if (ext == ".off")
        format = Format::Off;
    else
        format = sniff(bytes);

    if (ext == ".glb" && sniff(bytes) != Format::Gltf)
        detail::throwInput(path, "not a binary glTF file: it does not start with the 'glTF' magic");

    switch (format)
    {
    case Format::Obj:
        return detail::loadObj(path, std::move(bytes), context);
    case Format::Stl:
        return detail::loadStl(path, bytes, context);
    case Format::Ply:
        return detail::loadPly(path, bytes, context);
    case Format::Off:
        return detail::loadOff(path, bytes, context);
    case Format::Gltf:
        break;
    }
    return detail::loadGltf(path, bytes, context);
}

} // namespace vox::io
