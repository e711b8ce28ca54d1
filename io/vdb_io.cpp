// All OpenVDB code lives in this one translation unit: each file including OpenVDB costs ~30 s to compile.
//
// Two .vdb writers, picked at build time (io/CMakeLists.txt, VOXELIZE_VDB_FAST_WRITER). The tree-less one
// (writeVdbBricks) reproduces io::Archive's output from the sorted bricks and is compiled only where that was
// verified against the OpenVDB in use (io_tests compares its bytes with io::File's); the portable one
// (writeVdbTree) builds the FloatGrid and lets io::Archive write it, and compiles against any OpenVDB. Both write
// the same grid, and on a verified OpenVDB the same bytes.
#include "io/atomic_file.h"
#include "io/voxel_io_internal.h"

#ifndef VOXELIZE_VDB_FAST_WRITER
#error "VOXELIZE_VDB_FAST_WRITER (0 or 1) comes from io/CMakeLists.txt"
#endif

#if VOXELIZE_VDB_FAST_WRITER
#include <openvdb/io/DelayedLoadMetadata.h>
#endif
#include <openvdb/io/Archive.h>
#include <openvdb/io/Compression.h>
#include <openvdb/io/GridDescriptor.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstring>
#include <fstream>
#include <ios>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <sstream>
#include <streambuf>
#include <string_view>
#include <tuple>
#include <type_traits>

namespace vox::io::detail
{

namespace
{

using FloatLeaf = openvdb::FloatTree::LeafNodeType;
static_assert(FloatLeaf::LOG2DIM == kBrickLog2, "a brick must be exactly one OpenVDB leaf");
static_assert(FloatLeaf::NodeMaskType::WORD_COUNT == 8, "leaf value mask must be 8 words, like Brick::bits");

// Active tiles may add this many voxels a byte of the file, and 2^24 in any file: a fog volume from a level set
// (its interior as tiles) holds a few tens a byte; the digest and the set then stay proportionate to the file.
constexpr uint64_t kTileVoxelsPerByte = 256;
constexpr uint64_t kTileVoxelsFloor = uint64_t(1) << 24;

constexpr const char* kGridName = "density";
constexpr const char* kLevelSetName = "surface"; // the --sdf grid
// The attribute grids' names: what Blender's Principled Volume takes as its Color Attribute ("color", the name
// its own smoke simulations give that grid) and Houdini shows as the primitives' names.
constexpr const char* kColorGridName = "color";
constexpr const char* kNormalGridName = "normal";
constexpr const char* kMaterialGridName = "material";

// Archive::writeHeader (OpenVDB 10, io/Archive.cc) writes: int64 magic, uint32 file format version, uint32 library
// major, uint32 library minor, char hasGridOffsets, then the UUID as 36 ASCII characters from a random generator
// seeded with random_device and time. That UUID is the only varying byte in the file, so it is replaced with one
// derived from the rest of the file: the same grid gives the same bytes, and different grids still get
// different UUIDs (Houdini and others compare them to detect a changed file).
constexpr size_t kUuidOffset = 8 + 4 + 4 + 4 + 1;
constexpr size_t kUuidLength = 36;

void initOpenVdb()
{
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

// Archive's stream writers are protected; deriving gives both .vdb writers what io::File writes, with the archive's
// default compression, on a stream of ours.
class StreamArchive : public openvdb::io::Archive
{
public:
    // The file header (magic, versions, "has grid offsets", a UUID that getUniqueTag() then returns).
    void writeHeaderTo(std::ostream& os) const { writeHeader(os, /*seekable=*/true); }
    // The whole file for one grid: the call io::File::write makes, but on our stream, whose errors we check
    // (io::File closes its own without looking, so a full disk would go unnoticed).
    void writeGridsTo(std::ostream& os, const openvdb::GridCPtrVec& grids) const
    {
        write(os, grids, /*seekable=*/true, openvdb::MetaMap());
    }
    // One more grid after those already on `os`, as write() writes each of its grids: the stream's flags reset to the
    // archive's (write() does so before the first grid and after each), then Archive::writeGrid.
    void appendGridTo(std::ostream& os, const openvdb::GridBase::ConstPtr& grid) const
    {
        openvdb::io::setDataCompression(os, compression());
        openvdb::io::setWriteGridStatsMetadata(os, isGridStatsMetadataEnabled());
        openvdb::io::GridDescriptor gd(grid->getName(), grid->type(), grid->saveFloatAsHalf());
        writeGrid(gd, grid, os, /*seekable=*/true);
        openvdb::io::setDataCompression(os, compression());
    }
};

// A read-only streambuf over bytes already in memory (no copy, unlike std::istringstream).
class MemoryBuffer : public std::streambuf
{
public:
    MemoryBuffer(const char* data, size_t size)
    {
        char* p = const_cast<char*>(data);
        setg(p, p, p + size);
    }

protected:
    pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode which) override
    {
        if (!(which & std::ios_base::in))
            return pos_type(off_type(-1));
        off_type base = dir == std::ios_base::beg   ? 0
                        : dir == std::ios_base::cur ? gptr() - eback()
                                                    : egptr() - eback();
        const off_type pos = base + off;
        if (pos < 0 || pos > egptr() - eback())
            return pos_type(off_type(-1));
        setg(eback(), eback() + pos, egptr());
        return pos_type(pos);
    }
    pos_type seekpos(pos_type pos, std::ios_base::openmode which) override
    {
        return seekoff(off_type(pos), std::ios_base::beg, which);
    }
};

// The UUID's source: a fingerprint of everything the file is made from (bricks, grid, metadata, library
// version), so the same inputs give the same bytes and different grids different UUIDs, without reading
// the file back. Bricks enter as a sum of mixed per-brick hashes: the same whatever order they come in.
uint64_t mix64(uint64_t x)
{
    x ^= x >> 30;
    x *= 0xbf58476d1ce4e5b9ull;
    x ^= x >> 27;
    x *= 0x94d049bb133111ebull;
    return x ^ (x >> 31);
}

struct ContentHash
{
    uint64_t a = 14695981039346656037ull;
    uint64_t b = 0x9e3779b97f4a7c15ull;
    void add(std::string_view bytes)
    {
        for (const char ch : bytes)
        {
            const auto c = uint8_t(ch);
            a = (a ^ c) * 1099511628211ull;
            b = (b ^ c) * 0x100000001b5ull;
        }
        a = mix64(a + bytes.size());
    }
    void add(uint64_t v)
    {
        a = mix64(a ^ v);
        b = mix64(b + v);
    }
};

// Order-independent sums of two different mixes of each brick.
struct BrickSum
{
    uint64_t a = 0, b = 0;
    void add(const Brick& br)
    {
        uint64_t h = mix64((uint64_t(uint32_t(br.coord[0])) << 32) ^ uint32_t(br.coord[1]));
        h = mix64(h ^ uint32_t(br.coord[2]));
        uint64_t g = h;
        for (const uint64_t w : br.bits)
        {
            h = mix64(h ^ w);
            g = mix64(g + w * 0x9e3779b97f4a7c15ull);
        }
        a += h;
        b += g;
    }
    void merge(const BrickSum& o)
    {
        a += o.a;
        b += o.b;
    }
};

// The occupied box of a brick's (or leaf's) voxels, inclusive, in its own 0..7 coordinates; false if it has none.
// x from the non-empty words, y from the bytes, z from the bits.
bool brickExtent(const uint64_t (&bits)[8], Vec3i& lo, Vec3i& hi)
{
    int x0 = 8, x1 = -1;
    uint64_t yz = 0;
    for (int w = 0; w < 8; ++w)
        if (bits[w])
        {
            x0 = std::min(x0, w);
            x1 = w;
            yz |= bits[w];
        }
    if (x1 < 0)
        return false;
    uint64_t zs = yz;
    zs |= zs >> 32;
    zs |= zs >> 16;
    zs |= zs >> 8;
    const auto z8 = uint8_t(zs);
    lo = {x0, std::countr_zero(yz) / 8, std::countr_zero(z8)};
    hi = {x1, (63 - std::countl_zero(yz)) / 8, 7 - std::countl_zero(z8)};
    return true;
}

// RFC 9562 layout: version 8 (custom) and variant 10, so it still reads as a well-formed UUID.
std::string contentUuid(const ContentHash& h)
{
    uint8_t u[16];
    const uint64_t a = h.a;
    const uint64_t b = h.b;
    for (int i = 0; i < 8; ++i)
    {
        u[i] = uint8_t(a >> (8 * i));
        u[8 + i] = uint8_t(b >> (8 * i));
    }
    u[6] = uint8_t((u[6] & 0x0f) | 0x80);
    u[8] = uint8_t((u[8] & 0x3f) | 0x80);
    static const char* kHex = "0123456789abcdef";
    std::string s;
    for (int i = 0; i < 16; ++i)
    {
        if (i == 4 || i == 6 || i == 8 || i == 10)
            s += '-';
        s += kHex[u[i] >> 4];
        s += kHex[u[i] & 15];
    }
    return s;
}

// Names OpenVDB itself gives meaning to; a Metadata entry under one would change or hide the grid's own.
std::span<const std::string_view> reservedVdbKeys()
{
    using G = openvdb::GridBase;
    static const std::array<std::string_view, 12> keys = {
        G::META_GRID_CLASS,       G::META_GRID_CREATOR,   G::META_GRID_NAME,        G::META_SAVE_HALF_FLOAT,
        G::META_IS_LOCAL_SPACE,   G::META_VECTOR_TYPE,    G::META_FILE_BBOX_MIN,    G::META_FILE_BBOX_MAX,
        G::META_FILE_COMPRESSION, G::META_FILE_MEM_BYTES, G::META_FILE_VOXEL_COUNT, G::META_FILE_DELAYED_LOAD,
    };
    return keys;
}

bool isReservedVdbKey(std::string_view key)
{
    if (isGridKey(key))
        return true;
    for (std::string_view r : reservedVdbKeys())
        if (key == r)
            return true;
    return false;
}

// The FloatGrid our files hold, without its tree: name, class, transform and metadata. OpenVDB puts voxel
// centres on integer index coordinates; ours are at o + (i + 0.5) s, so index = our voxel index.
openvdb::math::Transform::Ptr transformOf(const GridSpec& g)
{
    auto xform = openvdb::math::Transform::createLinearTransform(g.voxelSize);
    xform->postTranslate(openvdb::Vec3d(g.origin[0] + 0.5 * g.voxelSize, g.origin[1] + 0.5 * g.voxelSize,
                                        g.origin[2] + 0.5 * g.voxelSize));
    return xform;
}

// The density by default; the level set (levelSetOf) with its name, class and background.
openvdb::FloatGrid::Ptr gridShell(const GridSpec& g, const Metadata& meta, const char* name = kGridName,
                                  openvdb::GridClass gridClass = openvdb::GRID_FOG_VOLUME, float background = 0.0f)
{
    auto grid = openvdb::FloatGrid::create(background);
    grid->setName(name);
    grid->setGridClass(gridClass);
    grid->setTransform(transformOf(g));
    for (const auto& [key, value] : meta.entries)
        grid->insertMeta(key, openvdb::StringMetadata(value));
    grid->insertMeta(std::string(kGridOriginKey), openvdb::StringMetadata(gridOriginText(g)));
    grid->insertMeta(std::string(kGridVoxelSizeKey), openvdb::StringMetadata(gridVoxelSizeText(g)));
    grid->insertMeta(std::string(kGridDimsKey), openvdb::StringMetadata(gridDimsText(g)));
    return grid;
}

// A brick's place in the order OpenVDB writes nodes: root children by origin (x, then y, then z; our
// coordinates are never negative), then depth first, the children of an internal node by offset (x-major).
// In brick units: a root child spans 512 bricks per axis, a 128^3 node 16.
static_assert(kMaxGridDim <= 1 << 21, "treeOrderKey packs 9 bits a root-child index: voxel coordinates < 2^21");
uint64_t treeOrderKey(const Vec3i& c)
{
    const auto x = uint64_t(uint32_t(c[0])), y = uint64_t(uint32_t(c[1])), z = uint64_t(uint32_t(c[2]));
    const uint64_t root = (x >> 9) << 18 | (y >> 9) << 9 | (z >> 9);
    const uint64_t mid = ((x >> 4) & 31) << 10 | ((y >> 4) & 31) << 5 | ((z >> 4) & 31);
    const uint64_t leaf = (x & 15) << 8 | (y & 15) << 4 | (z & 15);
    return root << 27 | mid << 12 | leaf;
}
constexpr int kRootShift = 27; // key >> kRootShift: the root child
constexpr int kMidShift = 12;  // key >> kMidShift: the 128^3 node
constexpr size_t kMidBricks = size_t(1) << kMidShift;

// The metadata that makes a solid (bake/bake.cpp), whose .vdb stores whole regions as active tiles.
constexpr std::string_view kFillKey = "voxelize:fill";
constexpr std::string_view kFillSolid = "solid";

// How a brick is stored: a leaf, an active tile of its 128^3 node (a whole brick, 512 voxels), or part of an active
// tile of its 4096^3 node (a 128^3 node all 4096 of whose bricks are whole). This is what tools::prune makes of a
// tree of leaves, short of root tiles (a whole 4096^3 node stays a node of 128^3 tiles), so OpenVDB and every
// reader take it; a solid's interior then costs a bit and a value of an internal node instead of a leaf's 128 bytes
// of masks and its compressed values.
enum class Stored : uint8_t
{
    Leaf,
    LeafTile,
    MidTile,
};

struct TilePlan
{
    std::vector<Stored> stored; // per brick, in the order given; empty: every brick a leaf
    size_t leaves = 0;          // bricks stored as leaves
    size_t midTiles = 0;        // 128^3 nodes stored as tiles
    Stored at(size_t i) const { return stored.empty() ? Stored::Leaf : stored[i]; }
};

bool wholeBrick(const Brick& b)
{
    return std::all_of(std::begin(b.bits), std::end(b.bits), [](uint64_t w) { return w == ~uint64_t(0); });
}

// Tiles only for a solid (metadata voxelize:fill = solid): a surface's file keeps a leaf a brick, byte for byte as
// before. None either where the tiles would hold more voxels than our reader expands for a file of this size
// (kTileVoxelsPerByte, counting each leaf at its two 64-byte masks only): the file then reads back everywhere.
TilePlan tilePlan(std::span<const Brick> bricks, const Metadata& meta)
{
    TilePlan plan;
    plan.leaves = bricks.size();
    const std::string* fill = meta.find(std::string(kFillKey));
    if (!fill || *fill != kFillSolid)
        return plan;
    std::vector<uint64_t> wholeMids; // 128^3 node of each whole brick, then those with all 4096 whole
    for (const Brick& b : bricks)
        if (wholeBrick(b))
            wholeMids.push_back(treeOrderKey(b.coord) >> kMidShift);
    if (wholeMids.empty())
        return plan;
    const size_t leaves = bricks.size() - wholeMids.size();
    const uint64_t budget = std::max(kTileVoxelsFloor, kTileVoxelsPerByte * 2 * sizeof(Brick::bits) * leaves);
    if (uint64_t(wholeMids.size()) * FloatLeaf::SIZE > budget)
        return plan;
    tbb::parallel_sort(wholeMids.begin(), wholeMids.end());
    size_t kept = 0;
    for (size_t i = 0; i < wholeMids.size();)
    {
        size_t e = i;
        while (e < wholeMids.size() && wholeMids[e] == wholeMids[i])
            ++e;
        if (e - i == kMidBricks)
            wholeMids[kept++] = wholeMids[i];
        i = e;
    }
    wholeMids.resize(kept);
    plan.stored.resize(bricks.size());
    tbb::parallel_for(size_t(0), bricks.size(), [&](size_t i) {
        plan.stored[i] = !wholeBrick(bricks[i]) ? Stored::Leaf
                         : std::binary_search(wholeMids.begin(), wholeMids.end(),
                                              treeOrderKey(bricks[i].coord) >> kMidShift)
                             ? Stored::MidTile
                             : Stored::LeafTile;
    });
    plan.leaves = leaves;
    plan.midTiles = kept;
    return plan;
}

// The fingerprint behind the UUID, the same for both writers: the order-independent brick sums, the leaf count,
// the library version, the grid and the metadata.
ContentHash contentHash(const BrickSum& sum, size_t leafCount, const GridSpec& spec, const Metadata& meta,
                        const VoxelAttributes& attrs)
{
    ContentHash hash;
    hash.add(sum.a);
    hash.add(sum.b);
    hash.add(uint64_t(leafCount));
    hash.add(std::string_view(OPENVDB_LIBRARY_VERSION_STRING));
    hash.add(gridOriginText(spec) + "|" + gridVoxelSizeText(spec) + "|" + gridDimsText(spec));
    for (const auto& [key, value] : meta.entries)
    {
        hash.add(key);
        hash.add(value);
    }
    // Only with attributes, so that a file without them keeps the UUID it had before they existed. The values
    // stored (RGB, not alpha), a multiply a 32-bit word: this runs over every voxel, so in chunks of a fixed size in
    // parallel (FNV-1a each), their digests then folded in order: the same value for any thread count.
    if (!attrs.empty())
    {
        constexpr size_t kChunk = size_t(1) << 16;
        const size_t n = std::max({attrs.color.size(), attrs.normal.size(), attrs.material.size()});
        std::vector<uint64_t> digests((n + kChunk - 1) / kChunk);
        tbb::parallel_for(size_t(0), digests.size(), [&](size_t chunk) {
            uint64_t h = 0x84222325cbf29ce4ull ^ attrs.mask;
            const auto add = [&](uint32_t word) { h = (h ^ word) * 0x100000001b3ull; };
            const size_t begin = chunk * kChunk, end = std::min(n, begin + kChunk);
            for (size_t i = begin; i < end && i < attrs.color.size(); ++i)
                for (int k = 0; k < 3; ++k)
                    add(std::bit_cast<uint32_t>(attrs.color[i][size_t(k)]));
            for (size_t i = begin; i < end && i < attrs.normal.size(); ++i)
                for (const float v : attrs.normal[i])
                    add(std::bit_cast<uint32_t>(v));
            for (size_t i = begin; i < end && i < attrs.material.size(); ++i)
                add(uint32_t(attrs.material[i]));
            digests[chunk] = h;
        });
        hash.add(uint64_t(attrs.mask));
        for (const uint64_t d : digests)
            hash.add(d);
    }
    return hash;
}

// The attribute grids (README "Attributes in the outputs"): leaves on exactly the bricks' voxels, each voxel the
// value(k) of its canonical position k, inactive voxels the background. Leaves filled in parallel, inserted serially,
// as gridOf does for the density.
template <typename GridT, typename Value>
typename GridT::Ptr attributeGrid(const GridSpec& spec, std::span<const Brick> bricks,
                                  const typename GridT::ValueType& background, const char* name, Value&& value)
{
    using Leaf = typename GridT::TreeType::LeafNodeType;
    static_assert(Leaf::LOG2DIM == kBrickLog2, "a brick must be exactly one OpenVDB leaf");
    const typename GridT::Ptr grid = GridT::create(background);
    grid->setName(name);
    grid->setTransform(transformOf(spec));
    const std::vector<uint64_t> starts = brickStarts(bricks);
    std::vector<std::unique_ptr<Leaf>> leaves(bricks.size());
    const auto fill = [&](const tbb::blocked_range<size_t>& r)
    {
        for (size_t i = r.begin(); i < r.end(); ++i)
        {
            const Brick& b = bricks[i];
            const openvdb::Coord origin(b.coord[0] * kBrickDim, b.coord[1] * kBrickDim, b.coord[2] * kBrickDim);
            auto leaf = std::make_unique<Leaf>(origin, background, false);
            uint64_t k = starts[i];
            for (int w = 0; w < 8; ++w)
                for (uint64_t bits = b.bits[w]; bits; bits &= bits - 1)
                    leaf->setValueOn(openvdb::Index(w * 64 + std::countr_zero(bits)), value(k++));
            leaves[i] = std::move(leaf);
        }
    };
    tbb::parallel_for(tbb::blocked_range<size_t>(0, bricks.size(), 256), fill);
    auto& tree = grid->tree();
    for (auto& leaf : leaves)
    {
        tree.addLeaf(leaf.get());
        leaf.release();
    }
    return grid;
}

// Colour (linear RGB; a colour is no vector to transform), unit normals (covariant, renormalized by a transform),
// material indices with the background -1 (none). Built from the canonical bricks, before a writer reorders them.
// `bit` is one of kAttrColor, kAttrNormal, kAttrMaterial present in attrs.mask.
openvdb::GridBase::Ptr attributeGrid(const GridSpec& spec, std::span<const Brick> bricks, const VoxelAttributes& attrs,
                                     uint32_t bit)
{
    if (bit == kAttrColor)
    {
        auto grid = attributeGrid<openvdb::Vec3SGrid>(spec, bricks, openvdb::Vec3s(0.0f), kColorGridName,
                                                      [&](uint64_t k)
                                                      {
                                                          const auto& c = attrs.color[k];
                                                          return openvdb::Vec3s(c[0], c[1], c[2]);
                                                      });
        grid->setVectorType(openvdb::VEC_INVARIANT);
        return grid;
    }
    if (bit == kAttrNormal)
    {
        auto grid = attributeGrid<openvdb::Vec3SGrid>(spec, bricks, openvdb::Vec3s(0.0f), kNormalGridName,
                                                      [&](uint64_t k)
                                                      {
                                                          const auto& n = attrs.normal[k];
                                                          return openvdb::Vec3s(n[0], n[1], n[2]);
                                                      });
        grid->setVectorType(openvdb::VEC_COVARIANT_NORMALIZE);
        return grid;
    }
    return attributeGrid<openvdb::Int32Grid>(spec, bricks, int32_t(-1), kMaterialGridName,
                                             [&](uint64_t k) { return attrs.material[k]; });
}

// Every attribute grid of `attrs`, in file order.
openvdb::GridCPtrVec attributeGrids(const GridSpec& spec, std::span<const Brick> bricks, const VoxelAttributes& attrs)
{
    openvdb::GridCPtrVec grids;
    for (const auto& [bit, name] : kAttributeNames)
        if (attrs.mask & bit)
            grids.push_back(attributeGrid(spec, bricks, attrs, bit));
    return grids;
}

// The temporary, through a 1 MiB buffer: OpenVDB writes a file in many small pieces (masks, counts, leaf values).
void openOutput(std::ofstream& os, std::vector<char>& buffer, const std::string& path, const AtomicFile& out)
{
    buffer.resize(size_t(1) << 20);
    os.rdbuf()->pubsetbuf(buffer.data(), std::streamsize(buffer.size()));
    errno = 0;
    os.open(out.tempPath(), std::ios::binary | std::ios::trunc);
    if (!os.is_open())
        throw IoError(path + ": cannot create " + out.tempPath() + ": " + std::strerror(errno));
}

void closeOutput(std::ofstream& os, const std::string& path, const AtomicFile& out)
{
    os.close();
    if (!os)
        throw IoError(path + ": writing " + out.tempPath() + " failed: " + std::strerror(errno));
}

// Runs a writer's OpenVDB part, turning what OpenVDB and the streams throw into our error types.
template <typename F> void translateOpenVdbErrors(const std::string& path, const AtomicFile& out, F&& write)
{
    try
    {
        write();
    }
    catch (const openvdb::Exception& e)
    {
        throw RuntimeError(path + ": OpenVDB: " + e.what());
    }
    catch (const std::ios_base::failure& e)
    {
        // The stream's own message says nothing useful ("iostream error"); errno holds why (ENOSPC, EFBIG, ...).
        throw IoError(path + ": writing " + out.tempPath() + " failed: " + std::strerror(errno));
    }
}

// Replaces OpenVDB's random UUID (`tag`, what the archive says it wrote) with one derived from the content: same
// grid, same bytes. Checks the header layout this assumes against `tag`, so a future OpenVDB that moves the UUID
// fails loudly instead of writing a corrupt or non-deterministic file.
void replaceUuid(const std::string& path, const AtomicFile& out, const std::string& tag, const ContentHash& hash)
{
    errno = 0;
    std::fstream f(out.tempPath(), std::ios::binary | std::ios::in | std::ios::out);
    if (!f.is_open())
        throw IoError(path + ": reopening " + out.tempPath() + " failed: " + std::strerror(errno));
    std::string head(kUuidOffset + kUuidLength, '\0');
    f.read(head.data(), std::streamsize(head.size()));
    if (f.gcount() != std::streamsize(head.size()) || head.compare(kUuidOffset, kUuidLength, tag) != 0)
        throw RuntimeError(path + ": unexpected OpenVDB " OPENVDB_LIBRARY_VERSION_STRING
                                  " header layout (UUID not at byte 21)");
    f.clear();
    f.seekp(std::streamoff(kUuidOffset));
    const std::string uuid = contentUuid(hash);
    f.write(uuid.data(), std::streamsize(uuid.size()));
    f.close();
    if (!f)
        throw IoError(path + ": patching " + out.tempPath() + " failed: " + std::strerror(errno));
}

// The grids makeGrids() returns, written by io::Archive to a temporary renamed into place, with the UUID from `hash`.
template <typename MakeGrids>
void writeGridsAtomically(const std::string& path, const ContentHash& hash, MakeGrids&& makeGrids)
{
    AtomicFile out(path);
    std::string tag;
    translateOpenVdbErrors(path, out, [&] {
        const openvdb::GridCPtrVec grids = makeGrids();
        std::vector<char> buffer;
        std::ofstream os;
        openOutput(os, buffer, path, out);
        StreamArchive archive;
        archive.writeGridsTo(os, grids);
        closeOutput(os, path, out);
        tag = archive.getUniqueTag();
    });
    replaceUuid(path, out, tag, hash);
    out.commit();
}

// The FloatGrid itself, for the portable writer: one leaf a brick, 1.0 on its voxels, the background 0 elsewhere.
// Only long-standing API (LeafNode::setValueOn, Tree::addLeaf), so it builds against any OpenVDB. The leaves are
// filled in parallel; inserting them, which creates the internal nodes, is serial.
openvdb::FloatGrid::Ptr gridOf(const GridSpec& spec, std::span<const Brick> bricks, const Metadata& meta)
{
    const openvdb::FloatGrid::Ptr grid = gridShell(spec, meta);
    const TilePlan plan = tilePlan(bricks, meta);
    std::vector<std::unique_ptr<FloatLeaf>> leaves(bricks.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, bricks.size(), 1024), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i)
        {
            if (plan.at(i) != Stored::Leaf)
                continue;
            const Brick& b = bricks[i];
            auto leaf = std::make_unique<FloatLeaf>(
                openvdb::Coord(b.coord[0] * kBrickDim, b.coord[1] * kBrickDim, b.coord[2] * kBrickDim), 0.0f, false);
            // Same bit order: bit n of the brick words is leaf offset n (x-major, then y, then z).
            for (int w = 0; w < 8; ++w)
                for (uint64_t bits = b.bits[w]; bits; bits &= bits - 1)
                    leaf->setValueOn(openvdb::Index(w * 64 + std::countr_zero(bits)), 1.0f);
            leaves[i] = std::move(leaf);
        }
    });
    openvdb::FloatTree& tree = grid->tree();
    for (size_t i = 0; i < bricks.size(); ++i)
    {
        const openvdb::Coord origin(bricks[i].coord[0] * kBrickDim, bricks[i].coord[1] * kBrickDim,
                                    bricks[i].coord[2] * kBrickDim);
        if (plan.at(i) == Stored::LeafTile)
            tree.addTile(1, origin, 1.0f, true); // level 1: a tile of a 128^3 node, one leaf's extent
        else if (plan.at(i) == Stored::MidTile)
            tree.addTile(2, origin, 1.0f, true); // level 2: a tile of a 4096^3 node (once per brick: the same tile)
        else
        {
            tree.addLeaf(leaves[i].get()); // the tree owns it once added; until then a throw leaves it to the unique_ptr
            leaves[i].release();
        }
    }
    return grid;
}

