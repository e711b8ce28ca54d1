// Voxel writers and readers: round trips, exact header layouts, determinism, atomic replacement and the
// failure paths (missing folder, size limit, truncation).
#include "core/error.h"
#include "io/atomic_file.h"
#include "io/voxel_io.h"
#include "io/voxel_io_internal.h"
#include "test_support.h"

#include <gtest/gtest.h>
#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Prune.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <future>
#include <mutex>
#include <random>
#include <sstream>
#include <thread>

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

namespace
{

using namespace vox;
using vox::test::expectThrows;
using vox::test::listDir;
using vox::test::readBytes;
namespace fs = std::filesystem;

GridSpec testGrid()
{
    GridSpec g;
    g.origin = {-1.25, 3.5, 0.125};
    g.voxelSize = 0.1;
    g.dims = {37, 21, 13}; // not a multiple of 8: partial bricks on every far face
    return g;
}

// A few hundred voxels over many bricks, including the grid corners, from a fixed LCG.
VoxelSet testSet(const GridSpec& g = testGrid())
{
    std::vector<Vec3i> voxels = {{0, 0, 0},
                                 {g.dims[0] - 1, g.dims[1] - 1, g.dims[2] - 1},
                                 {g.dims[0] - 1, 0, 0},
                                 {0, g.dims[1] - 1, 0},
                                 {0, 0, g.dims[2] - 1},
                                 {8, 8, 8},
                                 {7, 7, 7}};
    uint32_t state = 12345;
    auto next = [&](int n)
    {
        state = state * 1664525u + 1013904223u;
        return int((state >> 8) % uint32_t(n));
    };
    for (int i = 0; i < 400; ++i)
        voxels.push_back({next(g.dims[0]), next(g.dims[1]), next(g.dims[2])});
    return VoxelSet::fromVoxels(g, voxels);
}

Metadata testMeta()
{
    Metadata m;
    m.set("voxelize:version", "0.1.0");
    m.set("mode", "edge");
    m.set("inputs", "a b.obj\nc\\d.gltf"); // newline and backslash must survive header escaping
    m.set("empty", "");
    return m;
}

bool hasTemporaries(const fs::path& dir)
{
    for (const auto& name : listDir(dir))
        if (name.find(".tmp.") != std::string::npos)
            return true;
    return false;
}

void expectSameSet(const VoxelSet& expected, const VoxelSet& actual)
{
    EXPECT_EQ(expected.grid(), actual.grid());
    const SetDiff d = diff(expected, actual);
    EXPECT_EQ(d.onlyA, 0u);
    EXPECT_EQ(d.onlyB, 0u);
    EXPECT_EQ(d.both, expected.count());
    EXPECT_EQ(voxelHash(expected), voxelHash(actual));
    EXPECT_EQ(expected.bricks().size(), actual.bricks().size());
}

std::vector<std::pair<std::string, std::string>> sorted(std::vector<std::pair<std::string, std::string>> v)
{
    std::sort(v.begin(), v.end());
    return v;
}

struct FormatCase
{
    Format format;
    const char* name; // file the test writes
};
const FormatCase kFormats[] = {{Format::Vdb, "out.vdb"}, {Format::Raw, "out.nhdr"}, {Format::Ply, "out.ply"}};

// ---- formatFromPath and dispatch ----

TEST(VoxelIoTest, FormatFromPath)
{
    EXPECT_EQ(io::formatFromPath("a/b.vdb"), Format::Vdb);
    EXPECT_EQ(io::formatFromPath("B.VDB"), Format::Vdb);
    EXPECT_EQ(io::formatFromPath("x.raw"), Format::Raw);
    EXPECT_EQ(io::formatFromPath("x.NHDR"), Format::Raw);
    EXPECT_EQ(io::formatFromPath("x.Ply"), Format::Ply);
    EXPECT_EQ(io::formatFromPath("x.obj"), std::nullopt);
    EXPECT_EQ(io::formatFromPath("vdb"), std::nullopt);
    EXPECT_EQ(io::formatFromPath(""), std::nullopt);
}

TEST(VoxelIoTest, RoundTripEveryFormat)
{
    const auto dir = test::scratchDir();
    const VoxelSet set = testSet();
    ASSERT_GT(set.count(), 300u);
    ASSERT_GT(set.bricks().size(), 10u);
    for (const auto& fc : kFormats)
    {
        SCOPED_TRACE(fc.name);
        const std::string path = (dir / fc.name).string();
        io::writeVoxels(path, fc.format, set, testMeta());
        const io::VoxelFile file = io::readVoxels(path);
        EXPECT_EQ(file.format, fc.format);
        expectSameSet(set, file.set);
        if (fc.format == Format::Vdb) // OpenVDB metadata is a std::map: sorted by key
            EXPECT_EQ(sorted(file.meta.entries), sorted(testMeta().entries));
        else
            EXPECT_EQ(file.meta.entries, testMeta().entries);
    }
    EXPECT_FALSE(hasTemporaries(dir));
    EXPECT_EQ(listDir(dir), (std::vector<std::string>{"out.nhdr", "out.ply", "out.raw", "out.vdb"}));
}

TEST(VoxelIoTest, EmptySetRoundTrips)
{
    const auto dir = test::scratchDir();
    const VoxelSet empty(testGrid());
    for (const auto& fc : kFormats)
    {
        SCOPED_TRACE(fc.name);
        const std::string path = (dir / fc.name).string();
        io::writeVoxels(path, fc.format, empty, Metadata());
        const io::VoxelFile file = io::readVoxels(path);
        EXPECT_EQ(file.set.count(), 0u);
        EXPECT_TRUE(file.set.bricks().empty());
        EXPECT_EQ(file.set.grid(), testGrid());
        EXPECT_TRUE(file.meta.entries.empty());
    }
}

TEST(VoxelIoTest, SameInputGivesSameBytes)
{
    const auto dir = test::scratchDir();
    const VoxelSet set = testSet();
    for (const auto& fc : kFormats)
    {
        SCOPED_TRACE(fc.name);
        const fs::path a = dir / "a" / fc.name;
        const fs::path b = dir / "b" / fc.name;
        fs::create_directories(a.parent_path());
        fs::create_directories(b.parent_path());
        io::writeVoxels(a.string(), fc.format, set, testMeta());
        io::writeVoxels(b.string(), fc.format, set, testMeta());
        EXPECT_EQ(readBytes(a), readBytes(b));
        if (fc.format == Format::Raw)
        {
            EXPECT_EQ(readBytes(fs::path(a).replace_extension(".raw")),
                      readBytes(fs::path(b).replace_extension(".raw")));
        }
    }
}

TEST(VoxelIoTest, FormatIsDetectedByContent)
{
    // --format overrides the extension; reading must still work from the bytes.
    const auto dir = test::scratchDir();
    const VoxelSet set = testSet();
    const std::string vdb = (dir / "grid.dat").string();
    const std::string ply = (dir / "cloud.bin").string();
    io::writeVoxels(vdb, Format::Vdb, set, testMeta());
    io::writeVoxels(ply, Format::Ply, set, testMeta());
    EXPECT_EQ(io::readVoxels(vdb).format, Format::Vdb);
    EXPECT_EQ(io::readVoxels(ply).format, Format::Ply);
    expectSameSet(set, io::readVoxels(vdb).set);
    expectSameSet(set, io::readVoxels(ply).set);

    // A raw with another extension gets "<path>.nhdr" beside it.
    const std::string raw = (dir / "vol.bin").string();
    io::writeVoxels(raw, Format::Raw, set, testMeta());
    EXPECT_TRUE(fs::exists(raw + ".nhdr"));
    expectSameSet(set, io::readVoxels(raw + ".nhdr").set);
}

TEST(VoxelIoTest, MissingFileIsIoError)
{
    const auto dir = test::scratchDir();
    for (const char* name : {"none.vdb", "none.ply", "none.nhdr", "none.raw"})
    {
        const std::string path = (dir / name).string();
        const std::string msg = expectThrows<IoError>([&] { io::readVoxels(path); });
        EXPECT_EQ(msg.rfind(path, 0), 0u) << msg;
    }
}

TEST(VoxelIoTest, DevicesAndFifosAreIoErrors)
{
    const std::string msg = expectThrows<IoError>([&] { io::readVoxels("/dev/null"); });
    EXPECT_NE(msg.find("not a regular file"), std::string::npos) << msg;
    // A FIFO without a writer: opening it used to block forever. Bounded as in io_loader_test.cpp: after 10 s a writer
    // comes and goes, so the read returns and the test fails.
    const fs::path fifo = test::scratchDir() / "pipe.ply";
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    auto read =
        std::async(std::launch::async, [&] { return expectThrows<IoError>([&] { io::readVoxels(fifo.string()); }); });
    if (read.wait_for(std::chrono::seconds(10)) != std::future_status::ready)
    {
        ADD_FAILURE() << "reading a FIFO blocked";
        ::close(::open(fifo.c_str(), O_WRONLY | O_NONBLOCK));
    }
    EXPECT_NE(read.get().find("not a regular file"), std::string::npos);
}

TEST(VoxelIoTest, UnknownContentIsInputError)
{
    const auto dir = test::scratchDir();
    const auto path = test::writeFile(dir / "junk.vdb", "this is not a voxel file");
    const std::string msg = expectThrows<InputError>([&] { io::readVoxels(path.string()); });
    EXPECT_EQ(msg.rfind(path.string(), 0), 0u) << msg;
    test::writeFile(dir / "empty.ply", "");
    expectThrows<InputError>([&] { io::readVoxels((dir / "empty.ply").string()); });
}

TEST(VoxelIoTest, MissingFolderIsIoErrorAndCreatesNothing)
{
    const auto dir = test::scratchDir();
    for (const auto& fc : kFormats)
    {
        SCOPED_TRACE(fc.name);
        const std::string path = (dir / "no" / "such" / fc.name).string();
        const std::string msg = expectThrows<IoError>([&] { io::writeVoxels(path, fc.format, testSet(), testMeta()); });
        EXPECT_EQ(msg.rfind(path, 0), 0u) << msg;
        EXPECT_NE(msg.find("No such file or directory"), std::string::npos) << msg;
    }
    EXPECT_TRUE(listDir(dir).empty());

    // A "folder" that is a file.
    const auto file = test::writeFile(dir / "file", "x");
    const std::string path = (file / "out.vdb").string();
    const std::string msg = expectThrows<IoError>([&] { io::writeVoxels(path, Format::Vdb, testSet(), testMeta()); });
    EXPECT_NE(msg.find("Not a directory"), std::string::npos) << msg;
    EXPECT_EQ(listDir(dir), std::vector<std::string>{"file"});
}

TEST(VoxelIoTest, UnwritableFolderIsIoError)
{
    if (::geteuid() == 0)
        GTEST_SKIP() << "root ignores folder permissions";
    const auto dir = test::scratchDir() / "ro";
    fs::create_directories(dir);
    fs::permissions(dir, fs::perms::owner_read | fs::perms::owner_exec);
    const std::string path = (dir / "out.vdb").string();
    const std::string msg = expectThrows<IoError>([&] { io::writeVoxels(path, Format::Vdb, testSet(), testMeta()); });
    fs::permissions(dir, fs::perms::owner_all);
    EXPECT_EQ(msg.rfind(path, 0), 0u) << msg;
    EXPECT_NE(msg.find("Permission denied"), std::string::npos) << msg;
    EXPECT_TRUE(listDir(dir).empty());
}

TEST(VoxelIoTest, ReplacesExistingFilesCompletely)
{
    const auto dir = test::scratchDir();
    const VoxelSet small = VoxelSet::fromVoxels(testGrid(), {{1, 2, 3}});
    for (const auto& fc : kFormats)
    {
        SCOPED_TRACE(fc.name);
        const std::string path = (dir / fc.name).string();
        io::writeVoxels(path, fc.format, testSet(), testMeta());
        io::writeVoxels(path, fc.format, small, Metadata());
        expectSameSet(small, io::readVoxels(path).set);
    }
    EXPECT_FALSE(hasTemporaries(dir));
}

TEST(VoxelIoTest, FailedWriteKeepsExistingFile)
{
    // A file size limit makes write() fail part way (EFBIG), like a full disk would.
    const auto dir = test::scratchDir();
    const VoxelSet small = VoxelSet::fromVoxels(testGrid(), {{1, 2, 3}});
    for (const auto& fc : kFormats)
    {
        SCOPED_TRACE(fc.name);
        const std::string path = (dir / fc.name).string();
        io::writeVoxels(path, fc.format, small, Metadata());
        const std::string before = readBytes(path);

        rlimit old{};
        ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old), 0);
        const auto oldHandler = std::signal(SIGXFSZ, SIG_IGN);
        rlimit limited = old;
        limited.rlim_cur = 1000;
        ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &limited), 0);
        std::string msg;
        try
        {
            io::writeVoxels(path, fc.format, testSet(), testMeta());
        }
        catch (const IoError& e)
        {
            msg = e.what();
        }
        ::setrlimit(RLIMIT_FSIZE, &old);
        std::signal(SIGXFSZ, oldHandler);

        EXPECT_NE(msg.find("File too large"), std::string::npos) << msg;
        EXPECT_EQ(readBytes(path), before);
        expectSameSet(small, io::readVoxels(path).set);
        EXPECT_FALSE(hasTemporaries(dir));
    }
}

