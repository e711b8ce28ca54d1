// Raw 3D texture (.raw, one byte per voxel) with a detached NRRD header (.nhdr), the pair ParaView, 3D Slicer and
// VTK open directly. NRRD0004 format: https://teem.sourceforge.net/nrrd/format.html
#include "io/atomic_file.h"
#include "io/voxel_io_internal.h"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <numeric>
#include <optional>
#include <span>
#include <tuple>
#include <vector>

namespace vox::io::detail
{

namespace
{

constexpr uint8_t kOccupied = 255;

// The .nhdr records a hash of the .raw it was written with, so that a reader can tell a pair whose two files come
// from different writes (left by a SIGKILL or crash between the two renames, by writers on a file system without
// flock, or by hand) from a whole one. Format-internal like grid_*: stripped from the metadata readers return.
constexpr std::string_view kDataHashKey = "data_hash";
constexpr std::string_view kDataHashPrefix = "fnv1a64-words:";

// FNV-1a (64-bit) over the data taken as little-endian 64-bit words, the last one zero-padded: a multiply per 8
// bytes, not per byte, as the raw is hashed while it is written and read. It only has to tell one write from another.
class DataHash
{
public:
    void add(const uint8_t* p, size_t size)
    {
        for (size_t i = 0; i < size; ++i)
        {
            if (mFill == 0 && size - i >= 8)
            {
                uint64_t word;
                std::memcpy(&word, p + i, 8);
                mix(word);
                i += 7;
                continue;
            }
            mPending |= uint64_t(p[i]) << (8 * mFill);
            if (++mFill == 8)
            {
                mix(mPending);
                mPending = 0;
                mFill = 0;
            }
        }
    }
    std::string text() const
    {
        uint64_t h = mHash;
        if (mFill != 0)
            h = (h ^ mPending) * 0x100000001b3ull;
        char hex[17];
        std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
        return std::string(kDataHashPrefix) + hex;
    }

private:
    void mix(uint64_t word) { mHash = (mHash ^ word) * 0x100000001b3ull; }
    uint64_t mHash = 0xcbf29ce484222325ull;
    uint64_t mPending = 0;
    int mFill = 0;
};

struct RawPaths
{
    std::string header;
    std::string raw;
};

// out.nhdr <-> out.raw; a raw path with another extension gets "<path>.nhdr".
RawPaths outputPaths(const std::string& path)
{
    std::filesystem::path p(path);
    if (endsWithNoCase(path, ".nhdr"))
        return {path, std::filesystem::path(p).replace_extension(".raw").string()};
    if (endsWithNoCase(path, ".raw"))
        return {std::filesystem::path(p).replace_extension(".nhdr").string(), path};
    return {path + ".nhdr", path};
}

// The temporaries of a .nhdr/.raw pair. Every temporary is complete before any is renamed, so a failure leaves no file
// replaced; the file the caller named is created first, so an unwritable folder is reported under that name.
class RawPair
{
public:
    RawPair(const RawPaths& paths, const std::string& named)
        : mHeaderFirst(paths.header == named), mFirst(mHeaderFirst ? paths.header : paths.raw),
          mSecond(mHeaderFirst ? paths.raw : paths.header)
    {
    }
    AtomicFile& raw() { return mHeaderFirst ? mSecond : mFirst; }
    AtomicFile& header() { return mHeaderFirst ? mFirst : mSecond; }

private:
    bool mHeaderFirst;
    AtomicFile mFirst, mSecond;
};

std::string gibText(uint64_t bytes)
{
    char buf[64];
    const auto res =
        std::to_chars(buf, buf + sizeof(buf), double(bytes) / double(uint64_t(1) << 30), std::chars_format::fixed, 2);
    return std::string(buf, res.ptr);
}

// Keys of the main .nhdr that tie the attribute volumes to it: the companion header's name (relative to the main
// header's folder) and the hash of its data, so that a companion left by another write is refused like a mismatched
// .raw. Format-internal, stripped from the metadata readers return.
constexpr std::string_view kNormalFileKey = "normal_file";
constexpr std::string_view kNormalHashKey = "normal_data_hash";
constexpr std::string_view kMaterialFileKey = "material_file";
constexpr std::string_view kMaterialHashKey = "material_data_hash";
constexpr std::string_view kReservedRawKeys[] = {kDataHashKey, kNormalFileKey, kNormalHashKey, kMaterialFileKey,
                                                 kMaterialHashKey};

bool isReservedRawKey(std::string_view key)
{
    return isGridKey(key) ||
           std::find(std::begin(kReservedRawKeys), std::end(kReservedRawKeys), key) != std::end(kReservedRawKeys);
}

// What one volume of an output stores per voxel and how its header describes it. Every volume is written 4-D, its
// fastest axis the `components` samples of a voxel (1 for a scalar volume), because vtkNrrdReader (VTK, ParaView)
// ignores 'kinds' and guesses: a 3-D volume whose fastest axis has 9 or fewer samples is read as a 2-D image of
// vector voxels (issue 12: x size 6 came back as dims 256 256 1 with 6 components), while a 4-D one always takes
// its first axis as the components. "scalar" is the teem kind of an axis of 1 sample; teem, ITK and 3D Slicer read
// such a volume as a plain 3-D scalar one (ITK's NrrdImageIO: one range axis of kind scalar, size 1 component).
struct VolumeLayout
{
    const char* type;    // NRRD type
    int components;      // samples per voxel, the size of the fastest (range) axis
    const char* kind;    // that axis's NRRD kind
    int componentBytes;  // bytes a sample
    const char* comment; // what the values mean
};

// The occupancy volume, as before issue 9: 255 occupied, 0 empty.
constexpr VolumeLayout kOccupancyLayout = {"uint8", 1, "scalar", 1,
                                           "voxelize occupancy volume: 255 = occupied voxel, 0 = empty"};
// With colour: RGBA8, sRGB-encoded (what a VK_FORMAT_R8G8B8A8_SRGB image holds), alpha 255 occupied, 0 empty.
// "RGBA-color" is the teem kind for exactly 4 such samples (3D Slicer reads it as a colour volume).
constexpr VolumeLayout kColorLayout = {"uint8", 4, "RGBA-color", 1,
                                       "voxelize colour volume: sRGB red, green, blue; alpha 255 = occupied, 0 = "
                                       "empty"};
// Normals: 3 x int8, value / 127 (VK_FORMAT_R8G8B8_SNORM's reading), 0 0 0 where empty. "3-normal": a 3-component
// covariant vector, normalized (teem).
constexpr VolumeLayout kNormalLayout = {"int8", 3, "3-normal", 1,
                                        "voxelize normal volume: x y z as int8, value / 127; 0 0 0 = empty"};
// Materials: int32 little-endian, the material index, -1 where empty or without a material.
constexpr VolumeLayout kMaterialLayout = {"int32", 1, "scalar", 4,
                                          "voxelize material volume: material index, -1 = empty or none"};

std::string nrrdHeader(const GridSpec& g, const VolumeLayout& layout, const Metadata& meta, const std::string& dataFile,
                       const std::string& dataHash)
{
    const std::string s = formatDouble(g.voxelSize);
    std::string h;
    h += "NRRD0004\n";
    h += std::string("# ") + layout.comment + "; x fastest, then y, then z\n";
    h += std::string("type: ") + layout.type + "\n";
    // 'space dimension' before 'dimension': vtkNrrdReader sizes its axis list by the last of the two it has seen
    // when it reads 'sizes', so the other order drops the z axis (NRRD itself only needs 'dimension' before the
    // per-axis fields).
    h += "space dimension: 3\n";
    h += "dimension: 4\n";
    h += "sizes: " + std::to_string(layout.components) + " " + gridDimsText(g) + "\n";
    h += "space directions: none (" + s + ",0,0) (0," + s + ",0) (0,0," + s + ")\n";
    h += std::string("kinds: ") + layout.kind + " domain domain domain\n";
    if (layout.componentBytes > 1)
        h += "endian: little\n";
    h += "encoding: raw\n";
    // NRRD samples are cell centres here: the origin is the centre of voxel (0,0,0), not its corner.
    h += "space origin: (" + formatDouble(g.origin[0] + 0.5 * g.voxelSize) + "," +
         formatDouble(g.origin[1] + 0.5 * g.voxelSize) + "," + formatDouble(g.origin[2] + 0.5 * g.voxelSize) + ")\n";
    // The centre above is rounded; these give back the exact GridSpec.
    h += std::string(kGridOriginKey) + ":=" + gridOriginText(g) + "\n";
    h += std::string(kGridVoxelSizeKey) + ":=" + gridVoxelSizeText(g) + "\n";
    h += std::string(kGridDimsKey) + ":=" + gridDimsText(g) + "\n";
    for (const auto& [key, value] : meta.entries)
        h += key + ":=" + escapeValue(value) + "\n";
    h += std::string(kDataHashKey) + ":=" + dataHash + "\n";
    h += "data file: " + dataFile + "\n";
    return h;
}

// Visits every row of the grid in the file's order (x fastest, then y, then z), passing the row's occupied voxels
// as (x, canonical index) in increasing x, straight from the bricks: memory stays at one row's voxels plus an index
// of the bricks, whatever the grid size.
template <typename Row> void forEachRow(const VoxelSet& set, Row&& row)
{
    const Vec3i& dims = set.grid().dims;
    const auto& bricks = set.bricks();
    const std::vector<uint64_t> starts = brickStarts(set.bricks());
    // Canonical order is x-major; the file is z-major, so visit the bricks by (z, y, x).
    std::vector<uint32_t> order(bricks.size());
    std::iota(order.begin(), order.end(), 0u);
    std::sort(order.begin(), order.end(),
              [&](uint32_t a, uint32_t b)
              {
                  const Vec3i& ca = bricks[a].coord;
                  const Vec3i& cb = bricks[b].coord;
                  return std::tie(ca[2], ca[1], ca[0]) < std::tie(cb[2], cb[1], cb[0]);
              });
    std::vector<std::pair<int, uint64_t>> voxels;
    size_t layerBegin = 0;
    for (int z = 0; z < dims[2]; ++z)
    {
        const int bz = z >> kBrickLog2;
        while (layerBegin < order.size() && bricks[order[layerBegin]].coord[2] < bz)
            ++layerBegin;
        size_t cursor = layerBegin;
        for (int y = 0; y < dims[1]; ++y)
        {
            const int by = y >> kBrickLog2;
            voxels.clear();
            while (cursor < order.size() && bricks[order[cursor]].coord[2] == bz && bricks[order[cursor]].coord[1] < by)
                ++cursor;
            const uint32_t bit = uint32_t((y & 7) << 3 | (z & 7));
            for (size_t i = cursor; i < order.size(); ++i)
            {
                const Brick& b = bricks[order[i]];
                if (b.coord[2] != bz || b.coord[1] != by)
                    break;
                const int x0 = b.coord[0] * kBrickDim;
                for (int x = 0; x < kBrickDim; ++x)
                    if ((b.bits[x] >> bit) & 1u)
                        voxels.emplace_back(x0 + x, starts[order[i]] + rankInBrick(b.bits, uint32_t(x << 6) | bit));
            }
            row(y, z, std::span<const std::pair<int, uint64_t>>(voxels));
        }
    }
}

// Streams one volume row by row: `empty` for every voxel, then fill(dst, index) for the occupied ones, index being
// the voxel's canonical position. Returns the data's hash (DataHash).
template <typename Fill>
std::string writeVolume(AtomicFile& out, const VoxelSet& set, std::span<const uint8_t> empty, Fill&& fill)
{
    const size_t voxelBytes = empty.size();
    std::vector<uint8_t> blank(size_t(set.grid().dims[0]) * voxelBytes);
    for (size_t i = 0; i < blank.size(); ++i)
        blank[i] = empty[i % voxelBytes];
    std::vector<uint8_t> row = blank;
    DataHash hash;
    forEachRow(set,
               [&](int, int, std::span<const std::pair<int, uint64_t>> voxels)
               {
                   for (const auto& [x, index] : voxels)
                       fill(row.data() + size_t(x) * voxelBytes, index);
                   out.write(row.data(), row.size());
                   hash.add(row.data(), row.size());
                   if (!voxels.empty())
                       std::copy(blank.begin(), blank.end(), row.begin());
               });
    return hash.text();
}

struct NrrdHeader
{
    std::map<std::string, std::string> fields; // lowercase field name -> description
    Metadata keyValues;                        // key:=value lines, in file order, unescaped
};

std::string lowercase(std::string s)
{
    for (char& c : s)
        if (c >= 'A' && c <= 'Z')
            c = char(c - 'A' + 'a');
    return s;
}

NrrdHeader parseNrrd(const std::string& path, const std::string& text)
{
    NrrdHeader h;
    size_t pos = 0;
    bool first = true;
    while (pos < text.size())
    {
        size_t end = text.find('\n', pos);
        if (end == std::string::npos)
            end = text.size();
        std::string_view line(text.data() + pos, end - pos);
        pos = end + 1;
        if (!line.empty() && line.back() == '\r')
            line.remove_suffix(1);
        if (first)
        {
            if (line.size() != 8 || line.substr(0, 7) != "NRRD000" || line[7] < '1' || line[7] > '5')
                throw InputError(path + ": not a NRRD header (first line must be NRRD0001..NRRD0005)");
            first = false;
            continue;
        }
        if (line.empty())
        {
            if (pos < text.size())
                throw InputError(path + ": data attached to the header is not supported; use a detached .nhdr");
            break;
        }
        if (line.front() == '#')
            continue;
        const size_t field = line.find(": ");
        const size_t kv = line.find(":=");
        if (kv != std::string_view::npos && (field == std::string_view::npos || kv < field))
        {
            h.keyValues.entries.emplace_back(std::string(line.substr(0, kv)), unescapeValue(line.substr(kv + 2)));
            continue;
        }
        if (field == std::string_view::npos)
            throw InputError(path + ": malformed NRRD line '" + printable(line, 200) + "'");
        h.fields[lowercase(std::string(line.substr(0, field)))] = std::string(trim(line.substr(field + 2)));
    }
    if (first)
        throw InputError(path + ": empty NRRD header");
    return h;
}

const std::string* field(const NrrdHeader& h, const char* name)
{
    auto it = h.fields.find(name);
    return it == h.fields.end() ? nullptr : &it->second;
}


// "(a,b,c)" -> three doubles.
bool parseVector(std::string_view s, double v[3])
{
    s = trim(s);
    if (s.size() < 2 || s.front() != '(' || s.back() != ')')
        return false;
    s = s.substr(1, s.size() - 2);
    for (int i = 0; i < 3; ++i)
    {
        const size_t comma = i < 2 ? s.find(',') : s.size();
        if (comma == std::string_view::npos || !parseDouble(trim(s.substr(0, comma)), v[i]))
            return false;
        s = i < 2 ? s.substr(comma + 1) : std::string_view();
    }
    return true;
}

// The grid of a header without grid_* keys (written by another tool): axis-aligned cubic samples only.
GridSpec gridFromNrrd(const std::string& path, const NrrdHeader& h, const Vec3i& sizes)
{
    GridSpec g;
    g.dims = sizes;
    if (const std::string* dirs = field(h, "space directions"))
    {
        // Vectors may be separated by spaces; "(a, b, c)" with inner spaces is allowed too.
        std::vector<std::string> vecs;
        std::string cur;
        for (char c : *dirs)
        {
            if (c == '(')
                cur.clear();
            cur += c;
            if (c == ')')
                vecs.push_back(cur);
        }
        double m[3][3];
        if (vecs.size() != 3 || !parseVector(vecs[0], m[0]) || !parseVector(vecs[1], m[1]) ||
            !parseVector(vecs[2], m[2]))
            throw InputError(path + ": malformed 'space directions: " + printable(*dirs, 200) + "'");
        const double s = m[0][0];
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j)
                if (m[i][j] != (i == j ? s : 0.0))
                    throw InputError(path + ": only axis-aligned cubic voxels are supported ('space directions: " +
                                     printable(*dirs, 200) + "')");
        g.voxelSize = s;
    }
    else if (const std::string* sp = field(h, "spacings"))
    {
        auto w = splitWords(*sp);
        if (w.size() == 4 && w[0] == "nan") // a 4-D volume's component axis has no spacing
            w.erase(w.begin());
        double s[3];
        if (w.size() != 3 || !parseDouble(w[0], s[0]) || !parseDouble(w[1], s[1]) || !parseDouble(w[2], s[2]) ||
            s[0] != s[1] || s[0] != s[2])
            throw InputError(path + ": only equal 'spacings' are supported ('" + printable(*sp, 200) + "')");
        g.voxelSize = s[0];
    }
    double centre[3] = {0, 0, 0};
    if (const std::string* o = field(h, "space origin"); o && !parseVector(*o, centre))
        throw InputError(path + ": malformed 'space origin: " + printable(*o, 200) + "'");
    for (int a = 0; a < 3; ++a)
        g.origin[a] = centre[a] - 0.5 * g.voxelSize;
    validateGrid(path, g);
    return g;
}

// NAME.nhdr -> NAME.normal.nhdr + NAME.normal.raw (suffix "normal"), beside the main header.
RawPaths companionPaths(const RawPaths& main, std::string_view suffix)
{
    const std::string base = main.header.substr(0, main.header.size() - std::string_view(".nhdr").size());
    return {base + "." + std::string(suffix) + ".nhdr", base + "." + std::string(suffix) + ".raw"};
}

std::string fileName(const std::string& path)
{
    return std::filesystem::path(path).filename().string();
}

// One attribute volume and its header, each complete in its temporary; the main header records the returned keys.
struct CompanionWrite
{
    std::unique_ptr<AtomicFile> data, header;
};

template <typename Fill>
CompanionWrite writeCompanion(const RawPaths& paths, const VoxelSet& set, const VolumeLayout& layout,
                              std::span<const uint8_t> empty, std::string_view fileKey, std::string_view hashKey,
                              Metadata& mainKeys, Fill&& fill)
{
    CompanionWrite w;
    w.data = std::make_unique<AtomicFile>(paths.raw);
    w.header = std::make_unique<AtomicFile>(paths.header);
    const std::string hash = writeVolume(*w.data, set, empty, fill);
    w.header->write(nrrdHeader(set.grid(), layout, Metadata(), fileName(paths.raw), hash));
    mainKeys.entries.emplace_back(std::string(fileKey), fileName(paths.header));
    mainKeys.entries.emplace_back(std::string(hashKey), hash);
    return w;
}

} // namespace