#if VOXELIZE_VDB_FAST_WRITER

using Internal4 = openvdb::FloatTree::RootNodeType::ChildNodeType::ChildNodeType; // 128^3 voxels, 16^3 leaves
using Internal5 = openvdb::FloatTree::RootNodeType::ChildNodeType;                // 4096^3 voxels, 32^3 children
static_assert(Internal4::LOG2DIM == 4 && Internal5::LOG2DIM == 5, "the .vdb writer assumes a 5-4-3 FloatTree");


// Whether io::Archive's delayed-load metadata records each leaf's compressed size: only where the values are
// compressed (Blosc or zlib).
bool recordsCompressedSizes(uint32_t compression)
{
    return compression & (openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ZIP);
}

// compression flags and the background from it.
void tagStream(std::ios_base& os, uint32_t compression, const void* background)
{
    openvdb::io::setDataCompression(os, compression);
    openvdb::io::setGridBackgroundValuePtr(os, background);
}

// A leaf holds 1.0 on its active voxels and the background 0 elsewhere, so what io::writeCompressedValues writes
// after its value mask (the mask-compression code, then the active values, compressed) and the size the
// delayed-load metadata records depend only on how many voxels are active. Each count is encoded once, by
// OpenVDB's own routines on a leaf with that many voxels on, and the leaves reuse the bytes.
struct LeafCode
{
    int8_t metadata = 0;
    int64_t delayedSize = 0;
    std::string bytes; // everything writeCompressedValues writes for such a leaf
};

// The size io::Archive's delayed-load metadata records for a leaf (writeCompressedValuesSize + 8), read from what
// writeCompressedValues wrote for it (`bytes`) instead of compressing the values a second time: with Blosc, those
// bytes end with the Blosc block, an int64 byte count n and |n| bytes (compressed, or where n < 0 the values as they
// are: io::bloscToStream), and the size is 8 + |n| (bloscToStreamSize compresses the same way). In front of the block:
// the mask-compression code, the inactive values it names, the selection mask. -1 where `bytes` are not laid out so
// (another compression), for the caller to ask writeCompressedValuesSize.
template <typename Value, typename Mask> int64_t bloscBlockSize(const std::string& bytes, uint32_t compression)
{
    namespace io = openvdb::io;
    if (!(compression & io::COMPRESS_BLOSC) || bytes.empty())
        return -1;
    const auto code = int8_t(bytes[0]);
    size_t head = 1;
    if (compression & io::COMPRESS_ACTIVE_MASK)
    {
        if (code == io::NO_MASK_AND_ONE_INACTIVE_VAL || code == io::MASK_AND_ONE_INACTIVE_VAL)
            head += sizeof(Value);
        else if (code == io::MASK_AND_TWO_INACTIVE_VALS)
            head += 2 * sizeof(Value);
        if (code == io::MASK_AND_NO_INACTIVE_VALS || code == io::MASK_AND_ONE_INACTIVE_VAL ||
            code == io::MASK_AND_TWO_INACTIVE_VALS)
            head += Mask::SIZE / 8;
    }
    int64_t n = 0;
    if (bytes.size() < head + sizeof n)
        return -1;
    std::memcpy(&n, bytes.data() + head, sizeof n);
    const uint64_t length = n < 0 ? uint64_t(-n) : uint64_t(n);
    return head + sizeof n + length == bytes.size() ? int64_t(sizeof n + length) : -1;
}

// Empties a leaf's scratch stream; assigned, not moved in: the buffer keeps its capacity from leaf to leaf.
void clearBlob(std::ostringstream& blob)
{
    static const std::string kEmpty;
    blob.str(kEmpty);
}

// What LeafNode::writeBuffers writes after a leaf's value mask (the MaskCompress code, then io::writeCompressedValues)
// for `values` under `mask`, and the delayed-load entries io::Archive records for it (the size where `sizes`).
// `blob` is scratch, reused between leaves.
template <typename Value, typename Mask>
void encodeLeaf(Value* values, const Mask& mask, uint32_t compression, bool sizes, const Value& background,
                std::ostringstream& blob, LeafCode& code)
{
    clearBlob(blob);
    tagStream(blob, compression, &background);
    openvdb::io::writeCompressedValues(blob, values, Mask::SIZE, mask, Mask(), false);
    code.bytes = blob.view();
    // With active-mask compression writeCompressedValues starts with the code MaskCompress gives for this background.
    if (compression & openvdb::io::COMPRESS_ACTIVE_MASK)
        code.metadata = int8_t(code.bytes[0]);
    else
        code.metadata = openvdb::io::MaskCompress<Value, Mask>(mask, Mask(), values, background).metadata;
    if (!sizes)
        return;
    code.delayedSize = bloscBlockSize<Value, Mask>(code.bytes, compression);
    if (code.delayedSize < 0)
        code.delayedSize = int64_t(openvdb::io::writeCompressedValuesSize(values, Mask::SIZE, mask,
                                                                          uint8_t(code.metadata), false, compression)) +
                           8;
}