TEST(VoxelIoTest, ReservedOrUnsafeMetadataKeysAreRefused)
{
    const auto dir = test::scratchDir();
    for (const auto& fc : kFormats)
        for (const char* key : {"grid_origin", "grid_dims", "", "a=b", "a:=b", "a: b", "#x", "new\nline"})
        {
            SCOPED_TRACE(std::string(fc.name) + " key '" + key + "'");
            Metadata m;
            m.set(key, "v");
            expectThrows<UsageError>([&] { io::writeVoxels((dir / fc.name).string(), fc.format, testSet(), m); });
        }
    Metadata name;
    name.set("name", "clobbers the grid name");
    expectThrows<UsageError>([&] { io::writeVoxels((dir / "n.vdb").string(), Format::Vdb, testSet(), name); });
    EXPECT_TRUE(listDir(dir).empty());
}

TEST(VoxelIoTest, VoxelOutsideGridIsRefused)
{
    const auto dir = test::scratchDir();
    GridSpec g = testGrid();
    VoxelSet set = VoxelSet::fromVoxels(g, {{g.dims[0], 0, 0}});
    for (const auto& fc : kFormats)
    {
        SCOPED_TRACE(fc.name);
        expectThrows<RuntimeError>([&] { io::writeVoxels((dir / fc.name).string(), fc.format, set, Metadata()); });
    }
    EXPECT_TRUE(listDir(dir).empty());
}

// ---- .vdb ----

TEST(VdbIoTest, OpensWithPlainOpenVdb)
{
    const auto dir = test::scratchDir();
    const std::string path = (dir / "out.vdb").string();
    const VoxelSet set = testSet();
    io::writeVoxels(path, Format::Vdb, set, testMeta());

    openvdb::initialize();
    openvdb::io::File file(path);
    file.open(false);
    const openvdb::GridPtrVecPtr grids = file.getGrids();
    file.close();
    ASSERT_EQ(grids->size(), 1u);
    const auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>((*grids)[0]);
    ASSERT_TRUE(grid);
    EXPECT_EQ(grid->getName(), "density");
    EXPECT_EQ(grid->getGridClass(), openvdb::GRID_FOG_VOLUME);
    EXPECT_EQ(grid->background(), 0.0f);
    EXPECT_EQ(grid->activeVoxelCount(), openvdb::Index64(set.count()));
    EXPECT_EQ(grid->tree().leafCount(), openvdb::Index32(set.bricks().size()));
    EXPECT_FALSE(grid->tree().hasActiveTiles());

    const auto acc = grid->getConstAccessor();
    set.forEach(
        [&](int x, int y, int z)
        {
            ASSERT_TRUE(acc.isValueOn(openvdb::Coord(x, y, z)));
            ASSERT_EQ(acc.getValue(openvdb::Coord(x, y, z)), 1.0f);
        });
    ASSERT_FALSE(set.contains(1, 1, 1));
    EXPECT_FALSE(acc.isValueOn(openvdb::Coord(1, 1, 1)));
    EXPECT_EQ(acc.getValue(openvdb::Coord(1, 1, 1)), 0.0f);

    // Index (i,j,k) maps to the world centre of voxel (i,j,k).
    const GridSpec g = set.grid();
    const auto& xf = grid->transform();
    EXPECT_TRUE(xf.isLinear());
    for (const Vec3i& v : {Vec3i{0, 0, 0}, Vec3i{36, 20, 12}, Vec3i{5, 17, 3}})
    {
        const openvdb::Vec3d w = xf.indexToWorld(openvdb::Coord(v[0], v[1], v[2]));
        for (int a = 0; a < 3; ++a)
            EXPECT_NEAR(w[a], g.origin[a] + (v[a] + 0.5) * g.voxelSize, 1e-12);
    }
    EXPECT_NEAR(xf.voxelSize()[0], 0.1, 1e-15);

    for (const auto& [key, value] : testMeta().entries)
        EXPECT_EQ(grid->metaValue<std::string>(key), value) << key;
    EXPECT_EQ(grid->metaValue<std::string>("grid_origin"), "-1.25 3.5 0.125");
    EXPECT_EQ(grid->metaValue<std::string>("grid_voxel_size"), "0.1");
    EXPECT_EQ(grid->metaValue<std::string>("grid_dims"), "37 21 13");
}

TEST(VdbIoTest, UuidIsDerivedFromContent)
{
    const auto dir = test::scratchDir();
    const std::string a = (dir / "a.vdb").string();
    const std::string b = (dir / "b.vdb").string();
    io::writeVoxels(a, Format::Vdb, testSet(), testMeta());
    io::writeVoxels(b, Format::Vdb, VoxelSet::fromVoxels(testGrid(), {{1, 2, 3}}), testMeta());
    const std::string bytesA = readBytes(a);
    const std::string bytesB = readBytes(b);
    ASSERT_GT(bytesA.size(), 57u);

    // Header: int64 magic, uint32 file version, uint32 x2 library version, char hasGridOffsets, 36-char UUID.
    int64_t magic = 0;
    uint32_t fileVersion = 0, major = 0;
    std::memcpy(&magic, bytesA.data(), 8);
    std::memcpy(&fileVersion, bytesA.data() + 8, 4);
    std::memcpy(&major, bytesA.data() + 12, 4);
    EXPECT_EQ(magic, int64_t(openvdb::OPENVDB_MAGIC));
    EXPECT_EQ(fileVersion, uint32_t(openvdb::OPENVDB_FILE_VERSION));
    EXPECT_EQ(major, uint32_t(openvdb::OPENVDB_LIBRARY_MAJOR_VERSION));
    EXPECT_EQ(bytesA[20], 1) << "written with grid offsets, like io::File";
    const std::string uuid = bytesA.substr(21, 36);
    for (size_t i = 0; i < uuid.size(); ++i)
    {
        if (i == 8 || i == 13 || i == 18 || i == 23)
            EXPECT_EQ(uuid[i], '-');
        else
            EXPECT_TRUE(std::isxdigit(uint8_t(uuid[i]))) << uuid;
    }
    EXPECT_NE(uuid, bytesB.substr(21, 36));

    // OpenVDB reads back the UUID we wrote.
    openvdb::initialize();
    openvdb::io::File file(a);
    file.open(false);
    EXPECT_EQ(file.getUniqueTag(), uuid);
    file.close();
}

