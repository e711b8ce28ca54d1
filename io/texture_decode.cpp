// Texture images for the surface attributes (issue 9): PNG and JPEG, decoded with stb_image (Debian's libstb, which
// compiles the implementation; no STB_IMAGE_IMPLEMENTATION here).
//
// Only PNG and JPEG reach stb_image, told by their signature: glTF 2.0 allows only those two without an extension,
// they are what OBJ exporters write, and stb_image's other decoders (GIF, PSD, PIC, TGA, HDR) are the ones with most
// of its published memory-safety bugs. The image's size is read from its header first, so that nothing is allocated
// for an image over the side limit or the input's byte budget.
#include "core/error.h"
#include "core/printable.h"
#include "io/loaders_internal.h"

#include <stb_image.h>

#include <climits>
#include <cstring>
#include <memory>

namespace vox::io::detail
{

namespace
{

bool startsWith(const unsigned char* bytes, size_t size, std::string_view signature, size_t at = 0)
{
    return size >= at + signature.size() && std::memcmp(bytes + at, signature.data(), signature.size()) == 0;
}

// What the bytes are, when they are an image voxelize does not decode: named in the message, so that a user knows what
// to convert. Empty when not recognised.
std::string otherFormat(const unsigned char* bytes, size_t size)
{
    if (startsWith(bytes, size, "RIFF") && startsWith(bytes, size, "WEBP", 8))
        return "a WebP image (EXT_texture_webp)";
    if (startsWith(bytes, size, "\xABKTX 20\xBB\r\n\x1A\n"))
        return "a KTX2 image (KHR_texture_basisu)";
    if (startsWith(bytes, size, "\xABKTX 11\xBB\r\n\x1A\n"))
        return "a KTX image";
    if (startsWith(bytes, size, "sB"))
        return "a Basis Universal image";
    if (startsWith(bytes, size, "DDS "))
        return "a DDS image (MSFT_texture_dds)";
    if (startsWith(bytes, size, "ftypavif", 4))
        return "an AVIF image (EXT_texture_avif)";
    if (startsWith(bytes, size, "GIF8"))
        return "a GIF image";
    if (startsWith(bytes, size, "BM"))
        return "a BMP image";
    return {};
}

// A PNG whose chunks claim more bytes than the file holds: the chunk and what it claims, else empty. stb_image grows
// its buffer for the image data (IDAT) to a chunk's declared length, up to 2^30 bytes, before it reads a byte of it,
// so a corrupt length in a file of a few hundred bytes asked for a GiB (fuzz_obj finding, 2026-12-25).
std::string overlongPngChunk(const unsigned char* bytes, size_t size)
{
    size_t at = 8; // past the signature
    while (size - at >= 8)
    {
        const uint64_t length = uint64_t(bytes[at]) << 24 | uint64_t(bytes[at + 1]) << 16 |
                                uint64_t(bytes[at + 2]) << 8 | uint64_t(bytes[at + 3]);
        const std::string type(reinterpret_cast<const char*>(bytes + at + 4), 4);
        const uint64_t left = size - at - 8; // the chunk's data and its CRC must fit
        if (length + 4 > left)
            return "its '" + printable(type, 8) + "' chunk claims " + std::to_string(length) + " bytes, more than the " +
                   std::to_string(left < 4 ? 0 : left - 4) + " left in the file";
        if (type == "IEND")
            break;
        at += 8 + size_t(length) + 4;
    }
    return {};
}

} // namespace

bool decodeTexture(const std::string& path, const std::string& source, const unsigned char* bytes, size_t size,
                   LoadContext& context, Texture& out, std::string& problem)
{
    const bool png = startsWith(bytes, size, "\x89PNG\r\n\x1A\n");
    const bool jpeg = startsWith(bytes, size, "\xFF\xD8\xFF");
    if (!png && !jpeg)
    {
        const std::string other = otherFormat(bytes, size);
        problem = size == 0 ? std::string("it is empty")
                            : (other.empty() ? std::string("it is neither PNG nor JPEG") : "it is " + other);
        return false;
    }
    if (size > size_t(INT_MAX))
    {
        problem = "its " + std::to_string(size) + " bytes are more than stb_image reads";
        return false;
    }
    const auto* data = reinterpret_cast<const stbi_uc*>(bytes);
    int width = 0, height = 0, channels = 0;
    if (!stbi_info_from_memory(data, int(size), &width, &height, &channels) || width <= 0 || height <= 0)
    {
        problem = std::string("its header is corrupt (stb_image: ") + stbi_failure_reason() + ")";
        return false;
    }
    if (uint32_t(width) > kMaxTextureSide || uint32_t(height) > kMaxTextureSide)
    {
        problem = "it is " + std::to_string(width) + " x " + std::to_string(height) + " texels, over the limit of " +
                  std::to_string(kMaxTextureSide) + " a side";
        return false;
    }
    const uint64_t decoded = uint64_t(width) * uint64_t(height) * 4;
    const LoadOptions& options = context.options;
    const uint64_t left = options.maxInputBytes - std::min(context.bytesRead, options.maxInputBytes);
    if (decoded > left)
        throwOverLimit(path,
                       "texture '" + printable(source, 200) + "' decodes to " + std::to_string(decoded) +
                           " bytes of RGBA, which would take the input to " +
                           std::to_string(context.bytesRead + decoded) + " bytes",
                       options.maxInputBytes, "--max-input-bytes");
    if (png && !(problem = overlongPngChunk(bytes, size)).empty())
        return false;
    int decodedWidth = 0, decodedHeight = 0;
    std::unique_ptr<stbi_uc, decltype(&stbi_image_free)> texels(
        stbi_load_from_memory(data, int(size), &decodedWidth, &decodedHeight, &channels, 4), &stbi_image_free);
    if (!texels)
    {
        problem = std::string("it is corrupt (stb_image: ") + stbi_failure_reason() + ")";
        return false;
    }
    if (decodedWidth != width || decodedHeight != height)
    {
        problem = "its header and its data disagree on its size";
        return false;
    }
    context.bytesRead += decoded;
    out.source = source;
    out.width = uint32_t(width);
    out.height = uint32_t(height);
    out.rgba.assign(texels.get(), texels.get() + decoded);
    return true;
}

void badTexture(const std::string& path, const std::string& source, const std::string& problem,
                const LoadOptions& options, Warnings& warnings)
{
    const std::string what = "texture '" + source + "' cannot be used: " + problem;
    if (options.ignoreBadTextures)
    {
        warnings.add(what + "; ignored (--ignore-bad-textures), its material keeps its base colour factor");
        return;
    }
    throw UnsupportedError(printable(path) + ": " + printable(what) +
                           ". voxelize decodes PNG and JPEG textures: convert it, or pass --ignore-bad-textures to "
                           "bake without it");
}

} // namespace vox::io::detail