// encodeLeaf for a leaf whose inactive values are all the background, from its `n` active values in mask order,
// with active-mask compression and Blosc: MaskCompress gives NO_MASK_OR_INACTIVE_VALS, and writeCompressedValues
// writes that code, then the active values through writeData. The same bytes without the leaf's 512 values, the
// scan of its inactive ones and the copy of its active ones (a third of the colour grid's write).
template <typename Value, typename Mask>
void encodeActiveLeaf(const Value* active, uint32_t n, uint32_t compression, bool sizes, std::ostringstream& blob,
                      LeafCode& code)
{
    namespace io = openvdb::io;
    clearBlob(blob);
    code.metadata = io::NO_MASK_OR_INACTIVE_VALS;
    blob.write(reinterpret_cast<const char*>(&code.metadata), 1);
    io::writeData(blob, active, n, compression);
    code.bytes = blob.view();
    code.delayedSize = sizes ? bloscBlockSize<Value, Mask>(code.bytes, compression) : 0;
}

// codes[n] for each count n of active voxels some brick has; `sizes`: the delayed-load sizes are recorded.
std::vector<LeafCode> leafCodes(const std::vector<Brick>& bricks, uint32_t compression, bool sizes, float background)
{
    std::vector<LeafCode> codes(FloatLeaf::SIZE + 1);
    std::vector<char> present(FloatLeaf::SIZE + 1, 0);
    for (const Brick& b : bricks)
        present[b.count()] = 1;
    tbb::parallel_for(size_t(1), codes.size(), [&](size_t n) {
        if (!present[n])
            return;
        FloatLeaf::NodeMaskType mask;
        float values[FloatLeaf::SIZE];
        for (openvdb::Index v = 0; v < FloatLeaf::SIZE; ++v)
        {
            mask.set(v, v < n);
            values[v] = v < n ? 1.0f : 0.0f;
        }
        std::ostringstream blob;
        encodeLeaf(values, mask, compression, sizes, background, blob, codes[n]);
    });
    return codes;
}

struct LeafStats
{
    BrickSum sum;
    uint64_t voxels = 0;
    Vec3i lo{INT32_MAX, INT32_MAX, INT32_MAX}, hi{INT32_MIN, INT32_MIN, INT32_MIN};
};

// One pass over the bricks: the statistics addStatsMetadata would record (active voxel count and bounding box) and
// the brick sums behind the UUID; the same for every grid of the file, as they share the active set.
LeafStats leafStats(const std::vector<Brick>& bricks)
{
    return tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, bricks.size(), 4096), LeafStats{},
        [&](const tbb::blocked_range<size_t>& r, LeafStats acc) {
            for (size_t i = r.begin(); i < r.end(); ++i)
            {
                const Brick& b = bricks[i];
                acc.sum.add(b);
                acc.voxels += b.count();
                Vec3i lo, hi;
                if (!brickExtent(b.bits, lo, hi))
                    continue;
                for (int a = 0; a < 3; ++a)
                {
                    acc.lo[a] = std::min(acc.lo[a], b.coord[a] * kBrickDim + lo[a]);
                    acc.hi[a] = std::max(acc.hi[a], b.coord[a] * kBrickDim + hi[a]);
                }
            }
            return acc;
        },
        [](LeafStats x, const LeafStats& y) {
            x.sum.merge(y.sum);
            x.voxels += y.voxels;
            for (int a = 0; a < 3; ++a)
            {
                x.lo[a] = std::min(x.lo[a], y.lo[a]);
                x.hi[a] = std::max(x.hi[a], y.hi[a]);
            }
            return x;
        });
}

// tools::memUsage(tree) of the equivalent tree: tree, root, internal nodes (values + two masks + origin),
// leaves with their buffers allocated.
template <typename TreeT> uint64_t treeMemBytes(size_t rootChildren, size_t midNodes, size_t leafCount)
{
    using Root = typename TreeT::RootNodeType;
    using Upper = typename Root::ChildNodeType;
    using Lower = typename Upper::ChildNodeType;
    using Leaf = typename TreeT::LeafNodeType;
    const auto internalBytes = [](auto* node) {
        using Node = std::remove_pointer_t<decltype(node)>;
        return uint64_t(Node::NUM_VALUES * sizeof(typename Node::UnionType) +
                        2 * typename Node::NodeMaskType().memUsage() + sizeof(openvdb::Coord));
    };
    const uint64_t leafBytes = Leaf(openvdb::Coord(0), typename TreeT::ValueType(), false).memUsage();
    return sizeof(TreeT) + sizeof(Root) + rootChildren * internalBytes(static_cast<Upper*>(nullptr)) +
           midNodes * internalBytes(static_cast<Lower*>(nullptr)) + leafCount * leafBytes;
}

// The bricks in the order OpenVDB writes a tree's nodes, with their keys and node counts.
struct TreeOrder
{
    std::vector<uint64_t> keys; // treeOrderKey of each brick
    size_t rootChildren = 0, midNodes = 0;
};

void countNodes(TreeOrder& order)
{
    for (size_t i = 0; i < order.keys.size(); ++i)
    {
        order.rootChildren += i == 0 || (order.keys[i] >> kRootShift) != (order.keys[i - 1] >> kRootShift);
        order.midNodes += i == 0 || (order.keys[i] >> kMidShift) != (order.keys[i - 1] >> kMidShift);
    }
}

// Canonical bricks (sorted by coordinate) of a grid under 4096 voxels in y and z (one root child in y and z) into
// tree order, in place. Tree order then sorts by x >> 4 first, as canonical order does, so each slab of 16 brick
// layers in x stays where it is; within a slab it sorts by the 128^3 node (y >> 4, z >> 4), then x, y, z as canonical
// order does: a stable counting sort of each slab by its node, through a buffer of one slab a thread. The same order
// as sorting the keys, without a second copy of all the bricks (fresh memory is dear on the machines we run on).
bool canonicalTreeOrder(std::vector<Brick>& bricks, TreeOrder& order)
{
    int yMax = 0, zMax = 0;
    for (size_t i = 0; i < bricks.size(); ++i)
    {
        if (i > 0 && !(bricks[i - 1].coord < bricks[i].coord))
            return false;
        yMax = std::max(yMax, bricks[i].coord[1]);
        zMax = std::max(zMax, bricks[i].coord[2]);
    }
    if (yMax >= 512 || zMax >= 512)
        return false;
    const int zNodes = zMax / 16 + 1;
    const size_t nodes = size_t(yMax / 16 + 1) * size_t(zNodes);
    std::vector<size_t> slabs; // slab i is bricks [slabs[i], slabs[i + 1])
    for (size_t i = 0; i < bricks.size(); ++i)
        if (i == 0 || (bricks[i].coord[0] >> 4) != (bricks[i - 1].coord[0] >> 4))
            slabs.push_back(i);
    slabs.push_back(bricks.size());
    struct Scratch
    {
        std::vector<Brick> sorted;
        std::vector<size_t> starts;
    };
    tbb::enumerable_thread_specific<Scratch> scratch;
    tbb::parallel_for(size_t(0), slabs.size() - 1, [&](size_t k) {
        Scratch& s = scratch.local();
        const auto node = [&](const Brick& b)
        { return size_t(b.coord[1] >> 4) * size_t(zNodes) + size_t(b.coord[2] >> 4); };
        s.starts.assign(nodes + 1, 0);
        for (size_t i = slabs[k]; i < slabs[k + 1]; ++i)
            ++s.starts[node(bricks[i]) + 1];
        for (size_t n = 0; n < nodes; ++n)
            s.starts[n + 1] += s.starts[n];
        s.sorted.resize(slabs[k + 1] - slabs[k]);
        for (size_t i = slabs[k]; i < slabs[k + 1]; ++i)
            s.sorted[s.starts[node(bricks[i])]++] = bricks[i];
        std::copy(s.sorted.begin(), s.sorted.end(), bricks.begin() + std::ptrdiff_t(slabs[k]));
    });
    order.keys.resize(bricks.size());
    tbb::parallel_for(size_t(0), bricks.size(), [&](size_t i) { order.keys[i] = treeOrderKey(bricks[i].coord); });
    return true;
}

// The (key, index) pairs sorted, then the bricks moved once (sorting the 72-byte bricks themselves by a key computed
// at each comparison costs several times more); canonical bricks of most grids are reordered in place instead
// (canonicalTreeOrder). `source`, where given, receives each sorted brick's former index.
TreeOrder sortIntoTreeOrder(std::vector<Brick>& bricks, std::vector<size_t>* source = nullptr)
{
    if (!source)
    {
        TreeOrder order;
        if (canonicalTreeOrder(bricks, order))
        {
            countNodes(order);
            return order;
        }
    }
    std::vector<std::pair<uint64_t, size_t>> pairs(bricks.size());
    tbb::parallel_for(size_t(0), bricks.size(), [&](size_t i) { pairs[i] = {treeOrderKey(bricks[i].coord), i}; });
    tbb::parallel_sort(pairs.begin(), pairs.end());
    TreeOrder order;
    order.keys.resize(bricks.size());
    std::vector<Brick> sorted(bricks.size());
    tbb::parallel_for(size_t(0), bricks.size(), [&](size_t i) {
        sorted[i] = bricks[pairs[i].second];
        order.keys[i] = pairs[i].first;
    });
    bricks.swap(sorted);
    if (source)
    {
        source->resize(bricks.size());
        tbb::parallel_for(size_t(0), bricks.size(), [&](size_t i) { (*source)[i] = pairs[i].second; });
    }
    countNodes(order);
    return order;
}

// A tile of the root node (RootNode::writeTopology writes them, in origin order, before the children).
template <typename Value> struct RootTile
{
    openvdb::Coord origin;
    Value value;
    bool active = false;
};

// The tiles' values for writeTopology, of a grid without a flood fill: `active` on an active tile (TilePlan), the
// background on every other one; no root tiles. fill<Node>(begin, end, childMask, valueMask, values) sets the values
// of the tiles (not the children) of the node holding sorted bricks [begin, end); LevelSetTiles is the other kind.
template <typename Value> struct ConstantTiles
{
    Value background;
    Value active;
    std::vector<RootTile<Value>> rootTiles;
    template <typename Node>
    void fill(size_t, size_t, const typename Node::NodeMaskType&, const typename Node::NodeMaskType& valueMask,
              std::vector<Value>& values) const
    {
        for (openvdb::Index i = 0; i < Node::NUM_VALUES; ++i)
            values[i] = valueMask.isOn(i) ? active : background;
    }
};

// An internal node's topology (InternalNode::writeTopology): child and value masks, then its values compressed: zero
// under a child, `tiles`' value on a tile.
template <typename Node, typename Value, typename Tiles>
void writeInternalTopology(std::ostream& os, size_t begin, size_t end, const typename Node::NodeMaskType& childMask,
                           const typename Node::NodeMaskType& valueMask, const Tiles& tiles)
{
    childMask.save(os);
    valueMask.save(os);
    std::vector<Value> values(Node::NUM_VALUES);
    tiles.template fill<Node>(begin, end, childMask, valueMask, values);
    for (auto it = childMask.beginOn(); it; ++it)
        values[it.pos()] = openvdb::zeroVal<Value>();
    openvdb::io::writeCompressedValues(os, values.data(), Node::NUM_VALUES, valueMask, childMask, false);
}

// Topology, as Tree::writeTopology writes it: buffer count, background, tiles and children of the root, then each
// root child depth first (origin, child and value masks, compressed tile values from `tiles`), its leaves' value
// masks.
template <typename TreeT, typename Tiles>
void writeTopology(std::ostream& os, const std::vector<Brick>& bricks, const TreeOrder& order, const TilePlan& plan,
                   const typename TreeT::ValueType& background, const Tiles& tiles)
{
    using Value = typename TreeT::ValueType;
    using Upper = typename TreeT::RootNodeType::ChildNodeType;
    using Lower = typename Upper::ChildNodeType;
    const std::vector<uint64_t>& keys = order.keys;
    const size_t leafCount = bricks.size();
    const int32_t bufferCount = 1;
    os.write(reinterpret_cast<const char*>(&bufferCount), sizeof bufferCount);
    os.write(reinterpret_cast<const char*>(&background), sizeof background);
    const auto numTiles = openvdb::Index(tiles.rootTiles.size()), numChildren = openvdb::Index(order.rootChildren);
    os.write(reinterpret_cast<const char*>(&numTiles), sizeof numTiles);
    os.write(reinterpret_cast<const char*>(&numChildren), sizeof numChildren);
    for (const RootTile<Value>& t : tiles.rootTiles)
    {
        os.write(reinterpret_cast<const char*>(t.origin.asPointer()), 3 * sizeof(int32_t));
        os.write(reinterpret_cast<const char*>(&t.value), sizeof t.value);
        os.write(reinterpret_cast<const char*>(&t.active), sizeof t.active);
    }
    for (size_t r = 0; r < leafCount;)
    {
        size_t rEnd = r;
        while (rEnd < leafCount && (keys[rEnd] >> kRootShift) == (keys[r] >> kRootShift))
            ++rEnd;
        const Vec3i& c = bricks[r].coord;
        const int32_t origin[3] = {c[0] >> 9 << 12, c[1] >> 9 << 12, c[2] >> 9 << 12};
        os.write(reinterpret_cast<const char*>(origin), sizeof origin);
        typename Upper::NodeMaskType childMask5, valueMask5;
        for (size_t i = r; i < rEnd; ++i)
            (plan.at(i) == Stored::MidTile ? valueMask5 : childMask5).setOn(openvdb::Index((keys[i] >> kMidShift) & 0x7fff));
        writeInternalTopology<Upper, Value>(os, r, rEnd, childMask5, valueMask5, tiles);
        for (size_t m = r; m < rEnd;)
        {
            size_t mEnd = m;
            while (mEnd < rEnd && (keys[mEnd] >> kMidShift) == (keys[m] >> kMidShift))
                ++mEnd;
            if (plan.at(m) != Stored::MidTile)
            {
                typename Lower::NodeMaskType childMask4, valueMask4;
                for (size_t i = m; i < mEnd; ++i)
                    (plan.at(i) == Stored::LeafTile ? valueMask4 : childMask4).setOn(openvdb::Index(keys[i] & 0xfff));
                writeInternalTopology<Lower, Value>(os, m, mEnd, childMask4, valueMask4, tiles);
                for (size_t i = m; i < mEnd; ++i)
                    if (plan.at(i) == Stored::Leaf)
                        os.write(reinterpret_cast<const char*>(bricks[i].bits), sizeof bricks[i].bits);
            }
            m = mEnd;
        }
        r = rEnd;
    }
}

// Each leaf's delayed-load entries (tiles have none), in tree order.
template <typename Code>
void delayedEntries(const std::vector<Brick>& bricks, const TilePlan& plan, bool sizes, Code&& code,
                    openvdb::io::DelayedLoadMetadata& delayed)
{
    const auto set = [&](size_t leaf, size_t i) {
        const LeafCode& c = code(i);
        delayed.setMask(leaf, c.metadata);
        if (sizes)
            delayed.setCompressedSize(leaf, c.delayedSize);
    };
    if (plan.stored.empty()) // every brick a leaf
    {
        tbb::parallel_for(size_t(0), bricks.size(), [&](size_t i) { set(i, i); });
        return;
    }
    for (size_t i = 0, leaf = 0; i < bricks.size(); ++i)
        if (plan.at(i) == Stored::Leaf)
            set(leaf++, i);
}