// Rewriting our file with plain io::File gives the same bytes but for the random UUID at [21, 57): the
// writer in use produces exactly io::File's layout (grid offsets, compression, stats and delayed-load metadata,
// node order). For the tree-less writer that is what makes it trustworthy, and what io/CMakeLists.txt's list of
// verified OpenVDB versions rests on; for the portable one it checks that writing through io::Archive on our own
// stream is io::File's write.
void expectMatchesIoFile(const VoxelSet& set, const std::string& name, const Metadata& meta = testMeta())
{
    const auto dir = test::scratchDir();
    const std::string ours = (dir / (name + "-ours.vdb")).string();
    const std::string theirs = (dir / (name + "-theirs.vdb")).string();
    io::writeVoxels(ours, Format::Vdb, set, meta);
    openvdb::initialize();
    openvdb::io::File in(ours);
    in.open(false);
    const openvdb::GridPtrVecPtr grids = in.getGrids();
    in.close();
    openvdb::io::File out(theirs);
    out.write(*grids);
    out.close();
    const std::string a = readBytes(ours);
    const std::string b = readBytes(theirs);
    ASSERT_EQ(a.size(), b.size());
    EXPECT_EQ(a.substr(0, 21), b.substr(0, 21));
    EXPECT_TRUE(a.substr(57) == b.substr(57)) << "first difference at byte "
                                              << std::mismatch(a.begin(), a.end(), b.begin()).first - a.begin();
    EXPECT_NE(a.substr(21, 36), b.substr(21, 36));
}

// Several 4096^3 root children and 128^3 nodes in every order, a full brick, single voxels.
VoxelSet manyNodesSet()
{
    GridSpec g;
    g.dims = {9000, 300, 8300};
    g.voxelSize = 0.5;
    std::vector<Vec3i> voxels;
    uint32_t state = 99;
    auto next = [&](int n) {
        state = state * 1664525u + 1013904223u;
        return int((state >> 8) % uint32_t(n));
    };
    for (int i = 0; i < 3000; ++i)
        voxels.push_back({next(g.dims[0]), next(g.dims[1]), next(g.dims[2])});
    for (int x = 0; x < 8; ++x)
        for (int y = 0; y < 8; ++y)
            for (int z = 0; z < 8; ++z)
                voxels.push_back({4096 + x, 128 + y, 4088 + z});
    voxels.push_back({8999, 299, 8299});
    return VoxelSet::fromVoxels(g, voxels);
}

// A solid as --fill solid leaves it: whole bricks filling [0, 136)^3, so one whole 128^3 node and whole bricks in
// the next, a whole brick in another root child, partial bricks (single voxels, a brick short of one voxel).
VoxelSet solidSet()
{
    GridSpec g;
    g.dims = {4200, 150, 140};
    g.voxelSize = 0.25;
    VoxelSet set = VoxelSet::fromVoxels(g, {{140, 3, 4}, {4199, 149, 139}, {1, 145, 2}});
    std::vector<Brick>& bricks = set.mutableBricks();
    const auto whole = [&](int x, int y, int z) {
        Brick& b = bricks.emplace_back();
        b.coord = {x, y, z};
        std::fill(std::begin(b.bits), std::end(b.bits), ~uint64_t(0));
        return &b;
    };
    for (int x = 0; x < 17; ++x)
        for (int y = 0; y < 17; ++y)
            for (int z = 0; z < 17; ++z)
                whole(x, y, z);
    whole(4096 / 8, 2, 3);
    whole(20, 1, 1)->bits[3] &= ~uint64_t(16); // all but one voxel: a leaf
    set.canonicalize();
    return set;
}

Metadata solidMeta()
{
    Metadata m = testMeta();
    m.set("voxelize:fill", "solid");
    return m;
}

TEST(VdbIoTest, MatchesIoFileExceptUuid)
{
    expectMatchesIoFile(testSet(), "small");
}

TEST(VdbIoTest, MatchesIoFileAcrossNodesAndEmpty)
{
    expectMatchesIoFile(manyNodesSet(), "nodes");
    expectMatchesIoFile(VoxelSet(manyNodesSet().grid()), "empty");
}

TEST(VdbIoTest, MatchesIoFileWithSolidTiles)
{
    expectMatchesIoFile(solidSet(), "solid", solidMeta());
}

TEST(VdbIoTest, SolidTilesAreWhatPruneMakesOfTheLeaves)
{
    // A solid's file (voxelize:fill = solid) against plain OpenVDB: the same set written a leaf a brick (as any
    // other file), read, pruned by tools::prune and written by io::File, gives our bytes but for the UUID; and both
    // read back (our reader, OpenVDB) as the same voxels.
    const auto dir = test::scratchDir();
    const VoxelSet set = solidSet();
    const std::string ours = (dir / "tiles-ours.vdb").string(), leaves = (dir / "tiles-leaves.vdb").string();
    const std::string theirs = (dir / "tiles-theirs.vdb").string();
    io::writeVoxels(ours, Format::Vdb, set, solidMeta());
    io::writeVoxels(leaves, Format::Vdb, set, testMeta());
    openvdb::initialize();
    openvdb::io::File in(leaves);
    in.open(false);
    const openvdb::GridPtrVecPtr grids = in.getGrids();
    in.close();
    const auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>((*grids)[0]);
    ASSERT_TRUE(grid);
    EXPECT_EQ(grid->tree().leafCount(), set.bricks().size());
    openvdb::tools::prune(grid->tree());
    grid->insertMeta("voxelize:fill", openvdb::StringMetadata("solid"));
    openvdb::io::File out(theirs);
    out.write(*grids);
    out.close();
    const std::string a = readBytes(ours), b = readBytes(theirs);
    ASSERT_EQ(a.size(), b.size());
    EXPECT_TRUE(a.substr(57) == b.substr(57)) << "first difference at byte "
                                              << std::mismatch(a.begin(), a.end(), b.begin()).first - a.begin();
    EXPECT_LT(a.size() * 20, readBytes(leaves).size()) << "the tiles make the file far smaller";

    openvdb::io::File check(ours);
    check.open(false);
    const auto tiled = openvdb::gridPtrCast<openvdb::FloatGrid>((*check.getGrids())[0]);
    check.close();
    EXPECT_EQ(tiled->activeVoxelCount(), set.count());
    EXPECT_EQ(tiled->tree().leafCount(), 4u); // the partial bricks
    EXPECT_EQ(tiled->tree().activeTileCount(), 1u + (17 * 17 * 17 - 16 * 16 * 16) + 1u);
    expectSameSet(set, io::readVoxels(ours).set);
    const auto acc = tiled->getConstAccessor();
    set.forEach([&](int x, int y, int z) { ASSERT_TRUE(acc.isValueOn(openvdb::Coord(x, y, z))); });
}

// What 'voxelize info' prints (cli.cpp digestJson): format, grid, occupied count, bounding box, voxel hash and
// metadata, the grid in shortest round-trip form so that any bit of a difference shows.
std::string infoDigest(const io::VoxelFile& f)
{
    const GridSpec& g = f.set.grid();
    std::ostringstream s;
    s.precision(17);
    s << "format " << int(f.format) << "\ndims " << g.dims[0] << " " << g.dims[1] << " " << g.dims[2] << "\norigin "
      << g.origin[0] << " " << g.origin[1] << " " << g.origin[2] << "\nvoxel_size " << g.voxelSize << "\noccupied "
      << f.set.count();
    Vec3i lo, hi;
    if (f.set.bbox(lo, hi))
        s << "\nbbox " << lo[0] << " " << lo[1] << " " << lo[2] << " .. " << hi[0] << " " << hi[1] << " " << hi[2];
    else
        s << "\nbbox empty";
    s << "\nhash " << std::hex << voxelHash(f.set) << std::dec;
    for (const auto& [key, value] : sorted(f.meta.entries))
        s << "\nmeta " << key << ": " << value;
    return s.str();
}

struct WriterCase
{
    const char* name;
    VoxelSet set;
    Metadata meta;
};

// Several root nodes with a full brick, the small set with escapes in its metadata, an empty grid, no metadata.
std::vector<WriterCase> writerCases()
{
    std::vector<WriterCase> cases;
    cases.push_back({"nodes", manyNodesSet(), testMeta()});
    cases.push_back({"small", testSet(), testMeta()});
    cases.push_back({"empty", VoxelSet(testGrid()), testMeta()});
    cases.push_back({"nometa", VoxelSet::fromVoxels(testGrid(), {{0, 0, 0}, {36, 20, 12}}), Metadata()});
    cases.push_back({"solid", solidSet(), solidMeta()});
    return cases;
}

