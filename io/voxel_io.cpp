#include "io/voxel_io.h"

#include "io/voxel_io_internal.h"

#include <algorithm>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <vector>

namespace vox::io
{

namespace detail
{

bool isGridKey(std::string_view key)
{
    return key == kGridOriginKey || key == kGridVoxelSizeKey || key == kGridDimsKey;
}

std::string formatDouble(double v)
{
    return shortestText(v);
}

bool parseDouble(std::string_view text, double& v)
{
    const char* end = text.data() + text.size();
    const auto res = std::from_chars(text.data(), end, v);
    return res.ec == std::errc() && res.ptr == end && !text.empty();
}

bool parseInt64(std::string_view text, int64_t& v)
{
    const char* end = text.data() + text.size();
    const auto res = std::from_chars(text.data(), end, v);
    return res.ec == std::errc() && res.ptr == end && !text.empty();
}

std::string gridOriginText(const GridSpec& grid)
{
    return formatDouble(grid.origin[0]) + " " + formatDouble(grid.origin[1]) + " " + formatDouble(grid.origin[2]);
}

std::string gridVoxelSizeText(const GridSpec& grid)
{
    return formatDouble(grid.voxelSize);
}

// Splits on runs of spaces/tabs.
std::vector<std::string_view> splitWords(std::string_view s)
{
    std::vector<std::string_view> words;
    size_t i = 0;
    while (i < s.size())
    {
        while (i < s.size() && (s[i] == ' ' || s[i] == '\t'))
            ++i;
        size_t j = i;
        while (j < s.size() && s[j] != ' ' && s[j] != '\t')
            ++j;
        if (j > i)
            words.push_back(s.substr(i, j - i));
        i = j;
    }
    return words;
}

std::string gridDimsText(const GridSpec& grid)
{
    return std::to_string(grid.dims[0]) + " " + std::to_string(grid.dims[1]) + " " + std::to_string(grid.dims[2]);
}

GridSpec parseGridSpec(const std::string& path, const std::string& origin, const std::string& voxelSize,
                       const std::string& dims)
{
    GridSpec grid;
    const auto o = splitWords(origin);
    if (o.size() != 3 || !parseDouble(o[0], grid.origin[0]) || !parseDouble(o[1], grid.origin[1]) ||
        !parseDouble(o[2], grid.origin[2]))
        throw InputError(path + ": malformed " + std::string(kGridOriginKey) + " '" + printable(origin, 200) + "'");
    if (!parseDouble(trim(voxelSize), grid.voxelSize))
        throw InputError(path + ": malformed " + std::string(kGridVoxelSizeKey) + " '" + printable(voxelSize, 200) +
                         "'");
    const auto d = splitWords(dims);
    int64_t n[3];
    if (d.size() != 3 || !parseInt64(d[0], n[0]) || !parseInt64(d[1], n[1]) || !parseInt64(d[2], n[2]))
        throw InputError(path + ": malformed " + std::string(kGridDimsKey) + " '" + printable(dims, 200) + "'");
    for (int i = 0; i < 3; ++i)
    {
        if (n[i] < 0 || n[i] > kMaxGridDim)
            throw InputError(path + ": " + std::string(kGridDimsKey) + " '" + printable(dims, 200) + "' out of range");
        grid.dims[i] = int32_t(n[i]);
    }
    validateGrid(path, grid);
    return grid;
}

void validateGrid(const std::string& path, const GridSpec& grid)
{
    for (int i = 0; i < 3; ++i)
    {
        if (!std::isfinite(grid.origin[i]))
            throw InputError(path + ": grid origin is not finite");
        if (grid.dims[i] < 0 || grid.dims[i] > kMaxGridDim)
            throw InputError(path + ": grid dimensions out of range");
    }
    if (!std::isfinite(grid.voxelSize) || !(grid.voxelSize > 0))
        throw InputError(path + ": voxel size " + formatDouble(grid.voxelSize) + " is not positive and finite");
}

std::string escapeValue(std::string_view value)
{
    std::string out;
    out.reserve(value.size());
    for (char c : value)
    {
        if (c == '\\')
            out += "\\\\";
        else if (c == '\n')
            out += "\\n";
        else if (c == '\r')
            out += "\\r";
        else
            out += c;
    }
    return out;
}

std::string unescapeValue(std::string_view value)
{
    std::string out;
    out.reserve(value.size());
    for (size_t i = 0; i < value.size(); ++i)
    {
        if (value[i] == '\\' && i + 1 < value.size())
        {
            const char n = value[i + 1];
            if (n == '\\' || n == 'n' || n == 'r')
            {
                out += n == '\\' ? '\\' : n == 'n' ? '\n' : '\r';
                ++i;
                continue;
            }
        }
        out += value[i];
    }
    return out;
}

void checkMetadataKeys(const std::string& path, const Metadata& meta, std::span<const std::string_view> reserved)
{
    for (const auto& [key, value] : meta.entries)
    {
        bool printable = !key.empty() && key.front() != ' ' && key.back() != ' ';
        for (unsigned char c : key)
            printable = printable && c >= 0x20 && c < 0x7f && c != '=';
        // ":=" and ": " would end a NRRD key early, '#' would start a NRRD comment, '=' would end a PLY key.
        if (!printable || key.front() == '#' || key.find(":=") != std::string::npos ||
            key.find(": ") != std::string::npos)
            throw UsageError(path + ": metadata key '" + escapeValue(key) +
                             "' must be printable ASCII without '=', ':=', ': ', a leading '#' or outer spaces");
        bool clash = isGridKey(key);
        for (std::string_view r : reserved)
            clash = clash || key == r;
        if (clash)
            throw UsageError(path + ": metadata key '" + key + "' is reserved by the file format");
    }
}

void checkInsideGrid(const std::string& path, const VoxelSet& set)
{
    const Vec3i& dims = set.grid().dims;
    for (const Brick& b : set.bricks())
    {
        bool inside = true;
        for (int a = 0; a < 3; ++a)
            inside = inside && b.coord[a] >= 0 && int64_t(b.coord[a]) * kBrickDim + kBrickDim <= dims[a];
        if (inside)
            continue;
        for (int x = 0; x < kBrickDim; ++x)
            for (int y = 0; y < kBrickDim; ++y)
                for (int z = 0; z < kBrickDim; ++z)
                {
                    if (!b.test(x, y, z))
                        continue;
                    const int64_t v[3] = {int64_t(b.coord[0]) * kBrickDim + x, int64_t(b.coord[1]) * kBrickDim + y,
                                          int64_t(b.coord[2]) * kBrickDim + z};
                    for (int a = 0; a < 3; ++a)
                        if (v[a] < 0 || v[a] >= dims[a])
                            throw RuntimeError(path + ": voxel (" + std::to_string(v[0]) + ", " + std::to_string(v[1]) +
                                               ", " + std::to_string(v[2]) + ") lies outside the grid " +
                                               gridDimsText(set.grid()));
                }
    }
}

void checkAttributes(const std::string& path, const VoxelSet& set, const VoxelAttributes& attrs)
{
    const uint64_t n = set.count();
    const auto check = [&](uint32_t bit, size_t size, const char* name)
    {
        const uint64_t want = (attrs.mask & bit) ? n : 0;
        if (size != want)
            throw RuntimeError(path + ": " + name + " attribute has " + std::to_string(size) + " entries for " +
                               std::to_string(n) + " voxels" + ((attrs.mask & bit) ? "" : " (not in its mask)"));
    };
    check(kAttrColor, attrs.color.size(), "the color");
    check(kAttrNormal, attrs.normal.size(), "the normal");
    check(kAttrMaterial, attrs.material.size(), "the material");
    if (attrs.mask & ~uint32_t(kAttrColor | kAttrNormal | kAttrMaterial))
        throw RuntimeError(path + ": unknown attribute bits " + std::to_string(attrs.mask));
}

uint64_t canonicalIndex(const VoxelSet& set, const std::vector<uint64_t>& starts, const Vec3i& v)
{
    const auto& bricks = set.bricks();
    const Vec3i c{v[0] >> kBrickLog2, v[1] >> kBrickLog2, v[2] >> kBrickLog2};
    const auto it = std::lower_bound(bricks.begin(), bricks.end(), c,
                                     [](const Brick& b, const Vec3i& key) { return b.coord < key; });
    if (it == bricks.end() || it->coord != c || !it->test(v[0], v[1], v[2]))
        return UINT64_MAX;
    return starts[size_t(it - bricks.begin())] + rankInBrick(it->bits, brickBit(v[0], v[1], v[2]));
}

int8_t normalToSnorm8(float v)
{
    if (!(v == v)) // NaN
        return 0;
    return int8_t(std::lround(std::clamp(v, -1.0f, 1.0f) * 127.0f));
}

std::array<float, 3> snorm8ToNormal(const int8_t (&q)[3])
{
    // -128 reads as -1, as Vulkan's SNORM conversion clamps it. Not renormalized: value / 127 encodes back to the
    // same bytes, so a file read and written again is unchanged.
    return {std::max(float(q[0]) / 127.0f, -1.0f), std::max(float(q[1]) / 127.0f, -1.0f),
            std::max(float(q[2]) / 127.0f, -1.0f)};
}

std::string_view trim(std::string_view s)
{
    while (!s.empty() && (s.front() == ' ' || s.front() == '\t'))
        s.remove_prefix(1);
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t'))
        s.remove_suffix(1);
    return s;
}

bool endsWithNoCase(std::string_view s, std::string_view suffix)
{
    if (s.size() < suffix.size())
        return false;
    const std::string_view tail = s.substr(s.size() - suffix.size());
    for (size_t i = 0; i < suffix.size(); ++i)
    {
        const char a = tail[i] >= 'A' && tail[i] <= 'Z' ? char(tail[i] - 'A' + 'a') : tail[i];
        const char b = suffix[i] >= 'A' && suffix[i] <= 'Z' ? char(suffix[i] - 'A' + 'a') : suffix[i];
        if (a != b)
            return false;
    }
    return true;
}

} // namespace detail

std::optional<Format> formatFromPath(const std::string& path)
{
    using detail::endsWithNoCase;
    if (endsWithNoCase(path, ".vdb"))
        return Format::Vdb;
    if (endsWithNoCase(path, ".raw") || endsWithNoCase(path, ".nhdr"))
        return Format::Raw;
    if (endsWithNoCase(path, ".ply"))
        return Format::Ply;
    if (endsWithNoCase(path, ".binvox"))
        return Format::Binvox;
    if (endsWithNoCase(path, ".vox"))
        return Format::Vox;
    if (endsWithNoCase(path, ".nvdb"))
        return Format::Nvdb;
    return std::nullopt;
}

void writeVoxels(const std::string& path, Format format, const VoxelSet& set, const VoxelAttributes& attrs,
                 const Metadata& meta, uint64_t maxRawBytes)
{
    detail::checkAttributes(path, set, attrs);
    switch (format)
    {
    case Format::Vdb:
        detail::writeVdb(path, set, attrs, meta);
        return;
    case Format::Raw:
        detail::writeRaw(path, set, attrs, meta, maxRawBytes);
        return;
    case Format::Ply:
        detail::writePly(path, set, attrs, meta);
        return;
    case Format::Binvox:
        checkWritable(path, format, set.grid(), maxRawBytes);
        detail::writeBinvox(path, set);
        return;
    case Format::Vox:
        detail::writeVox(path, set, attrs, meta);
        return;
    case Format::Nvdb:
        detail::writeNvdb(path, set, attrs);
        return;
    }
    throw UsageError(path + ": unknown output format");
}

void writeVoxels(const std::string& path, Format format, VoxelSet&& set, VoxelAttributes&& attrs, const Metadata& meta,
                 uint64_t maxRawBytes)
{
    // Both are left empty, success or not, as the set-consuming overload promises.
    struct Release
    {
        VoxelSet& set;
        VoxelAttributes& attrs;
        ~Release()
        {
            set.mutableBricks().clear();
            set.mutableBricks().shrink_to_fit();
            attrs = VoxelAttributes();
        }
    } release{set, attrs};
    if (format == Format::Vdb)
    {
        detail::checkAttributes(path, set, attrs);
        detail::writeVdb(path, std::move(set), attrs, meta);
        return;
    }
    writeVoxels(path, format, static_cast<const VoxelSet&>(set), attrs, meta, maxRawBytes);
}

void writeVoxels(const std::string& path, Format format, const VoxelSet& set, const Metadata& meta,
                 uint64_t maxRawBytes)
{
    writeVoxels(path, format, set, VoxelAttributes(), meta, maxRawBytes);
}

void writeVoxels(const std::string& path, Format format, VoxelSet&& set, const Metadata& meta, uint64_t maxRawBytes)
{
    if (format == Format::Vdb)
        detail::writeVdb(path, std::move(set), VoxelAttributes(), meta);
    else
        writeVoxels(path, format, static_cast<const VoxelSet&>(set), VoxelAttributes(), meta, maxRawBytes);
}

uint64_t rawBytes(const GridSpec& grid, uint32_t attributeMask)
{
    const uint64_t perVoxel = ((attributeMask & kAttrColor) ? 4 : 1) + ((attributeMask & kAttrNormal) ? 3 : 0) +
                              ((attributeMask & kAttrMaterial) ? 4 : 0);
    const uint64_t voxels = grid.voxelCount();
    return voxels > UINT64_MAX / perVoxel ? UINT64_MAX : voxels * perVoxel;
}

void checkWritable(const std::string& path, Format format, const GridSpec& grid, uint64_t maxRawBytes,
                   uint32_t attributeMask)
{
    const uint64_t bytes = rawBytes(grid, attributeMask);
    if (format == Format::Raw && bytes > maxRawBytes)
    {
        char gib[32];
        std::snprintf(gib, sizeof gib, "%.2f", double(bytes) / double(uint64_t(1) << 30));
        throw UsageError(path + ": the raw volume" + std::string(attributeMask ? "s" : "") + " would be " +
                         std::to_string(bytes) + " bytes (" + gib + " GiB), over --max-raw-bytes " +
                         std::to_string(maxRawBytes));
    }
    // A .binvox is dense: its empty runs alone are 2 bytes per 255 voxels of the padded cube.
    if (format == Format::Binvox)
    {
        const auto n = uint64_t(std::max({grid.dims[0], grid.dims[1], grid.dims[2]}));
        const double least = 2.0 * std::ceil(double(n) * double(n) * double(n) / 255.0);
        if (least > double(maxRawBytes))
            throw UsageError(path + ": a .binvox of the " + std::to_string(n) + "^3 cube this grid pads to is at least " +
                             std::to_string(uint64_t(least)) + " bytes, over --max-raw-bytes " +
                             std::to_string(maxRawBytes) + "; use a coarser grid or write .vdb");
    }
    // openvdb::math::ScaleMap throws "Non-zero scale values required" when isApproxEqual(s^3, 0) (1e-15).
    if (format == Format::Vdb && grid.voxelSize * grid.voxelSize * grid.voxelSize < 2e-15)
    {
        char size[32];
        std::snprintf(size, sizeof size, "%.3g", grid.voxelSize);
        throw UsageError(path + ": voxel size " + size +
                         " is below what an OpenVDB transform accepts (about 1.3e-5 world units); scale the mesh up, "
                         "use a coarser grid, or write .nhdr or .ply");
    }
}

void checkDistanceWritable(const std::string& path, Format format, const GridSpec& grid, uint64_t maxRawBytes)
{
    if (format == Format::Ply)
        throw UsageError(path + ": --sdf writes a distance field, which a .ply point cloud cannot hold; write .vdb "
                                "(a level set) or .nhdr/.raw (float32)");
    const uint64_t voxels = grid.voxelCount();
    const uint64_t bytes = voxels > UINT64_MAX / 4 ? UINT64_MAX : voxels * 4;
    if (format == Format::Raw && bytes > maxRawBytes)
        throw UsageError(path + ": the float32 distance volume would be " + std::to_string(bytes) +
                         " bytes, over --max-raw-bytes " + std::to_string(maxRawBytes));
    checkWritable(path, format, grid, maxRawBytes);
}

void writeDistance(const std::string& path, Format format, const DistanceField& field, const Metadata& meta,
                   uint64_t maxRawBytes)
{
    checkDistanceWritable(path, format, field.grid, maxRawBytes);
    if (format == Format::Vdb)
        detail::writeVdbLevelSet(path, field, meta);
    else
        detail::writeRawDistance(path, field, meta, maxRawBytes);
}

VoxelFile readVoxels(const std::string& path)
{
    // A .raw holds no signature, so its name decides; everything else is recognised by its first bytes, which
    // also reads a file whose extension was overridden with --format.
    if (detail::endsWithNoCase(path, ".raw"))
        return detail::readRaw(path);

    unsigned char head[8] = {};
    size_t n = 0;
    {
        detail::InFile in(path);
        n = in.readSome(head, sizeof(head));
    }
    // OPENVDB_MAGIC (0x56444220) as a little-endian int64.
    static const unsigned char kVdbMagic[8] = {0x20, 0x42, 0x44, 0x56, 0, 0, 0, 0};
    if (n == 8 && std::memcmp(head, kVdbMagic, 8) == 0)
        return detail::readVdb(path);
    if (n >= 4 && std::memcmp(head, "ply", 3) == 0 && (head[3] == '\n' || head[3] == '\r'))
        return detail::readPly(path);
    if (n >= 4 && std::memcmp(head, "NRRD", 4) == 0)
        return detail::readRaw(path);
    if (n >= 7 && std::memcmp(head, "#binvox", 7) == 0)
        return detail::readBinvox(path);
    if (n >= 4 && std::memcmp(head, "VOX ", 4) == 0)
        return detail::readVox(path);
    if (n == 8 && std::memcmp(head, "NanoVDB0", 8) == 0)
        return detail::readNvdb(path);
    // --format raw with another extension writes PATH (the data) and PATH.nhdr.
    if (std::filesystem::exists(path + ".nhdr"))
        return detail::readRaw(path + ".nhdr");
    throw InputError(path + ": not a voxel file written by voxelize (expected .vdb, .nhdr/.raw, .ply, .binvox, .vox or .nvdb content)");
}

} // namespace vox::io