// What io::Archive's writeGrid would write for one grid of this file, without the tree: the grid's leaves are the
// sorted bricks `plan` stores as leaves and `code(i)` what writeCompressedValues writes after leaf i's value mask
// (with its delayed-load entries); the others are active tiles, their values and those of the inactive tiles from
// `tiles` (ConstantTiles, LevelSetTiles). Descriptor (with offsets patched once known), compression flags, metadata
// with the statistics addStatsMetadata records, transform, topology, leaf buffers. `compression` is the grid's
// (setGridCompression).
template <typename TreeT, typename Tiles, typename Code>
void writeGridRecord(std::ostream& os, openvdb::GridBase& grid, const std::vector<Brick>& bricks,
                     const TreeOrder& order, const TilePlan& plan, const LeafStats& stats, uint32_t compression,
                     const typename TreeT::ValueType& background, const Tiles& tiles, Code&& code)
{
    const size_t leafCount = plan.leaves;
    const bool sizes = recordsCompressedSizes(compression);
    auto delayed = std::make_shared<openvdb::io::DelayedLoadMetadata>(); // empty for an empty tree, as there
    if (leafCount != 0)
    {
        delayed->resizeMask(leafCount);
        if (sizes)
            delayed->resizeCompressedSize(leafCount);
    }
    delayedEntries(bricks, plan, sizes, code, *delayed);
    openvdb::CoordBBox bbox; // empty (min INT_MAX, max INT_MIN): what io::Archive records for an empty tree
    if (!bricks.empty())
        bbox = openvdb::CoordBBox(openvdb::Coord(stats.lo[0], stats.lo[1], stats.lo[2]),
                                  openvdb::Coord(stats.hi[0], stats.hi[1], stats.hi[2]));
    const uint64_t memBytes = treeMemBytes<TreeT>(order.rootChildren, order.midNodes - plan.midTiles, leafCount);
    grid.insertMeta(openvdb::GridBase::META_FILE_BBOX_MIN, openvdb::Vec3IMetadata(bbox.min().asVec3i()));
    grid.insertMeta(openvdb::GridBase::META_FILE_BBOX_MAX, openvdb::Vec3IMetadata(bbox.max().asVec3i()));
    grid.insertMeta(openvdb::GridBase::META_FILE_MEM_BYTES, openvdb::Int64Metadata(int64_t(memBytes)));
    grid.insertMeta(openvdb::GridBase::META_FILE_VOXEL_COUNT, openvdb::Int64Metadata(int64_t(stats.voxels)));
    grid.insertMeta(openvdb::GridBase::META_FILE_DELAYED_LOAD, *delayed);
    grid.insertMeta(openvdb::GridBase::META_FILE_COMPRESSION,
                    openvdb::StringMetadata(openvdb::io::compressionToString(compression)));

    tagStream(os, compression, &background);
    openvdb::io::GridDescriptor gd(grid.getName(), grid.type(), /*saveFloatAsHalf=*/false);
    gd.writeHeader(os);
    const std::streamoff offsetPos = os.tellp();
    gd.writeStreamPos(os);
    gd.setGridPos(os.tellp());
    os.write(reinterpret_cast<const char*>(&compression), sizeof compression);
    grid.writeMeta(os);
    grid.writeTransform(os);
    writeTopology<TreeT>(os, bricks, order, plan, background, tiles);
    gd.setBlockPos(os.tellp());
    // Leaf buffers in the same order: the value mask (LeafNode::writeBuffers saves it again), then the values.
    for (size_t i = 0; i < bricks.size(); ++i)
    {
        if (plan.at(i) != Stored::Leaf)
            continue;
        os.write(reinterpret_cast<const char*>(bricks[i].bits), sizeof bricks[i].bits);
        const std::string& bytes = code(i).bytes;
        os.write(bytes.data(), std::streamsize(bytes.size()));
    }
    gd.setEndPos(os.tellp());
    os.seekp(offsetPos);
    gd.writeStreamPos(os);
    os.seekp(0, std::ios::end);
}

// An attribute grid's leaves, each encoded as LeafNode::writeBuffers encodes it (after the value mask) and with its
// delayed-load entries: voxel k of the canonical order holds value(k), inactive voxels the background. `first[i]` is
// the canonical position of sorted brick i's first voxel. In parallel; the bytes are the leaves' compressed values
// (at most 3 words a voxel), far less than the tree io::Archive would need (~6 KiB a Vec3s leaf).
template <typename Value, typename F>
std::vector<LeafCode> attributeLeafCodes(const std::vector<Brick>& bricks, const std::vector<uint64_t>& first,
                                         uint32_t compression, bool sizes, const Value& background, F&& value)
{
    using Mask = openvdb::util::NodeMask<kBrickLog2>;
    namespace io = openvdb::io;
    constexpr openvdb::Index kSize = Mask::SIZE;
    const bool direct = (compression & io::COMPRESS_ACTIVE_MASK) && (compression & io::COMPRESS_BLOSC);
    std::vector<LeafCode> codes(bricks.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, bricks.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
        std::vector<Value> values(kSize);
        std::ostringstream blob;
        for (size_t i = r.begin(); i < r.end(); ++i)
        {
            const Brick& b = bricks[i];
            if (direct) // the values in canonical order are the active ones in mask order
            {
                const uint32_t n = b.count();
                for (uint32_t j = 0; j < n; ++j)
                    values[j] = value(first[i] + j);
                encodeActiveLeaf<Value, Mask>(values.data(), n, compression, sizes, blob, codes[i]);
                continue;
            }
            Mask mask;
            std::fill(values.begin(), values.end(), background);
            uint64_t k = first[i];
            for (int w = 0; w < 8; ++w)
                for (uint64_t bits = b.bits[w]; bits; bits &= bits - 1)
                {
                    const auto bit = openvdb::Index(w * 64 + std::countr_zero(bits));
                    mask.setOn(bit);
                    values[bit] = value(k++);
                }
            encodeLeaf(values.data(), mask, compression, sizes, background, blob, codes[i]);
        }
    });
    return codes;
}

// One attribute grid of `attrs` (`bit` in its mask), written as writeGridRecord writes the density: the shell that
// attributeGrid would build (name, transform, vector type), the leaves encoded from the values. io::Archive writes
// grids of unknown class with the archive's compression as it is.
void writeAttributeRecord(std::ostream& os, const GridSpec& spec, const std::vector<Brick>& bricks,
                          const TreeOrder& order, const LeafStats& stats, const std::vector<uint64_t>& first,
                          const VoxelAttributes& attrs, uint32_t bit, uint32_t compression)
{
    const bool sizes = recordsCompressedSizes(compression);
    TilePlan plan; // every brick a leaf: attribute grids have no tiles (a solid has no attributes)
    plan.leaves = bricks.size();
    const auto vectorRecord = [&](const auto& source, const char* name, openvdb::VecType type) {
        const openvdb::Vec3s background(0.0f);
        auto grid = openvdb::Vec3SGrid::create(background);
        grid->setName(name);
        grid->setTransform(transformOf(spec));
        grid->setVectorType(type);
        const auto codes = attributeLeafCodes(bricks, first, compression, sizes, background, [&](uint64_t k) {
            return openvdb::Vec3s(source[k][0], source[k][1], source[k][2]);
        });
        writeGridRecord<openvdb::Vec3STree>(os, *grid, bricks, order, plan, stats, compression, background,
                                            ConstantTiles<openvdb::Vec3s>{background, background, {}},
                                            [&](size_t i) -> const LeafCode& { return codes[i]; });
    };
    if (bit == kAttrColor)
        return vectorRecord(attrs.color, kColorGridName, openvdb::VEC_INVARIANT);
    if (bit == kAttrNormal)
        return vectorRecord(attrs.normal, kNormalGridName, openvdb::VEC_COVARIANT_NORMALIZE);
    const int32_t background = -1;
    auto grid = openvdb::Int32Grid::create(background);
    grid->setName(kMaterialGridName);
    grid->setTransform(transformOf(spec));
    const auto codes = attributeLeafCodes(bricks, first, compression, sizes, background,
                                          [&](uint64_t k) { return attrs.material[k]; });
    writeGridRecord<openvdb::Int32Tree>(os, *grid, bricks, order, plan, stats, compression, background,
                                        ConstantTiles<int32_t>{background, background, {}},
                                        [&](size_t i) -> const LeafCode& { return codes[i]; });
}

// The canonical position of each sorted brick's first voxel: its attributes' index.
std::vector<uint64_t> canonicalFirsts(const std::vector<Brick>& canonical, const std::vector<Brick>& sorted)
{
    const std::vector<uint64_t> starts = brickStarts(canonical);
    std::vector<uint64_t> first(sorted.size());
    tbb::parallel_for(size_t(0), sorted.size(), [&](size_t i) {
        const auto it = std::lower_bound(canonical.begin(), canonical.end(), sorted[i].coord,
                                         [](const Brick& b, const Vec3i& c) { return b.coord < c; });
        first[i] = starts[size_t(it - canonical.begin())];
    });
    return first;
}

// The file io::File would write for `gridCount` grids, through a temporary renamed into place: the archive's header,
// no file metadata, the grid count, then what records(os) writes (each grid as writeGridRecord does), on a stream
// tagged as io::Archive::write tags it (`compression`, `background` for the first grid); the UUID from the hash that
// hash() returns once the file is written (a writer may compute it meanwhile).
template <typename Hash, typename Records>
void writeRecordsAtomically(const std::string& path, Hash&& hash, const StreamArchive& archive, int32_t gridCount,
                            uint32_t compression, float background, Records&& records)
{
    AtomicFile out(path);
    std::string tag;
    translateOpenVdbErrors(path, out, [&] {
        std::vector<char> buffer;
        std::ofstream os;
        openOutput(os, buffer, path, out);
        auto streamMeta = std::make_shared<openvdb::io::StreamMetadata>();
        openvdb::io::setStreamMetadataPtr(os, streamMeta, /*transfer=*/false);
        tagStream(os, compression, &background);

        archive.writeHeaderTo(os);
        openvdb::MetaMap().writeMeta(os); // file-level metadata: none
        os.write(reinterpret_cast<const char*>(&gridCount), sizeof gridCount);
        records(os);
        closeOutput(os, path, out);
        tag = archive.getUniqueTag();
    });
    replaceUuid(path, out, tag, hash());
    out.commit();
}

#endif // VOXELIZE_VDB_FAST_WRITER

} // namespace

// The portable writer: the FloatGrid our files hold, written by io::Archive exactly as io::File writes it (the same
// grid, class, transform and metadata as writeVdbBricks, OpenVDB adding its statistics itself), then the UUID
// derived from the content. Memory: unlike writeVdbBricks it builds the tree, held for as long as the write lasts
// on top of the bricks: ~2.1 KiB a leaf (its 2 KiB value buffer, against 72 bytes a brick), 33 KiB a 128^3 node,
// 264 KiB a 4096^3 node. That is ~1.9 GiB for the Stanford bunny at 4096^3 (0.9 M leaves), where writeVdbBricks
// needs nothing beyond the bricks. Time: io::Archive compresses and writes the leaves one after another, and the
// tree is inserted serially; ~10x the fast writer's time (torus knot at 1024^3, 2 cores: ~1.2 s against ~0.12 s).
void writeVdbTree(const std::string& path, const GridSpec& spec, std::span<const Brick> bricks, const Metadata& meta,
                  const VoxelAttributes& attrs)
{
    initOpenVdb();
    const BrickSum sum = tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, bricks.size(), 4096), BrickSum{},
        [&](const tbb::blocked_range<size_t>& r, BrickSum acc) {
            for (size_t i = r.begin(); i < r.end(); ++i)
                acc.add(bricks[i]);
            return acc;
        },
        [](BrickSum x, const BrickSum& y) {
            x.merge(y);
            return x;
        });
    const ContentHash hash = contentHash(sum, bricks.size(), spec, meta, attrs);

    writeGridsAtomically(path, hash, [&] {
        openvdb::GridCPtrVec grids = attributeGrids(spec, bricks, attrs);
        grids.insert(grids.begin(), gridOf(spec, bricks, meta));
        return grids;
    });
}

#if VOXELIZE_VDB_FAST_WRITER
// Writes `bricks` (reordered here) as the file io::Archive would write for the equivalent FloatGrid: the
// same header, descriptor, compression flags, metadata (with the statistics OpenVDB adds), transform,
// topology and leaf buffers, each part serialized by OpenVDB's own routines (MetaMap, Transform,
// GridDescriptor, DelayedLoadMetadata, NodeMask::save, io::writeCompressedValues); the result is byte for
// byte what io::File writes for the tree (tests check it), UUID aside. What differs is that no tree is built:
// the topology comes from the sorted bricks and the leaves are compressed in parallel, so memory stays at the
// bricks' 72 bytes each instead of a FloatGrid's ~2.1 KiB a leaf.
// It mirrors io::Archive::writeGrid of OpenVDB 10 (delayed-load metadata, statistics); io/CMakeLists.txt enables
// it only for the versions where io_tests' byte comparison passed, and this is the backstop for a build that
// bypasses that check.
static_assert(OPENVDB_LIBRARY_MAJOR_VERSION_NUMBER == 10,
              "writeVdbBricks mirrors OpenVDB 10's io::Archive: configure with -DVOXELIZE_VDB_FAST_WRITER=OFF");
//
// Attribute grids, where there are any, follow the density grid as io::Archive::write would write them, from the
// same sorted bricks; their leaves' values differ from leaf to leaf, so each leaf is encoded on its own (in
// parallel), where the density's leaves share the bytes of their count.
void writeVdbBricks(const std::string& path, const GridSpec& spec, std::vector<Brick>& bricks, const Metadata& meta,
                    const VoxelAttributes& attrs)
{
    initOpenVdb();
    // The attribute values follow the canonical order, which the sort gives up: where each sorted brick's values
    // start, from a copy of the canonical bricks (72 bytes a brick) dropped once known.
    std::vector<Brick> canonical = attrs.empty() ? std::vector<Brick>() : bricks;
    const TreeOrder order = sortIntoTreeOrder(bricks);
    const TilePlan plan = tilePlan(bricks, meta);
    std::vector<uint64_t> first;
    if (!attrs.empty())
        first = canonicalFirsts(canonical, bricks);
    canonical = std::vector<Brick>();

    StreamArchive archive; // default compression: Blosc where built in, else zlib, with active-mask compression
    // A fog volume is never zip-compressed (io::Archive::setGridCompression).
    const uint32_t compression = archive.compression() & ~uint32_t(openvdb::io::COMPRESS_ZIP);
    const float background = 0.0f;
    const bool sizes = recordsCompressedSizes(compression);
    const std::vector<LeafCode> codes = leafCodes(bricks, compression, sizes, background);
    const LeafStats stats = leafStats(bricks);
    const ContentHash hash = contentHash(stats.sum, bricks.size(), spec, meta, attrs);

    const auto gridCount = int32_t(1 + std::popcount(attrs.mask));
    const auto hashed = [&] { return hash; };
    writeRecordsAtomically(path, hashed, archive, gridCount, compression, background, [&](std::ostream& os) {
        const openvdb::FloatGrid::Ptr grid = gridShell(spec, meta);
        writeGridRecord<openvdb::FloatTree>(os, *grid, bricks, order, plan, stats, compression, background,
                                            ConstantTiles<float>{background, 1.0f, {}},
                                            [&](size_t i) -> const LeafCode& { return codes[bricks[i].count()]; });
        for (const auto& [bit, name] : kAttributeNames)
            if (attrs.mask & bit)
                writeAttributeRecord(os, spec, bricks, order, stats, first, attrs, bit, archive.compression());
    });
}
#endif // VOXELIZE_VDB_FAST_WRITER

void checkVdbInput(const std::string& path, const VoxelSet& set, const VoxelAttributes& attrs, const Metadata& meta)
{
    checkMetadataKeys(path, meta, reservedVdbKeys());
    // OpenVDB could store it, but the file would not read back as the same set (the reader checks grid_dims).
    checkInsideGrid(path, set);
    checkAttributes(path, set, attrs);
}

void writeVdb(const std::string& path, const VoxelSet& set, const VoxelAttributes& attrs, const Metadata& meta)
{
    checkVdbInput(path, set, attrs, meta);
#if VOXELIZE_VDB_FAST_WRITER
    std::vector<Brick> bricks = set.bricks();
    writeVdbBricks(path, set.grid(), bricks, meta, attrs);
#else
    writeVdbTree(path, set.grid(), set.bricks(), meta, attrs);
#endif
}

void writeVdb(const std::string& path, VoxelSet&& set, const VoxelAttributes& attrs, const Metadata& meta)
{
    checkVdbInput(path, set, attrs, meta);
    // The fast writer reorders the bricks in place; success or not, the set is left empty, never half sorted.
    struct Empty
    {
        VoxelSet& set;
        ~Empty()
        {
            set.mutableBricks().clear();
            set.mutableBricks().shrink_to_fit();
        }
    } empty{set};
#if VOXELIZE_VDB_FAST_WRITER
    writeVdbBricks(path, set.grid(), set.mutableBricks(), meta, attrs);
#else
    writeVdbTree(path, set.grid(), set.bricks(), meta, attrs);
#endif
}

