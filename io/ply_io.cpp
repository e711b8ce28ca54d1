// Binary little-endian PLY point cloud: one vertex per occupied voxel, at its world-space centre. The header
// comments carry the exact grid, so the reader recovers voxel indices instead of guessing them from floats.
#include "io/atomic_file.h"
#include "io/voxel_io_internal.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <optional>
#include <vector>

namespace vox::io::detail
{

namespace
{

constexpr size_t kMaxHeaderBytes = size_t(1) << 20;

// float has 24 significant bits: far from the world origin, or with many voxels, a float centre can be closer to
// a neighbouring voxel's centre than to its own. Then the coordinates are written as double, which every PLY
// reader accepts, rather than a file that reads back as a different set.
bool needsDouble(const GridSpec& g)
{
    double maxAbs = 0;
    for (int a = 0; a < 3; ++a)
        maxAbs = std::max({maxAbs, std::abs(g.origin[a]), std::abs(g.origin[a] + double(g.dims[a]) * g.voxelSize)});
    // Rounding to float moves a value by at most 2^-24 of its magnitude; keep that under a quarter voxel.
    return std::ldexp(maxAbs, -24) >= 0.25 * g.voxelSize;
}

void putLittle(std::vector<char>& out, uint64_t bits, int bytes)
{
    for (int i = 0; i < bytes; ++i)
        out.push_back(char(uint8_t(bits >> (8 * i))));
}

uint64_t getLittle(const char* p, int bytes)
{
    uint64_t v = 0;
    for (int i = 0; i < bytes; ++i)
        v |= uint64_t(uint8_t(p[i])) << (8 * i);
    return v;
}

struct PlyLayout
{
    uint64_t vertexCount = 0;
    int scalarBytes = 4; // float or double x, y, z
    uint32_t attributes = 0; // AttributeBits: the optional properties after x y z, in this order
    size_t headerBytes = 0;
    Metadata comments; // "comment key=value" lines, in file order, unescaped