// Everything plain OpenVDB sees of the grid besides the tree: name, class, background, transform, all metadata
// (OpenVDB's statistics included).
std::string vdbHeaderDigest(const std::string& path)
{
    openvdb::initialize();
    openvdb::io::File file(path);
    file.open(false);
    const openvdb::GridPtrVecPtr grids = file.getGrids();
    file.close();
    if (grids->size() != 1)
        return "grids: " + std::to_string(grids->size());
    const auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>((*grids)[0]);
    if (!grid)
        return "not a FloatGrid";
    std::ostringstream xf; // the transform as stored, bit for bit
    grid->transform().write(xf);
    std::ostringstream s;
    s << "name " << grid->getName() << "\nclass " << openvdb::GridBase::gridClassToString(grid->getGridClass())
      << "\nbackground " << grid->background() << "\ntransform " << grid->transform() << "\ntransform bytes"
      << std::hex;
    for (const char c : xf.str())
        s << " " << int(uint8_t(c));
    s << std::dec << "\nmeta " << grid->str();
    return s.str();
}

TEST(VdbIoTest, PortableWriterStoresTheSameGrid)
{
    // The default writer (tree-less where the build enabled it) and the portable one, read back: the same digest
    // as 'voxelize info' gives, the same set as was written, the same grid as plain OpenVDB sees it.
    const auto dir = test::scratchDir();
    for (const WriterCase& c : writerCases())
    {
        SCOPED_TRACE(c.name);
        const std::string byDefault = (dir / (std::string(c.name) + "-default.vdb")).string();
        const std::string portable = (dir / (std::string(c.name) + "-portable.vdb")).string();
        io::writeVoxels(byDefault, Format::Vdb, c.set, c.meta);
        io::detail::writeVdbPortable(portable, c.set, c.meta);
        const io::VoxelFile a = io::readVoxels(byDefault);
        const io::VoxelFile b = io::readVoxels(portable);
        EXPECT_EQ(infoDigest(a), infoDigest(b));
        expectSameSet(c.set, b.set);
        EXPECT_EQ(b.meta.entries, sorted(c.meta.entries));
        EXPECT_EQ(vdbHeaderDigest(byDefault), vdbHeaderDigest(portable));
    }
    EXPECT_FALSE(hasTemporaries(dir));
}

TEST(VdbIoTest, PortableWriterGivesTheFastWritersBytes)
{
    // Both derive the UUID from the content and the fast writer reproduces io::File, so on an OpenVDB it was
    // verified against the files are identical, UUID included.
    if (!io::detail::vdbFastWriterEnabled())
        GTEST_SKIP() << "built with VOXELIZE_VDB_FAST_WRITER=OFF: the default writer is the portable one";
    const auto dir = test::scratchDir();
    for (const WriterCase& c : writerCases())
    {
        SCOPED_TRACE(c.name);
        const std::string fast = (dir / (std::string(c.name) + "-fast.vdb")).string();
        const std::string portable = (dir / (std::string(c.name) + "-portable.vdb")).string();
        io::writeVoxels(fast, Format::Vdb, c.set, c.meta);
        io::detail::writeVdbPortable(portable, c.set, c.meta);
        const std::string a = readBytes(fast);
        const std::string b = readBytes(portable);
        ASSERT_EQ(a.size(), b.size());
        EXPECT_TRUE(a == b) << "first difference at byte "
                            << std::mismatch(a.begin(), a.end(), b.begin()).first - a.begin();
    }
}

TEST(VdbIoTest, PortableWriterChecksItsInput)
{
    const auto dir = test::scratchDir();
    Metadata reserved;
    reserved.set("class", "level set");
    expectThrows<UsageError>([&] { io::detail::writeVdbPortable((dir / "r.vdb").string(), testSet(), reserved); });
    expectThrows<IoError>(
        [&] { io::detail::writeVdbPortable((dir / "none" / "m.vdb").string(), testSet(), testMeta()); });
    EXPECT_TRUE(listDir(dir).empty());
}

TEST(VdbIoTest, TruncatedFileIsInputError)
{
    const auto dir = test::scratchDir();
    const std::string path = (dir / "out.vdb").string();
    io::writeVoxels(path, Format::Vdb, testSet(), testMeta());
    const std::string bytes = readBytes(path);
    const std::string cut = (dir / "cut.vdb").string();
    const size_t step = bytes.size() > 4000 ? 7 : 1;
    for (size_t n = 0; n < bytes.size(); n += (n < 200 ? 1 : step))
    {
        test::writeFile(cut, bytes.substr(0, n));
        try
        {
            io::readVoxels(cut);
            ADD_FAILURE() << "no error at length " << n << " of " << bytes.size();
        }
        catch (const InputError& e)
        {
            EXPECT_EQ(std::string(e.what()).rfind(cut, 0), 0u) << e.what();
        }
        catch (const std::exception& e)
        {
            ADD_FAILURE() << "length " << n << ": " << e.what();
        }
    }
}

TEST(VdbIoTest, ReadsGridWrittenByOtherTools)
{
    // No grid_* metadata: the grid is the active bounding box, placed by the transform (centres on indices).
    const auto dir = test::scratchDir();
    const std::string path = (dir / "foreign.vdb").string();
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setName("smoke");
    grid->setTransform(openvdb::math::Transform::createLinearTransform(0.5));
    grid->transform().postTranslate(openvdb::Vec3d(1.0, 2.0, 3.0));
    auto acc = grid->getAccessor();
    acc.setValue(openvdb::Coord(-3, 5, 10), 0.7f);
    acc.setValue(openvdb::Coord(4, 6, 10), 1.0f);
    acc.setValue(openvdb::Coord(0, 9, 12), 2.0f);
    openvdb::io::File out(path);
    out.write(openvdb::GridPtrVec{grid});
    out.close();

    const io::VoxelFile file = io::readVoxels(path);
    const GridSpec& g = file.set.grid();
    EXPECT_EQ(g.voxelSize, 0.5);
    EXPECT_EQ(g.dims, (Vec3i{8, 5, 3}));
    EXPECT_DOUBLE_EQ(g.origin[0], 1.0 - 3 * 0.5 - 0.25);
    EXPECT_DOUBLE_EQ(g.origin[1], 2.0 + 5 * 0.5 - 0.25);
    EXPECT_DOUBLE_EQ(g.origin[2], 3.0 + 10 * 0.5 - 0.25);
    EXPECT_EQ(file.set.count(), 3u);
    EXPECT_TRUE(file.set.contains(0, 0, 0));
    EXPECT_TRUE(file.set.contains(7, 1, 0));
    EXPECT_TRUE(file.set.contains(3, 4, 2));
}

// ---- .vdb files from other writers, and malformed ones (issue 13) ----

// Writes `grids` as plain OpenVDB does: io::File (with grid offsets), or io::Stream (without).
void writeWithOpenVdb(const std::string& path, const openvdb::GridPtrVec& grids, uint32_t compression,
                      bool stream = false)
{
    openvdb::initialize();
    if (stream)
    {
        std::ofstream os(path, std::ios::binary);
        openvdb::io::Stream out(os);
        out.setCompression(compression);
        out.write(grids);
        return;
    }
    openvdb::io::File out(path);
    out.setCompression(compression);
    out.write(grids);
    out.close();
}

// The active voxels plain OpenVDB reads for grid `name` of `path` (io::File, or io::Stream for a file without
// grid offsets), active tiles voxelized, in file index coordinates.
std::vector<Vec3i> openVdbActiveVoxels(const std::string& path, const std::string& name, bool stream = false)
{
    openvdb::initialize();
    openvdb::GridPtrVecPtr grids;
    if (stream)
    {
        std::ifstream is(path, std::ios::binary);
        openvdb::io::Stream in(is);
        grids = in.getGrids();
    }
    else
    {
        openvdb::io::File in(path);
        in.open(false);
        grids = in.getGrids();
        in.close();
    }
    std::vector<Vec3i> voxels;
    for (const auto& g : *grids)
        if (const auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(g); grid && grid->getName() == name)
        {
            grid->tree().voxelizeActiveTiles();
            for (auto leaf = grid->tree().cbeginLeaf(); leaf; ++leaf)
                for (auto v = leaf->cbeginValueOn(); v; ++v)
                    voxels.push_back({v.getCoord().x(), v.getCoord().y(), v.getCoord().z()});
            break;
        }
    return voxels;
}

// readVoxels on a file from another writer gives what plain OpenVDB reads: the same voxels, the grid's corner at
// the active box's minimum, placed by the transform.
void expectReadsAsOpenVdb(const std::string& path, const std::string& name, bool stream = false)
{
    const std::vector<Vec3i> theirs = openVdbActiveVoxels(path, name, stream);
    ASSERT_FALSE(theirs.empty());
    Vec3i lo = theirs[0];
    for (const Vec3i& v : theirs)
        for (int a = 0; a < 3; ++a)
            lo[a] = std::min(lo[a], v[a]);
    std::vector<Vec3i> shifted;
    for (const Vec3i& v : theirs)
        shifted.push_back({v[0] - lo[0], v[1] - lo[1], v[2] - lo[2]});
    const io::VoxelFile file = io::readVoxels(path);
    expectSameSet(VoxelSet::fromVoxels(file.set.grid(), shifted), file.set);
}