void writeVdbPortable(const std::string& path, const VoxelSet& set, const VoxelAttributes& attrs, const Metadata& meta)
{
    checkVdbInput(path, set, attrs, meta);
    writeVdbTree(path, set.grid(), set.bricks(), meta, attrs);
}

void writeVdbPortable(const std::string& path, const VoxelSet& set, const Metadata& meta)
{
    writeVdbPortable(path, set, VoxelAttributes(), meta);
}

namespace
{
// The level set's tree: one leaf a band brick (values and active mask as they are), then the internal nodes' and
// the root's inactive tiles signed by openvdb::tools::signedFloodFill from the leaves' boundary values (minLevel 1:
// the leaves keep the inside rule's signs, which the flood fill would only repeat where the band is closed).
openvdb::FloatGrid::Ptr levelSetOf(const DistanceField& f, const Metadata& meta)
{
    auto grid = gridShell(f.grid, meta, kLevelSetName, openvdb::GRID_LEVEL_SET, f.background);
    std::vector<std::unique_ptr<FloatLeaf>> leaves(f.bricks.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, f.bricks.size(), 256), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i)
        {
            const DistanceBrick& b = f.bricks[i];
            auto leaf = std::make_unique<FloatLeaf>(
                openvdb::Coord(b.coord[0] * kBrickDim, b.coord[1] * kBrickDim, b.coord[2] * kBrickDim), f.background);
            // The brick is in the leaf's layout (brickBit order, 64-bit mask words): expanded in place.
            static_assert(kBrickVoxels == FloatLeaf::SIZE);
            f.expand(b, leaf->buffer().data());
            FloatLeaf::NodeMaskType mask;
            for (openvdb::Index w = 0; w < FloatLeaf::NodeMaskType::WORD_COUNT; ++w)
                mask.getWord<uint64_t>(w) = b.active[w];
            leaf->setValueMask(mask);
            leaves[i] = std::move(leaf);
        }
    });
    for (auto& leaf : leaves)
        grid->tree().addLeaf(leaf.release());
    openvdb::tools::signedFloodFill(grid->tree(), /*threaded=*/true, /*grainSize=*/1, /*minLevel=*/1);
    return grid;
}

ContentHash levelSetHash(const DistanceField& f, const Metadata& meta)
{
    ContentHash hash;
    hash.add(std::string_view(OPENVDB_LIBRARY_VERSION_STRING));
    hash.add(std::string_view(kLevelSetName));
    hash.add(gridOriginText(f.grid) + "|" + gridVoxelSizeText(f.grid) + "|" + gridDimsText(f.grid));
    for (const auto& [key, value] : meta.entries)
    {
        hash.add(key);
        hash.add(value);
    }
    // A sum of the bricks' hashes (wrapping): the same in any order, so summed in parallel.
    const uint64_t sum = tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, f.bricks.size(), 256), uint64_t(0),
        [&](const tbb::blocked_range<size_t>& r, uint64_t acc)
        {
            // A brick's hash is a chain of 523 dependent mixes (latency bound): kLanes bricks' chains side by side
            // keep the multiplier busy (2.5-2.9x faster on this machine), the same sums.
            // Each brick's leaf values expanded first (the last brick's repeated in the lanes past the range's end).
            constexpr size_t kLanes = 4;
            float values[kLanes][FloatLeaf::SIZE];
            for (size_t i = r.begin(); i < r.end(); i += kLanes)
            {
                const size_t n = std::min(kLanes, r.end() - i);
                uint64_t h[kLanes] = {};
                for (size_t k = 0; k < kLanes; ++k)
                {
                    const DistanceBrick& b = f.bricks[i + std::min(k, n - 1)];
                    f.expand(b, values[k]);
                    h[k] = mix64((uint64_t(uint32_t(b.coord[0])) << 32) ^ uint32_t(b.coord[1]));
                    h[k] = mix64(h[k] ^ uint32_t(b.coord[2]));
                    for (uint64_t w : b.active)
                        h[k] = mix64(h[k] ^ w);
                }
                for (size_t v = 0; v < FloatLeaf::SIZE; ++v)
                    for (size_t k = 0; k < kLanes; ++k)
                        h[k] = mix64(h[k] ^ std::bit_cast<uint32_t>(values[k][v]));
                for (size_t k = 0; k < n; ++k)
                    acc += h[k];
            }
            return acc;
        },
        [](uint64_t a, uint64_t b) { return a + b; });
    hash.add(sum);
    hash.add(uint64_t(f.bricks.size()));
    return hash;
}

#if VOXELIZE_VDB_FAST_WRITER
// SignedFloodFillOp::operator()(NodeT&) of OpenVDB 10 (tools/SignedFloodFill.h) on an internal node with children:
// the inside flag carried along the x, y and z scanlines, started by the first child's first value and then set by
// each child's last value where the scan meets the child (at (x, 0, 0), at (x, y, 0), along z), each tile set to
// `inside` or `outside` by it. `ends(j)`: the first and last values of the node's j-th child in offset order. Writes
// the tiles' values into `values` where given; returns the node's first and last values after the fill
// (InternalNode::getFirstValue, getLastValue).
template <typename Node, typename Ends>
std::array<float, 2> floodFillNode(const typename Node::NodeMaskType& childMask, float inside, float outside,
                                   Ends&& ends, std::vector<float>* values)
{
    constexpr openvdb::Index kDim = 1 << Node::LOG2DIM;
    constexpr openvdb::Index kLast = Node::NUM_VALUES - 1;
    std::array<float, 2> result{};
    size_t child = 0; // the next child's ordinal: every offset before the scan's position has been visited
    bool xInside = ends(0)[0] < 0;
    for (openvdb::Index x = 0; x != kDim; ++x)
    {
        const openvdb::Index x00 = x << (2 * Node::LOG2DIM);
        if (childMask.isOn(x00))
            xInside = ends(child)[1] < 0;
        bool yInside = xInside;
        for (openvdb::Index y = 0; y != kDim; ++y)
        {
            const openvdb::Index xy0 = x00 + (y << Node::LOG2DIM);
            if (childMask.isOn(xy0))
                yInside = ends(child)[1] < 0;
            bool zInside = yInside;
            for (openvdb::Index xyz = xy0; xyz != xy0 + kDim; ++xyz)
            {
                if (childMask.isOn(xyz))
                {
                    const std::array<float, 2> e = ends(child++);
                    zInside = e[1] < 0;
                    if (xyz == 0)
                        result[0] = e[0];
                    if (xyz == kLast)
                        result[1] = e[1];
                    continue;
                }
                const float v = zInside ? inside : outside;
                if (values)
                    (*values)[xyz] = v;
                if (xyz == 0)
                    result[0] = v;
                if (xyz == kLast)
                    result[1] = v;
            }
        }
    }
    return result;
}

// The level set's tiles as signedFloodFill(tree, threaded, grain 1, minLevel 1) leaves them (levelSetOf): each
// internal node's tiles flood filled from its children (floodFillNode; nodes here always have children), bottom up,
// and between two root children of one z column, where the first's last value and the second's first value are both
// inside, inactive root tiles holding the inside value (SignedFloodFillOp::operator()(RootT&)).
struct LevelSetTiles
{
    float inside = 0, outside = 0;
    std::vector<RootTile<float>> rootTiles;
    std::span<const std::array<float, 2>> leafEnds; // per sorted brick: value[0] and value[511]
    std::vector<size_t> midStarts;                  // the first sorted brick of each 128^3 node
    std::vector<std::array<float, 2>> midEnds;      // each 128^3 node's first and last values after the fill

    template <typename Node>
    void fill(size_t begin, size_t, const typename Node::NodeMaskType& childMask, const typename Node::NodeMaskType&,
              std::vector<float>& values) const
    {
        if constexpr (Node::LEVEL == 1)
            floodFillNode<Node>(childMask, inside, outside, [&](size_t j) { return leafEnds[begin + j]; }, &values);
        else
            floodFillNode<Node>(childMask, inside, outside, [&, m = midOf(begin)](size_t j) { return midEnds[m + j]; },
                                &values);
    }
    size_t midOf(size_t brick) const
    {
        return size_t(std::lower_bound(midStarts.begin(), midStarts.end(), brick) - midStarts.begin());
    }
};

// The flood fill's values for the sorted bricks (`ends`: each one's first and last value), `background` the level
// set's (positive).
LevelSetTiles levelSetTiles(const std::vector<Brick>& bricks, const TreeOrder& order,
                            std::span<const std::array<float, 2>> ends, float background)
{
    LevelSetTiles t;
    t.outside = std::abs(background);
    t.inside = -t.outside;
    t.leafEnds = ends;
    const std::vector<uint64_t>& keys = order.keys;
    for (size_t i = 0; i < keys.size(); ++i)
        if (i == 0 || (keys[i] >> kMidShift) != (keys[i - 1] >> kMidShift))
            t.midStarts.push_back(i);
    t.midStarts.push_back(keys.size());
    t.midEnds.resize(t.midStarts.size() - 1);
    tbb::parallel_for(size_t(0), t.midEnds.size(), [&](size_t m) {
        Internal4::NodeMaskType mask;
        for (size_t i = t.midStarts[m]; i < t.midStarts[m + 1]; ++i)
            mask.setOn(openvdb::Index(keys[i] & 0xfff));
        t.midEnds[m] = floodFillNode<Internal4>(mask, t.inside, t.outside,
                                                [&](size_t j) { return ends[t.midStarts[m] + j]; }, nullptr);
    });
    // The root children in origin order with their first and last values, then the tiles between z neighbours.
    std::vector<std::pair<openvdb::Coord, std::array<float, 2>>> roots;
    for (size_t m = 0; m + 1 < t.midStarts.size();)
    {
        const uint64_t root = keys[t.midStarts[m]] >> kRootShift;
        const size_t m0 = m;
        Internal5::NodeMaskType mask;
        for (; m + 1 < t.midStarts.size() && (keys[t.midStarts[m]] >> kRootShift) == root; ++m)
            mask.setOn(openvdb::Index((keys[t.midStarts[m]] >> kMidShift) & 0x7fff));
        const Vec3i& c = bricks[t.midStarts[m0]].coord;
        roots.emplace_back(openvdb::Coord(c[0] >> 9 << 12, c[1] >> 9 << 12, c[2] >> 9 << 12),
                           floodFillNode<Internal5>(mask, t.inside, t.outside,
                                                    [&](size_t j) { return t.midEnds[m0 + j]; }, nullptr));
    }
    constexpr int kDim = int(Internal5::DIM);
    for (size_t r = 1; r < roots.size(); ++r)
    {
        const auto& [a, aEnds] = roots[r - 1];
        const auto& [b, bEnds] = roots[r];
        if (a[0] != b[0] || a[1] != b[1] || b[2] - a[2] == kDim || !(aEnds[1] < 0) || !(bEnds[0] < 0))
            continue;
        for (int z = a[2] + kDim; z != b[2]; z += kDim)
            t.rootTiles.push_back({openvdb::Coord(a[0], a[1], z), t.inside, false});
    }
    return t;
}

// The file writeVdbLevelSetTree writes (levelSetOf through io::Archive), byte for byte, without the tree: the bricks'
// masks sorted into tree order as writeVdbBricks sorts the density's, each leaf's values encoded in parallel by
// OpenVDB's routines from its DistanceBrick expanded to the leaf's buffer, the tiles from LevelSetTiles.
// Memory: the leaves' compressed bytes and 72 bytes a brick, against a FloatLeaf's ~2.1 KiB.
void writeVdbLevelSetBricks(const std::string& path, const DistanceField& f, const Metadata& meta)
{
    std::vector<Brick> bricks(f.bricks.size());
    tbb::parallel_for(size_t(0), bricks.size(), [&](size_t i) {
        bricks[i].coord = f.bricks[i].coord;
        std::copy(std::begin(f.bricks[i].active), std::end(f.bricks[i].active), bricks[i].bits);
    });
    std::vector<size_t> source;
    const TreeOrder order = sortIntoTreeOrder(bricks, &source);
    TilePlan plan; // every brick a leaf
    plan.leaves = bricks.size();

    StreamArchive archive;
    // A level set is never zip-compressed (io::Archive::setGridCompression).
    const uint32_t compression = archive.compression() & ~uint32_t(openvdb::io::COMPRESS_ZIP);
    // signedFloodFill makes the background |background|, where the tree has a node (the root's fill does).
    const float background = bricks.empty() ? f.background : std::abs(f.background);
    const bool sizes = recordsCompressedSizes(compression);
    std::vector<LeafCode> codes(bricks.size());
    std::vector<std::array<float, 2>> ends(bricks.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, bricks.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
        float values[FloatLeaf::SIZE];
        std::ostringstream blob;
        for (size_t i = r.begin(); i < r.end(); ++i)
        {
            const DistanceBrick& b = f.bricks[source[i]];
            f.expand(b, values);
            ends[i] = {values[0], values[FloatLeaf::SIZE - 1]};
            FloatLeaf::NodeMaskType mask;
            for (openvdb::Index w = 0; w < FloatLeaf::NodeMaskType::WORD_COUNT; ++w)
                mask.getWord<uint64_t>(w) = b.active[w];
            encodeLeaf(values, mask, compression, sizes, background, blob, codes[i]);
        }
    });
    const LevelSetTiles tiles = levelSetTiles(bricks, order, ends, background);
    const LeafStats stats = leafStats(bricks);

    // The UUID's hash reads every value again, a chain of dependent multiplies a brick (~2 us): on a TBB worker while
    // this thread writes the file, which is serial.
    ContentHash hash;
    tbb::task_group hashing;
    hashing.run([&] { hash = levelSetHash(f, meta); });
    const auto hashed = [&] {
        hashing.wait();
        return hash;
    };
    writeRecordsAtomically(path, hashed, archive, 1, compression, background, [&](std::ostream& os) {
        const openvdb::FloatGrid::Ptr grid = gridShell(f.grid, meta, kLevelSetName, openvdb::GRID_LEVEL_SET,
                                                       background);
        writeGridRecord<openvdb::FloatTree>(os, *grid, bricks, order, plan, stats, compression, background, tiles,
                                            [&](size_t i) -> const LeafCode& { return codes[i]; });
    });
}
#endif // VOXELIZE_VDB_FAST_WRITER
} // namespace

void writeVdbLevelSet(const std::string& path, const DistanceField& field, const Metadata& meta)
{
#if VOXELIZE_VDB_FAST_WRITER
    checkMetadataKeys(path, meta, reservedVdbKeys());
    initOpenVdb();
    writeVdbLevelSetBricks(path, field, meta);
#else
    writeVdbLevelSetPortable(path, field, meta);
#endif
}

void writeVdbLevelSetPortable(const std::string& path, const DistanceField& field, const Metadata& meta)
{
    checkMetadataKeys(path, meta, reservedVdbKeys());
    initOpenVdb();
    writeGridsAtomically(path, levelSetHash(field, meta),
                         [&] { return openvdb::GridCPtrVec{levelSetOf(field, meta)}; });
}

bool vdbFastWriterEnabled()
{
    return VOXELIZE_VDB_FAST_WRITER != 0;
}

// ---- Reading ----
//
// readVdb parses the file itself; OpenVDB's io::Stream and io::File are not used for reading, because they trust
// the file (issue 13, tests/fuzz/README.md): MetaMap::readMeta, GridDescriptor::read and Transform::read size a
// string from a 32-bit length before reading it (GBs from a 175-byte file), io::bloscFromStream and
// io::unzipFromStream allocate a block's stated size first (64 GiB+), RootNode::readTopology reads a tile's flag
// byte straight into a bool, and a read that throws part way leaks the node being filled.
//
// Of the two ways out, a strict walk of the whole file before OpenVDB reads it (a) or a bounded reader of our own
// for the subset we read (b), this is (b). A walk in front of OpenVDB has to take every byte exactly as OpenVDB's
// reader will (code that lives in the library, not its headers, and changes between versions: 13.0 dropped the
// old formats' paths), and wherever the two disagree the hole is open again; with one parser, what is checked is
// what is read. It also never builds the tree, whose nodes are where the leaks were: the voxel set needs only the
// value masks (a leaf costs its 72-byte brick instead of a FloatTree's ~2.1 KiB), and the file is parsed once.
// OpenVDB still does two things, on bytes already bounded: Transform::read, over exactly the bytes of a linear
// map, and the blosc / zlib decompression of each node's values, into a buffer of the size the node needs, which
// checks the values as OpenVDB's own reader would although the set needs only the masks.
//
// What is read: file format versions 222 (per-grid compression) to 224 (OpenVDB 10's), little-endian (OpenVDB
// writes the host's byte order, little-endian on every platform it builds for now); of the grids, the FloatGrid (type
// Tree_float_5_4_3, values stored as float or half) named "density", else the first FloatGrid. Other grids are skipped
// through their descriptor's offsets; a file without offsets (io::Stream's) can only skip instances. Everything else is
// refused as malformed, with what and where: an unknown grid type, tree configuration, value or map type, compression
// flag or code, a tile flag other than 0/1, a length past the end, nodes out of order or overlapping, offsets that
// disagree with the content, trailing bytes. Each read checks the bytes left first, lengths are views into the file,
// counts only drive loops that consume the file, and active tiles, the one thing in a .vdb that is worth more voxels
// than bytes, are expanded only up to kTileVoxelsPerByte a byte of the file.

