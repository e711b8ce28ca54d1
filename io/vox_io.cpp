// MagicaVoxel .vox, version 150 (https://github.com/ephtracy/voxel-model/blob/master/MagicaVoxel-file-format-vox.txt
// and MagicaVoxel-file-format-vox-extension.txt): "VOX " 150, then a MAIN chunk whose children are, per model, SIZE
// and XYZI (x, y, z, colour index: one byte each, so a model is at most 256^3), then the scene graph (nTRN, nGRP,
// nSHP) and the palette (RGBA: 256 entries, entry i is colour index i + 1).
//
// Ours: MagicaVoxel is z-up, our grids (like glTF) y-up, so our voxel (x, y, z) is MagicaVoxel's (x, Z-1-z, y) in a
// volume of X x Z x Y, as Blender's glTF importer turns y-up into z-up. That volume is cut into models of at most
// 256^3 (tiles from the low corner); each is placed by a transform node whose translation _t is the tile's low corner
// plus size / 2 (integer division): MagicaVoxel centres a model on its translation that way. The root transform
// node's attributes hold the exact grid and the metadata (keys "voxelize:grid_origin" and so on, which MagicaVoxel
// keeps and ignores), so that our reader gives back the grid it was written from. Colours (--attributes color) are
// indexed through a palette of at most 255 entries (buildPalette, core/palette.h); without colour every voxel is
// index 1, light grey.
#include "core/palette.h"
#include "io/atomic_file.h"
#include "io/voxel_io_internal.h"

#include <algorithm>
#include <cstring>
#include <map>