void writeRaw(const std::string& path, const VoxelSet& set, const VoxelAttributes& attrs, const Metadata& meta,
              uint64_t maxRawBytes)
{
    const GridSpec& g = set.grid();
    const uint64_t bytes = rawBytes(g, attrs.mask);
    // Before anything touches the disk: a dense volume of a large grid is easily terabytes.
    if (bytes > maxRawBytes)
        throw UsageError(path + ": " + (attrs.empty() ? "a raw volume" : "the raw volumes") + " of " +
                         std::to_string(g.dims[0]) + "x" + std::to_string(g.dims[1]) + "x" + std::to_string(g.dims[2]) +
                         " voxels " + (attrs.empty() ? "is " : "are ") + std::to_string(bytes) + " bytes (" +
                         gibText(bytes) + " GiB), over the limit of " + std::to_string(maxRawBytes) + " bytes (" +
                         gibText(maxRawBytes) + " GiB); raise --max-raw-bytes or write a sparse .vdb");
    checkMetadataKeys(path, meta, kReservedRawKeys);
    checkInsideGrid(path, set);
    checkAttributes(path, set, attrs);

    const RawPaths paths = outputPaths(path);

    RawPair pair(paths, path);
    AtomicFile& raw = pair.raw();
    AtomicFile& hdr = pair.header();

    Metadata mainMeta = meta; // with the companions' names and hashes after the caller's entries
    std::vector<CompanionWrite> companions;
    if (attrs.mask & kAttrNormal)
    {
        static constexpr uint8_t kEmpty[3] = {0, 0, 0};
        companions.push_back(writeCompanion(companionPaths(paths, "normal"), set, kNormalLayout, kEmpty, kNormalFileKey,
                                            kNormalHashKey, mainMeta,
                                            [&](uint8_t* dst, uint64_t i)
                                            {
                                                for (size_t c = 0; c < 3; ++c)
                                                    dst[c] = uint8_t(normalToSnorm8(attrs.normal[i][c]));
                                            }));
    }
    if (attrs.mask & kAttrMaterial)
    {
        static constexpr uint8_t kNone[4] = {0xff, 0xff, 0xff, 0xff}; // -1
        companions.push_back(writeCompanion(companionPaths(paths, "material"), set, kMaterialLayout, kNone,
                                            kMaterialFileKey, kMaterialHashKey, mainMeta,
                                            [&](uint8_t* dst, uint64_t i)
                                            {
                                                const auto m = uint32_t(attrs.material[i]);
                                                for (int b = 0; b < 4; ++b)
                                                    dst[b] = uint8_t(m >> (8 * b));
                                            }));
    }

    std::string dataHash;
    const VolumeLayout* layout = &kOccupancyLayout;
    if (attrs.mask & kAttrColor)
    {
        layout = &kColorLayout;
        static constexpr uint8_t kEmpty[4] = {0, 0, 0, 0};
        dataHash = writeVolume(raw, set, kEmpty,
                               [&](uint8_t* dst, uint64_t i)
                               {
                                   for (size_t c = 0; c < 3; ++c)
                                       dst[c] = linearToSrgb8(attrs.color[i][c]);
                                   dst[3] = kOccupied;
                               });
    }
    else
    {
        static constexpr uint8_t kEmpty[1] = {0};
        dataHash = writeVolume(raw, set, kEmpty, [](uint8_t* dst, uint64_t) { dst[0] = kOccupied; });
    }
    hdr.write(nrrdHeader(g, *layout, mainMeta, fileName(paths.raw), dataHash));

    // The data first, the header last, as one step for readRaw (commitAll): concurrent writers to one .nhdr
    // left a mismatched pair in 1 of 200 trials, and a SIGTERM between the renames the new .raw under the old
    // .nhdr. The companions go before the main pair: the main header, renamed last, names them by hash. The names
    // stay out.nhdr and out.raw, which the README promises and users open in other tools.
    std::vector<AtomicFile*> order;
    for (const CompanionWrite& c : companions)
    {
        order.push_back(c.data.get());
        order.push_back(c.header.get());
    }
    order.push_back(&raw);
    order.push_back(&hdr);
    commitAll(order);
}