namespace
{

static_assert(std::endian::native == std::endian::little, "the .vdb reader takes OpenVDB's fields as they are");
static_assert(openvdb::FloatTree::RootNodeType::ChildNodeType::LOG2DIM == 5 &&
                  openvdb::FloatTree::RootNodeType::ChildNodeType::ChildNodeType::LOG2DIM == 4 &&
                  FloatLeaf::LOG2DIM == 3,
              "the .vdb reader reads OpenVDB's FloatTree, a 5-4-3 tree");

constexpr std::string_view kHalfFloatSuffix = "_HalfFloat"; // GridDescriptor: the values are stored as halves
constexpr char kUniqueNameSeparator = '\x1e';               // GridDescriptor: "name\x1e1" for a second "name"
constexpr int kRootChildLog2 = 12;                          // a root child spans 4096 voxels a side
constexpr size_t kBloscHeaderBytes = 16;                    // c-blosc 1.x BLOSC_MAX_OVERHEAD
// An attribute grid's values kept (32-bit words), and the attribute values given to the set's voxels, at most this
// many a byte of the file and 2^24 in any file. voxelize's own files store well under one voxel's attributes a byte
// (every grid has a leaf per brick), so this leaves them room while a file of tiles cannot make a colour for each of
// the 256 voxels a byte its density may expand to.
constexpr uint64_t kAttributeWordsPerByte = 16;
constexpr uint64_t kAttributeWordsFloor = uint64_t(1) << 24;

using Coord3 = std::array<int32_t, 3>;

const std::string& floatGridType()
{
    static const std::string type = openvdb::FloatGrid::gridType(); // "Tree_float_5_4_3"
    return type;
}

// A name from the file, fit for a message: quoted, printable ASCII only, at most 64 characters.
std::string shownName(std::string_view s)
{
    std::string out = "'";
    for (size_t i = 0; i < s.size() && i < 64; ++i)
        out += s[i] >= 0x20 && s[i] < 0x7f ? s[i] : '?';
    return out + (s.size() > 64 ? "...'" : "'");
}

// A cursor over the file's bytes. Every read checks the bytes left first, so no length or count from the file
// can make it read past the end or allocate: strings come back as views into the file.
class VdbCursor
{
public:
    VdbCursor(const std::string& path, std::string_view bytes) : mPath(path), mBytes(bytes) {}

    const std::string& path() const { return mPath; }
    std::string_view bytes() const { return mBytes; }
    size_t pos() const { return mPos; }
    size_t left() const { return mBytes.size() - mPos; }
    void seek(size_t pos) { mPos = std::min(pos, mBytes.size()); }

    [[noreturn]] void fail(const std::string& why) const
    {
        throw InputError(mPath + ": malformed .vdb file at byte " + std::to_string(mPos) + ": " + why);
    }
    std::string_view take(uint64_t n, std::string_view what)
    {
        if (n > left())
            throw InputError(mPath + ": truncated or malformed .vdb file: " + std::string(what) + " at byte " +
                             std::to_string(mPos) + " needs " + std::to_string(n) + " bytes, " +
                             std::to_string(left()) + " are left");
        const std::string_view s = mBytes.substr(mPos, size_t(n));
        mPos += size_t(n);
        return s;
    }
    template <typename T> T get(std::string_view what)
    {
        static_assert(std::is_trivially_copyable_v<T>);
        T v;
        std::memcpy(&v, take(sizeof(T), what).data(), sizeof(T));
        return v;
    }
    // openvdb::writeString's layout, and Metadata::write's: a uint32 byte count, then the bytes.
    std::string_view string(std::string_view what) { return take(get<uint32_t>(what), what); }

private:
    const std::string& mPath;
    std::string_view mBytes;
    size_t mPos = 0;
};

struct VdbHeader
{
    uint32_t fileVersion = 0;
    bool gridOffsets = false; // io::File writes them; io::Stream does not
};

// Archive::writeHeader: int64 magic, uint32 file format version, uint32 x2 library version, char "has grid
// offsets", 36-character UUID (from version 222 on, no file-wide compression flag).
VdbHeader readVdbHeader(VdbCursor& in)
{
    if (in.get<int64_t>("the magic number") != openvdb::OPENVDB_MAGIC)
        in.fail("not an OpenVDB file (no magic number)");
    VdbHeader h;
    h.fileVersion = in.get<uint32_t>("the file format version");
    if (h.fileVersion < openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION ||
        h.fileVersion > openvdb::OPENVDB_FILE_VERSION)
        in.fail("file format version " + std::to_string(h.fileVersion) + "; this reader knows versions " +
                std::to_string(openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION) + " to " +
                std::to_string(openvdb::OPENVDB_FILE_VERSION));
    in.take(8, "the library version");
    const auto offsets = in.get<uint8_t>("the grid offsets flag");
    if (offsets > 1)
        in.fail("the grid offsets flag is " + std::to_string(offsets) + ", not 0 or 1");
    h.gridOffsets = offsets == 1;
    in.take(kUuidLength, "the UUID");
    return h;
}

using StringEntries = std::vector<std::pair<std::string_view, std::string_view>>;

// MetaMap::writeMeta: uint32 count, then each entry's name, type name and value (a byte count, then the bytes).
// Returns the entries of type "string" (StringMetadata); the others are skipped by their byte count. A name
// twice is refused (OpenVDB would keep the last).
StringEntries readMetaMap(VdbCursor& in, std::string_view what)
{
    const auto count = in.get<uint32_t>("a metadata count");
    std::vector<std::string_view> names;
    StringEntries strings;
    for (uint32_t i = 0; i < count; ++i) // each entry takes 12 bytes or more: a false count runs out of file
    {
        const std::string_view name = in.string("a metadata name");
        const std::string_view type = in.string("a metadata type name");
        const std::string_view value = in.string("a metadata value");
        names.push_back(name);
        if (type == openvdb::StringMetadata::staticTypeName())
            strings.emplace_back(name, value);
    }
    std::sort(names.begin(), names.end());
    if (const auto twice = std::adjacent_find(names.begin(), names.end()); twice != names.end())
        in.fail("the " + std::string(what) + " name " + shownName(*twice) + " appears twice");
    return strings;
}

struct VdbDescriptor
{
    std::string_view uniqueName, type, parent;
    bool half = false;
    int64_t gridPos = 0, blockPos = 0, endPos = 0;

    std::string_view name() const { return uniqueName.substr(0, uniqueName.find(kUniqueNameSeparator)); }
    std::string what() const { return "grid " + shownName(name()) + " (" + shownName(type) + ")"; }
};

// GridDescriptor::writeHeader and writeStreamPos: unique name, type (with kHalfFloatSuffix where the values are
// halves), instance parent name, then the grid's start, buffers and end offsets (zeros without grid offsets).
// With offsets, they must describe the grid that follows: it starts here, its buffers and end lie within the file.
VdbDescriptor readDescriptor(VdbCursor& in, const VdbHeader& h)
{
    VdbDescriptor d;
    d.uniqueName = in.string("a grid name");
    d.type = in.string("a grid type");
    if (d.type.ends_with(kHalfFloatSuffix))
    {
        d.half = true;
        d.type.remove_suffix(kHalfFloatSuffix.size());
    }
    d.parent = in.string("a grid's instance parent name");
    d.gridPos = in.get<int64_t>("a grid's start offset");
    d.blockPos = in.get<int64_t>("a grid's buffers offset");
    d.endPos = in.get<int64_t>("a grid's end offset");
    const auto here = int64_t(in.pos());
    const auto size = int64_t(in.bytes().size());
    // An instance has no buffers (Archive::writeGridInstance leaves their offset at 0).
    const bool blockFits = d.parent.empty() ? d.blockPos >= here && d.blockPos <= d.endPos : d.blockPos == 0;
    if (h.gridOffsets && (d.gridPos != here || d.endPos < here || d.endPos > size || !blockFits))
        in.fail(d.what() + ": its offsets (start " + std::to_string(d.gridPos) + ", buffers " +
                std::to_string(d.blockPos) + ", end " + std::to_string(d.endPos) + ") do not fit a file of " +
                std::to_string(size) + " bytes with the grid starting here");
    return d;
}

// Grid::writeTransform: the map's type name, then its fields (math/Maps.h), all doubles. Only the linear maps,
// of fixed size, are accepted; OpenVDB's Transform::read then reads exactly those bytes.
openvdb::math::Transform::Ptr readTransform(VdbCursor& in, uint32_t fileVersion, const VdbDescriptor& d)
{
    struct MapLayout
    {
        std::string_view type;
        size_t bytes;
    };
    static constexpr MapLayout kMaps[] = {
        {"AffineMap", 16 * 8}, // a Mat4d
        {"UnitaryMap", 16 * 8},
        {"ScaleMap", 5 * 24}, // scale, voxel size and three inverses, Vec3ds
        {"UniformScaleMap", 5 * 24},
        {"TranslationMap", 24},
        {"ScaleTranslateMap", 6 * 24}, // the translation, then a ScaleMap's fields
        {"UniformScaleTranslateMap", 6 * 24},
    };
    const size_t start = in.pos();
    const std::string_view type = in.string("the transform's map type");
    const auto map =
        std::find_if(std::begin(kMaps), std::end(kMaps), [&](const MapLayout& m) { return m.type == type; });
    if (map == std::end(kMaps))
        throw InputError(in.path() + ": " + d.what() + " has a " + shownName(type) +
                         " transform; only linear ones, with axis-aligned cubic voxels, are supported");
    in.take(map->bytes, "the transform");
    MemoryBuffer buffer(in.bytes().data() + start, in.pos() - start);
    std::istream is(&buffer);
    is.exceptions(std::ios_base::failbit | std::ios_base::badbit);
    openvdb::io::setVersion(
        is, openvdb::VersionId(openvdb::OPENVDB_LIBRARY_MAJOR_VERSION, openvdb::OPENVDB_LIBRARY_MINOR_VERSION),
        fileVersion);
    auto transform = std::make_shared<openvdb::math::Transform>();
    transform->read(is);
    return transform;
}

// The value types of the grids read: the density's float, the colour's and normal's Vec3s, the material's int32.
struct ValueType
{
    uint32_t components; // 32-bit words a value
    bool real;           // stored as halves in a grid of halves (io::RealToHalf), else as they are
};
constexpr ValueType kFloatValue{1, true};
constexpr ValueType kVec3sValue{3, true};
constexpr ValueType kInt32Value{1, false};

// A node's values as NodeValues::read found them: all of the node's slots, or only its active ones in slot order;
// each value `components` words, halves widened to floats.
struct NodeData
{
    const uint32_t* words = nullptr;
    bool activeOnly = false;
};

// A node's values, as io::writeCompressedValues writes them (io/Compression.h): a code byte saying what follows,
// up to two inactive values (full floats, also in a grid of halves) and a selection mask, then the values: all
// of them, or with COMPRESS_ACTIVE_MASK and any code but NO_MASK_AND_ALL_VALS only the active ones; as floats or
// halves, in a blosc or zip block (readData) or stored as they are.
class NodeValues
{
public:
    // `keep`: the values are decoded and returned (attribute grids), else only checked (the density: the set needs
    // only the masks).
    NodeValues(VdbCursor& in, uint32_t compression, bool half, ValueType type, bool keep)
        : mIn(in), mBuffer(in.bytes().data(), in.bytes().size()), mStream(&mBuffer), mCompression(compression),
          mHalf(half && type.real), mType(type), mKeep(keep)
    {
        mStream.exceptions(std::ios_base::failbit | std::ios_base::badbit);
    }

    // `slots`: the node's value count (512 for a leaf); `valueMask`: its slots / 64 value mask words. With `keep`,
    // returns the values, valid until the next read.
    NodeData read(const uint64_t* valueMask, uint32_t slots)
    {
        using namespace openvdb::io;
        const size_t valueBytes = 4 * mType.components; // sizeof(ValueT): inactive values are never halves
        const auto code = mIn.get<int8_t>("a node's value compression code");
        if (code < NO_MASK_OR_INACTIVE_VALS || code > NO_MASK_AND_ALL_VALS)
            mIn.fail("value compression code " + std::to_string(code) + ", not 0 to 6");
        if (code == NO_MASK_AND_ONE_INACTIVE_VAL || code == MASK_AND_ONE_INACTIVE_VAL)
            mIn.take(valueBytes, "an inactive value");
        else if (code == MASK_AND_TWO_INACTIVE_VALS)
            mIn.take(2 * valueBytes, "two inactive values");
        if (code == MASK_AND_NO_INACTIVE_VALS || code == MASK_AND_ONE_INACTIVE_VAL ||
            code == MASK_AND_TWO_INACTIVE_VALS)
            mIn.take(slots / 8, "a selection mask");
        uint64_t count = slots;
        NodeData data;
        if ((mCompression & COMPRESS_ACTIVE_MASK) && code != NO_MASK_AND_ALL_VALS)
        {
            data.activeOnly = true;
            count = 0;
            for (uint32_t w = 0; w < slots / 64; ++w)
                count += uint64_t(std::popcount(valueMask[w]));
        }
        if (mHalf && count == 0)
            return data; // HalfReader::read returns before reading anything
        const size_t bytes = size_t(count) * mType.components * (mHalf ? 2 : 4);
        std::string_view stored;
        if (mCompression & (COMPRESS_BLOSC | COMPRESS_ZIP))
            stored = block(bytes);
        else
            stored = mIn.take(bytes, "a node's values");
        if (mKeep)
            data.words = widen(stored, size_t(count) * mType.components);
        return data;
    }

private:
    // readData's block (io::bloscFromStream, io::unzipFromStream): an int64 size, then that many compressed bytes,
    // or for a size <= 0 its magnitude of bytes as they are. OpenVDB allocates the size before reading; here it is
    // bounded first, by what `valueBytes` can compress to and by the bytes left. blosc_decompress trusts the sizes
    // in the block's own header over the buffer it is given, so the header must agree with both.
    // Returns the values' bytes (in the file or in mScratch).
    std::string_view block(size_t valueBytes)
    {
        const size_t start = mIn.pos();
        const auto stored = mIn.get<int64_t>("a compressed block's size");
        if (stored <= 0)
        {
            if (stored != -int64_t(valueBytes))
                mIn.fail("an uncompressed block's size is " + std::to_string(stored) + ", not -" +
                         std::to_string(valueBytes));
            return mIn.take(valueBytes, "a node's values");
        }
        const bool blosc = mCompression & openvdb::io::COMPRESS_BLOSC;
        // blosc adds at most its header; zlib's compressBound a thousandth and a few bytes (io::zipToStream keeps
        // only smaller output, but other versions need not).
        const uint64_t bound = blosc ? valueBytes + kBloscHeaderBytes : valueBytes + valueBytes / 1000 + 64;
        if (uint64_t(stored) > bound)
            mIn.fail("a compressed block of " + std::to_string(stored) + " bytes for " + std::to_string(valueBytes) +
                     " bytes of values");
        const std::string_view data = mIn.take(uint64_t(stored), "a compressed block");
        if (blosc)
            checkBloscHeader(data, valueBytes);
        mScratch.resize(valueBytes);
        try
        {
            mStream.clear();
            mStream.seekg(std::streamoff(start));
            if (blosc)
                openvdb::io::bloscFromStream(mStream, mScratch.data(), valueBytes);
            else
                openvdb::io::unzipFromStream(mStream, mScratch.data(), valueBytes);
        }
        catch (const openvdb::Exception& e)
        {
            mIn.fail(std::string("a block that does not decompress: ") + e.what());
        }
        return std::string_view(mScratch.data(), mScratch.size());
    }

