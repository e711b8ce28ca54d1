// All OpenVDB code lives in this one translation unit: each file including OpenVDB costs ~30 s to compile.
#include "io/atomic_file.h"
#include "io/voxel_io_internal.h"

#include <openvdb/io/GridDescriptor.h>
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>


#include <array>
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

// The seekable Archive::write is protected: io::File only writes to a path it opens itself, and io::Stream writes
// without grid offsets. Deriving lets the exact layout io::File produces go straight into our temporary file
// (no in-memory copy: at 4096^3 the file alone is ~170 MB), where the UUID is fixed before the rename.
class StreamArchive : public openvdb::io::Archive
{
public:
    void writeTo(std::ostream& os, const openvdb::GridCPtrVec& grids, const openvdb::MetaMap& meta) const
    {
        openvdb::io::Archive::write(os, grids, /*seekable=*/true, meta);
        if (!os)
            throw std::ios_base::failure("write failed");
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

// nextBrick() hands out `count` bricks, in any order; `sum` receives their fingerprint.
template <class NextBrick>
openvdb::FloatGrid::Ptr buildGrid(const GridSpec& g, size_t count, NextBrick nextBrick, const Metadata& meta,
                                  BrickSum& sum)
{
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setName(kGridName);
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    // OpenVDB puts voxel centres on integer index coordinates; ours are at o + (i + 0.5) s.
    auto xform = openvdb::math::Transform::createLinearTransform(g.voxelSize);
    xform->postTranslate(openvdb::Vec3d(g.origin[0] + 0.5 * g.voxelSize, g.origin[1] + 0.5 * g.voxelSize,
                                        g.origin[2] + 0.5 * g.voxelSize));
    grid->setTransform(xform);

    // One leaf per brick: the value mask is the brick's bit words as they are (same bit order), and only the
    // active values are set; no dense intermediate, no per-voxel tree descent. Leaves are made in parallel,
    // a chunk at a time (the bricks' memory goes back as they are taken), and linked into the tree in order.
    openvdb::FloatTree& tree = grid->tree();
    constexpr size_t kChunk = size_t(1) << 16;
    std::vector<Brick> chunk;
    std::vector<FloatLeaf*> leaves;
    for (size_t done = 0; done < count; done += chunk.size())
    {
        chunk.clear();
        for (size_t i = done; i < std::min(count, done + kChunk); ++i)
            chunk.push_back(nextBrick());
        leaves.assign(chunk.size(), nullptr);
        struct FreeUnlinked // leaves made before an exception (out of memory) that the tree never took
        {
            std::vector<FloatLeaf*>& leaves;
            ~FreeUnlinked()
            {
                for (FloatLeaf* leaf : leaves)
                    delete leaf;
            }
        } guard{leaves};
        const BrickSum part = tbb::parallel_reduce(
            tbb::blocked_range<size_t>(0, chunk.size(), 1024), BrickSum{},
            [&](const tbb::blocked_range<size_t>& r, BrickSum acc) {
                for (size_t i = r.begin(); i < r.end(); ++i)
                {
                    const Brick& b = chunk[i];
                    acc.add(b);
                    const openvdb::Coord origin(b.coord[0] * kBrickDim, b.coord[1] * kBrickDim, b.coord[2] * kBrickDim);
                    auto leaf = std::make_unique<FloatLeaf>(origin, 0.0f, false);
                    FloatLeaf::NodeMaskType mask;
                    for (openvdb::Index w = 0; w < 8; ++w)
                        mask.getWord<uint64_t>(w) = b.bits[w];
                    leaf->setValueMask(mask);
                    for (auto it = mask.beginOn(); it; ++it)
                        leaf->setValueOnly(it.pos(), 1.0f);
                    leaves[i] = leaf.release();
                }
                return acc;
            },
            [](BrickSum x, const BrickSum& y) {
                x.merge(y);
                return x;
            });
        sum.merge(part);
        for (FloatLeaf*& leaf : leaves)
        {
            tree.addLeaf(leaf); // takes ownership
            leaf = nullptr;
        }
    }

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

} // namespace

template <class NextBrick>
void writeVdbGrid(const std::string& path, const GridSpec& spec, size_t count, NextBrick nextBrick, const Metadata& meta)
{
    initOpenVdb();

    AtomicFile out(path);
    std::string tag;
    ContentHash hash;
    try
    {
        BrickSum bricks;
        const openvdb::FloatGrid::Ptr grid = buildGrid(spec, count, nextBrick, meta, bricks);
        hash.add(bricks.a);
        hash.add(bricks.b);
        hash.add(uint64_t(count));
        hash.add(std::string_view(OPENVDB_LIBRARY_VERSION_STRING));
        hash.add(gridOriginText(spec) + "|" + gridVoxelSizeText(spec) + "|" + gridDimsText(spec));
        for (const auto& [key, value] : meta.entries)
        {
            hash.add(key);
            hash.add(value);
        }
        StreamArchive archive; // default compression: Blosc where built in, else zlib, with active-mask compression
        std::ofstream os(out.tempPath(), std::ios::binary | std::ios::trunc);
        errno = 0;
        archive.writeTo(os, openvdb::GridCPtrVec{grid}, openvdb::MetaMap());
        os.close();
        if (!os)
            throw IoError(path + ": writing " + out.tempPath() + " failed: " + std::strerror(errno));
        tag = archive.getUniqueTag();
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

    // Replace OpenVDB's random UUID with one derived from the content: same grid, same bytes. Check the header
    // layout this assumes against what the library says it wrote, so a future OpenVDB that moves the UUID fails
    // loudly instead of writing a corrupt or non-deterministic file.
    std::fstream f(out.tempPath(), std::ios::binary | std::ios::in | std::ios::out);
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
    out.commit();
}

void checkVdbInput(const std::string& path, const VoxelSet& set, const Metadata& meta)
{
    checkMetadataKeys(path, meta, reservedVdbKeys());
    // OpenVDB could store it, but the file would not read back as the same set (the reader checks grid_dims).
    checkInsideGrid(path, set);
}

void writeVdb(const std::string& path, const VoxelSet& set, const Metadata& meta)
{
    checkVdbInput(path, set, meta);
    size_t i = 0;
    writeVdbGrid(path, set.grid(), set.bricks().size(), [&] { return set.bricks()[i++]; }, meta);
}

void writeVdb(const std::string& path, VoxelSet&& set, const Metadata& meta)
{
    checkVdbInput(path, set, meta);
    auto& bricks = set.mutableBricks();
    size_t taken = 0;
    writeVdbGrid(path, set.grid(), bricks.size(), [&] {
        // From the back, handing the vector's memory back every 64 Ki bricks.
        const Brick b = bricks.back();
        bricks.pop_back();
        if ((++taken & 0xffff) == 0)
            bricks.shrink_to_fit();
        return b;
    }, meta);
    bricks.clear();
    bricks.shrink_to_fit();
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