void writeRawDistance(const std::string& path, const DistanceField& field, const Metadata& meta, uint64_t maxRawBytes)
{
    const GridSpec& g = field.grid;
    checkDistanceWritable(path, Format::Raw, g, maxRawBytes);
    checkMetadataKeys(path, meta, kReservedRawKeys);
    const RawPaths paths = outputPaths(path);
    RawPair pair(paths, path);
    AtomicFile& raw = pair.raw();
    AtomicFile& hdr = pair.header();

    // Slabs of 8 z layers (one brick deep), x fastest: +background, -background where the inside rule says inside,
    // then the band bricks' values over it.
    const auto byLayer = [&](const auto& bricks) {
        std::vector<std::vector<uint32_t>> layers(size_t((g.dims[2] + kBrickDim - 1) / kBrickDim));
        for (size_t i = 0; i < bricks.size(); ++i)
            if (bricks[i].coord[2] >= 0 && size_t(bricks[i].coord[2]) < layers.size())
                layers[size_t(bricks[i].coord[2])].push_back(uint32_t(i));
        return layers;
    };
    const auto insideLayers = byLayer(field.inside.bricks());
    const auto bandLayers = byLayer(field.bricks);
    const size_t nx = size_t(g.dims[0]), ny = size_t(g.dims[1]);
    std::vector<float> slab(nx * ny * kBrickDim);
    DataHash hash;
    for (size_t bz = 0; bz < insideLayers.size(); ++bz)
    {
        std::fill(slab.begin(), slab.end(), field.background);
        const auto put = [&](const Vec3i& c, int x, int y, int z, float v) {
            const size_t gx = size_t(c[0]) * kBrickDim + size_t(x), gy = size_t(c[1]) * kBrickDim + size_t(y);
            if (gx < nx && gy < ny)
                slab[(size_t(z) * ny + gy) * nx + gx] = v;
        };
        for (uint32_t i : insideLayers[bz])
        {
            const Brick& b = field.inside.bricks()[i];
            for (int x = 0; x < kBrickDim; ++x)
                for (int y = 0; y < kBrickDim; ++y)
                    for (int z = 0; z < kBrickDim; ++z)
                        if (b.test(x, y, z))
                            put(b.coord, x, y, z, -field.background);
        }
        for (uint32_t i : bandLayers[bz])
        {
            const DistanceBrick& b = field.bricks[i];
            float values[kBrickVoxels];
            field.expand(b, values);
            for (int x = 0; x < kBrickDim; ++x)
                for (int y = 0; y < kBrickDim; ++y)
                    for (int z = 0; z < kBrickDim; ++z)
                        put(b.coord, x, y, z, values[brickBit(x, y, z)]);
        }
        const size_t layers = std::min<size_t>(kBrickDim, size_t(g.dims[2]) - bz * kBrickDim);
        const size_t bytes = layers * nx * ny * sizeof(float);
        raw.write(slab.data(), bytes); // little-endian, as every supported host (vdb_io.cpp asserts it)
        hash.add(reinterpret_cast<const uint8_t*>(slab.data()), bytes);
    }
    const std::string comment = "voxelize signed distance field: float32 world units, negative inside; outside the "
                                "band of " +
                                formatDouble(field.halfWidth) + " voxels -" + formatDouble(field.background) +
                                " inside, +" + formatDouble(field.background) + " outside";
    const VolumeLayout layout = {"float", 1, "scalar", 4, comment.c_str()};
    hdr.write(nrrdHeader(g, layout, meta, fileName(paths.raw), hash.text()));
    AtomicFile* order[] = {&raw, &hdr};
    commitAll(order);
}