// A FloatGrid as other tools write them: values other than 1, voxels at negative and unaligned coordinates in two
// root children, a fuller leaf, an active leaf-sized tile beside an inactive one, an inactive root tile.
openvdb::FloatGrid::Ptr foreignGrid(const std::string& name)
{
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setName(name);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(0.25));
    grid->transform().postTranslate(openvdb::Vec3d(-1.0, 2.0, 0.5));
    auto acc = grid->getAccessor();
    acc.setValue(openvdb::Coord(-3, 5, 10), 0.7f);
    acc.setValue(openvdb::Coord(4, 6, 10), 1.0f);
    acc.setValue(openvdb::Coord(0, 9, 12), -2.0f);
    acc.setValue(openvdb::Coord(-4000, 100, 37), 3.0f);
    for (int i = 0; i < 300; ++i)
        acc.setValue(openvdb::Coord(40 + i % 8, 48 + i / 8 % 8, 56 + i % 5), float(i));
    grid->tree().addTile(1, openvdb::Coord(512, 8, 16), 2.0f, /*active=*/true);
    grid->tree().addTile(1, openvdb::Coord(520, 8, 16), 2.0f, /*active=*/false);
    grid->tree().addTile(3, openvdb::Coord(8192, 0, 0), 9.0f, /*active=*/false);
    return grid;
}

TEST(VdbIoTest, ReadsWhatOpenVdbWritesInEveryEncoding)
{
    using namespace openvdb::io;
    const auto dir = test::scratchDir();
    for (const uint32_t compression : {uint32_t(COMPRESS_NONE), uint32_t(COMPRESS_ACTIVE_MASK), uint32_t(COMPRESS_ZIP),
                                       uint32_t(COMPRESS_ZIP | COMPRESS_ACTIVE_MASK), uint32_t(COMPRESS_BLOSC),
                                       uint32_t(COMPRESS_BLOSC | COMPRESS_ACTIVE_MASK)})
        for (const bool half : {false, true})
            for (const bool stream : {false, true})
            {
                SCOPED_TRACE(compressionToString(compression) + (half ? ", half" : "") + (stream ? ", stream" : ""));
                const auto grid = foreignGrid("smoke");
                grid->setSaveFloatAsHalf(half);
                const std::string path = (dir / "foreign.vdb").string();
                writeWithOpenVdb(path, {grid}, compression, stream);
                expectReadsAsOpenVdb(path, "smoke", stream);
            }
}

TEST(VdbIoTest, ActiveTilesBecomeVoxels)
{
    // A 128^3 tile and a leaf-sized one, on an aligned and an unaligned active box.
    const auto dir = test::scratchDir();
    for (const bool aligned : {true, false})
    {
        SCOPED_TRACE(aligned ? "aligned" : "unaligned");
        openvdb::initialize();
        auto grid = openvdb::FloatGrid::create(0.0f);
        grid->setName("tiles");
        grid->tree().addTile(2, openvdb::Coord(128, 0, 256), 1.0f, true);
        grid->tree().addTile(1, openvdb::Coord(8, 8, 8), 1.0f, true);
        grid->tree().setValueOn(aligned ? openvdb::Coord(0, 0, 0) : openvdb::Coord(3, 2, 5), 1.0f);
        const std::string path = (dir / "tiles.vdb").string();
        writeWithOpenVdb(path, {grid}, openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK);
        expectReadsAsOpenVdb(path, "tiles");
        EXPECT_EQ(io::readVoxels(path).set.count(), 128u * 128 * 128 + 512 + 1);
    }
}

TEST(VdbIoTest, TilesBeyondTheBudgetAreInputError)
{
    // One active root tile is 4096^3 voxels in a file of a few hundred bytes: not expanded.
    const auto dir = test::scratchDir();
    auto grid = foreignGrid("big");
    grid->tree().addTile(3, openvdb::Coord(-8192, 0, 0), 1.0f, true);
    const std::string path = (dir / "big.vdb").string();
    writeWithOpenVdb(path, {grid}, openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK);
    const std::string msg = expectThrows<InputError>([&] { io::readVoxels(path); });
    EXPECT_EQ(msg.rfind(path, 0), 0u) << msg;
    EXPECT_NE(msg.find("active tiles"), std::string::npos) << msg;
}

TEST(VdbIoTest, PicksTheDensityGridElseTheFirstFloatGrid)
{
    const auto dir = test::scratchDir();
    const uint32_t blosc = openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK;
    openvdb::initialize();
    auto vel = openvdb::Vec3SGrid::create();
    vel->setName("vel");
    vel->tree().setValueOn(openvdb::Coord(1, 2, 3), openvdb::Vec3s(1, 0, 0));
    auto smoke = foreignGrid("smoke");
    auto density = openvdb::FloatGrid::create(0.0f);
    density->setName("density");
    density->tree().setValueOn(openvdb::Coord(7, 7, 7), 1.0f);
    density->tree().setValueOn(openvdb::Coord(9, 7, 7), 1.0f);
    auto doubles = openvdb::DoubleGrid::create(0.0);
    doubles->setName("density");

    const std::string path = (dir / "grids.vdb").string();
    writeWithOpenVdb(path, {vel, smoke, density}, blosc);
    expectReadsAsOpenVdb(path, "density");
    EXPECT_EQ(io::readVoxels(path).set.count(), 2u);
    writeWithOpenVdb(path, {vel, smoke, doubles}, blosc);
    expectReadsAsOpenVdb(path, "smoke");
    writeWithOpenVdb(path, {smoke, density}, blosc, /*stream=*/true);
    expectReadsAsOpenVdb(path, "density", /*stream=*/true);

    // Without grid offsets a grid of another type cannot be skipped; with none of float type there is nothing.
    writeWithOpenVdb(path, {vel, density}, blosc, /*stream=*/true);
    std::string msg = expectThrows<InputError>([&] { io::readVoxels(path); });
    EXPECT_NE(msg.find("'vel' ('Tree_vec3s_5_4_3') cannot be skipped"), std::string::npos) << msg;
    writeWithOpenVdb(path, {vel, doubles}, blosc);
    msg = expectThrows<InputError>([&] { io::readVoxels(path); });
    EXPECT_EQ(msg, path + ": no float grid (Tree_float_5_4_3) in the file; it holds grid 'vel' ('Tree_vec3s_5_4_3'), "
                          "grid 'density' ('Tree_double_5_4_3')");
}

TEST(VdbIoTest, InstancedGrids)
{
    // An instance shares an earlier grid's tree and is written without one: skipped, or refused where it is the
    // grid to read.
    const auto dir = test::scratchDir();
    const uint32_t blosc = openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK;
    const auto smoke = foreignGrid("smoke");
    const auto copy = openvdb::gridPtrCast<openvdb::FloatGrid>(smoke->copyGrid()); // shares the tree
    const std::string path = (dir / "instances.vdb").string();
    for (const bool stream : {false, true})
    {
        SCOPED_TRACE(stream ? "stream" : "file");
        copy->setName("copy");
        writeWithOpenVdb(path, {smoke, copy}, blosc, stream);
        expectReadsAsOpenVdb(path, "smoke", stream);
        copy->setName("density");
        writeWithOpenVdb(path, {smoke, copy}, blosc, stream);
        const std::string msg = expectThrows<InputError>([&] { io::readVoxels(path); });
        EXPECT_NE(msg.find("is an instance of grid 'smoke'"), std::string::npos) << msg;
    }
}

// Where a .vdb's first grid keeps its buffers (the descriptor's second offset), read from the bytes.
size_t vdbBlockPos(const std::string& bytes)
{
    size_t at = 57 + 4 + 4;     // header, an empty file metadata map, the grid count
    for (int s = 0; s < 3; ++s) // name, type, instance parent
    {
        uint32_t n = 0;
        std::memcpy(&n, bytes.data() + at, 4);
        at += 4 + n;
    }
    int64_t pos = 0;
    std::memcpy(&pos, bytes.data() + at + 8, 8);
    return size_t(pos);
}

template <typename T> void patch(std::string& bytes, size_t at, T value)
{
    ASSERT_LE(at + sizeof value, bytes.size());
    std::memcpy(bytes.data() + at, &value, sizeof value);
}

// Each is an InputError naming the file, at once: no length or count from the file is allocated before the bytes
// are there (the fuzz findings of tests/fuzz/regressions/vdb/).
void expectMalformed(const fs::path& path, const std::string& bytes, const std::string& expected)
{
    test::writeFile(path, bytes);
    const std::string msg = expectThrows<InputError>([&] { io::readVoxels(path.string()); });
    EXPECT_EQ(msg.rfind(path.string() + ": ", 0), 0u) << msg;
    EXPECT_NE(msg.find(expected), std::string::npos) << msg;
}

TEST(VdbIoTest, LengthPastTheEndIsInputError)
{
    const auto dir = test::scratchDir();
    const std::string path = (dir / "ours.vdb").string();
    io::writeVoxels(path, Format::Vdb, testSet(), testMeta());
    const std::string good = readBytes(path);
    const auto bad = dir / "bad.vdb";
    const auto u32 = [](uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };

    // File metadata: one string entry of 3 GB.
    expectMalformed(bad, good.substr(0, 57) + u32(1) + u32(4) + "name" + u32(6) + "string" + u32(3u << 30) + "abc",
                    "a metadata value at byte 83 needs 3221225472 bytes, 3 are left");
    // The grid's own metadata: grid_dims' value.
    std::string bytes = good;
    const size_t key = bytes.find("grid_dims");
    ASSERT_NE(key, std::string::npos);
    ASSERT_EQ(bytes.substr(key + 9, 10), u32(6) + "string");
    patch(bytes, key + 19, uint32_t(0xfffffff0));
    expectMalformed(bad, bytes, "a metadata value at byte " + std::to_string(key + 23) + " needs 4294967280 bytes");
    // The grid descriptor's name.
    bytes = good;
    patch(bytes, 65, uint32_t(0x7fffffff));
    expectMalformed(bad, bytes, "a grid name at byte 69 needs 2147483647 bytes");

    // The first leaf's values: its block size (after the leaf's value mask and compression code), for the blosc
    // block of our writer and a zip block of io::File's.
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->tree().setValueOn(openvdb::Coord(1, 2, 3), 0.5f);
    const std::string zipPath = (dir / "zip.vdb").string();
    writeWithOpenVdb(zipPath, {grid}, openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK);
    for (const std::string& file : {good, readBytes(zipPath)})
    {
        const size_t block = vdbBlockPos(file) + 64;
        ASSERT_EQ(file[block], 0) << "compression code NO_MASK_OR_INACTIVE_VALS: the block size follows";
        for (const int64_t size : {int64_t(1) << 36, int64_t(5) << 50, int64_t(-1) << 40, INT64_MIN, int64_t(1)})
        {
            SCOPED_TRACE(size);
            bytes = file;
            patch(bytes, block + 1, size);
            expectMalformed(bad, bytes, size < 0 ? "an uncompressed block's size is " : "block");
        }
    }
}

