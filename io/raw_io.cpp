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
#include <numeric>
#include <optional>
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

std::string gibText(uint64_t bytes)
{
    char buf[64];
    const auto res =
        std::to_chars(buf, buf + sizeof(buf), double(bytes) / double(uint64_t(1) << 30), std::chars_format::fixed, 2);
    return std::string(buf, res.ptr);
}

std::string nrrdHeader(const VoxelSet& set, const Metadata& meta, const std::string& dataFile,
                       const std::string& dataHash)
{
    const GridSpec& g = set.grid();
    const std::string s = formatDouble(g.voxelSize);
    std::string h;
    h += "NRRD0004\n";
    h += "# voxelize occupancy volume: 255 = occupied voxel, 0 = empty; x fastest, then y, then z\n";
    h += "type: uint8\n";
    h += "dimension: 3\n";
    h += "space dimension: 3\n";
    h += "sizes: " + gridDimsText(g) + "\n";
    h += "space directions: (" + s + ",0,0) (0," + s + ",0) (0,0," + s + ")\n";
    h += "kinds: domain domain domain\n";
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

// Streams the volume row by row (x fastest) straight from the bricks, so memory stays at one row plus an index
// of the bricks, whatever the grid size. Returns the data's hash (DataHash).
std::string writeRawData(AtomicFile& out, const VoxelSet& set)
{
    const Vec3i& dims = set.grid().dims;
    const auto& bricks = set.bricks();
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

    std::vector<uint8_t> row(static_cast<size_t>(dims[0]));
    DataHash hash;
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
            std::fill(row.begin(), row.end(), uint8_t(0));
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
                        row[size_t(x0 + x)] = kOccupied;
            }
            out.write(row.data(), row.size());
            hash.add(row.data(), row.size());
        }
    }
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
        const auto w = splitWords(*sp);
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

} // namespace

void writeRaw(const std::string& path, const VoxelSet& set, const Metadata& meta, uint64_t maxRawBytes)
{
    const GridSpec& g = set.grid();
    const uint64_t bytes = g.voxelCount();
    // Before anything touches the disk: a dense volume of a large grid is easily terabytes.
    if (bytes > maxRawBytes)
        throw UsageError(path + ": a raw volume of " + std::to_string(g.dims[0]) + "x" + std::to_string(g.dims[1]) +
                         "x" + std::to_string(g.dims[2]) + " voxels is " + std::to_string(bytes) + " bytes (" +
                         gibText(bytes) + " GiB), over the limit of " + std::to_string(maxRawBytes) + " bytes (" +
                         gibText(maxRawBytes) + " GiB); raise --max-raw-bytes or write a sparse .vdb");
    const std::string_view reserved[] = {kDataHashKey};
    checkMetadataKeys(path, meta, reserved);
    checkInsideGrid(path, set);

    const RawPaths paths = outputPaths(path);
    const std::string dataFile = std::filesystem::path(paths.raw).filename().string();

    // Both temporaries are complete before either is renamed, so a failure leaves neither file replaced.
    // The file the caller named is created first, so an unwritable folder is reported under that name.
    const bool headerFirst = paths.header == path;
    std::optional<AtomicFile> first(std::in_place, headerFirst ? paths.header : paths.raw);
    std::optional<AtomicFile> second(std::in_place, headerFirst ? paths.raw : paths.header);
    AtomicFile& raw = headerFirst ? *second : *first;
    AtomicFile& hdr = headerFirst ? *first : *second;
    const std::string dataHash = writeRawData(raw, set);
    hdr.write(nrrdHeader(set, meta, dataFile, dataHash));
    // The data first, the header last, as one step for readRaw (commitPair): concurrent writers to one .nhdr
    // left a mismatched pair in 1 of 200 trials, and a SIGTERM between the renames the new .raw under the old
    // .nhdr. The names stay out.nhdr and out.raw, which the README promises and users open in other tools.
    commitPair(raw, hdr);
}