// The fields of the main volume's header: a one-byte, raw-encoded volume, 3-D (occupancy, another tool's or voxelize's
// before issue 12) or 4-D with a fastest axis of 1 sample (occupancy) or 4 (RGBA), as writeRaw writes them. Throws
// InputError.
struct RawHeaderInfo
{
    Vec3i sizes{0, 0, 0};
    int components = 1;
};
RawHeaderInfo checkRawHeader(const std::string& headerPath, const NrrdHeader& h)
{
    const std::string* type = field(h, "type");
    static const char* kByteTypes[] = {"uint8", "uchar",       "unsigned char", "uint8_t",
                                       "int8",  "signed char", "int8_t",        "char"};
    if (!type || std::none_of(std::begin(kByteTypes), std::end(kByteTypes), [&](const char* t) { return *type == t; }))
        throw InputError(headerPath + ": 'type' must be a one-byte type (uint8)");
    const std::string* dimension = field(h, "dimension");
    if (!dimension || (*dimension != "3" && *dimension != "4"))
        throw InputError(headerPath + ": 'dimension' must be 3 (occupancy), or 4 with 'sizes: 1 X Y Z' (occupancy) or "
                                      "'sizes: 4 X Y Z' (RGBA)");
    const int dims = *dimension == "4" ? 4 : 3;
    const std::string* encoding = field(h, "encoding");
    if (!encoding || *encoding != "raw")
        throw InputError(headerPath + ": only 'encoding: raw' is supported");
    for (const char* skip : {"byte skip", "line skip", "byteskip", "lineskip"})
        if (const std::string* v = field(h, skip); v && *v != "0")
            throw InputError(headerPath + ": '" + skip + "' is not supported");
    const std::string* sizesText = field(h, "sizes");
    RawHeaderInfo info;
    const auto w = sizesText ? splitWords(*sizesText) : std::vector<std::string_view>();
    if (w.size() != size_t(dims))
        throw InputError(headerPath + ": 'sizes' must list " + std::to_string(dims) + " sizes");
    if (dims == 4)
    {
        if (w[0] != "1" && w[0] != "4")
            throw InputError(headerPath + ": a 4-D volume must have 1 sample (occupancy) or 4 (RGBA) on its first "
                                          "axis, not '" +
                             printable(w[0], 20) + "'");
        info.components = w[0] == "4" ? 4 : 1;
    }
    for (int a = 0; a < 3; ++a)
    {
        int64_t n = 0;
        if (!parseInt64(w[size_t(dims - 3 + a)], n) || n < 0 || n > kMaxGridDim)
            throw InputError(headerPath + ": malformed 'sizes: " + printable(*sizesText, 200) + "'");
        info.sizes[a] = int32_t(n);
    }
    return info;
}