TEST(VdbIoTest, TileFlagOtherThanZeroOrOneIsInputError)
{
    // A grid of one inactive root tile: its active flag, a bool in OpenVDB's reader, is the file's last byte.
    const auto dir = test::scratchDir();
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->tree().addTile(3, openvdb::Coord(0, 0, 0), 2.0f, /*active=*/false);
    const std::string path = (dir / "tile.vdb").string();
    writeWithOpenVdb(path, {grid}, openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK);
    std::string bytes = readBytes(path);
    ASSERT_EQ(bytes.back(), 0);
    EXPECT_EQ(io::readVoxels(path).set.count(), 0u) << "an inactive tile holds no voxel";
    for (const char flag : {'\x02', '\x07', '\xff'})
    {
        bytes.back() = flag;
        expectMalformed(dir / "bad.vdb", bytes,
                        "a root tile's active flag is " + std::to_string(uint8_t(flag)) + ", not 0 or 1");
    }
}

// Every prefix of each small file is an InputError naming it; in memory (readVdbBytes), so that each length is
// tried, not a sample.
TEST(VdbIoTest, EveryTruncationIsInputError)
{
    const auto dir = test::scratchDir();
    std::vector<std::string> files;
    const std::string ours = (dir / "ours.vdb").string();
    io::writeVoxels(ours, Format::Vdb, VoxelSet::fromVoxels(testGrid(), {{0, 0, 0}, {36, 20, 12}}), testMeta());
    files.push_back(readBytes(ours));
    const std::string foreign = (dir / "foreign.vdb").string();
    for (const bool stream : {false, true})
    {
        writeWithOpenVdb(foreign, {foreignGrid("smoke")}, openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK,
                         stream);
        files.push_back(readBytes(foreign));
    }
    const std::string cut = (dir / "cut.vdb").string();
    for (const std::string& bytes : files)
    {
        EXPECT_NO_THROW(io::detail::readVdbBytes(cut, bytes));
        for (size_t n = 0; n < bytes.size(); ++n)
        {
            const std::string msg =
                expectThrows<InputError>([&] { io::detail::readVdbBytes(cut, std::string_view(bytes).substr(0, n)); });
            ASSERT_EQ(msg.rfind(cut + ": ", 0), 0u) << "length " << n << " of " << bytes.size() << ": " << msg;
        }
        expectThrows<InputError>([&] { io::detail::readVdbBytes(cut, bytes + '\0'); });
    }
}

// Any byte of a small file changed: read, or an InputError, never anything else (the fuzz target tries far more).
TEST(VdbIoTest, EveryChangedByteIsReadOrInputError)
{
    const auto dir = test::scratchDir();
    const std::string path = (dir / "ours.vdb").string();
    io::writeVoxels(path, Format::Vdb, VoxelSet::fromVoxels(testGrid(), {{0, 0, 0}, {36, 20, 12}}), testMeta());
    const std::string good = readBytes(path);
    for (size_t i = 0; i < good.size(); ++i)
        for (const uint8_t change : {uint8_t(0x01), uint8_t(0x80), uint8_t(0xff)})
        {
            std::string bytes = good;
            bytes[i] = char(uint8_t(bytes[i]) ^ change);
            try
            {
                io::detail::readVdbBytes(path, bytes);
            }
            catch (const InputError&)
            {
            }
            catch (const std::exception& e)
            {
                ADD_FAILURE() << "byte " << i << " ^ " << int(change) << ": " << e.what();
            }
        }
}

// ---- .raw + .nhdr ----

TEST(RawIoTest, HeaderLayout)
{
    const auto dir = test::scratchDir();
    io::writeVoxels((dir / "vol.raw").string(), Format::Raw, testSet(), testMeta());
    EXPECT_EQ(listDir(dir), (std::vector<std::string>{"vol.nhdr", "vol.raw"}));
    EXPECT_EQ(readBytes(dir / "vol.nhdr"), "NRRD0004\n"
                                           "# voxelize occupancy volume: 255 = occupied voxel, 0 = empty; x fastest, "
                                           "then y, then z\n"
                                           "type: uint8\n"
                                           "space dimension: 3\n"
                                           "dimension: 4\n"
                                           "sizes: 1 37 21 13\n"
                                           "space directions: none (0.1,0,0) (0,0.1,0) (0,0,0.1)\n"
                                           "kinds: scalar domain domain domain\n"
                                           "encoding: raw\n"
                                           "space origin: (-1.2,3.55,0.175)\n"
                                           "grid_origin:=-1.25 3.5 0.125\n"
                                           "grid_voxel_size:=0.1\n"
                                           "grid_dims:=37 21 13\n"
                                           "voxelize:version:=0.1.0\n"
                                           "mode:=edge\n"
                                           "inputs:=a b.obj\\nc\\\\d.gltf\n"
                                           "empty:=\n"
                                           "data_hash:=fnv1a64-words:eee36d00c0312e52\n"
                                           "data file: vol.raw\n");
    // The hash, computed independently: FNV-1a 64 over little-endian 64-bit words, the last one zero-padded.
    const std::string raw = readBytes(dir / "vol.raw");
    uint64_t h = 0xcbf29ce484222325ull;
    for (size_t i = 0; i < raw.size(); i += 8)
    {
        uint64_t word = 0;
        for (size_t k = 0; k < 8 && i + k < raw.size(); ++k)
            word |= uint64_t(uint8_t(raw[i + k])) << (8 * k);
        h = (h ^ word) * 0x100000001b3ull;
    }
    EXPECT_EQ(h, 0xeee36d00c0312e52ull);
}

TEST(RawIoTest, RawBytesAreXFastest)
{
    const auto dir = test::scratchDir();
    const VoxelSet set = testSet();
    io::writeVoxels((dir / "vol.nhdr").string(), Format::Raw, set, Metadata());
    const std::string raw = readBytes(dir / "vol.raw");
    const Vec3i d = set.grid().dims;
    ASSERT_EQ(raw.size(), size_t(d[0]) * d[1] * d[2]);
    uint64_t occupied = 0;
    for (int z = 0; z < d[2]; ++z)
        for (int y = 0; y < d[1]; ++y)
            for (int x = 0; x < d[0]; ++x)
            {
                const uint8_t b = uint8_t(raw[size_t(x) + size_t(d[0]) * (size_t(y) + size_t(d[1]) * size_t(z))]);
                ASSERT_EQ(b, set.contains(x, y, z) ? 255 : 0) << x << " " << y << " " << z;
                occupied += b != 0;
            }
    EXPECT_EQ(occupied, set.count());
}

TEST(RawIoTest, ReadsThroughEitherFile)
{
    const auto dir = test::scratchDir();
    const VoxelSet set = testSet();
    io::writeVoxels((dir / "vol.nhdr").string(), Format::Raw, set, testMeta());
    expectSameSet(set, io::readVoxels((dir / "vol.raw").string()).set);
    expectSameSet(set, io::readVoxels((dir / "vol.nhdr").string()).set);
    EXPECT_EQ(io::readVoxels((dir / "vol.raw").string()).meta.entries, testMeta().entries);
}

TEST(RawIoTest, OverLimitIsRefusedBeforeTouchingFiles)
{
    const auto dir = test::scratchDir();
    const std::string path = (dir / "vol.raw").string();
    const VoxelSet set = testSet();
    io::writeVoxels(path, Format::Raw, set, testMeta());
    const std::string rawBefore = readBytes(dir / "vol.raw");
    const std::string hdrBefore = readBytes(dir / "vol.nhdr");

    const uint64_t bytes = set.grid().voxelCount();
    const std::string msg = expectThrows<UsageError>(
        [&] { io::writeVoxels(path, Format::Raw, VoxelSet(testGrid()), Metadata(), bytes - 1); });
    EXPECT_EQ(msg.rfind(path, 0), 0u) << msg;
    EXPECT_NE(msg.find(std::to_string(bytes) + " bytes"), std::string::npos) << msg;
    EXPECT_NE(msg.find("GiB"), std::string::npos) << msg;
    EXPECT_NE(msg.find("--max-raw-bytes"), std::string::npos) << msg;
    EXPECT_EQ(readBytes(dir / "vol.raw"), rawBefore);
    EXPECT_EQ(readBytes(dir / "vol.nhdr"), hdrBefore);
    EXPECT_EQ(listDir(dir), (std::vector<std::string>{"vol.nhdr", "vol.raw"}));

    // Exactly at the limit is fine.
    io::writeVoxels(path, Format::Raw, set, testMeta(), bytes);

    // Default limit is 4 GiB.
    GridSpec huge = testGrid();
    huge.dims = {2048, 2048, 1025};
    const std::string big = (dir / "big.raw").string();
    const std::string hugeMsg =
        expectThrows<UsageError>([&] { io::writeVoxels(big, Format::Raw, VoxelSet(huge), Metadata()); });
    EXPECT_NE(hugeMsg.find("4.00 GiB"), std::string::npos) << hugeMsg;
    EXPECT_EQ(listDir(dir), (std::vector<std::string>{"vol.nhdr", "vol.raw"}));
}

