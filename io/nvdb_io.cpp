// NanoVDB .nvdb (Debian's libnanovdb-dev, NanoVDB 32.4 as in OpenVDB 10): the GPU-friendly linearized form of a VDB
// grid, which GPU path tracers and Blender's Cycles (since 3.0, through NanoVDB) render.
//
// Ours: a Float grid "density", class fog volume, 1.0 on the occupied voxels, the transform of our .vdb (voxel size s,
// index (0,0,0)'s centre at origin + s/2); with colour, a Vec3f grid "color" (linear RGB) on the same voxels. NanoVDB
// grids carry no metadata, so a third, empty Float grid is named "voxelize_grid ORIGIN | SIZE | DIMS" (the grid_*
// values): renderers pick grids by name and ignore it; our reader gives back the grid exactly from it. Written
// uncompressed with a full checksum, which the reader verifies before it walks a grid.
#include "io/atomic_file.h"
#include "io/voxel_io_internal.h"

#include <nanovdb/NanoVDB.h>
#include <nanovdb/util/GridBuilder.h>
#include <nanovdb/util/GridValidator.h>
#include <nanovdb/util/IO.h>

#include <cstring>
#include <functional>
#include <limits>
#include <optional>
#include <sstream>

namespace vox::io::detail
{

namespace
{

constexpr std::string_view kGridNamePrefix = "voxelize_grid ";

template <typename ValueT>
nanovdb::GridHandle<> buildGrid(const GridSpec& g, const std::string& name, nanovdb::GridClass cls,
                                const std::function<void(nanovdb::GridBuilder<ValueT>&)>& fill)
{
    nanovdb::GridBuilder<ValueT> builder(ValueT(0));
    builder.setGridClass(cls);
    builder.setChecksum(nanovdb::ChecksumMode::Full);
    fill(builder);
    const nanovdb::Vec3d centre(g.origin[0] + 0.5 * g.voxelSize, g.origin[1] + 0.5 * g.voxelSize,
                                g.origin[2] + 0.5 * g.voxelSize);
    return builder.template getHandle<>(g.voxelSize, centre, name);
}

} // namespace

void writeNvdb(const std::string& path, const VoxelSet& set, const VoxelAttributes& attrs)
{
    checkInsideGrid(path, set);
    const GridSpec& g = set.grid();
    std::vector<nanovdb::GridHandle<>> handles;
    try
    {
        handles.push_back(buildGrid<float>(g, "density", nanovdb::GridClass::FogVolume,
                                           [&](nanovdb::GridBuilder<float>& b)
                                           {
                                               auto acc = b.getAccessor();
                                               set.forEach([&](int x, int y, int z)
                                                           { acc.setValue(nanovdb::Coord(x, y, z), 1.0f); });
                                           }));
        if (attrs.mask & kAttrColor)
            handles.push_back(buildGrid<nanovdb::Vec3f>(
                g, "color", nanovdb::GridClass::Unknown,
                [&](nanovdb::GridBuilder<nanovdb::Vec3f>& b)
                {
                    auto acc = b.getAccessor();
                    size_t i = 0;
                    set.forEach(
                        [&](int x, int y, int z)
                        {
                            const auto& c = attrs.color[i++];
                            // The background is 0 0 0: a black voxel would be left inactive, so it gets the
                            // smallest positive red instead (invisible, and still a voxel of the grid).
                            nanovdb::Vec3f v(c[0], c[1], c[2]);
                            if (v == nanovdb::Vec3f(0.0f))
                                v[0] = std::numeric_limits<float>::denorm_min();
                            acc.setValue(nanovdb::Coord(x, y, z), v);
                        });
                }));
        const std::string exact = std::string(kGridNamePrefix) + gridOriginText(g) + " | " + gridVoxelSizeText(g) +
                                  " | " + gridDimsText(g);
        // One voxel: NanoVDB cannot write a grid without any node.
        handles.push_back(buildGrid<float>(g, exact, nanovdb::GridClass::Unknown,
                                           [](nanovdb::GridBuilder<float>& b)
                                           { b.getAccessor().setValue(nanovdb::Coord(0, 0, 0), 0.0f); }));
    }
    catch (const std::exception& e)
    {
        throw RuntimeError(path + ": NanoVDB: " + e.what());
    }
    std::stringstream os;
    try
    {
        // writeGrids seeks past the segment header it writes last, which a string stream allows only within what
        // it holds: room for the header first.
        nanovdb::io::Segment segment(nanovdb::io::Codec::NONE);
        for (const auto& h : handles)
            segment.add(h);
        os << std::string(segment.memUsage(), '\0');
        os.seekp(0);
        nanovdb::io::writeGrids(os, handles, nanovdb::io::Codec::NONE);
    }
    catch (const std::exception& e)
    {
        throw RuntimeError(path + ": NanoVDB: " + e.what());
    }
    AtomicFile file(path);
    file.write(os.str());
    file.commit();
}

namespace
{

struct NvdbGrid
{
    std::string name;
    nanovdb::GridType type;
    nanovdb::GridHandle<> handle;
};

template <typename T> T load(std::string_view bytes, size_t at)
{
    T v;
    std::memcpy(&v, bytes.data() + at, sizeof(T));
    return v;
}

// The node arrays and the root table of a grid lie inside its buffer: checked before anything (the checksum
// included) follows the tree's offsets.
template <typename ValueT> void checkLayout(const std::string& path, const nanovdb::GridHandle<>& h)
{
    using GridT = nanovdb::NanoGrid<ValueT>;
    using TreeT = typename GridT::TreeType;
    const uint64_t size = h.size();
    const auto* data = reinterpret_cast<const uint8_t*>(h.data());
    const auto fail = [&](const std::string& what) { throw InputError(path + ": malformed .nvdb: " + what); };
    if (size < GridT::memUsage() + TreeT::memUsage())
        fail("grid smaller than its header");
    const auto* grid = reinterpret_cast<const GridT*>(data);
    if (!grid->isValid() || grid->gridSize() != size || !grid->isBreadthFirst())
        fail("bad grid header (magic, size or node order)");
    // Each grid is read into a buffer of its own: as the first of its buffer (NanoVDB's lookup of grid n walks the
    // buffer from its first grid to the one whose index is n, past the end for any other index).
    if (grid->gridIndex() != 0)
        fail("grid index " + std::to_string(grid->gridIndex()) + " of " + std::to_string(grid->gridCount()) +
             " in its buffer; only single grids (index 0) are read");
    // The grid's own type, which the handle checks, against the one its segment header gave (which chose ValueT).
    const GridT* typed = h.template grid<ValueT>();
    if (!typed)
        fail("grid's value type differs from its segment header's");
    const auto* tree = reinterpret_cast<const typename TreeT::DataType*>(data + GridT::memUsage());
    const uint64_t treeAt = GridT::memUsage();
    const uint64_t nodeBytes[3] = {sizeof(typename TreeT::LeafNodeType), sizeof(typename TreeT::Node1),
                                   sizeof(typename TreeT::Node2)};
    for (int level = 0; level < 3; ++level)
    {
        const uint64_t count = tree->mNodeCount[level], offset = tree->mNodeOffset[level];
        if (count != 0 && (offset > size - treeAt || count > (size - treeAt - offset) / nodeBytes[level]))
            fail("node array outside the grid");
    }
    const uint64_t rootAt = tree->mNodeOffset[3];
    using RootT = typename TreeT::RootType;
    if (rootAt > size - treeAt || RootT::memUsage(0) > size - treeAt - rootAt)
        fail("root outside the grid");
    const auto* root = reinterpret_cast<const typename RootT::DataType*>(data + treeAt + rootAt);
    if (root->mTableSize > (size - treeAt - rootAt) / sizeof(typename RootT::Tile) ||
        RootT::memUsage(root->mTableSize) > size - treeAt - rootAt)
        fail("root table outside the grid");
    if (!nanovdb::isValid(*typed, true, false))
        fail("grid fails NanoVDB's validation (checksum)");
    if (tree->mTileCount[0] + tree->mTileCount[1] + tree->mTileCount[2] != 0)
        throw InputError(path + ": .nvdb grid '" + printable(grid->shortGridName(), 100) +
                         "' has active tiles; only voxel grids (as voxelize writes) are read");
}

std::vector<NvdbGrid> parseNvdb(const std::string& path, std::string_view bytes)
{
    using namespace nanovdb::io;
    const auto fail = [&](const std::string& what) { throw InputError(path + ": malformed .nvdb: " + what); };
    std::vector<NvdbGrid> grids;
    size_t pos = 0;
    while (pos < bytes.size())
    {
        if (bytes.size() - pos < sizeof(Header))
            fail("truncated segment header");
        const auto header = load<Header>(bytes, pos);
        if (header.magic != NANOVDB_MAGIC_NUMBER)
            fail("no NanoVDB signature");
        if (header.version.getMajor() != NANOVDB_MAJOR_VERSION_NUMBER)
            fail("NanoVDB file version " + std::to_string(header.version.getMajor()) + ", this build reads " +
                 std::to_string(NANOVDB_MAJOR_VERSION_NUMBER));
        if (header.codec != Codec::NONE)
            fail("compressed grids are not supported");
        pos += sizeof(Header);
        std::vector<std::pair<MetaData, std::string>> metas;
        for (uint16_t k = 0; k < header.gridCount; ++k)
        {
            if (bytes.size() - pos < sizeof(MetaData))
                fail("truncated grid description");
            const auto meta = load<MetaData>(bytes, pos);
            pos += sizeof(MetaData);
            if (meta.nameSize > bytes.size() - pos || meta.codec != Codec::NONE)
                fail("grid name runs past the file, or a compressed grid");
            std::string name(bytes.substr(pos, meta.nameSize));
            pos += meta.nameSize;
            if (!name.empty() && name.back() == '\0')
                name.pop_back();
            metas.emplace_back(meta, std::move(name));
        }
        for (const auto& [meta, name] : metas)
        {
            if (meta.gridSize != meta.fileSize || meta.gridSize > bytes.size() - pos || meta.gridSize % 32 != 0)
                fail("grid '" + printable(name, 100) + "' of " + std::to_string(meta.gridSize) +
                     " bytes does not fit the file");
            auto buffer = nanovdb::HostBuffer::create(meta.gridSize);
            std::memcpy(buffer.data(), bytes.data() + pos, meta.gridSize);
            pos += meta.gridSize;
            grids.push_back({name, meta.gridType, nanovdb::GridHandle<>(std::move(buffer))});
        }
    }
    return grids;
}

GridSpec exactGrid(const std::string& path, std::string_view name)
{
    const std::string rest(name.substr(kGridNamePrefix.size()));
    const size_t a = rest.find(" | "), b = a == std::string::npos ? a : rest.find(" | ", a + 3);
    if (b == std::string::npos)
        throw InputError(path + ": malformed .nvdb grid name '" + printable(name, 100) + "'");
    return parseGridSpec(path, rest.substr(0, a), rest.substr(a + 3, b - a - 3), rest.substr(b + 3));
}

template <typename ValueT, typename Visit> void forEachLeafVoxel(const nanovdb::NanoGrid<ValueT>& grid, Visit&& visit)
{
    const auto& tree = grid.tree();
    const auto* leaf = tree.getFirstLeaf();
    for (uint32_t i = 0; i < tree.nodeCount(0); ++i)
    {
        const nanovdb::Coord o = leaf[i].origin();
        for (uint32_t n = 0; n < 512; ++n)
            if (leaf[i].valueMask().isOn(n))
                visit(Vec3i{o[0] + int(n >> 6), o[1] + int((n >> 3) & 7), o[2] + int(n & 7)}, leaf[i].getValue(n));
    }
}

} // namespace

VoxelFile readNvdb(const std::string& path)
{
    const std::string bytes = readWholeFile(path);
    std::vector<NvdbGrid> grids = parseNvdb(path, bytes);
    const NvdbGrid* density = nullptr;
    const NvdbGrid* color = nullptr;
    std::optional<GridSpec> exact;
    for (const NvdbGrid& g : grids)
    {
        if (g.type == nanovdb::GridType::Float && g.name.rfind(kGridNamePrefix, 0) == 0)
            exact = exactGrid(path, g.name);
        else if (g.type == nanovdb::GridType::Float && (!density || g.name == "density"))
            density = &g;
        else if (g.type == nanovdb::GridType::Vec3f && g.name == "color")
            color = &g;
    }
    if (!density)
        throw InputError(path + ": .nvdb holds no Float grid");
    checkLayout<float>(path, density->handle);
    const auto& dg = *density->handle.grid<float>();
    VoxelFile file;
    file.format = Format::Nvdb;
    std::vector<Vec3i> voxels;
    forEachLeafVoxel(dg, [&](const Vec3i& v, float) { voxels.push_back(v); });
    GridSpec grid;
    if (exact)
        grid = *exact;
    else
    {
        // Another tool's grid: its index bounding box from (0,0,0) (negative indices are refused), its voxel size
        // and translation (index centres, as OpenVDB's).
        const double s = dg.voxelSize()[0];
        const auto t = dg.map().applyMap(nanovdb::Vec3d(0.0));
        grid.voxelSize = s;
        grid.origin = {t[0] - 0.5 * s, t[1] - 0.5 * s, t[2] - 0.5 * s};
        const auto bbox = dg.indexBBox();
        for (int a = 0; a < 3; ++a)
        {
            if (!voxels.empty() && (bbox.min()[a] < 0 || bbox.max()[a] >= kMaxGridDim))
                throw InputError(path + ": .nvdb voxels at negative or huge indices are not supported");
            grid.dims[a] = voxels.empty() ? 0 : bbox.max()[a] + 1;
        }
        validateGrid(path, grid);
    }
    for (const Vec3i& v : voxels)
        for (int a = 0; a < 3; ++a)
            if (v[a] < 0 || v[a] >= grid.dims[a])
                throw InputError(path + ": .nvdb voxel outside the grid " + gridDimsText(grid));
    file.set = VoxelSet::fromVoxels(grid, voxels);
    if (color)
    {
        checkLayout<nanovdb::Vec3f>(path, color->handle);
        const std::vector<uint64_t> starts = brickStarts(file.set.bricks());
        file.attrs.mask = kAttrColor;
        file.attrs.color.assign(size_t(file.set.count()), {0.0f, 0.0f, 0.0f, 1.0f});
        forEachLeafVoxel(*color->handle.grid<nanovdb::Vec3f>(),
                         [&](const Vec3i& v, const nanovdb::Vec3f& c)
                         {
                             const uint64_t at = canonicalIndex(file.set, starts, v);
                             if (at == UINT64_MAX)
                                 throw InputError(path + ": .nvdb colour on a voxel the density grid lacks");
                             const float r = c[0] == std::numeric_limits<float>::denorm_min() ? 0.0f : c[0];
                             file.attrs.color[at] = {r, c[1], c[2], 1.0f};
                         });
    }
    return file;
}

} // namespace vox::io::detail