// The data file the header names, relative to the header's folder. Throws InputError.
std::filesystem::path rawDataPath(const std::string& headerPath, const NrrdHeader& h)
{
    const std::string* dataFile = field(h, "data file");
    if (!dataFile)
        dataFile = field(h, "datafile");
    if (!dataFile || dataFile->empty())
        throw InputError(headerPath + ": no 'data file'");
    if (dataFile->rfind("LIST", 0) == 0 || dataFile->find('%') != std::string::npos)
        throw InputError(headerPath + ": multi-file 'data file' lists are not supported");
    std::filesystem::path rawPath(*dataFile);
    if (rawPath.is_relative())
        rawPath = std::filesystem::path(headerPath).parent_path() / rawPath;
    return rawPath;
}

// The occupied voxels of `grid.voxelCount()` voxels of `components` bytes from `in` (1: occupied where not 0; 4: RGBA,
// occupied where alpha is not 0, their RGB appended to `colors` in the file's order), x fastest, one layer of bricks
// (8 z-slices) at a time so memory is a row plus one layer of bricks; the bytes go through `hash`.
VoxelSet scanRawData(InFile& in, const GridSpec& grid, int components, DataHash& hash,
                     std::vector<std::array<uint8_t, 3>>& colors)
{
    const uint64_t expected = grid.voxelCount();
    VoxelSet set(grid);
    auto& bricks = set.mutableBricks();
    const int X = grid.dims[0], Y = grid.dims[1], Z = grid.dims[2];
    const size_t bx = size_t((X + kBrickDim - 1) / kBrickDim);
    const size_t by = size_t((Y + kBrickDim - 1) / kBrickDim);
    // Sized by X and Y alone, so a grid with no voxels (a zero size: an empty data file passes the size check) gets
    // none: "sizes: 1048576 1048576 0" would otherwise ask for 64 GiB (found by fuzz_nhdr).
    std::vector<int32_t> slot(expected == 0 ? 0 : bx * by, -1);
    std::vector<Brick> layer;
    const auto voxelBytes = size_t(components);
    std::vector<uint8_t> row(size_t(X) * voxelBytes + sizeof(uint64_t));
    for (int z = 0; z < Z; ++z)
    {
        for (int y = 0; y < Y; ++y)
        {
            in.read(row.data(), size_t(X) * voxelBytes);
            hash.add(row.data(), size_t(X) * voxelBytes);
            for (int x = 0; x < X; ++x)
            {
                // Rows are mostly empty: skip eight zero voxels at a time.
                if ((x & 7) == 0 && x + 8 <= X)
                {
                    uint64_t any = 0;
                    for (size_t w = 0; w < voxelBytes; ++w)
                    {
                        uint64_t word;
                        std::memcpy(&word, row.data() + size_t(x) * voxelBytes + w * 8, sizeof(word));
                        any |= word;
                    }
                    if (any == 0)
                    {
                        x += 7;
                        continue;
                    }
                }
                const uint8_t* voxel = row.data() + size_t(x) * voxelBytes;
                if (voxel[voxelBytes - 1] == 0)
                    continue;
                if (components == 4)
                    colors.push_back({voxel[0], voxel[1], voxel[2]});
                const size_t idx = size_t(x >> kBrickLog2) + bx * size_t(y >> kBrickLog2);
                if (slot[idx] < 0)
                {
                    slot[idx] = int32_t(layer.size());
                    Brick b;
                    b.coord = {x >> kBrickLog2, y >> kBrickLog2, z >> kBrickLog2};
                    layer.push_back(b);
                }
                layer[size_t(slot[idx])].set(x, y, z);
            }
        }
        if ((z & 7) == 7 || z == Z - 1)
        {
            for (const Brick& b : layer)
                slot[size_t(b.coord[0]) + bx * size_t(b.coord[1])] = -1;
            bricks.insert(bricks.end(), layer.begin(), layer.end());
            layer.clear();
        }
    }
    set.canonicalize();
    return set;
}