    // The stored values as 32-bit words: copied, or halves widened to floats.
    const uint32_t* widen(std::string_view stored, size_t words)
    {
        mWords.resize(words);
        if (!mHalf)
        {
            if (words != 0) // an internal node with no tile values: both pointers may be null
                std::memcpy(mWords.data(), stored.data(), words * 4);
            return mWords.data();
        }
        for (size_t i = 0; i < words; ++i)
        {
            uint16_t bits;
            std::memcpy(&bits, stored.data() + 2 * i, 2);
            openvdb::math::half h;
            h.setBits(bits);
            mWords[i] = std::bit_cast<uint32_t>(float(h));
        }
        return mWords.data();
    }

    // c-blosc 1.x header: version, compressor version, flags, type size, then uint32 uncompressed size, block
    // size and compressed size.
    void checkBloscHeader(std::string_view data, size_t valueBytes)
    {
        uint32_t nbytes = 0, blocksize = 0, cbytes = 0;
        if (data.size() >= kBloscHeaderBytes)
        {
            std::memcpy(&nbytes, data.data() + 4, 4);
            std::memcpy(&blocksize, data.data() + 8, 4);
            std::memcpy(&cbytes, data.data() + 12, 4);
        }
        if (data.size() < kBloscHeaderBytes || data[3] == 0 || nbytes != valueBytes || cbytes != data.size() ||
            (nbytes != 0 && blocksize == 0))
            mIn.fail("a blosc block of " + std::to_string(data.size()) + " bytes for " + std::to_string(valueBytes) +
                     " bytes of values whose header says " + std::to_string(cbytes) + " for " + std::to_string(nbytes));
    }

    VdbCursor& mIn;
    MemoryBuffer mBuffer; // the whole file, for OpenVDB's decompression, positioned at each block in turn
    std::istream mStream;
    std::vector<char> mScratch;   // one node's values, decompressed
    std::vector<uint32_t> mWords; // the same as words, where they are kept
    uint32_t mCompression;
    bool mHalf;
    ValueType mType;
    bool mKeep;
};

struct VdbLeaf
{
    Coord3 origin;
    uint64_t bits[8];    // value mask: the same bit order as Brick::bits
    uint64_t values = 0; // attribute grids: where its active values start in VdbGrid::values, in bit order
};

struct VdbTile // an active tile: a cube of `dim` voxels a side, all active
{
    Coord3 origin;
    int32_t dim;
    uint64_t value = 0; // attribute grids: where its value is in VdbGrid::values
};

struct VdbGrid
{
    std::string name;
    ValueType type = kFloatValue;
    bool keep = false;            // the values are kept (attribute grids)
    std::vector<uint32_t> values; // type.components words a value: leaves' active values, tile values
    std::vector<uint32_t> background;
    StringEntries strings; // its string metadata, views into the file
    openvdb::math::Transform::Ptr transform;
    std::vector<VdbLeaf> leaves; // in topology order, which is also the buffers' order
    std::vector<VdbTile> tiles;
    uint64_t tileVoxels = 0;
};

// The tree: Tree::writeTopology (int32 buffer count, then RootNode::writeTopology: background, uint32 tile and
// child counts, the tiles as origin, value and active byte, then each child's origin and topology, depth first),
// then Tree::writeBuffers (each leaf's value mask again and its values, in the same order).
class TreeReader
{
public:
    TreeReader(VdbCursor& in, NodeValues& values, VdbGrid& grid)
        : mIn(in), mValues(values), mGrid(grid),
          mTileBudget(std::max(kTileVoxelsFloor, kTileVoxelsPerByte * uint64_t(in.bytes().size()))),
          mValueBudget(std::max(kAttributeWordsFloor, kAttributeWordsPerByte * uint64_t(in.bytes().size())))
    {
    }

    void topology()
    {
        const auto buffers = mIn.get<int32_t>("the tree's buffer count");
        if (buffers != 1)
            mIn.fail("a tree of " + std::to_string(buffers) + " buffers (OpenVDB writes 1)");
        const size_t valueBytes = 4 * mGrid.type.components;
        const std::string_view background = mIn.take(valueBytes, "the background value");
        if (mGrid.keep)
        {
            mGrid.background.resize(mGrid.type.components);
            std::memcpy(mGrid.background.data(), background.data(), valueBytes);
        }
        const auto tileCount = mIn.get<uint32_t>("the root's tile count");
        const auto childCount = mIn.get<uint32_t>("the root's child count");
        // A tile takes 17 bytes, a child far more: false counts run out of file, not of memory.
        std::vector<Coord3> tiles;
        for (uint32_t i = 0; i < tileCount; ++i)
        {
            const Coord3 origin = rootOrigin(tiles.empty() ? nullptr : &tiles.back(), "a root tile");
            const std::string_view value = mIn.take(valueBytes, "a root tile's value");
            const auto active = mIn.get<uint8_t>("a root tile's active flag");
            if (active > 1)
                mIn.fail("a root tile's active flag is " + std::to_string(active) + ", not 0 or 1");
            tiles.push_back(origin);
            if (active)
            {
                addTile(origin, kRootChildLog2);
                if (mGrid.keep)
                {
                    std::array<uint32_t, 3> words{};
                    std::memcpy(words.data(), value.data(), valueBytes);
                    keepValue(mGrid.tiles.back().value, words.data());
                }
            }
        }
        Coord3 previous{};
        for (uint32_t i = 0; i < childCount; ++i)
        {
            const Coord3 origin = rootOrigin(i == 0 ? nullptr : &previous, "a root child");
            if (std::binary_search(tiles.begin(), tiles.end(), origin))
                mIn.fail("a root child where there is a root tile");
            previous = origin;
            internal(origin, 5);
        }
    }

    void buffers()
    {
        for (VdbLeaf& leaf : mGrid.leaves)
        {
            if (std::memcmp(mIn.take(sizeof leaf.bits, "a leaf's value mask").data(), leaf.bits, sizeof leaf.bits))
                mIn.fail("a leaf's value mask differs from the one in the topology");
            const NodeData data = mValues.read(leaf.bits, FloatLeaf::SIZE);
            if (!mGrid.keep)
                continue;
            leaf.values = mGrid.values.size() / mGrid.type.components;
            uint32_t k = 0;
            for (int w = 0; w < 8; ++w)
                for (uint64_t bits = leaf.bits[w]; bits; bits &= bits - 1, ++k)
                {
                    uint64_t ignored;
                    keepValue(ignored, valueOf(data, k, uint32_t(w * 64 + std::countr_zero(bits))));
                }
        }
    }

private:
    // The value of the k-th active slot, slot `slot`, of a node's values.
    const uint32_t* valueOf(const NodeData& data, uint32_t k, uint32_t slot) const
    {
        return data.words + size_t(data.activeOnly ? k : slot) * mGrid.type.components;
    }

    // Appends a value to VdbGrid::values, its index to `at`; bounded by the attribute budget.
    void keepValue(uint64_t& at, const uint32_t* words)
    {
        at = mGrid.values.size() / mGrid.type.components;
        if (mGrid.values.size() >= mValueBudget)
            throw InputError(mIn.path() + ": grid " + shownName(mGrid.name) + " holds more than " +
                             std::to_string(mValueBudget) + " values, the most this reader keeps for a file of " +
                             std::to_string(mIn.bytes().size()) + " bytes");
        mGrid.values.insert(mGrid.values.end(), words, words + mGrid.type.components);
    }

    // A root tile's or child's origin: a multiple of 4096, after the previous one in the order RootNode writes
    // its table (a std::map by Coord: x, then y, then z).
    Coord3 rootOrigin(const Coord3* previous, const std::string& what)
    {
        Coord3 o;
        std::memcpy(o.data(), mIn.take(sizeof o, what + "'s origin").data(), sizeof o);
        for (const int32_t c : o)
            if ((c & ((1 << kRootChildLog2) - 1)) != 0)
                mIn.fail(what + "'s origin " + std::to_string(c) + " is not a multiple of 4096");
        if (previous && !(*previous < o))
            mIn.fail(what + " out of order (or twice)");
        return o;
    }

    // InternalNode::writeTopology: child mask, value mask, the node's values, then each child's topology in mask
    // order. A node of 32^3 slots (log2Dim 5) has nodes of 16^3 slots as children, those have leaves
    // (LeafNode::writeTopology: the value mask). A slot is a child or a tile; an active tile is a cube of voxels.
    void internal(const Coord3& origin, int log2Dim)
    {
        const int childLog2 = log2Dim == 5 ? 7 : 3; // a child spans 128 voxels, or 8 (a leaf)
        const uint32_t slots = 1u << (3 * log2Dim);
        const size_t maskBytes = slots / 8, words = slots / 64;
        std::array<uint64_t, 512> childMask, valueMask; // 32^3 bits, the larger node's
        std::memcpy(childMask.data(), mIn.take(maskBytes, "an internal node's child mask").data(), maskBytes);
        std::memcpy(valueMask.data(), mIn.take(maskBytes, "an internal node's value mask").data(), maskBytes);
        for (size_t w = 0; w < words; ++w)
            if (childMask[w] & valueMask[w])
                mIn.fail("an internal node slot that is both a child and an active tile");
        const NodeData data = mValues.read(valueMask.data(), slots);
        const auto slotOrigin = [&](size_t w, uint64_t bits)
        {
            const auto i = uint32_t(w * 64 + size_t(std::countr_zero(bits)));
            const uint32_t m = (1u << log2Dim) - 1;
            return Coord3{origin[0] + int32_t((i >> (2 * log2Dim)) << childLog2),
                          origin[1] + int32_t(((i >> log2Dim) & m) << childLog2),
                          origin[2] + int32_t((i & m) << childLog2)};
        };
        uint32_t k = 0;
        for (size_t w = 0; w < words; ++w)
            for (uint64_t bits = valueMask[w]; bits; bits &= bits - 1, ++k)
            {
                addTile(slotOrigin(w, bits), childLog2);
                if (mGrid.keep)
                    keepValue(mGrid.tiles.back().value,
                              valueOf(data, k, uint32_t(w * 64 + size_t(std::countr_zero(bits)))));
            }
        for (size_t w = 0; w < words; ++w)
            for (uint64_t bits = childMask[w]; bits; bits &= bits - 1)
            {
                const Coord3 child = slotOrigin(w, bits);
                if (log2Dim == 5)
                {
                    internal(child, 4);
                    continue;
                }
                VdbLeaf& leaf = mGrid.leaves.emplace_back();
                leaf.origin = child;
                std::memcpy(leaf.bits, mIn.take(sizeof leaf.bits, "a leaf's value mask").data(), sizeof leaf.bits);
            }
    }

    void addTile(const Coord3& origin, int log2Dim)
    {
        mGrid.tileVoxels += uint64_t(1) << (3 * log2Dim);
        if (mGrid.tileVoxels > mTileBudget)
            throw InputError(mIn.path() + ": grid " + shownName(mGrid.name) + ": its active tiles (constant regions) " +
                             "hold more than " + std::to_string(mTileBudget) + " voxels, the most this reader " +
                             "expands for a file of " + std::to_string(mIn.bytes().size()) + " bytes (" +
                             std::to_string(kTileVoxelsPerByte) + " a byte, at least " +
                             std::to_string(kTileVoxelsFloor) + ")");
        mGrid.tiles.push_back({origin, int32_t(1) << log2Dim});
    }

    VdbCursor& mIn;
    NodeValues& mValues;
    VdbGrid& mGrid;
    uint64_t mTileBudget;
    uint64_t mValueBudget; // words of VdbGrid::values
};

// Archive::writeGrid after the descriptor: uint32 compression flags, the grid's metadata, its transform, the
// topology, then the buffers; with grid offsets, these end where the descriptor says.
VdbGrid readGrid(VdbCursor& in, const VdbHeader& h, const VdbDescriptor& d, ValueType type = kFloatValue,
                 bool keep = false)
{
    using namespace openvdb::io;
    VdbGrid grid;
    grid.name = std::string(d.name());
    grid.type = type;
    grid.keep = keep;
    const auto compression = in.get<uint32_t>("a grid's compression flags");
    if (compression & ~uint32_t(COMPRESS_ZIP | COMPRESS_ACTIVE_MASK | COMPRESS_BLOSC))
        in.fail(d.what() + ": unknown compression flags " + std::to_string(compression));
    grid.strings = readMetaMap(in, "grid metadata");
    grid.transform = readTransform(in, h.fileVersion, d);
    NodeValues values(in, compression, d.half, type, keep);
    TreeReader tree(in, values, grid);
    tree.topology();
    if (h.gridOffsets && int64_t(in.pos()) != d.blockPos)
        in.fail(d.what() + ": its topology ends here, but its descriptor puts its buffers at byte " +
                std::to_string(d.blockPos));
    tree.buffers();
    if (h.gridOffsets && int64_t(in.pos()) != d.endPos)
        in.fail(d.what() + ": its buffers end here, but its descriptor says at byte " + std::to_string(d.endPos));
    return grid;
}

// What Archive::writeGridInstance writes for a grid sharing another's tree: no topology or buffers.
void skipInstance(VdbCursor& in, const VdbHeader& h, const VdbDescriptor& d)
{
    in.get<uint32_t>("a grid's compression flags");
    readMetaMap(in, "grid metadata");
    readTransform(in, h.fileVersion, d);
}

// The attribute grids writeVdb writes, by name and type (AttributeBits order: colour, normal, material).
struct AttributeGridKind
{
    const char* name;
    uint32_t bit;
    ValueType type;
    const std::string& gridType() const
    {
        static const std::string vec3s = openvdb::Vec3SGrid::gridType(); // "Tree_vec3s_5_4_3"
        static const std::string int32 = openvdb::Int32Grid::gridType(); // "Tree_int32_5_4_3"
        return type.components == 3 ? vec3s : int32;
    }
};
const AttributeGridKind kAttributeGrids[3] = {
    {kColorGridName, kAttrColor, kVec3sValue},
    {kNormalGridName, kAttrNormal, kVec3sValue},
    {kMaterialGridName, kAttrMaterial, kInt32Value},
};

struct VdbGrids
{
    VdbGrid density;
    std::optional<VdbGrid> attributes[3]; // by kAttributeGrids
};

// File metadata, then each grid's descriptor followed by the grid. Reads the FloatGrid named kGridName, else
// the first FloatGrid, and the first grid of each kAttributeGrids name and type; skips the others (without grid
// offsets, float grids are read to get past them).
VdbGrids readGrids(VdbCursor& in, const VdbHeader& h)
{
    VdbGrids grids;
    readMetaMap(in, "file metadata");
    const auto count = in.get<int32_t>("the grid count");
    if (count < 0)
        in.fail("a grid count of " + std::to_string(count));
    std::optional<VdbGrid> chosen;
    std::string others; // the first few grids of other types, for the message if there is no float grid
    int othersListed = 0;
    for (int32_t i = 0; i < count; ++i) // a descriptor takes 36 bytes or more
    {
        const VdbDescriptor d = readDescriptor(in, h);
        const auto attribute =
            std::find_if(std::begin(kAttributeGrids), std::end(kAttributeGrids),
                         [&](const AttributeGridKind& k) { return d.name() == k.name && d.type == k.gridType(); });
        if (attribute != std::end(kAttributeGrids) && d.parent.empty())
        {
            std::optional<VdbGrid>& slot = grids.attributes[attribute - std::begin(kAttributeGrids)];
            VdbGrid grid = readGrid(in, h, d, attribute->type, /*keep=*/true);
            if (!slot)
                slot = std::move(grid);
            continue;
        }
        const bool isFloat = d.type == floatGridType();
        const bool better = isFloat && (!chosen || (chosen->name != kGridName && d.name() == kGridName));
        if (better && !d.parent.empty())
            throw InputError(in.path() + ": " + d.what() + " is an instance of grid " + shownName(d.parent) +
                             " (it shares that grid's tree); instanced grids are not supported");
        if (!isFloat && othersListed++ < 4)
            others += (others.empty() ? "; it holds " : ", ") + d.what();
        if (better || (isFloat && !h.gridOffsets && d.parent.empty()))
        {
            VdbGrid grid = readGrid(in, h, d);
            if (better)
                chosen = std::move(grid);
        }
        else if (h.gridOffsets)
            in.seek(size_t(d.endPos));
        else if (!d.parent.empty())
            skipInstance(in, h, d);
        else
            throw InputError(in.path() + ": " + d.what() + " cannot be skipped: the file has no grid offsets " +
                             "(io::Stream output), and this reader reads only float grids (" + floatGridType() + ")");
    }
    if (in.left() != 0)
        in.fail(std::to_string(in.left()) + " bytes after the last grid");
    if (!chosen)
        throw InputError(in.path() + ": no float grid (" + floatGridType() + ") in the file" + others);
    grids.density = std::move(*chosen);
    return grids;
}

struct ActiveBox // in file index coordinates, inclusive
{
    std::array<int64_t, 3> lo{INT64_MAX, INT64_MAX, INT64_MAX}, hi{INT64_MIN, INT64_MIN, INT64_MIN};