namespace
{

// Three versions of one .nhdr/.raw pair: A and B differ in grid (so in the raw's size), A and C only in their voxels.
// Each carries its own tag in the metadata, which the header holds: a read whose tag and voxels disagree saw the
// header of one version and the raw of another.
struct PairVersion
{
    std::string tag;
    VoxelSet set;
};

std::vector<PairVersion> pairVersions()
{
    GridSpec other = testGrid();
    other.dims = {40, 16, 9};
    GridSpec same = testGrid();
    VoxelSet c = VoxelSet::fromVoxels(same, {{1, 2, 3}, {30, 20, 12}});
    return {{"A", testSet()}, {"B", testSet(other)}, {"C", std::move(c)}};
}

Metadata tagged(const std::string& tag)
{
    Metadata m;
    m.set("tag", tag);
    return m;
}

// "" when the pair at `path` is one whole version (or absent, if allowed); else what was mixed.
std::string checkPair(const std::string& path, const std::vector<PairVersion>& versions, bool mayBeAbsent)
{
    io::VoxelFile file;
    try
    {
        file = io::readVoxels(path);
    }
    catch (const IoError& e)
    {
        return mayBeAbsent ? "" : std::string("unreadable: ") + e.what();
    }
    catch (const std::exception& e)
    {
        return std::string("mixed: ") + e.what();
    }
    const std::string* tag = file.meta.find("tag");
    for (const PairVersion& v : versions)
        if (tag && *tag == v.tag)
            return file.set.grid() == v.set.grid() && voxelHash(file.set) == voxelHash(v.set)
                       ? ""
                       : "mixed: header of " + v.tag + ", voxels of another version";
    return "no tag";
}

} // namespace

TEST(RawIoTest, MismatchedPairIsRefused)
{
    // What a SIGKILL between the two renames can still leave: a raw of the same size from another write.
    const auto dir = test::scratchDir();
    const std::vector<PairVersion> versions = pairVersions();
    io::writeVoxels((dir / "a.nhdr").string(), Format::Raw, versions[0].set, tagged("A"));
    io::writeVoxels((dir / "c.nhdr").string(), Format::Raw, versions[2].set, tagged("C"));
    fs::copy_file(dir / "c.raw", dir / "a.raw", fs::copy_options::overwrite_existing);
    const std::string msg = expectThrows<InputError>([&] { io::readVoxels((dir / "a.nhdr").string()); });
    EXPECT_NE(msg.find("come from different writes"), std::string::npos) << msg;
    EXPECT_EQ(msg.rfind((dir / "a.raw").string(), 0), 0u) << msg;
    // The key is the format's own.
    Metadata meta;
    meta.set("data_hash", "x");
    expectThrows<UsageError>([&] { io::writeVoxels((dir / "d.nhdr").string(), Format::Raw, testSet(), meta); });
}

TEST(RawIoTest, ConcurrentWritersAndReadersSeeWholePairs)
{
    // Two runs writing the same .nhdr left a mismatched pair in 1 of 200 trials (both exiting 0), and a reader
    // between a writer's two renames sees one too.
    const auto dir = test::scratchDir();
    const std::string path = (dir / "out.nhdr").string();
    const std::vector<PairVersion> versions = pairVersions();
    io::writeVoxels(path, Format::Raw, versions[0].set, tagged("A"));
    std::atomic<bool> done{false};
    std::atomic<int> mixes{0};
    std::string firstMix;
    std::mutex firstMixLock;
    auto note = [&](const std::string& problem)
    {
        if (problem.empty())
            return;
        if (mixes++ == 0)
        {
            std::lock_guard<std::mutex> lock(firstMixLock);
            firstMix = problem;
        }
    };
    std::thread reader(
        [&]
        {
            while (!done)
                note(checkPair(path, versions, false));
        });
    std::vector<std::thread> writers;
    for (const PairVersion& v : versions)
        writers.emplace_back(
            [&, v = &v]
            {
                for (int trial = 0; trial < 50; ++trial)
                    io::writeVoxels(path, Format::Raw, v->set, tagged(v->tag));
            });
    for (std::thread& w : writers)
        w.join();
    done = true;
    reader.join();
    note(checkPair(path, versions, false));
    EXPECT_EQ(mixes.load(), 0) << firstMix;
    EXPECT_EQ(listDir(dir), (std::vector<std::string>{"out.nhdr", "out.raw"}));
}

TEST(RawIoTest, SigtermNeverLeavesAMixedPair)
{
    // A SIGTERM between the two renames left the new .raw under the old .nhdr. A child process rewrites the pair in
    // a loop, alternating two versions, and is killed at a random moment; the pair left must be one version.
    const auto dir = test::scratchDir();
    const std::string path = (dir / "out.nhdr").string();
    const std::vector<PairVersion> versions = pairVersions();
    std::mt19937 rng(11);
    int mixes = 0;
    std::string firstMix;
    for (int trial = 0; trial < 40; ++trial)
    {
        io::writeVoxels(path, Format::Raw, versions[0].set, tagged("A"));
        const pid_t child = ::fork();
        ASSERT_GE(child, 0);
        if (child == 0)
        {
            io::removeTemporariesOnSignal();
            for (size_t i = 1;; ++i)
                io::writeVoxels(path, Format::Raw, versions[i % 2 ? 1 : 2].set, tagged(versions[i % 2 ? 1 : 2].tag));
        }
        std::this_thread::sleep_for(std::chrono::microseconds(2000 + rng() % 30000));
        ::kill(child, SIGTERM);
        int status = 0;
        ::waitpid(child, &status, 0);
        EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGTERM);
        const std::string problem = checkPair(path, versions, false);
        if (!problem.empty() && mixes++ == 0)
            firstMix = problem;
        // A signal while open() created a temporary leaked it (it was registered for removal only afterwards).
        EXPECT_FALSE(hasTemporaries(dir)) << "trial " << trial << ": " << ::testing::PrintToString(listDir(dir));
    }
    EXPECT_EQ(mixes, 0) << firstMix;
}

TEST(RawIoTest, WrongRawSizeIsInputError)
{
    const auto dir = test::scratchDir();
    io::writeVoxels((dir / "vol.raw").string(), Format::Raw, testSet(), testMeta());
    const std::string raw = readBytes(dir / "vol.raw");
    for (size_t n : {size_t(0), size_t(1), raw.size() / 2, raw.size() - 1, raw.size() + 1})
    {
        SCOPED_TRACE(n);
        test::writeFile(dir / "vol.raw", n <= raw.size() ? raw.substr(0, n) : raw + "x");
        const std::string msg = expectThrows<InputError>([&] { io::readVoxels((dir / "vol.nhdr").string()); });
        EXPECT_EQ(msg.rfind((dir / "vol.raw").string(), 0), 0u) << msg;
    }
    fs::remove(dir / "vol.raw");
    expectThrows<IoError>([&] { io::readVoxels((dir / "vol.nhdr").string()); });
}

TEST(RawIoTest, MalformedHeaderIsInputError)
{
    const auto dir = test::scratchDir();
    test::writeFile(dir / "v.raw", std::string(8, '\0'));
    const std::string good = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: v.raw\n";
    EXPECT_EQ(io::readVoxels(test::writeFile(dir / "v.nhdr", good).string()).set.grid().dims, (Vec3i{2, 2, 2}));
    // The 4-D scalar layout voxelize writes since issue 12 (a first axis of 1 sample), as another tool might write it.
    const std::string good4 = "NRRD0004\ntype: uint8\ndimension: 4\nsizes: 1 2 2 2\nspacings: nan 1 1 1\n"
                              "encoding: raw\ndata file: v.raw\n";
    EXPECT_EQ(io::readVoxels(test::writeFile(dir / "v.nhdr", good4).string()).set.grid().dims, (Vec3i{2, 2, 2}));
    const char* bad[] = {
        "NRRD0004\ntype: uint8\ndimension: 4\nsizes: 2 2 2 2\nencoding: raw\ndata file: v.raw\n",
        "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: v.raw\n",
        "NRRD0004\ntype: uint8\ndimension: 2\nsizes: 2 4\nencoding: raw\ndata file: v.raw\n",
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2\nencoding: raw\ndata file: v.raw\n",
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 x\nencoding: raw\ndata file: v.raw\n",
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: gzip\ndata file: v.raw\n",
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n",
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: v.raw\ngrid_dims:=2 2 3\n",
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: v.raw\ngrid_voxel_size:=0\n",
        "NRRD0004\ntype: uint8\nnonsense line\n",
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\nattached data",
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nspace directions: (1,0,0) (0,2,0) (0,0,1)\n"
        "encoding: raw\ndata file: v.raw\n",
        "NRRD9\n",
    };
    for (const char* text : bad)
    {
        SCOPED_TRACE(text);
        const auto path = test::writeFile(dir / "v.nhdr", text);
        const std::string msg = expectThrows<InputError>([&] { io::readVoxels(path.string()); });
        EXPECT_EQ(msg.rfind(path.string(), 0), 0u) << msg;
    }
}