    // A vertex: x y z, then red green blue (uchar), nx ny nz (float), material (int), those present.
    uint64_t stride() const
    {
        return uint64_t(scalarBytes) * 3 + ((attributes & kAttrColor) ? 3 : 0) + ((attributes & kAttrNormal) ? 12 : 0) +
               ((attributes & kAttrMaterial) ? 4 : 0);
    }
};

// The property groups that may follow x y z, in the order the writer puts them; types by their PLY names and the
// sized aliases (PLY 1.0 lists both).
struct PropertyGroup
{
    uint32_t bit;
    std::vector<std::string> names;
    std::vector<std::string> types;
};
const std::vector<PropertyGroup>& propertyGroups()
{
    static const std::vector<PropertyGroup> groups = {
        {kAttrColor, {"red", "green", "blue"}, {"uchar", "uint8"}},
        {kAttrNormal, {"nx", "ny", "nz"}, {"float", "float32"}},
        {kAttrMaterial, {"material"}, {"int", "int32"}},
    };
    return groups;
}

// Which attribute groups the properties after x y z are, or nullopt where they are anything else.
std::optional<uint32_t> attributeProperties(const std::vector<std::pair<std::string, std::string>>& props)
{
    uint32_t mask = 0;
    size_t i = 3;
    for (const PropertyGroup& g : propertyGroups())
    {
        if (i >= props.size() || props[i].second != g.names[0])
            continue;
        for (size_t k = 0; k < g.names.size(); ++k, ++i)
            if (i >= props.size() || props[i].second != g.names[k] ||
                std::find(g.types.begin(), g.types.end(), props[i].first) == g.types.end())
                return std::nullopt;
        mask |= g.bit;
    }
    if (i != props.size())
        return std::nullopt;
    return mask;
}

PlyLayout parseHeader(const std::string& path, InFile& in)
{
    // Byte by byte up to end_header, through the FILE buffer: the header is small and its end is only found by
    // reading it.
    std::string header;
    const std::string kEnd = "end_header\n";
    for (;;)
    {
        char c;
        if (in.readSome(&c, 1) != 1)
            throw InputError(path + ": truncated PLY header (no end_header)");
        header += c;
        if (header.size() >= kEnd.size() && header.compare(header.size() - kEnd.size(), kEnd.size(), kEnd) == 0)
            break;
        if (header.size() > kMaxHeaderBytes)
            throw InputError(path + ": PLY header longer than 1 MiB (no end_header)");
    }

    PlyLayout layout;
    layout.headerBytes = header.size();
    std::vector<std::string> lines;
    size_t pos = 0;
    while (pos < header.size())
    {
        size_t end = header.find('\n', pos);
        std::string line = header.substr(pos, end - pos);
        if (!line.empty() && line.back() == '\r')
            line.pop_back();
        lines.push_back(line);
        pos = end + 1;
    }
    auto fail = [&](const std::string& why)
    {
        return InputError(printable(path) + ": " + printable(why) +
                          " (voxelize reads the binary little-endian point clouds it writes)");
    };
    if (lines.size() < 2 || lines[0] != "ply")
        throw fail("not a PLY file");
    if (lines[1] != "format binary_little_endian 1.0")
        throw fail("unsupported PLY format '" + lines[1] + "'");

    bool haveVertex = false;
    std::vector<std::pair<std::string, std::string>> properties; // type, name
    for (size_t i = 2; i + 1 < lines.size(); ++i)
    {
        const std::string& line = lines[i];
        if (line.rfind("comment ", 0) == 0 || line == "comment")
        {
            const std::string text = line.size() > 8 ? line.substr(8) : std::string();
            const size_t eq = text.find('=');
            if (eq != std::string::npos && eq > 0)
                layout.comments.entries.emplace_back(text.substr(0, eq), unescapeValue(text.substr(eq + 1)));
            continue;
        }
        if (line.rfind("obj_info", 0) == 0)
            continue;
        if (line.rfind("element ", 0) == 0)
        {
            if (haveVertex)
                throw fail("more than one PLY element");
            char name[16] = {};
            unsigned long long count = 0;
            char extra = 0;
            if (std::sscanf(line.c_str(), "element %15s %llu %c", name, &count, &extra) != 2 ||
                std::strcmp(name, "vertex") != 0)
                throw fail("unsupported PLY element '" + line + "'");
            layout.vertexCount = count;
            haveVertex = true;
            continue;
        }
        if (line.rfind("property ", 0) == 0)
        {
            char type[16] = {}, name[16] = {};
            char extra = 0;
            if (!haveVertex || std::sscanf(line.c_str(), "property %15s %15s %c", type, name, &extra) != 2)
                throw fail("unsupported PLY property '" + line + "'");
            properties.emplace_back(type, name);
            continue;
        }
        throw fail("unsupported PLY header line '" + line + "'");
    }
    // x y z, all float or all double, then the attribute groups writePly writes.
    const auto scalar = [](const std::string& t) { return t == "float32" ? "float" : t == "float64" ? "double" : t; };
    const std::string scalarType = properties.empty() ? "" : scalar(properties[0].first);
    bool positions = haveVertex && properties.size() >= 3 && (scalarType == "float" || scalarType == "double");
    for (size_t i = 0; positions && i < 3; ++i)
        positions = properties[i].second == std::string(1, char('x' + i)) && scalar(properties[i].first) == scalarType;
    const std::optional<uint32_t> attributes = positions ? attributeProperties(properties) : std::nullopt;
    if (!attributes)
        throw fail("expected one 'vertex' element with float properties x, y, z, then optionally uchar red, green, "
                   "blue, float nx, ny, nz and int material");
    layout.scalarBytes = scalarType == "double" ? 8 : 4;
    layout.attributes = *attributes;
    return layout;
}

// The attribute properties of a vertex, appended after its position.
void putAttributes(std::vector<char>& chunk, const VoxelAttributes& attrs, uint64_t i)
{
    if (attrs.mask & kAttrColor)
        for (int c = 0; c < 3; ++c)
            chunk.push_back(char(linearToSrgb8(attrs.color[i][size_t(c)])));
    if (attrs.mask & kAttrNormal)
        for (int c = 0; c < 3; ++c)
            putLittle(chunk, std::bit_cast<uint32_t>(attrs.normal[i][size_t(c)]), 4);
    if (attrs.mask & kAttrMaterial)
        putLittle(chunk, uint32_t(attrs.material[i]), 4);
}

} // namespace

void writePly(const std::string& path, const VoxelSet& set, const VoxelAttributes& attrs, const Metadata& meta)
{
    checkMetadataKeys(path, meta);
    checkInsideGrid(path, set);
    checkAttributes(path, set, attrs);
    const GridSpec& g = set.grid();
    const bool useDouble = needsDouble(g);
    const char* type = useDouble ? "double" : "float";

    std::string h;
    h += "ply\n";
    h += "format binary_little_endian 1.0\n";
    h += "comment voxelize point cloud: one vertex per occupied voxel, at its centre\n";
    h += "comment " + std::string(kGridOriginKey) + "=" + gridOriginText(g) + "\n";
    h += "comment " + std::string(kGridVoxelSizeKey) + "=" + gridVoxelSizeText(g) + "\n";
    h += "comment " + std::string(kGridDimsKey) + "=" + gridDimsText(g) + "\n";
    for (const auto& [key, value] : meta.entries)
        h += "comment " + key + "=" + escapeValue(value) + "\n";
    h += "element vertex " + std::to_string(set.count()) + "\n";
    h += std::string("property ") + type + " x\n";
    h += std::string("property ") + type + " y\n";
    h += std::string("property ") + type + " z\n";
    // The names and types MeshLab, CloudCompare, Open3D and Blender read as vertex colour, normal and a scalar.
    for (const PropertyGroup& group : propertyGroups())
        if (attrs.mask & group.bit)
            for (const std::string& name : group.names)
                h += "property " + group.types[0] + " " + name + "\n";
    h += "end_header\n";

    AtomicFile out(path);
    out.write(h);
    // Encoded byte by byte so the file is little-endian on any host.
    std::vector<char> chunk;
    chunk.reserve(size_t(1) << 16);
    uint64_t index = 0;
    set.forEach(
        [&](int x, int y, int z)
        {
            const int v[3] = {x, y, z};
            for (int a = 0; a < 3; ++a)
            {
                const double c = g.origin[a] + (double(v[a]) + 0.5) * g.voxelSize;
                if (useDouble)
                    putLittle(chunk, std::bit_cast<uint64_t>(c), 8);
                else
                    putLittle(chunk, std::bit_cast<uint32_t>(float(c)), 4);
            }
            if (attrs.mask)
                putAttributes(chunk, attrs, index++);
            if (chunk.size() + 64 > chunk.capacity())
            {
                out.write(chunk.data(), chunk.size());
                chunk.clear();
            }
        });
    out.write(chunk.data(), chunk.size());
    out.commit();
}

namespace
{

// A vertex's attribute properties (layout.attributes), at `p` just after its position.
struct VertexAttributes
{
    std::array<float, 4> color{1, 1, 1, 1};
    std::array<float, 3> normal{0, 0, 0};
    int32_t material = -1;
};

VertexAttributes readAttributes(const PlyLayout& layout, const char* p)
{
    VertexAttributes v;
    if (layout.attributes & kAttrColor)
    {
        for (int c = 0; c < 3; ++c)
            v.color[size_t(c)] = srgbToLinear(float(uint8_t(p[c])) / 255.0f);
        p += 3;
    }
    if (layout.attributes & kAttrNormal)
    {
        for (int c = 0; c < 3; ++c)
            v.normal[size_t(c)] = std::bit_cast<float>(uint32_t(getLittle(p + 4 * c, 4)));
        p += 12;
    }
    if (layout.attributes & kAttrMaterial)
        v.material = int32_t(uint32_t(getLittle(p, 4)));
    return v;
}

} // namespace

VoxelFile readPly(const std::string& path)
{
    InFile in(path);
    PlyLayout layout = parseHeader(path, in);

    const uint64_t stride = layout.stride();
    const uint64_t body = in.size() - layout.headerBytes;
    if (layout.vertexCount > body / stride || body != layout.vertexCount * stride)
        throw InputError(path + ": " + std::to_string(body) + " bytes of vertex data, but the header declares " +
                         std::to_string(layout.vertexCount) + " vertices of " + std::to_string(stride) + " bytes" +
                         (body < layout.vertexCount * stride ? "; truncated?" : ""));

    VoxelFile file;
    file.format = Format::Ply;
    const std::string* origin = layout.comments.find(std::string(kGridOriginKey));
    const std::string* size = layout.comments.find(std::string(kGridVoxelSizeKey));
    const std::string* dims = layout.comments.find(std::string(kGridDimsKey));
    if (!origin || !size || !dims)
        throw InputError(path + ": no grid_origin/grid_voxel_size/grid_dims comments; not a voxelize point cloud");
    const GridSpec grid = parseGridSpec(path, *origin, *size, *dims);
    for (const auto& [key, value] : layout.comments.entries)
        if (!isGridKey(key))
            file.meta.entries.emplace_back(key, value);

    VoxelSet set(grid);
    auto& bricks = set.mutableBricks();
    // With attributes, each vertex's voxel and values, to be put in canonical order once the set is known (the
    // vertices of another tool's file may come in any order; a voxel given twice keeps the last vertex's values).
    std::vector<Vec3i> voxels;
    std::vector<VertexAttributes> values;
    std::vector<char> chunk(size_t(stride) * 4096);
    uint64_t left = layout.vertexCount;
    uint64_t index = 0;
    while (left > 0)
    {
        const size_t n = size_t(std::min<uint64_t>(left, 4096));
        in.read(chunk.data(), n * size_t(stride));
        for (size_t i = 0; i < n; ++i, ++index)
        {
            int v[3];
            const char* vertex = chunk.data() + i * stride;
            for (int a = 0; a < 3; ++a)
            {
                const char* p = vertex + size_t(a * layout.scalarBytes);
                const double c = layout.scalarBytes == 8 ? std::bit_cast<double>(getLittle(p, 8))
                                                         : double(std::bit_cast<float>(uint32_t(getLittle(p, 4))));
                const double u = (c - grid.origin[a]) / grid.voxelSize - 0.5;
                const double r = std::round(u);
                if (!(std::abs(u - r) < 0.25) || r < 0 || r >= double(grid.dims[a]))
                    throw InputError(path + ": vertex " + std::to_string(index) +
                                     " is not at the centre of a voxel inside the grid " + gridDimsText(grid));
                v[a] = int(r);
            }
            if (layout.attributes)
            {
                voxels.push_back({v[0], v[1], v[2]});
                values.push_back(readAttributes(layout, vertex + 3 * layout.scalarBytes));
            }
            // Vertices come in canonical order, so consecutive ones mostly share a brick.
            const Vec3i coord{v[0] >> kBrickLog2, v[1] >> kBrickLog2, v[2] >> kBrickLog2};
            if (bricks.empty() || bricks.back().coord != coord)
            {
                Brick b;
                b.coord = coord;
                bricks.push_back(b);
            }
            bricks.back().set(v[0], v[1], v[2]);
        }
        left -= n;
    }
    set.canonicalize();
    if (layout.attributes)
    {
        VoxelAttributes& attrs = file.attrs;
        attrs.mask = layout.attributes;
        const uint64_t count = set.count();
        if (attrs.mask & kAttrColor)
            attrs.color.resize(size_t(count));
        if (attrs.mask & kAttrNormal)
            attrs.normal.resize(size_t(count));
        if (attrs.mask & kAttrMaterial)
            attrs.material.resize(size_t(count));
        const std::vector<uint64_t> starts = brickStarts(set.bricks());
        for (size_t k = 0; k < voxels.size(); ++k)
        {
            const auto at = size_t(canonicalIndex(set, starts, voxels[k]));
            if (attrs.mask & kAttrColor)
                attrs.color[at] = values[k].color;
            if (attrs.mask & kAttrNormal)
                attrs.normal[at] = values[k].normal;
            if (attrs.mask & kAttrMaterial)
                attrs.material[at] = values[k].material;
        }
    }
    file.set = std::move(set);
    return file;
}

} // namespace vox::io::detail