    bool empty() const { return lo[0] > hi[0]; }
    void add(const Coord3& origin, const Vec3i& from, const Vec3i& to)
    {
        for (int a = 0; a < 3; ++a)
        {
            lo[a] = std::min(lo[a], int64_t(origin[a]) + from[a]);
            hi[a] = std::max(hi[a], int64_t(origin[a]) + to[a]);
        }
    }
};

// The box of the active voxels, tiles included (what FloatGrid::evalActiveVoxelBoundingBox gives).
ActiveBox activeBox(const VdbGrid& grid)
{
    ActiveBox box;
    for (const VdbLeaf& leaf : grid.leaves)
        if (Vec3i lo, hi; brickExtent(leaf.bits, lo, hi))
            box.add(leaf.origin, lo, hi);
    for (const VdbTile& tile : grid.tiles)
        box.add(tile.origin, Vec3i{0, 0, 0}, Vec3i{tile.dim - 1, tile.dim - 1, tile.dim - 1});
    return box;
}

// GridSpec and index offset (file index = our index + offset) of a grid written without grid_* metadata (by
// another tool): the grid is the active bounding box, placed by the transform.
GridSpec gridFromTransform(const std::string& path, const VdbGrid& grid, const ActiveBox& box,
                           std::array<int64_t, 3>& offset)
{
    const openvdb::math::Transform& xf = *grid.transform;
    const openvdb::Vec3d base = xf.indexToWorld(openvdb::Vec3d(0, 0, 0));
    const openvdb::Vec3d ex = xf.indexToWorld(openvdb::Vec3d(1, 0, 0)) - base;
    const openvdb::Vec3d ey = xf.indexToWorld(openvdb::Vec3d(0, 1, 0)) - base;
    const openvdb::Vec3d ez = xf.indexToWorld(openvdb::Vec3d(0, 0, 1)) - base;
    const double s = ex[0];
    const double tol = 1e-9 * std::abs(s);
    const bool axisAligned = xf.isLinear() && std::abs(ex[1]) <= tol && std::abs(ex[2]) <= tol &&
                             std::abs(ey[0]) <= tol && std::abs(ey[2]) <= tol && std::abs(ez[0]) <= tol &&
                             std::abs(ez[1]) <= tol && std::abs(ey[1] - s) <= tol && std::abs(ez[2] - s) <= tol;
    if (!axisAligned || !(s > 0))
        throw InputError(path + ": grid " + shownName(grid.name) +
                         " has a rotated, non-uniform or non-linear transform; only axis-aligned cubic voxels are "
                         "supported");
    GridSpec spec;
    spec.voxelSize = s;
    offset = box.empty() ? std::array<int64_t, 3>{0, 0, 0} : box.lo;
    const openvdb::Vec3d corner =
        xf.indexToWorld(openvdb::Vec3d(double(offset[0]), double(offset[1]), double(offset[2]))) -
        openvdb::Vec3d(0.5 * s);
    for (int a = 0; a < 3; ++a)
    {
        const int64_t dim = box.empty() ? 0 : box.hi[a] - box.lo[a] + 1;
        if (dim > kMaxGridDim)
            throw InputError(path + ": grid " + shownName(grid.name) + ": its active voxels span " +
                             std::to_string(dim) + " voxels along " + "xyz"[a] + ", more than " +
                             std::to_string(kMaxGridDim));
        spec.origin[a] = corner[a];
        spec.dims[a] = int32_t(dim);
    }
    validateGrid(path, spec);
    return spec;
}

// ORs a leaf's voxels, its first one placed at `at` (our voxel coordinates, any alignment), into the up to eight
// bricks it straddles.
void addShiftedLeaf(std::vector<Brick>& bricks, const uint64_t (&bits)[8], const std::array<int64_t, 3>& at)
{
    Brick out[8]; // by (x, y, z) brick step: 4x + 2y + z
    const Vec3i base{int(at[0] >> kBrickLog2), int(at[1] >> kBrickLog2), int(at[2] >> kBrickLog2)};
    for (int w = 0; w < 8; ++w)
        for (uint64_t b = bits[w]; b; b &= b - 1)
        {
            const int bit = std::countr_zero(b);
            const int x = int(at[0]) + w, y = int(at[1]) + (bit >> 3), z = int(at[2]) + (bit & 7);
            out[((x >> kBrickLog2) - base[0]) * 4 + ((y >> kBrickLog2) - base[1]) * 2 + ((z >> kBrickLog2) - base[2])]
                .set(x, y, z);
        }
    for (int i = 0; i < 8; ++i)
        if (!out[i].empty())
        {
            out[i].coord = {base[0] + (i >> 2), base[1] + ((i >> 1) & 1), base[2] + (i & 1)};
            bricks.push_back(out[i]);
        }
}

// The bricks covering the box [lo, hi] (our voxel coordinates, inclusive), each with the box's part of it set.
void addBox(std::vector<Brick>& bricks, const std::array<int64_t, 3>& lo, const std::array<int64_t, 3>& hi)
{
    std::array<int, 3> b0, b1;
    for (int a = 0; a < 3; ++a)
    {
        b0[a] = int(lo[a] >> kBrickLog2);
        b1[a] = int(hi[a] >> kBrickLog2);
    }
    for (int bx = b0[0]; bx <= b1[0]; ++bx)
        for (int by = b0[1]; by <= b1[1]; ++by)
            for (int bz = b0[2]; bz <= b1[2]; ++bz)
            {
                const Vec3i c{bx, by, bz};
                int from[3], to[3]; // the box's part in the brick's own 0..7
                for (int a = 0; a < 3; ++a)
                {
                    from[a] = int(std::max<int64_t>(lo[a] - c[a] * kBrickDim, 0));
                    to[a] = int(std::min<int64_t>(hi[a] - c[a] * kBrickDim, kBrickDim - 1));
                }
                const auto zBits = uint64_t((0xffu >> (7 - to[2])) & (0xffu << from[2]) & 0xffu);
                uint64_t word = 0;
                for (int y = from[1]; y <= to[1]; ++y)
                    word |= zBits << (8 * y);
                Brick& brick = bricks.emplace_back();
                brick.coord = c;
                for (int x = from[0]; x <= to[0]; ++x)
                    brick.bits[x] = word;
            }
}

VoxelSet voxelSetOf(const GridSpec& spec, const VdbGrid& grid, const std::array<int64_t, 3>& offset)
{
    VoxelSet set(spec);
    std::vector<Brick>& bricks = set.mutableBricks();
    const bool aligned = (offset[0] & 7) == 0 && (offset[1] & 7) == 0 && (offset[2] & 7) == 0;
    const auto tileBox = [&](const VdbTile& tile, std::array<int64_t, 3>& lo, std::array<int64_t, 3>& hi)
    {
        for (int a = 0; a < 3; ++a)
        {
            lo[a] = tile.origin[a] - offset[a];
            hi[a] = lo[a] + tile.dim - 1;
        }
    };
    size_t count = grid.leaves.size() * (aligned ? 1 : 8);
    for (const VdbTile& tile : grid.tiles)
    {
        std::array<int64_t, 3> lo, hi;
        tileBox(tile, lo, hi);
        size_t n = 1;
        for (int a = 0; a < 3; ++a)
            n *= size_t((hi[a] >> kBrickLog2) - (lo[a] >> kBrickLog2) + 1);
        count += n;
    }
    bricks.reserve(count);
    for (const VdbLeaf& leaf : grid.leaves)
    {
        const std::array<int64_t, 3> at{leaf.origin[0] - offset[0], leaf.origin[1] - offset[1],
                                        leaf.origin[2] - offset[2]};
        const bool empty = std::all_of(std::begin(leaf.bits), std::end(leaf.bits), [](uint64_t w) { return w == 0; });
        if (empty)
            continue;
        if (!aligned)
        {
            addShiftedLeaf(bricks, leaf.bits, at);
            continue;
        }
        Brick& b = bricks.emplace_back(); // same bit order: the mask words are the brick words
        b.coord = {int(at[0] >> kBrickLog2), int(at[1] >> kBrickLog2), int(at[2] >> kBrickLog2)};
        std::copy(std::begin(leaf.bits), std::end(leaf.bits), b.bits);
    }
    for (const VdbTile& tile : grid.tiles)
    {
        std::array<int64_t, 3> lo, hi;
        tileBox(tile, lo, hi);
        addBox(bricks, lo, hi);
    }
    set.canonicalize();
    return set;
}

// An attribute grid's value at a file index coordinate: from the leaf holding it where it is active there, else
// from the active tile covering it, else the grid's background.
class ValueLookup
{
public:
    explicit ValueLookup(const VdbGrid& grid) : mGrid(grid)
    {
        for (size_t i = 0; i < grid.leaves.size(); ++i)
            mLeaves.emplace_back(grid.leaves[i].origin, uint32_t(i));
        std::sort(mLeaves.begin(), mLeaves.end());
        for (size_t i = 0; i < grid.tiles.size(); ++i)
            mTiles.push_back({grid.tiles[i].dim, grid.tiles[i].origin, uint32_t(i)});
        std::sort(mTiles.begin(), mTiles.end());
    }

    const uint32_t* at(const Coord3& c) const
    {
        // The origin of the node of `dim` voxels a side holding c (two's complement: also for negative c).
        const auto floorTo = [&](int32_t dim)
        {
            const int32_t mask = ~(dim - 1);
            return Coord3{c[0] & mask, c[1] & mask, c[2] & mask};
        };
        const Coord3 origin = floorTo(kBrickDim);
        const auto leaf = std::lower_bound(mLeaves.begin(), mLeaves.end(), std::make_pair(origin, uint32_t(0)));
        if (leaf != mLeaves.end() && leaf->first == origin)
        {
            const VdbLeaf& l = mGrid.leaves[leaf->second];
            const uint32_t bit = brickBit(c[0], c[1], c[2]);
            if ((l.bits[bit >> 6] >> (bit & 63)) & 1)
            {
                return word(l.values + rankInBrick(l.bits, bit));
            }
        }
        for (const int32_t dim : {kBrickDim, 1 << 7, 1 << kRootChildLog2})
        {
            const Tile key{dim, floorTo(dim), 0};
            const auto tile = std::lower_bound(mTiles.begin(), mTiles.end(), key);
            if (tile != mTiles.end() && tile->dim == dim && tile->origin == key.origin)
                return word(mGrid.tiles[tile->index].value);
        }
        return mGrid.background.data();
    }

private:
    struct Tile
    {
        int32_t dim;
        Coord3 origin;
        uint32_t index;
        bool operator<(const Tile& o) const { return std::tie(dim, origin) < std::tie(o.dim, o.origin); }
    };
    const uint32_t* word(uint64_t value) const { return mGrid.values.data() + value * mGrid.type.components; }

    const VdbGrid& mGrid;
    std::vector<std::pair<Coord3, uint32_t>> mLeaves;
    std::vector<Tile> mTiles;
};

// The attribute grids' values at the set's voxels (file index = our index + offset), in canonical order. An attribute
// grid must share the density's transform; the values given are bounded like the values kept.
VoxelAttributes attributesOf(const std::string& path, const VdbGrids& grids, const VoxelSet& set,
                             const std::array<int64_t, 3>& offset, size_t fileBytes)
{
    VoxelAttributes attrs;
    const uint64_t budget = std::max(kAttributeWordsFloor, kAttributeWordsPerByte * uint64_t(fileBytes));
    uint64_t given = 0;
    for (size_t k = 0; k < 3; ++k)
    {
        if (!grids.attributes[k])
            continue;
        const VdbGrid& grid = *grids.attributes[k];
        const AttributeGridKind& kind = kAttributeGrids[k];
        if (!(*grid.transform == *grids.density.transform))
            throw InputError(path + ": grid " + shownName(grid.name) + " is not on the transform of grid " +
                             shownName(grids.density.name) + "; its values cannot be given to that grid's voxels");
        given += set.count() * kind.type.components;
        if (given > budget)
            throw InputError(path + ": the attribute grids would give " + std::to_string(given) +
                             " values to the voxels of grid " + shownName(grids.density.name) + ", more than the " +
                             std::to_string(budget) + " this reader gives for a file of " + std::to_string(fileBytes) +
                             " bytes (" + std::to_string(kAttributeWordsPerByte) + " a byte, at least " +
                             std::to_string(kAttributeWordsFloor) + ")");
        attrs.mask |= kind.bit;
        const ValueLookup lookup(grid);
        const auto n = size_t(set.count());
        if (kind.bit == kAttrColor)
            attrs.color.resize(n);
        else if (kind.bit == kAttrNormal)
            attrs.normal.resize(n);
        else
            attrs.material.resize(n);
        size_t i = 0;
        set.forEach(
            [&](int x, int y, int z)
            {
                const uint32_t* w =
                    lookup.at(Coord3{int32_t(x + offset[0]), int32_t(y + offset[1]), int32_t(z + offset[2])});
                if (kind.bit == kAttrColor)
                    attrs.color[i] = {std::bit_cast<float>(w[0]), std::bit_cast<float>(w[1]),
                                      std::bit_cast<float>(w[2]), 1.0f};
                else if (kind.bit == kAttrNormal)
                    attrs.normal[i] = {std::bit_cast<float>(w[0]), std::bit_cast<float>(w[1]),
                                       std::bit_cast<float>(w[2])};
                else
                    attrs.material[i] = int32_t(w[0]);
                ++i;
            });
    }
    return attrs;
}

std::string_view stringEntry(const StringEntries& entries, std::string_view key)
{
    for (const auto& [k, v] : entries)
        if (k == key)
            return v;
    return {};
}

} // namespace

VoxelFile readVdb(const std::string& path)
{
    return readVdbBytes(path, readWholeFile(path));
}

VoxelFile readVdbBytes(const std::string& path, std::string_view bytes)
{
    initOpenVdb();
    VdbGrids grids;
    try
    {
        VdbCursor in(path, bytes);
        const VdbHeader header = readVdbHeader(in);
        grids = readGrids(in, header);
    }
    catch (const Error&)
    {
        throw;
    }
    catch (const openvdb::Exception& e) // Transform::read: a singular matrix
    {
        throw InputError(path + ": malformed .vdb file: " + e.what());
    }
    catch (const std::ios_base::failure&) // never expected: every read is bounded before OpenVDB sees the bytes
    {
        throw InputError(path + ": truncated or malformed .vdb file");
    }

    // Our files give the grid exactly (grid_* metadata); others get the active voxels' box.
    VdbGrid& grid = grids.density;
    const ActiveBox box = activeBox(grid);
    const std::string_view origin = stringEntry(grid.strings, kGridOriginKey);
    const std::string_view size = stringEntry(grid.strings, kGridVoxelSizeKey);
    const std::string_view dims = stringEntry(grid.strings, kGridDimsKey);
    GridSpec spec;
    std::array<int64_t, 3> offset{0, 0, 0};
    if (!origin.empty() || !size.empty() || !dims.empty())
    {
        spec = parseGridSpec(path, std::string(origin), std::string(size), std::string(dims));
        if (!box.empty())
            for (int a = 0; a < 3; ++a)
                if (box.lo[a] < 0 || box.hi[a] >= spec.dims[a])
                    throw InputError(path + ": active voxels lie outside the grid " + gridDimsText(spec));
    }
    else
        spec = gridFromTransform(path, grid, box, offset);

    VoxelFile file;
    file.format = Format::Vdb;
    file.set = voxelSetOf(spec, grid, offset);
    file.attrs = attributesOf(path, grids, file.set, offset, bytes.size());
    // Sorted by key, as OpenVDB's MetaMap (a std::map) gave them.
    std::sort(grid.strings.begin(), grid.strings.end());
    for (const auto& [key, value] : grid.strings)
        if (!isReservedVdbKey(key))
            file.meta.entries.emplace_back(std::string(key), std::string(value));
    return file;
}

} // namespace vox::io::detail