// The header fields a one-byte, 3-D, raw-encoded volume needs; returns its sizes. Throws InputError.
Vec3i checkRawHeader(const std::string& headerPath, const NrrdHeader& h)
{
    const std::string* type = field(h, "type");
    static const char* kByteTypes[] = {"uint8", "uchar",       "unsigned char", "uint8_t",
                                       "int8",  "signed char", "int8_t",        "char"};
    if (!type || std::none_of(std::begin(kByteTypes), std::end(kByteTypes), [&](const char* t) { return *type == t; }))
        throw InputError(headerPath + ": 'type' must be a one-byte type (uint8)");
    const std::string* dimension = field(h, "dimension");
    if (!dimension || *dimension != "3")
        throw InputError(headerPath + ": 'dimension' must be 3");
    const std::string* encoding = field(h, "encoding");
    if (!encoding || *encoding != "raw")
        throw InputError(headerPath + ": only 'encoding: raw' is supported");
    for (const char* skip : {"byte skip", "line skip", "byteskip", "lineskip"})
        if (const std::string* v = field(h, skip); v && *v != "0")
            throw InputError(headerPath + ": '" + skip + "' is not supported");
    const std::string* sizesText = field(h, "sizes");
    Vec3i sizes{0, 0, 0};
    {
        const auto w = sizesText ? splitWords(*sizesText) : std::vector<std::string_view>();
        if (w.size() != 3)
            throw InputError(headerPath + ": 'sizes' must list 3 sizes");
        for (int a = 0; a < 3; ++a)
        {
            int64_t n = 0;
            if (!parseInt64(w[a], n) || n < 0 || n > kMaxGridDim)
                throw InputError(headerPath + ": malformed 'sizes: " + printable(*sizesText, 200) + "'");
            sizes[a] = int32_t(n);
        }
    }
    return sizes;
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

// The occupied voxels of `grid.voxelCount()` bytes from `in`, x fastest, one layer of bricks (8 z-slices) at a time
// so memory is a row plus one layer of bricks; the bytes go through `hash`.
VoxelSet scanRawData(InFile& in, const GridSpec& grid, DataHash& hash)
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
    std::vector<uint8_t> row(size_t(X) + sizeof(uint64_t));
    for (int z = 0; z < Z; ++z)
    {
        for (int y = 0; y < Y; ++y)
        {
            in.read(row.data(), size_t(X));
            hash.add(row.data(), size_t(X));
            for (int x = 0; x < X; ++x)
            {
                // Rows are mostly empty: skip eight zero bytes at a time.
                if ((x & 7) == 0 && x + 8 <= X)
                {
                    uint64_t word;
                    std::memcpy(&word, row.data() + x, sizeof(word));
                    if (word == 0)
                    {
                        x += 7;
                        continue;
                    }
                }
                if (row[size_t(x)] == 0)
                    continue;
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
    // Held while the header is read and the raw opened, so no commitPair of this folder is between its renames;
    // what follows reads through the open files, which later renames do not change.
    std::optional<FolderLock> lock;
    {
        std::error_code ec;
        const std::filesystem::path real = std::filesystem::canonical(headerPath, ec);
        if (!ec)
            lock.emplace(real.parent_path().string(), false);
    }
    const NrrdHeader h = parseNrrd(headerPath, readWholeFile(headerPath));

    const Vec3i sizes = checkRawHeader(headerPath, h);
    const std::string* sizesText = field(h, "sizes");
    const std::filesystem::path rawPath = rawDataPath(headerPath, h);

    VoxelFile file;
    file.format = Format::Raw;
    const std::string* origin = h.keyValues.find(std::string(kGridOriginKey));
    const std::string* size = h.keyValues.find(std::string(kGridVoxelSizeKey));
    const std::string* dims = h.keyValues.find(std::string(kGridDimsKey));
    GridSpec grid;
    if (origin || size || dims)
    {
        grid = parseGridSpec(headerPath, origin ? *origin : "", size ? *size : "", dims ? *dims : "");
        if (grid.dims != sizes)
            throw InputError(headerPath + ": grid_dims '" + printable(*dims, 200) +
                             "' disagree with 'sizes: " + printable(*sizesText, 200) + "'");
    }
    else
    {
        grid = gridFromNrrd(headerPath, h, sizes);
    }
    for (const auto& [key, value] : h.keyValues.entries)
        if (!isGridKey(key) && key != kDataHashKey)
            file.meta.entries.emplace_back(key, value);
    const std::string* dataHash = h.keyValues.find(std::string(kDataHashKey));

    InFile in(rawPath.string());
    lock.reset();
    const uint64_t expected = grid.voxelCount();
    if (in.size() != expected)
        throw InputError(printable(rawPath.string()) + ": " + std::to_string(in.size()) + " bytes, but '" + headerPath +
                         "' describes " + std::to_string(expected) + " (" + gridDimsText(grid) +
                         " voxels, one byte each)" + (in.size() < expected ? "; truncated?" : ""));

    DataHash hash;
    VoxelSet set = scanRawData(in, grid, hash);
    // Checked when the header records a hash (voxelize's own pairs); another tool's header has none.
    if (dataHash && *dataHash != hash.text())
        throw InputError(printable(rawPath.string()) + ": its bytes are not the ones '" + printable(headerPath) +
                         "' was written with (its data_hash differs): the two files come from different writes, "
                         "e.g. a run killed between replacing one and the other; write the pair again");
    file.set = std::move(set);
    return file;
}

} // namespace vox::io::detail