namespace
{

// The grid of a header: exactly, from its grid_* keys (voxelize's files), else from its NRRD fields.
GridSpec headerGrid(const std::string& headerPath, const NrrdHeader& h, const Vec3i& sizes)
{
    const std::string* origin = h.keyValues.find(std::string(kGridOriginKey));
    const std::string* size = h.keyValues.find(std::string(kGridVoxelSizeKey));
    const std::string* dims = h.keyValues.find(std::string(kGridDimsKey));
    if (!origin && !size && !dims)
        return gridFromNrrd(headerPath, h, sizes);
    const GridSpec grid = parseGridSpec(headerPath, origin ? *origin : "", size ? *size : "", dims ? *dims : "");
    if (grid.dims != sizes)
        throw InputError(headerPath + ": grid_dims '" + printable(dims ? *dims : "", 200) +
                         "' disagree with 'sizes: " + printable(*field(h, "sizes"), 200) + "'");
    return grid;
}

// An attribute volume the main header names (kNormalFileKey, kMaterialFileKey), opened while the folder lock is held.
struct Companion
{
    const VolumeLayout* layout = nullptr;
    uint32_t bit = 0;
    std::string headerPath;
    std::string rawPath;
    std::string expectedHash; // what the main header recorded
    std::string ownHash;      // what its own header records
    std::unique_ptr<InFile> in;
};

// Opens the companion `fileKey` names, if the main header names one: a header beside the main one, written by
// writeRaw with `layout` on the same grid, and its data. Throws InputError or IoError.
std::optional<Companion> openCompanion(const std::string& mainHeader, const NrrdHeader& h, const GridSpec& grid,
                                       std::string_view fileKey, std::string_view hashKey, const VolumeLayout& layout,
                                       uint32_t bit)
{
    const std::string* name = h.keyValues.find(std::string(fileKey));
    if (!name)
        return std::nullopt;
    const std::string* expected = h.keyValues.find(std::string(hashKey));
    if (name->empty() || name->find('/') != std::string::npos || *name == "." || *name == ".." || !expected)
        throw InputError(mainHeader + ": malformed " + std::string(fileKey) + " '" + printable(*name, 200) +
                         "' (a file name beside the header, with its " + std::string(hashKey) + ")");
    Companion c;
    c.layout = &layout;
    c.bit = bit;
    c.headerPath = (std::filesystem::path(mainHeader).parent_path() / *name).string();
    c.expectedHash = *expected;
    const NrrdHeader ch = parseNrrd(c.headerPath, readWholeFile(c.headerPath));
    const std::string sizes = std::to_string(layout.components) + " " + gridDimsText(grid);
    const auto is = [&](const char* f, const std::string& want)
    {
        const std::string* v = field(ch, f);
        return v && (want.empty() || *v == want);
    };
    // Only what writeRaw writes: this is voxelize's own companion, not a general NRRD reader. A scalar volume is 4-D
    // with a first axis of 1 since issue 12, 3-D before it; both read.
    const bool layoutMatches = (is("dimension", "4") && is("sizes", sizes)) ||
                               (layout.components == 1 && is("dimension", "3") && is("sizes", gridDimsText(grid)));
    if (!is("type", layout.type) || !layoutMatches || !is("encoding", "raw") ||
        (layout.componentBytes > 1 && !is("endian", "little")))
        throw InputError(c.headerPath + ": not the " + layout.comment + " header '" + mainHeader +
                         "' names (expected type " + layout.type + ", sizes " + sizes + ", raw encoding)");
    if (headerGrid(c.headerPath, ch, grid.dims) != grid)
        throw InputError(c.headerPath + ": its grid differs from the one of '" + mainHeader + "'");
    const std::string* own = ch.keyValues.find(std::string(kDataHashKey));
    c.ownHash = own ? *own : "";
    c.rawPath = rawDataPath(c.headerPath, ch).string();
    c.in = std::make_unique<InFile>(c.rawPath);
    return c;
}

void checkDataSize(const std::string& rawPath, const std::string& headerPath, uint64_t actual, const GridSpec& grid,
                   uint64_t voxelBytes)
{
    // Compared by division: a grid of up to kMaxGridDim^3 voxels times 4 bytes would overflow.
    if (actual % voxelBytes == 0 && actual / voxelBytes == grid.voxelCount())
        return;
    const uint64_t voxels = grid.voxelCount();
    const uint64_t expected = voxels > UINT64_MAX / voxelBytes ? UINT64_MAX : voxels * voxelBytes;
    throw InputError(printable(rawPath) + ": " + std::to_string(actual) + " bytes, but '" + headerPath +
                     "' describes " + std::to_string(expected) + " (" + gridDimsText(grid) + " voxels, " +
                     (voxelBytes == 1 ? std::string("one byte") : std::to_string(voxelBytes) + " bytes") + " each)" +
                     (actual < expected ? "; truncated?" : ""));
}

void checkDataHash(const std::string& rawPath, const std::string& headerPath, const std::string* recorded,
                   const DataHash& hash)
{
    // Checked when the header records a hash (voxelize's own pairs); another tool's header has none.
    if (recorded && *recorded != hash.text())
        throw InputError(printable(rawPath) + ": its bytes are not the ones '" + printable(headerPath) +
                         "' was written with (its data_hash differs): the two files come from different writes, "
                         "e.g. a run killed between replacing one and the other; write the output again");
}

// Reads a companion's values for the voxels of `set` into `attrs`, row by row.
void readCompanion(Companion& c, const std::string& mainHeader, const VoxelSet& set, VoxelAttributes& attrs)
{
    const size_t voxelBytes = size_t(c.layout->components * c.layout->componentBytes);
    checkDataSize(c.rawPath, c.headerPath, c.in->size(), set.grid(), voxelBytes);
    attrs.mask |= c.bit;
    if (c.bit == kAttrNormal)
        attrs.normal.resize(size_t(set.count()));
    else
        attrs.material.resize(size_t(set.count()));
    std::vector<uint8_t> row(size_t(set.grid().dims[0]) * voxelBytes);
    DataHash hash;
    forEachRow(set,
               [&](int, int, std::span<const std::pair<int, uint64_t>> voxels)
               {
                   c.in->read(row.data(), row.size());
                   hash.add(row.data(), row.size());
                   for (const auto& [x, index] : voxels)
                   {
                       const uint8_t* v = row.data() + size_t(x) * voxelBytes;
                       if (c.bit == kAttrNormal)
                       {
                           const int8_t q[3] = {int8_t(v[0]), int8_t(v[1]), int8_t(v[2])};
                           attrs.normal[index] = snorm8ToNormal(q);
                       }
                       else
                           attrs.material[index] = int32_t(uint32_t(v[0]) | uint32_t(v[1]) << 8 | uint32_t(v[2]) << 16 |
                                                           uint32_t(v[3]) << 24);
                   }
               });
    checkDataHash(c.rawPath, c.headerPath, c.ownHash.empty() ? nullptr : &c.ownHash, hash);
    checkDataHash(c.rawPath, mainHeader, &c.expectedHash, hash);
}

// The RGB of the occupied voxels, in the file's order, into attrs.color in canonical order (alpha 1).
void placeColors(const VoxelSet& set, const std::vector<std::array<uint8_t, 3>>& colors, VoxelAttributes& attrs)
{
    attrs.mask |= kAttrColor;
    attrs.color.resize(size_t(set.count()));
    size_t k = 0;
    forEachRow(set,
               [&](int, int, std::span<const std::pair<int, uint64_t>> voxels)
               {
                   for (const auto& voxel : voxels)
                   {
                       const auto& c = colors[k++];
                       attrs.color[voxel.second] = {srgbToLinear(float(c[0]) / 255.0f),
                                                    srgbToLinear(float(c[1]) / 255.0f),
                                                    srgbToLinear(float(c[2]) / 255.0f), 1.0f};
                   }
               });
}

} // namespace

