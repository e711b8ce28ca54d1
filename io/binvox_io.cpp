// Min's binvox format (https://www.patrickmin.com/binvox/binvox.html), the format of the ML voxel datasets
// (ShapeNet's, ModelNet's voxelizations) and what binvox-rw-py, trimesh and viewvox read:
//   #binvox 1 / dim D H W / translate tx ty tz / scale s / data, then (value, count) byte pairs, count 1..255,
// over the voxels in the order index = x * (W * H) + z * W + y: x slowest, then z, y fastest. A voxel's centre in
// world space is translate + (index3 + 0.5) / max(D, H, W) * scale.
//
// Ours: our x, y, z are binvox's x, y, z (no axis swap; binvox's viewer takes y as up, as glTF does). The readers
// (binvox-rw-py: "dims" is a cube, one scale for all axes) assume a cube, so a non-cubic grid is written padded
// with empty voxels on its high sides to a cube of its longest dimension N: dim N N N, translate = our grid origin,
// scale = N * voxel size. The format has no room for metadata, so none is written; read back, the grid is the
// N^3 cube.
#include "io/atomic_file.h"
#include "io/voxel_io_internal.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>

namespace vox::io::detail
{

namespace
{

constexpr std::string_view kBinvoxMagic = "#binvox";

void appendRuns(std::string& out, uint8_t value, uint64_t count)
{
    while (count > 0)
    {
        const auto n = uint8_t(std::min<uint64_t>(count, 255));
        out += char(value);
        out += char(n);
        count -= n;
    }
}

// N * voxel size, exactly for N <= 2048 (a long double's 64-bit mantissa holds the 53 + 11 bits of the product), in
// as many digits as that takes: readers parsing it as a double get the nearest double, ours gets the voxel size
// back bit for bit (voxelSizeOf).
std::string scaleText(uint64_t n, double voxelSize)
{
    char buf[64];
    const long double scale = static_cast<long double>(n) * static_cast<long double>(voxelSize);
    const auto res = std::to_chars(buf, buf + sizeof buf, scale);
    return std::string(buf, res.ptr);
}

} // namespace

void writeBinvox(const std::string& path, const VoxelSet& set)
{
    checkInsideGrid(path, set);
    const GridSpec& g = set.grid();
    const uint64_t n = uint64_t(std::max({g.dims[0], g.dims[1], g.dims[2]}));
    // Every occupied voxel's index in the file's order, sorted: the runs between them are the empty ones.
    std::vector<uint64_t> indices;
    indices.reserve(size_t(set.count()));
    set.forEach([&](int x, int y, int z) { indices.push_back((uint64_t(x) * n + uint64_t(z)) * n + uint64_t(y)); });
    std::sort(indices.begin(), indices.end());

    std::string out = "#binvox 1\ndim " + std::to_string(n) + " " + std::to_string(n) + " " + std::to_string(n) +
                      "\ntranslate " + formatDouble(g.origin[0]) + " " + formatDouble(g.origin[1]) + " " +
                      formatDouble(g.origin[2]) + "\nscale " + scaleText(n, g.voxelSize) + "\ndata\n";
    uint64_t pos = 0;
    for (size_t i = 0; i < indices.size();)
    {
        size_t j = i + 1;
        while (j < indices.size() && indices[j] == indices[j - 1] + 1)
            ++j;
        appendRuns(out, 0, indices[i] - pos);
        appendRuns(out, 1, uint64_t(j - i));
        pos = indices[j - 1] + 1;
        i = j;
    }
    appendRuns(out, 0, n * n * n - pos);
    AtomicFile file(path);
    file.write(out);
    file.commit();
}

namespace
{

struct BinvoxHeader
{
    int64_t dim[3] = {-1, -1, -1}; // as written: D H W
    double translate[3] = {0, 0, 0};
    long double scale = 1;
    size_t dataOffset = 0;
};

BinvoxHeader parseBinvoxHeader(const std::string& path, std::string_view bytes)
{
    BinvoxHeader h;
    size_t pos = 0;
    for (int line = 0;; ++line)
    {
        const size_t end = bytes.find('\n', pos);
        if (end == std::string_view::npos || line > 16)
            throw InputError(path + ": binvox header has no 'data' line");
        std::string_view text = bytes.substr(pos, end - pos);
        pos = end + 1;
        if (!text.empty() && text.back() == '\r')
            text.remove_suffix(1);
        const auto w = splitWords(text);
        if (line == 0)
        {
            if (w.size() != 2 || w[0] != kBinvoxMagic)
                throw InputError(path + ": not a binvox file (first line must be '#binvox VERSION')");
            continue;
        }
        if (w.size() == 1 && w[0] == "data")
            break;
        if (w.size() == 4 && w[0] == "dim")
        {
            for (int a = 0; a < 3; ++a)
                if (!parseInt64(w[size_t(a) + 1], h.dim[a]) || h.dim[a] < 0 || h.dim[a] > kMaxGridDim)
                    throw InputError(path + ": malformed or out-of-range 'dim' line '" + printable(text, 100) + "'");
        }
        else if (w.size() == 4 && w[0] == "translate")
        {
            for (int a = 0; a < 3; ++a)
                if (!parseDouble(w[size_t(a) + 1], h.translate[a]))
                    throw InputError(path + ": malformed 'translate' line '" + printable(text, 100) + "'");
        }
        else if (w.size() == 2 && w[0] == "scale")
        {
            const char* end = w[1].data() + w[1].size();
            const auto res = std::from_chars(w[1].data(), end, h.scale);
            if (res.ec != std::errc() || res.ptr != end)
                throw InputError(path + ": malformed 'scale' line '" + printable(text, 100) + "'");
        }
        else
            throw InputError(path + ": unexpected binvox header line '" + printable(text, 100) + "'");
    }
    if (h.dim[0] < 0)
        throw InputError(path + ": binvox header has no 'dim' line");
    h.dataOffset = pos;
    return h;
}

// scale / N, rounded once: the voxel size scaleText wrote.
double voxelSizeOf(long double scale, uint64_t n)
{
    return static_cast<double>(scale / static_cast<long double>(n));
}

} // namespace

VoxelFile readBinvox(const std::string& path)
{
    const std::string bytes = readWholeFile(path);
    const BinvoxHeader h = parseBinvoxHeader(path, bytes);
    // dim D H W: x < D, z < H, y < W (index = x * W * H + z * W + y).
    const uint64_t d = uint64_t(h.dim[0]), hh = uint64_t(h.dim[1]), w = uint64_t(h.dim[2]);
    const uint64_t total = d * hh * w;
    GridSpec grid;
    grid.dims = {int32_t(d), int32_t(w), int32_t(hh)};
    grid.origin = {h.translate[0], h.translate[1], h.translate[2]};
    grid.voxelSize = voxelSizeOf(h.scale, std::max<uint64_t>({d, hh, w, 1}));
    validateGrid(path, grid);

    std::vector<Vec3i> voxels;
    uint64_t index = 0;
    const size_t dataBytes = bytes.size() - h.dataOffset;
    if (dataBytes % 2 != 0)
        throw InputError(path + ": binvox data is " + std::to_string(dataBytes) +
                         " bytes, not whole (value, count) pairs; truncated?");
    for (size_t i = h.dataOffset; i < bytes.size(); i += 2)
    {
        const auto value = uint8_t(bytes[i]);
        const auto count = uint8_t(bytes[i + 1]);
        if (count > total - index)
            throw InputError(path + ": binvox data describes more than the " + std::to_string(total) +
                             " voxels of its 'dim'");
        if (value != 0)
            for (uint64_t k = index; k < index + count; ++k)
            {
                const uint64_t x = k / (w * hh), rest = k % (w * hh);
                voxels.push_back({int32_t(x), int32_t(rest % w), int32_t(rest / w)});
            }
        index += count;
    }
    if (index != total)
        throw InputError(path + ": binvox data describes " + std::to_string(index) + " voxels, its 'dim' " +
                         std::to_string(total) + "; truncated?");
    VoxelFile file;
    file.format = Format::Binvox;
    file.set = VoxelSet::fromVoxels(grid, voxels);
    return file;
}

} // namespace vox::io::detail
