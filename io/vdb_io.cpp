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
#include <openvdb/io/GridDescriptor.h>
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_sort.h>


#include <array>
#include <bit>
#include <climits>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <ios>
#include <memory>
#include <mutex>
#include <span>
#include <sstream>
#include <streambuf>

namespace vox::io::detail
{

namespace
{

using FloatLeaf = openvdb::FloatTree::LeafNodeType;
static_assert(FloatLeaf::LOG2DIM == kBrickLog2, "a brick must be exactly one OpenVDB leaf");
static_assert(FloatLeaf::NodeMaskType::WORD_COUNT == 8, "leaf value mask must be 8 words, like Brick::bits");

constexpr const char* kGridName = "density";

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
    void writeGridTo(std::ostream& os, const openvdb::GridBase::ConstPtr& grid) const
    {
        write(os, openvdb::GridCPtrVec{grid}, /*seekable=*/true, openvdb::MetaMap());
    }
};

// Reads just the header, file metadata and grid descriptors, to find where the grid data ends without parsing it:
// OpenVDB leaks the nodes it was filling when a read throws part way (RootNode::readTopology), so a truncated file
// is refused before the trees are read.
class DescriptorReader : public openvdb::io::Archive
{
public:
    // The end offset of the last grid, or 0 for a stream without grid offsets (io::Stream output).
    int64_t gridDataEnd(std::istream& is, int64_t fileSize)
    {
        readHeader(is);
        if (!inputHasGridOffsets())
            return 0;
        auto streamMeta = std::make_shared<openvdb::io::StreamMetadata>();
        openvdb::io::setStreamMetadataPtr(is, streamMeta, /*transfer=*/false);
        setFormatVersion(is);
        setLibraryVersion(is);
        setDataCompression(is);
        openvdb::MetaMap fileMeta;
        fileMeta.readMeta(is);
        int64_t end = int64_t(is.tellg());
        for (int32_t i = 0, n = readGridCount(is); i < n; ++i)
        {
            openvdb::io::GridDescriptor gd;
            gd.read(is);
            if (gd.getEndPos() < int64_t(is.tellg()))
                throw openvdb::IoError("grid descriptor offsets out of order");
            end = gd.getEndPos();
            if (end > fileSize)
                break;
            gd.seekToEnd(is);
        }
        return end;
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
openvdb::FloatGrid::Ptr gridShell(const GridSpec& g, const Metadata& meta)
{
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setName(kGridName);
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    auto xform = openvdb::math::Transform::createLinearTransform(g.voxelSize);
    xform->postTranslate(openvdb::Vec3d(g.origin[0] + 0.5 * g.voxelSize, g.origin[1] + 0.5 * g.voxelSize,
                                        g.origin[2] + 0.5 * g.voxelSize));
    grid->setTransform(xform);
    for (const auto& [key, value] : meta.entries)
        grid->insertMeta(key, openvdb::StringMetadata(value));
    grid->insertMeta(std::string(kGridOriginKey), openvdb::StringMetadata(gridOriginText(g)));
    grid->insertMeta(std::string(kGridVoxelSizeKey), openvdb::StringMetadata(gridVoxelSizeText(g)));
    grid->insertMeta(std::string(kGridDimsKey), openvdb::StringMetadata(gridDimsText(g)));
    return grid;
}


std::string stringMeta(const openvdb::GridBase& grid, std::string_view key)
{
    const auto m = grid.getMetadata<openvdb::StringMetadata>(std::string(key));
    return m ? m->value() : std::string();
}

// GridSpec and index offset (file index = our index + offset) of a grid written without grid_* metadata (by
// another tool): the grid is the active bounding box, placed by the transform.
GridSpec gridFromTransform(const std::string& path, const openvdb::FloatGrid& grid, openvdb::Coord& offset)
{
    const openvdb::math::Transform& xf = grid.transform();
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
        throw InputError(path + ": grid '" + grid.getName() +
                         "' has a rotated, non-uniform or non-linear transform; only axis-aligned cubic voxels are "
                         "supported");
    GridSpec spec;
    spec.voxelSize = s;
    const openvdb::CoordBBox bbox = grid.evalActiveVoxelBoundingBox();
    offset = bbox.empty() ? openvdb::Coord(0, 0, 0) : bbox.min();
    const openvdb::Vec3d corner = xf.indexToWorld(offset.asVec3d()) - openvdb::Vec3d(0.5 * s);
    for (int a = 0; a < 3; ++a)
    {
        spec.origin[a] = corner[a];
        spec.dims[a] = bbox.empty() ? 0 : int32_t(bbox.dim()[a]);
    }
    validateGrid(path, spec);
    return spec;
}

VoxelSet voxelsOf(const std::string& path, openvdb::FloatGrid& grid, const GridSpec& spec, const openvdb::Coord& offset)
{
    openvdb::FloatTree& tree = grid.tree();
    // Files from other tools may hold active tiles (pruned constant regions); ours never do.
    if (tree.hasActiveTiles())
        tree.voxelizeActiveTiles();

    const openvdb::CoordBBox bbox = grid.evalActiveVoxelBoundingBox();
    if (!bbox.empty())
        for (int a = 0; a < 3; ++a)
            if (bbox.min()[a] - offset[a] < 0 || bbox.max()[a] - offset[a] >= spec.dims[a])
                throw InputError(path + ": active voxels lie outside the grid " + gridDimsText(spec));

    VoxelSet set(spec);
    auto& bricks = set.mutableBricks();
    const bool aligned = (offset.x() & 7) == 0 && (offset.y() & 7) == 0 && (offset.z() & 7) == 0;
    for (auto it = tree.cbeginLeaf(); it; ++it)
    {
        const FloatLeaf& leaf = *it;
        const FloatLeaf::NodeMaskType& mask = leaf.getValueMask();
        const openvdb::Coord o = leaf.origin() - offset;
        if (aligned)
        {
            // Same bit order: the mask words are the brick words.
            Brick b;
            b.coord = {o.x() >> kBrickLog2, o.y() >> kBrickLog2, o.z() >> kBrickLog2};
            for (openvdb::Index w = 0; w < 8; ++w)
                b.bits[w] = mask.getWord<uint64_t>(w);
            bricks.push_back(b);
            continue;
        }
        for (auto on = mask.beginOn(); on; ++on)
        {
            const openvdb::Coord v = o + FloatLeaf::offsetToLocalCoord(on.pos());
            Brick b;
            b.coord = {v.x() >> kBrickLog2, v.y() >> kBrickLog2, v.z() >> kBrickLog2};
            b.set(v.x(), v.y(), v.z());
            bricks.push_back(b);
        }
    }
    set.canonicalize();
    return set;
}

// The fingerprint behind the UUID, the same for both writers: the order-independent brick sums, the leaf count,
// the library version, the grid and the metadata.
ContentHash contentHash(const BrickSum& sum, size_t leafCount, const GridSpec& spec, const Metadata& meta)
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
    return hash;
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

// The FloatGrid itself, for the portable writer: one leaf a brick, 1.0 on its voxels, the background 0 elsewhere.
// Only long-standing API (LeafNode::setValueOn, Tree::addLeaf), so it builds against any OpenVDB. The leaves are
// filled in parallel; inserting them, which creates the internal nodes, is serial.
openvdb::FloatGrid::Ptr gridOf(const GridSpec& spec, std::span<const Brick> bricks, const Metadata& meta)
{
    const openvdb::FloatGrid::Ptr grid = gridShell(spec, meta);
    std::vector<std::unique_ptr<FloatLeaf>> leaves(bricks.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, bricks.size(), 1024), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i)
        {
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
    for (auto& leaf : leaves)
    {
        tree.addLeaf(leaf.get()); // the tree owns it once added; until then a throw leaves it to the unique_ptr
        leaf.release();
    }
    return grid;
}

#if VOXELIZE_VDB_FAST_WRITER

using Internal4 = openvdb::FloatTree::RootNodeType::ChildNodeType::ChildNodeType; // 128^3 voxels, 16^3 leaves
using Internal5 = openvdb::FloatTree::RootNodeType::ChildNodeType;                // 4096^3 voxels, 32^3 children
static_assert(Internal4::LOG2DIM == 4 && Internal5::LOG2DIM == 5, "the .vdb writer assumes a 5-4-3 FloatTree");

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

// compression flags and the background from it.
void tagStream(std::ios_base& os, uint32_t compression, const float* background)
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
        const openvdb::io::MaskCompress<float, FloatLeaf::NodeMaskType> mc(mask, FloatLeaf::NodeMaskType(), values,
                                                                          background);
        codes[n].metadata = mc.metadata;
        if (sizes)
            codes[n].delayedSize = int64_t(openvdb::io::writeCompressedValuesSize(
                                       values, FloatLeaf::SIZE, mask, uint8_t(mc.metadata), false, compression)) +
                                   8;
        std::ostringstream blob;
        tagStream(blob, compression, &background);
        openvdb::io::writeCompressedValues(blob, values, FloatLeaf::SIZE, mask, FloatLeaf::NodeMaskType(), false);
        codes[n].bytes = std::move(blob).str();
    });
    return codes;
}