VoxelFile readRaw(const std::string& path)
{
    std::string headerPath = path;
    if (endsWithNoCase(path, ".raw"))
    {
        headerPath = std::filesystem::path(path).replace_extension(".nhdr").string();
        std::error_code ec;
        if (!std::filesystem::exists(headerPath, ec))
        {
            if (!std::filesystem::exists(path, ec))
                throw IoError(path + ": cannot open: No such file or directory");
            throw IoError(path + ": no NRRD header '" + headerPath + "' beside the raw file");
        }
    }
    // Held while the headers are read and the data files opened, so no commitAll of this folder is between its
    // renames; what follows reads through the open files, which later renames do not change.
    std::optional<FolderLock> lock;
    {
        std::error_code ec;
        const std::filesystem::path real = std::filesystem::canonical(headerPath, ec);
        if (!ec)
            lock.emplace(real.parent_path().string(), false);
    }
    const NrrdHeader h = parseNrrd(headerPath, readWholeFile(headerPath));
    const RawHeaderInfo info = checkRawHeader(headerPath, h);
    const std::filesystem::path rawPath = rawDataPath(headerPath, h);

    VoxelFile file;
    file.format = Format::Raw;
    const GridSpec grid = headerGrid(headerPath, h, info.sizes);
    for (const auto& [key, value] : h.keyValues.entries)
        if (!isReservedRawKey(key))
            file.meta.entries.emplace_back(key, value);
    const std::string* dataHash = h.keyValues.find(std::string(kDataHashKey));

    InFile in(rawPath.string());
    std::optional<Companion> companions[] = {
        openCompanion(headerPath, h, grid, kNormalFileKey, kNormalHashKey, kNormalLayout, kAttrNormal),
        openCompanion(headerPath, h, grid, kMaterialFileKey, kMaterialHashKey, kMaterialLayout, kAttrMaterial),
    };
    lock.reset();
    checkDataSize(rawPath.string(), headerPath, in.size(), grid, uint64_t(info.components));

    DataHash hash;
    std::vector<std::array<uint8_t, 3>> colors;
    VoxelSet set = scanRawData(in, grid, info.components, hash, colors);
    checkDataHash(rawPath.string(), headerPath, dataHash, hash);
    if (info.components == 4)
        placeColors(set, colors, file.attrs);
    for (std::optional<Companion>& c : companions)
        if (c)
            readCompanion(*c, headerPath, set, file.attrs);
    file.set = std::move(set);
    return file;
}

} // namespace vox::io::detail