namespace vox::io::detail
{

namespace
{

constexpr int kModelMax = 256;
constexpr std::string_view kVoxKeyPrefix = "voxelize:";
constexpr std::string_view kColorKey = "voxelize:color";
constexpr Rgb8 kDefaultColor = {200, 200, 200};

void putU32(std::string& out, uint32_t v)
{
    for (int b = 0; b < 4; ++b)
        out += char(uint8_t(v >> (8 * b)));
}

void putString(std::string& out, std::string_view s)
{
    putU32(out, uint32_t(s.size()));
    out += s;
}

using Dict = std::vector<std::pair<std::string, std::string>>;

void putDict(std::string& out, const Dict& d)
{
    putU32(out, uint32_t(d.size()));
    for (const auto& [k, v] : d)
    {
        putString(out, k);
        putString(out, v);
    }
}

void putChunk(std::string& out, const char (&id)[5], const std::string& content, const std::string& children = {})
{
    out.append(id, 4);
    putU32(out, uint32_t(content.size()));
    putU32(out, uint32_t(children.size()));
    out += content;
    out += children;
}

struct Model
{
    int size[3];   // MagicaVoxel axes
    int corner[3]; // low corner in the whole MagicaVoxel volume
    std::string xyzi;
    uint32_t count = 0;
};

// nTRN: node id, attributes, child id, reserved -1, layer, one frame with its attributes.
std::string transformNode(int id, const Dict& attributes, int child, int layer, const Dict& frame)
{
    std::string c;
    putU32(c, uint32_t(id));
    putDict(c, attributes);
    putU32(c, uint32_t(child));
    putU32(c, uint32_t(-1));
    putU32(c, uint32_t(layer));
    putU32(c, 1);
    putDict(c, frame);
    return c;
}

// The scene graph: root nTRN 0 -> nGRP 1 -> per model k, nTRN 2 + 2k -> nSHP 3 + 2k -> model k.
std::string sceneGraph(const std::vector<Model>& models, const Dict& rootAttributes)
{
    std::string out;
    putChunk(out, "nTRN", transformNode(0, rootAttributes, 1, -1, {}));
    std::string group;
    putU32(group, 1);
    putDict(group, {});
    putU32(group, uint32_t(models.size()));
    for (size_t k = 0; k < models.size(); ++k)
        putU32(group, uint32_t(2 + 2 * k));
    putChunk(out, "nGRP", group);
    for (size_t k = 0; k < models.size(); ++k)
    {
        const Model& m = models[k];
        std::string t;
        for (int a = 0; a < 3; ++a)
        {
            if (a > 0)
                t += ' ';
            t += std::to_string(m.corner[a] + m.size[a] / 2);
        }
        putChunk(out, "nTRN", transformNode(int(2 + 2 * k), {}, int(3 + 2 * k), 0, {{"_t", t}}));
        std::string shape;
        putU32(shape, uint32_t(3 + 2 * k));
        putDict(shape, {});
        putU32(shape, 1);
        putU32(shape, uint32_t(k));
        putDict(shape, {});
        putChunk(out, "nSHP", shape);
    }
    return out;
}

} // namespace

void writeVox(const std::string& path, const VoxelSet& set, const VoxelAttributes& attrs, const Metadata& meta)
{
    checkInsideGrid(path, set);
    checkMetadataKeys(path, meta);
    const Vec3i& d = set.grid().dims;
    const int volume[3] = {d[0], d[2], d[1]}; // MagicaVoxel x, y, z
    const int tiles[3] = {std::max(1, (volume[0] + kModelMax - 1) / kModelMax),
                          std::max(1, (volume[1] + kModelMax - 1) / kModelMax),
                          std::max(1, (volume[2] + kModelMax - 1) / kModelMax)};
    const bool color = (attrs.mask & kAttrColor) != 0;
    std::vector<Rgb8> colors;
    if (color)
        for (const auto& c : attrs.color)
            colors.push_back({linearToSrgb8(c[0]), linearToSrgb8(c[1]), linearToSrgb8(c[2])});
    const Palette palette = color ? buildPalette(colors) : Palette{{kDefaultColor}, {}};

    std::map<int, Model> models; // by tile index, so models come out in a fixed order
    uint64_t i = 0;
    set.forEach(
        [&](int x, int y, int z)
        {
            const int v[3] = {x, d[2] - 1 - z, y};
            const int t[3] = {v[0] / kModelMax, v[1] / kModelMax, v[2] / kModelMax};
            Model& m = models[(t[2] * tiles[1] + t[1]) * tiles[0] + t[0]];
            if (m.count == 0)
                for (int a = 0; a < 3; ++a)
                {
                    m.corner[a] = t[a] * kModelMax;
                    m.size[a] = std::min(kModelMax, volume[a] - m.corner[a]);
                }
            for (int a = 0; a < 3; ++a)
                m.xyzi += char(uint8_t(v[a] - m.corner[a]));
            m.xyzi += char(uint8_t(1 + (color ? palette.indices[i] : 0)));
            ++m.count;
            ++i;
        });
    std::vector<Model> list;
    for (auto& [k, m] : models)
        list.push_back(std::move(m));
    if (list.empty()) // MagicaVoxel needs a model: an empty one of the grid's size, at least 1
        list.push_back({{std::clamp(volume[0], 1, kModelMax), std::clamp(volume[1], 1, kModelMax),
                         std::clamp(volume[2], 1, kModelMax)},
                        {0, 0, 0},
                        {},
                        0});

    std::string children;
    for (const Model& m : list)
    {
        std::string size, xyzi;
        for (int a = 0; a < 3; ++a)
            putU32(size, uint32_t(m.size[a]));
        putChunk(children, "SIZE", size);
        putU32(xyzi, m.count);
        xyzi += m.xyzi;
        putChunk(children, "XYZI", xyzi);
    }
    Dict root = {{std::string(kVoxKeyPrefix) + std::string(kGridOriginKey), gridOriginText(set.grid())},
                 {std::string(kVoxKeyPrefix) + std::string(kGridVoxelSizeKey), gridVoxelSizeText(set.grid())},
                 {std::string(kVoxKeyPrefix) + std::string(kGridDimsKey), gridDimsText(set.grid())},
                 {std::string(kColorKey), color ? "1" : "0"}};
    for (const auto& [k, v] : meta.entries)
        root.emplace_back(std::string(kVoxKeyPrefix) + "meta:" + k, v);
    children += sceneGraph(list, root);
    std::string rgba;
    for (size_t k = 0; k < 256; ++k)
    {
        const Rgb8 c = k < palette.colors.size() ? palette.colors[k] : Rgb8{0, 0, 0};
        rgba += char(c[0]);
        rgba += char(c[1]);
        rgba += char(c[2]);
        rgba += char(k < palette.colors.size() ? 255 : 0);
    }
    putChunk(children, "RGBA", rgba);

    std::string out = "VOX ";
    putU32(out, 150);
    putChunk(out, "MAIN", {}, children);
    AtomicFile file(path);
    file.write(out);
    file.commit();
}

namespace
{

// Bounds-checked little-endian reads over the file's bytes; every failure is an InputError naming the file.
class VoxCursor
{
public:
    VoxCursor(const std::string& path, std::string_view bytes) : mPath(path), mBytes(bytes) {}
    uint32_t u32()
    {
        need(4, "a number");
        uint32_t v = 0;
        for (int b = 0; b < 4; ++b)
            v |= uint32_t(uint8_t(mBytes[mPos + size_t(b)])) << (8 * b);
        mPos += 4;
        return v;
    }
    int32_t i32() { return int32_t(u32()); }
    std::string_view take(size_t n, const char* what)
    {
        need(n, what);
        const std::string_view s = mBytes.substr(mPos, n);
        mPos += n;
        return s;
    }
    std::string string() { return std::string(take(u32(), "a string")); }
    Dict dict()
    {
        const uint32_t n = u32();
        if (n > remaining() / 8)
            fail("a dictionary of " + std::to_string(n) + " entries does not fit its chunk");
        Dict d;
        for (uint32_t k = 0; k < n; ++k)
        {
            std::string key = string();
            d.emplace_back(std::move(key), string());
        }
        return d;
    }
    size_t remaining() const { return mBytes.size() - mPos; }
    [[noreturn]] void fail(const std::string& what) const { throw InputError(mPath + ": malformed .vox: " + what); }

private:
    void need(size_t n, const char* what) const
    {
        if (n > remaining())
            fail(std::string("truncated (") + what + " runs past its chunk)");
    }
    const std::string& mPath;
    std::string_view mBytes;
    size_t mPos = 0;
};

struct VoxNode
{
    char type = 0; // 'T' transform, 'G' group, 'S' shape
    std::vector<int> children; // transform: 1 child; group: any; shape: the model ids
    int t[3] = {0, 0, 0};
    Dict attributes;
};

struct VoxContent
{
    std::vector<std::array<int, 3>> sizes;
    std::vector<std::string_view> xyzi; // per model: 4 bytes a voxel
    std::map<int, VoxNode> nodes;
    uint32_t palette[256];
    bool havePalette = false;
};

const std::string* findKey(const Dict& d, std::string_view key)
{
    for (const auto& [k, v] : d)
        if (k == key)
            return &v;
    return nullptr;
}

VoxNode parseNode(VoxCursor& c, std::string_view id, int& nodeId)
{
    VoxNode n;
    nodeId = c.i32();
    n.attributes = c.dict();
    if (id == "nTRN")
    {
        n.type = 'T';
        n.children.push_back(c.i32());
        c.i32(); // reserved
        c.i32(); // layer
        const uint32_t frames = c.u32();
        for (uint32_t f = 0; f < frames; ++f)
        {
            const Dict frame = c.dict();
            if (f != 0)
                continue;
            if (const std::string* t = findKey(frame, "_t"))
            {
                const auto w = splitWords(*t);
                int64_t v[3];
                if (w.size() != 3 || !parseInt64(w[0], v[0]) || !parseInt64(w[1], v[1]) || !parseInt64(w[2], v[2]) ||
                    std::abs(v[0]) > kMaxGridDim || std::abs(v[1]) > kMaxGridDim || std::abs(v[2]) > kMaxGridDim)
                    c.fail("translation '" + printable(*t, 60) + "' of node " + std::to_string(nodeId));
                for (int a = 0; a < 3; ++a)
                    n.t[a] = int(v[a]);
            }
            if (const std::string* r = findKey(frame, "_r"); r && *r != "4")
                c.fail("node " + std::to_string(nodeId) + " rotates its model (_r " + printable(*r, 20) +
                       "); only translations are supported");
        }
    }
    else
    {
        n.type = id == "nGRP" ? 'G' : 'S';
        const uint32_t count = c.u32();
        if (count > c.remaining() / 4)
            c.fail("node " + std::to_string(nodeId) + " lists more children than its chunk holds");
        for (uint32_t k = 0; k < count; ++k)
        {
            n.children.push_back(c.i32());
            if (n.type == 'S')
                c.dict();
        }
    }
    return n;
}

VoxContent parseVox(const std::string& path, std::string_view bytes)
{
    VoxCursor top(path, bytes);
    if (top.take(4, "the signature") != "VOX ")
        top.fail("no 'VOX ' signature");
    top.u32(); // version: 150 and 200 share the chunks read here
    if (top.take(4, "the MAIN chunk") != "MAIN")
        top.fail("no MAIN chunk");
    const uint32_t mainContent = top.u32(), mainChildren = top.u32();
    top.take(mainContent, "MAIN's content");
    VoxCursor c(path, top.take(mainChildren, "MAIN's children"));
    VoxContent v;
    while (c.remaining() > 0)
    {
        const std::string_view id = c.take(4, "a chunk id");
        const uint32_t content = c.u32(), children = c.u32();
        VoxCursor body(path, c.take(content, "a chunk's content"));
        c.take(children, "a chunk's children");
        if (id == "SIZE")
        {
            std::array<int, 3> s{};
            for (int& a : s)
            {
                a = body.i32();
                if (a < 1 || a > kModelMax)
                    body.fail("model size " + std::to_string(a) + " outside 1..256");
            }
            v.sizes.push_back(s);
        }
        else if (id == "XYZI")
        {
            const uint32_t n = body.u32();
            if (v.xyzi.size() + 1 != v.sizes.size())
                body.fail("XYZI without its SIZE");
            if (n > body.remaining() / 4)
                body.fail("XYZI declares " + std::to_string(n) + " voxels, more than its chunk holds");
            v.xyzi.push_back(body.take(size_t(n) * 4, "voxels"));
        }
        else if (id == "RGBA")
        {
            for (uint32_t& p : v.palette)
                p = body.u32();
            v.havePalette = true;
        }
        else if (id == "nTRN" || id == "nGRP" || id == "nSHP")
        {
            int nodeId = 0;
            VoxNode node = parseNode(body, id, nodeId);
            if (!v.nodes.emplace(nodeId, std::move(node)).second)
                body.fail("node id " + std::to_string(nodeId) + " appears twice");
        }
        // Other chunks (LAYR, MATL, rOBJ, rCAM, NOTE, IMAP, PACK) do not change which voxels there are.
    }
    if (v.xyzi.size() != v.sizes.size())
        c.fail("SIZE without its XYZI");
    return v;
}

// Each model's translation: the sum of the transforms above its shape node, found from the root (node 0); a model no
// shape names (a file without a scene graph) is placed at its centre, as MagicaVoxel places it.
void placeModels(const std::string& path, const VoxContent& v, int node, const int (&t)[3], int depth,
                 std::vector<std::array<int, 3>>& offset, std::vector<bool>& placed)
{
    const auto it = v.nodes.find(node);
    if (it == v.nodes.end() || depth > 64)
        throw InputError(path + ": malformed .vox: scene graph names a missing node " + std::to_string(node) +
                         " or nests deeper than 64");
    const VoxNode& n = it->second;
    int here[3] = {t[0] + n.t[0], t[1] + n.t[1], t[2] + n.t[2]};
    for (int child : n.children)
    {
        if (n.type != 'S')
        {
            placeModels(path, v, child, here, depth + 1, offset, placed);
            continue;
        }
        if (child < 0 || size_t(child) >= v.sizes.size())
            throw InputError(path + ": malformed .vox: shape node names model " + std::to_string(child) + " of " +
                             std::to_string(v.sizes.size()));
        offset[size_t(child)] = {here[0], here[1], here[2]};
        placed[size_t(child)] = true;
    }
}

} // namespace

VoxelFile readVox(const std::string& path)
{
    const std::string bytes = readWholeFile(path);
    const VoxContent v = parseVox(path, bytes);
    std::vector<std::array<int, 3>> offset(v.sizes.size(), {0, 0, 0});
    std::vector<bool> placed(v.sizes.size(), false);
    if (!v.nodes.empty())
        placeModels(path, v, 0, {0, 0, 0}, 0, offset, placed);
    // World voxel w = translation + v - size / 2 (MagicaVoxel's centring).
    struct Voxel
    {
        int64_t w[3];
        uint8_t index;
    };
    std::vector<Voxel> voxels;
    int64_t lo[3] = {INT64_MAX, INT64_MAX, INT64_MAX}, hi[3] = {INT64_MIN, INT64_MIN, INT64_MIN};
    for (size_t m = 0; m < v.sizes.size(); ++m)
        for (size_t k = 0; k + 4 <= v.xyzi[m].size(); k += 4)
        {
            Voxel vx{};
            for (int a = 0; a < 3; ++a)
            {
                const int c = uint8_t(v.xyzi[m][k + size_t(a)]);
                if (c >= v.sizes[m][size_t(a)])
                    throw InputError(path + ": malformed .vox: voxel outside its model's SIZE");
                vx.w[a] = int64_t(offset[m][size_t(a)]) + c - v.sizes[m][size_t(a)] / 2;
                lo[a] = std::min(lo[a], vx.w[a]);
                hi[a] = std::max(hi[a], vx.w[a]);
            }
            vx.index = uint8_t(v.xyzi[m][k + 3]);
            voxels.push_back(vx);
        }
    const Dict* root = v.nodes.count(0) ? &v.nodes.at(0).attributes : nullptr;
    const auto key = [&](std::string_view k) { return root ? findKey(*root, std::string(kVoxKeyPrefix) + std::string(k)) : nullptr; };
    VoxelFile file;
    file.format = Format::Vox;
    GridSpec grid;
    int64_t base[3] = {0, 0, 0}; // MagicaVoxel coordinates of our voxel (0, Y-1... ) corner: see below
    if (key(kGridOriginKey) || key(kGridVoxelSizeKey) || key(kGridDimsKey))
    {
        const auto text = [&](std::string_view k) { const std::string* s = key(k); return s ? *s : std::string(); };
        grid = parseGridSpec(path, text(kGridOriginKey), text(kGridVoxelSizeKey), text(kGridDimsKey));
        for (const auto& [k, val] : *root)
            if (k.rfind(std::string(kVoxKeyPrefix) + "meta:", 0) == 0)
                file.meta.entries.emplace_back(k.substr(kVoxKeyPrefix.size() + 5), val);
    }
    else
    {
        // Another tool's file: the voxels' bounding box, one world unit a voxel.
        for (int a = 0; a < 3; ++a)
            base[a] = voxels.empty() ? 0 : lo[a];
        const int64_t ext[3] = {voxels.empty() ? 0 : hi[0] - lo[0] + 1, voxels.empty() ? 0 : hi[1] - lo[1] + 1,
                                voxels.empty() ? 0 : hi[2] - lo[2] + 1};
        if (ext[0] > kMaxGridDim || ext[1] > kMaxGridDim || ext[2] > kMaxGridDim)
            throw InputError(path + ": .vox models span more than " + std::to_string(kMaxGridDim) + " voxels");
        grid.dims = {int32_t(ext[0]), int32_t(ext[2]), int32_t(ext[1])};
        grid.voxelSize = 1;
    }
    // Ours (x, y, z) is MagicaVoxel's (x, Z-1-z, y) from `base`.
    std::vector<Vec3i> coords;
    coords.reserve(voxels.size());
    for (const Voxel& vx : voxels)
    {
        const int64_t x = vx.w[0] - base[0], y = vx.w[2] - base[2], z = int64_t(grid.dims[2]) - 1 - (vx.w[1] - base[1]);
        if (x < 0 || y < 0 || z < 0 || x >= grid.dims[0] || y >= grid.dims[1] || z >= grid.dims[2])
            throw InputError(path + ": .vox voxel lies outside the grid " + gridDimsText(grid));
        coords.push_back({int32_t(x), int32_t(y), int32_t(z)});
    }
    file.set = VoxelSet::fromVoxels(grid, coords);
    const std::string* colorKey = root ? findKey(*root, kColorKey) : nullptr;
    if (colorKey ? *colorKey == "1" : !voxels.empty())
    {
        file.attrs.mask = kAttrColor;
        file.attrs.color.resize(size_t(file.set.count()));
        const std::vector<uint64_t> starts = brickStarts(file.set.bricks());
        for (size_t k = 0; k < voxels.size(); ++k)
        {
            // Index i is palette entry i - 1; a file without RGBA uses MagicaVoxel's default palette, which we do
            // not carry: its voxels read as white.
            const uint32_t p = v.havePalette ? v.palette[uint8_t(voxels[k].index - 1)] : 0xffffffffu;
            const uint64_t at = canonicalIndex(file.set, starts, coords[k]);
            file.attrs.color[at] = {srgbToLinear(float(p & 0xff) / 255.0f), srgbToLinear(float((p >> 8) & 0xff) / 255.0f),
                                    srgbToLinear(float((p >> 16) & 0xff) / 255.0f), 1.0f};
        }
    }
    return file;
}

} // namespace vox::io::detail