struct LeafStats
{
    BrickSum sum;
    uint64_t voxels = 0;
    Vec3i lo{INT32_MAX, INT32_MAX, INT32_MAX}, hi{INT32_MIN, INT32_MIN, INT32_MIN};
};

// One pass over the sorted bricks: each leaf's delayed-load entries, the statistics addStatsMetadata would record
// (active voxel count and bounding box) and the brick sums behind the UUID.
LeafStats leafStats(const std::vector<Brick>& bricks, const std::vector<LeafCode>& codes, bool sizes,
                    openvdb::io::DelayedLoadMetadata& delayed)
{
    return tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, bricks.size(), 4096), LeafStats{},
        [&](const tbb::blocked_range<size_t>& r, LeafStats acc) {
            for (size_t i = r.begin(); i < r.end(); ++i)
            {
                const Brick& b = bricks[i];
                acc.sum.add(b);
                const uint32_t n = b.count();
                acc.voxels += n;
                delayed.setMask(i, codes[n].metadata);
                if (sizes)
                    delayed.setCompressedSize(i, codes[n].delayedSize);
                // The brick's occupied box: x from the non-empty words, y from the bytes, z from the bits.
                int x0 = 8, x1 = -1;
                uint64_t yz = 0;
                for (int w = 0; w < 8; ++w)
                    if (b.bits[w])
                    {
                        x0 = std::min(x0, w);
                        x1 = w;
                        yz |= b.bits[w];
                    }
                if (x1 < 0)
                    continue;
                uint64_t zs = yz;
                zs |= zs >> 32;
                zs |= zs >> 16;
                zs |= zs >> 8;
                const auto z8 = uint8_t(zs);
                const Vec3i lo{x0, std::countr_zero(yz) / 8, std::countr_zero(z8)};
                const Vec3i hi{x1, (63 - std::countl_zero(yz)) / 8, 7 - std::countl_zero(z8)};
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
uint64_t treeMemBytes(size_t rootChildren, size_t midNodes, size_t leafCount)
{
    const auto internalBytes = [](auto* node) {
        using Node = std::remove_pointer_t<decltype(node)>;
        return uint64_t(Node::NUM_VALUES * sizeof(typename Node::UnionType) +
                        2 * typename Node::NodeMaskType().memUsage() + sizeof(openvdb::Coord));
    };
    const uint64_t leafBytes = FloatLeaf(openvdb::Coord(0), 0.0f, false).memUsage();
    return sizeof(openvdb::FloatTree) + sizeof(openvdb::FloatTree::RootNodeType) +
           rootChildren * internalBytes(static_cast<Internal5*>(nullptr)) +
           midNodes * internalBytes(static_cast<Internal4*>(nullptr)) + leafCount * leafBytes;
}

// Topology, as Tree::writeTopology writes it: buffer count, background, tiles and children of the root, then each
// root child depth first (origin, child and value masks, compressed tile values), its leaves' value masks.
void writeTopology(std::ostream& os, const std::vector<Brick>& bricks, const std::vector<uint64_t>& keys,
                   size_t rootChildren, float background)
{
    const size_t leafCount = bricks.size();
    const int32_t bufferCount = 1;
    os.write(reinterpret_cast<const char*>(&bufferCount), sizeof bufferCount);
    os.write(reinterpret_cast<const char*>(&background), sizeof background);
    const openvdb::Index numTiles = 0, numChildren = openvdb::Index(rootChildren);
    os.write(reinterpret_cast<const char*>(&numTiles), sizeof numTiles);
    os.write(reinterpret_cast<const char*>(&numChildren), sizeof numChildren);
    std::vector<float> zeros(Internal5::NUM_VALUES, 0.0f);
    for (size_t r = 0; r < leafCount;)
    {
        size_t rEnd = r;
        while (rEnd < leafCount && (keys[rEnd] >> kRootShift) == (keys[r] >> kRootShift))
            ++rEnd;
        const Vec3i& c = bricks[r].coord;
        const int32_t origin[3] = {c[0] >> 9 << 12, c[1] >> 9 << 12, c[2] >> 9 << 12};
        os.write(reinterpret_cast<const char*>(origin), sizeof origin);
        Internal5::NodeMaskType childMask5, valueMask5;
        for (size_t i = r; i < rEnd; ++i)
            childMask5.setOn(openvdb::Index((keys[i] >> kMidShift) & 0x7fff));
        childMask5.save(os);
        valueMask5.save(os);
        openvdb::io::writeCompressedValues(os, zeros.data(), Internal5::NUM_VALUES, valueMask5, childMask5, false);
        for (size_t m = r; m < rEnd;)
        {
            size_t mEnd = m;
            while (mEnd < rEnd && (keys[mEnd] >> kMidShift) == (keys[m] >> kMidShift))
                ++mEnd;
            Internal4::NodeMaskType childMask4, valueMask4;
            for (size_t i = m; i < mEnd; ++i)
                childMask4.setOn(openvdb::Index(keys[i] & 0xfff));
            childMask4.save(os);
            valueMask4.save(os);
            openvdb::io::writeCompressedValues(os, zeros.data(), Internal4::NUM_VALUES, valueMask4, childMask4, false);
            for (size_t i = m; i < mEnd; ++i)
                os.write(reinterpret_cast<const char*>(bricks[i].bits), sizeof bricks[i].bits);
            m = mEnd;
        }
        r = rEnd;
    }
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
void writeVdbTree(const std::string& path, const GridSpec& spec, std::span<const Brick> bricks, const Metadata& meta)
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
    const ContentHash hash = contentHash(sum, bricks.size(), spec, meta);

    AtomicFile out(path);
    std::string tag;
    translateOpenVdbErrors(path, out, [&] {
        const openvdb::FloatGrid::Ptr grid = gridOf(spec, bricks, meta);
        std::vector<char> buffer;
        std::ofstream os;
        openOutput(os, buffer, path, out);
        StreamArchive archive;
        archive.writeGridTo(os, grid);
        closeOutput(os, path, out);
        tag = archive.getUniqueTag();
    });
    replaceUuid(path, out, tag, hash);
    out.commit();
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
void writeVdbBricks(const std::string& path, const GridSpec& spec, std::vector<Brick>& bricks, const Metadata& meta)
{
    initOpenVdb();

    std::vector<uint64_t> keys; // tree-order key of each brick, after sorting
    tbb::parallel_sort(bricks.begin(), bricks.end(),
                       [](const Brick& a, const Brick& b) { return treeOrderKey(a.coord) < treeOrderKey(b.coord); });
    keys.resize(bricks.size());
    tbb::parallel_for(size_t(0), bricks.size(), [&](size_t i) { keys[i] = treeOrderKey(bricks[i].coord); });

    // Statistics OpenVDB's addStatsMetadata would record, and the fingerprint behind the UUID.
    const size_t leafCount = bricks.size();
    size_t rootChildren = 0, midNodes = 0;
    for (size_t i = 0; i < leafCount; ++i)
    {
        rootChildren += i == 0 || (keys[i] >> kRootShift) != (keys[i - 1] >> kRootShift);
        midNodes += i == 0 || (keys[i] >> kMidShift) != (keys[i - 1] >> kMidShift);
    }
    StreamArchive archive; // default compression: Blosc where built in, else zlib, with active-mask compression
    // A fog volume is never zip-compressed (io::Archive::setGridCompression).
    const uint32_t compression = archive.compression() & ~uint32_t(openvdb::io::COMPRESS_ZIP);
    const float background = 0.0f;
    // io::Archive's delayed-load metadata: each leaf's mask-compression code and compressed buffer size.
    auto delayed = std::make_shared<openvdb::io::DelayedLoadMetadata>();
    const bool sizes = compression & (openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ZIP);
    if (!bricks.empty())
    {
        delayed->resizeMask(bricks.size());
        if (sizes)
            delayed->resizeCompressedSize(bricks.size());
    }
    const std::vector<LeafCode> codes = leafCodes(bricks, compression, sizes, background);
    const LeafStats stats = leafStats(bricks, codes, sizes, *delayed);
    const uint64_t memBytes = treeMemBytes(rootChildren, midNodes, leafCount);
    const ContentHash hash = contentHash(stats.sum, leafCount, spec, meta);

    AtomicFile out(path);
    std::string tag;
    translateOpenVdbErrors(path, out, [&] {
        const openvdb::FloatGrid::Ptr grid = gridShell(spec, meta);
        openvdb::CoordBBox bbox; // empty (min INT_MAX, max INT_MIN): what io::Archive records for an empty tree
        if (leafCount != 0)
            bbox = openvdb::CoordBBox(openvdb::Coord(stats.lo[0], stats.lo[1], stats.lo[2]),
                                      openvdb::Coord(stats.hi[0], stats.hi[1], stats.hi[2]));
        grid->insertMeta(openvdb::GridBase::META_FILE_BBOX_MIN, openvdb::Vec3IMetadata(bbox.min().asVec3i()));
        grid->insertMeta(openvdb::GridBase::META_FILE_BBOX_MAX, openvdb::Vec3IMetadata(bbox.max().asVec3i()));
        grid->insertMeta(openvdb::GridBase::META_FILE_MEM_BYTES, openvdb::Int64Metadata(int64_t(memBytes)));
        grid->insertMeta(openvdb::GridBase::META_FILE_VOXEL_COUNT, openvdb::Int64Metadata(int64_t(stats.voxels)));
        grid->insertMeta(openvdb::GridBase::META_FILE_DELAYED_LOAD, *delayed); // empty for an empty tree, as there
        grid->insertMeta(openvdb::GridBase::META_FILE_COMPRESSION,
                         openvdb::StringMetadata(openvdb::io::compressionToString(compression)));

        std::vector<char> buffer;
        std::ofstream os;
        openOutput(os, buffer, path, out);
        auto streamMeta = std::make_shared<openvdb::io::StreamMetadata>();
        openvdb::io::setStreamMetadataPtr(os, streamMeta, /*transfer=*/false);
        tagStream(os, compression, &background);

        archive.writeHeaderTo(os);
        openvdb::MetaMap().writeMeta(os); // file-level metadata: none
        const int32_t gridCount = 1;
        os.write(reinterpret_cast<const char*>(&gridCount), sizeof gridCount);
        openvdb::io::GridDescriptor gd(kGridName, grid->type(), /*saveFloatAsHalf=*/false);
        gd.writeHeader(os);
        const std::streamoff offsetPos = os.tellp();
        gd.writeStreamPos(os);
        gd.setGridPos(os.tellp());
        os.write(reinterpret_cast<const char*>(&compression), sizeof compression);
        grid->writeMeta(os);
        grid->writeTransform(os);
        writeTopology(os, bricks, keys, rootChildren, background);
        gd.setBlockPos(os.tellp());

        // Leaf buffers in the same order: the value mask (LeafNode::writeBuffers saves it again), then the values.
        for (const Brick& b : bricks)
        {
            os.write(reinterpret_cast<const char*>(b.bits), sizeof b.bits);
            const std::string& code = codes[b.count()].bytes;
            os.write(code.data(), std::streamsize(code.size()));
        }
        gd.setEndPos(os.tellp());
        os.seekp(offsetPos);
        gd.writeStreamPos(os);
        os.seekp(0, std::ios::end);
        closeOutput(os, path, out);
        tag = archive.getUniqueTag();
    });
    replaceUuid(path, out, tag, hash);
    out.commit();
}
#endif // VOXELIZE_VDB_FAST_WRITER

void checkVdbInput(const std::string& path, const VoxelSet& set, const Metadata& meta)
{
    checkMetadataKeys(path, meta, reservedVdbKeys());
    // OpenVDB could store it, but the file would not read back as the same set (the reader checks grid_dims).
    checkInsideGrid(path, set);
}

void writeVdb(const std::string& path, const VoxelSet& set, const Metadata& meta)
{
    checkVdbInput(path, set, meta);
#if VOXELIZE_VDB_FAST_WRITER
    std::vector<Brick> bricks = set.bricks();
    writeVdbBricks(path, set.grid(), bricks, meta);
#else
    writeVdbTree(path, set.grid(), set.bricks(), meta);
#endif
}

void writeVdb(const std::string& path, VoxelSet&& set, const Metadata& meta)
{
    checkVdbInput(path, set, meta);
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
    writeVdbBricks(path, set.grid(), set.mutableBricks(), meta);
#else
    writeVdbTree(path, set.grid(), set.bricks(), meta);
#endif
}

void writeVdbPortable(const std::string& path, const VoxelSet& set, const Metadata& meta)
{
    checkVdbInput(path, set, meta);
    writeVdbTree(path, set.grid(), set.bricks(), meta);
}

bool vdbFastWriterEnabled()
{
    return VOXELIZE_VDB_FAST_WRITER != 0;
}

VoxelFile readVdb(const std::string& path)
{
    initOpenVdb();
    const std::string bytes = readWholeFile(path);

    openvdb::GridPtrVecPtr grids;
    try
    {
        {
            MemoryBuffer buffer(bytes.data(), bytes.size());
            std::istream in(&buffer);
            in.exceptions(std::ios_base::failbit | std::ios_base::badbit);
            const int64_t end = DescriptorReader().gridDataEnd(in, int64_t(bytes.size()));
            if (end > int64_t(bytes.size()))
                throw InputError(path + ": truncated .vdb file: " + std::to_string(bytes.size()) +
                                 " bytes, but its grid data ends at byte " + std::to_string(end));
        }
        MemoryBuffer buffer(bytes.data(), bytes.size());
        std::istream in(&buffer);
        // Throw at the first short read: OpenVDB does not check every read, and a truncated file would otherwise
        // go on with uninitialized sizes and counts.
        in.exceptions(std::ios_base::failbit | std::ios_base::badbit);
        openvdb::io::Stream stream(in, /*delayLoad=*/false);
        grids = stream.getGrids();
    }
    catch (const Error&)
    {
        throw;
    }
    catch (const std::ios_base::failure&)
    {
        throw InputError(path + ": truncated or malformed .vdb file");
    }
    catch (const openvdb::Exception& e)
    {
        throw InputError(path + ": malformed .vdb file: " + e.what());
    }
    catch (const std::exception& e)
    {
        // Corrupt sizes surface as bad_alloc or length_error from the containers OpenVDB fills.
        throw InputError(path + ": malformed .vdb file: " + e.what());
    }

    // Our grid by name; else the first float grid of a file from another tool.
    openvdb::FloatGrid::Ptr grid;
    if (grids)
    {
        for (const auto& g : *grids)
            if (auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(g); f && f->getName() == kGridName)
            {
                grid = f;
                break;
            }
        if (!grid)
            for (const auto& g : *grids)
                if ((grid = openvdb::gridPtrCast<openvdb::FloatGrid>(g)))
                    break;
    }
    if (!grid)
        throw InputError(path + ": no float grid in the file");

    VoxelFile file;
    file.format = Format::Vdb;
    GridSpec spec;
    openvdb::Coord offset(0, 0, 0);
    const std::string origin = stringMeta(*grid, kGridOriginKey);
    const std::string size = stringMeta(*grid, kGridVoxelSizeKey);
    const std::string dims = stringMeta(*grid, kGridDimsKey);
    if (!origin.empty() || !size.empty() || !dims.empty())
        spec = parseGridSpec(path, origin, size, dims);
    else
        spec = gridFromTransform(path, *grid, offset);
    file.set = voxelsOf(path, *grid, spec, offset);

    // MetaMap is a std::map: entries come back sorted by key, not in the order they were written.
    for (auto it = grid->beginMeta(); it != grid->endMeta(); ++it)
    {
        if (isReservedVdbKey(it->first))
            continue;
        if (const auto s = openvdb::DynamicPtrCast<openvdb::StringMetadata>(it->second))
            file.meta.entries.emplace_back(it->first, s->value());
    }
    return file;
}

} // namespace vox::io::detail