TEST(RawIoTest, ReadsHeaderWithoutGridKeys)
{
    // From another tool: the grid comes from space directions and the centre of the first sample.
    const auto dir = test::scratchDir();
    std::string raw(2 * 3 * 4, '\0');
    raw[1 + 2 * (2 + 3 * 3)] = char(1); // voxel (1,2,3); any nonzero byte is occupied
    test::writeFile(dir / "v.raw", raw);
    const auto hdr = test::writeFile(dir / "v.nhdr", "NRRD0005\n# comment\ntype: unsigned char\ndimension: 3\n"
                                                     "space: left-posterior-superior\nsizes: 2 3 4\n"
                                                     "space directions: (0.5,0,0) (0,0.5,0) (0,0,0.5)\n"
                                                     "encoding: raw\nspace origin: (10,20,30)\ndata file: v.raw\n");
    const io::VoxelFile file = io::readVoxels(hdr.string());
    EXPECT_EQ(file.set.grid().dims, (Vec3i{2, 3, 4}));
    EXPECT_EQ(file.set.grid().voxelSize, 0.5);
    EXPECT_EQ(file.set.grid().origin, (Vec3d{9.75, 19.75, 29.75}));
    EXPECT_EQ(file.set.count(), 1u);
    EXPECT_TRUE(file.set.contains(1, 2, 3));
}

// ---- .ply ----

TEST(PlyIoTest, HeaderLayoutAndVertices)
{
    const auto dir = test::scratchDir();
    const VoxelSet set = testSet();
    io::writeVoxels((dir / "out.ply").string(), Format::Ply, set, testMeta());
    const std::string bytes = readBytes(dir / "out.ply");
    const std::string header = "ply\n"
                               "format binary_little_endian 1.0\n"
                               "comment voxelize point cloud: one vertex per occupied voxel, at its centre\n"
                               "comment grid_origin=-1.25 3.5 0.125\n"
                               "comment grid_voxel_size=0.1\n"
                               "comment grid_dims=37 21 13\n"
                               "comment voxelize:version=0.1.0\n"
                               "comment mode=edge\n"
                               "comment inputs=a b.obj\\nc\\\\d.gltf\n"
                               "comment empty=\n"
                               "element vertex " +
                               std::to_string(set.count()) +
                               "\n"
                               "property float x\n"
                               "property float y\n"
                               "property float z\n"
                               "end_header\n";
    ASSERT_EQ(bytes.substr(0, header.size()), header);
    ASSERT_EQ(bytes.size(), header.size() + 12 * set.count());

    // Vertices in canonical order at the float world centres.
    const GridSpec& g = set.grid();
    size_t at = header.size();
    set.forEach(
        [&](int x, int y, int z)
        {
            const int v[3] = {x, y, z};
            for (int a = 0; a < 3; ++a)
            {
                float f;
                std::memcpy(&f, bytes.data() + at, 4); // the test host is little-endian
                at += 4;
                ASSERT_EQ(f, float(g.origin[a] + (v[a] + 0.5) * g.voxelSize));
            }
        });
}

TEST(PlyIoTest, FarFromOriginFallsBackToDouble)
{
    // float cannot tell 1e6 + 0.0005 from 1e6 + 0.0015: double keeps the indices exact.
    const auto dir = test::scratchDir();
    GridSpec g;
    g.origin = {1e6, -2e6, 0.5};
    g.voxelSize = 0.001;
    g.dims = {64, 64, 64};
    const VoxelSet set = testSet(g);
    const std::string path = (dir / "far.ply").string();
    io::writeVoxels(path, Format::Ply, set, Metadata());
    EXPECT_NE(readBytes(path).find("property double x\n"), std::string::npos);
    expectSameSet(set, io::readVoxels(path).set);
}

TEST(PlyIoTest, TruncatedOrInconsistentFileIsInputError)
{
    const auto dir = test::scratchDir();
    const std::string path = (dir / "out.ply").string();
    io::writeVoxels(path, Format::Ply, testSet(), testMeta());
    const std::string bytes = readBytes(path);
    const std::string cut = (dir / "cut.ply").string();
    for (size_t n = 0; n < bytes.size(); n += (n < 600 ? 1 : 5))
    {
        test::writeFile(cut, bytes.substr(0, n));
        try
        {
            io::readVoxels(cut);
            ADD_FAILURE() << "no error at length " << n;
        }
        catch (const InputError& e)
        {
            EXPECT_EQ(std::string(e.what()).rfind(cut, 0), 0u) << e.what();
        }
    }
    test::writeFile(cut, bytes + "xyz");
    expectThrows<InputError>([&] { io::readVoxels(cut); });

    // A vertex off the voxel centres, or outside the grid.
    const size_t body = bytes.find("end_header\n") + 11;
    for (float bad : {-10.0f, 1000.0f, -1.15f})
    {
        std::string broken = bytes;
        std::memcpy(broken.data() + body, &bad, 4);
        test::writeFile(cut, broken);
        expectThrows<InputError>([&] { io::readVoxels(cut); });
    }
    const std::string ascii = "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
                              "property float z\nend_header\n";
    test::writeFile(cut, ascii);
    expectThrows<InputError>([&] { io::readVoxels(cut); });
}

// ---- AtomicFile ----

TEST(AtomicFileTest, CommitReplacesAndUncommittedLeavesDestinationAlone)
{
    const auto dir = test::scratchDir();
    const auto path = test::writeFile(dir / "f.txt", "old");
    {
        io::AtomicFile f(path.string());
        f.write("new contents");
        EXPECT_EQ(fs::path(f.tempPath()).parent_path(), dir);
        EXPECT_EQ(fs::path(f.tempPath()).filename().string().rfind(".f.txt.tmp.", 0), 0u);
        EXPECT_TRUE(fs::exists(f.tempPath()));
        EXPECT_EQ(readBytes(path), "old");
        // Destroyed without commit, as when an exception unwinds a writer.
    }
    EXPECT_EQ(readBytes(path), "old");
    EXPECT_EQ(listDir(dir), std::vector<std::string>{"f.txt"});
    {
        io::AtomicFile f(path.string());
        std::string big(3 << 20, 'x'); // larger than the write buffer
        f.write(big);
        f.commit();
        EXPECT_EQ(readBytes(path), big);
    }
    EXPECT_EQ(listDir(dir), std::vector<std::string>{"f.txt"});
}

TEST(AtomicFileTest, FileModeFollowsUmaskOrExistingFile)
{
    const auto dir = test::scratchDir();
    const mode_t mask = ::umask(022);
    ::umask(mask);
    {
        io::AtomicFile f((dir / "a").string());
        f.commit();
    }
    EXPECT_EQ(fs::status(dir / "a").permissions(), fs::perms(0666 & ~mask));
    const auto b = test::writeFile(dir / "b", "x");
    fs::permissions(b, fs::perms::owner_read | fs::perms::owner_write);
    {
        io::AtomicFile f(b.string());
        f.commit();
    }
    EXPECT_EQ(fs::status(b).permissions(), fs::perms::owner_read | fs::perms::owner_write);
}

TEST(AtomicFileTest, FolderDestinationIsRefusedUpFront)
{
    const auto dir = test::scratchDir();
    fs::create_directories(dir / "taken" / "child");
    const std::string msg = expectThrows<IoError>([&] { io::AtomicFile f((dir / "taken").string()); });
    EXPECT_EQ(msg.rfind((dir / "taken").string(), 0), 0u) << msg;
    EXPECT_NE(msg.find("not a regular file"), std::string::npos) << msg;
    EXPECT_EQ(listDir(dir), std::vector<std::string>{"taken"});
}

TEST(AtomicFileTest, DevicesAndFifosAreRefused)
{
    const auto dir = test::scratchDir();
    ASSERT_EQ(::mkfifo((dir / "fifo").c_str(), 0644), 0);
    EXPECT_THROW(io::AtomicFile f((dir / "fifo").string()), IoError);
    EXPECT_THROW(io::AtomicFile f("/dev/null"), IoError);
    EXPECT_TRUE(fs::is_fifo(dir / "fifo"));
    EXPECT_TRUE(fs::is_character_file("/dev/null"));
    EXPECT_EQ(listDir(dir), std::vector<std::string>{"fifo"});
}

TEST(AtomicFileTest, SymlinkIsWrittenThrough)
{
    const auto dir = test::scratchDir();
    fs::create_directories(dir / "real");
    test::writeFile(dir / "real" / "t.bin", "old");
    fs::create_symlink("real/t.bin", dir / "link.bin");
    io::AtomicFile f((dir / "link.bin").string());
    f.write("new");
    f.commit();
    EXPECT_TRUE(fs::is_symlink(dir / "link.bin"));
    EXPECT_EQ(readBytes((dir / "real" / "t.bin").string()), "new");
    EXPECT_EQ(listDir(dir / "real"), std::vector<std::string>{"t.bin"});
}

} // namespace

// fuzz_nhdr: a header with a zero size passes the data size check with an empty file, and the reader sized its
// brick table by the other two sizes alone (64 GiB here; tests/fuzz/regressions/nhdr/oom-raw-slot-table).
TEST(RawIoTest, ZeroSizedGridReadsEmptyWithoutAllocating)
{
    const auto dir = test::scratchDir();
    test::writeFile(dir / "in.nhdr", "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 1048576 1048576 0\n"
                                     "encoding: raw\ndata file: in.raw\n\n");
    test::writeFile(dir / "in.raw", "");
    const io::VoxelFile f = io::readVoxels((dir / "in.nhdr").string());
    EXPECT_EQ(f.set.count(), 0u);
    EXPECT_EQ(f.set.grid().dims, (Vec3i{1048576, 1048576, 0}));
}
