// Per-voxel attributes in the outputs (issue 9): every format and attribute combination round trips, empty
// attributes write today's bytes, writes are deterministic, bad sizes and failures leave nothing behind, truncated
// attribute data is refused cleanly, and the attribute comparison behind 'voxelize compare' honours its tolerances.
#include "core/attribute_diff.h"
#include "core/attributes.h"
#include "core/error.h"
#include "io/voxel_io.h"
#include "io/voxel_io_internal.h"
#include "test_support.h"

#include <gtest/gtest.h>
#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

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
    g.dims = {37, 21, 13}; // partial bricks on every far face
    return g;
}

uint32_t gState = 1;
uint32_t nextRandom()
{
    gState = gState * 1664525u + 1013904223u;
    return gState >> 8;
}

VoxelSet testSet()
{
    const GridSpec g = testGrid();
    gState = 12345;
    std::vector<Vec3i> voxels = {{0, 0, 0}, {g.dims[0] - 1, g.dims[1] - 1, g.dims[2] - 1}, {8, 8, 8}, {7, 7, 7}};
    for (int i = 0; i < 400; ++i)
        voxels.push_back({int(nextRandom() % uint32_t(g.dims[0])), int(nextRandom() % uint32_t(g.dims[1])),
                          int(nextRandom() % uint32_t(g.dims[2]))});
    return VoxelSet::fromVoxels(g, voxels);
}

// Deterministic attributes for every voxel of `set`: colours over the whole range (0 and 1 included), unit normals
// (one zero normal), materials -1 to 5. Alpha is 1: no format stores another.
VoxelAttributes testAttributes(const VoxelSet& set, uint32_t mask)
{
    VoxelAttributes a;
    a.mask = mask;
    const auto n = size_t(set.count());
    gState = 777 + mask;
    for (size_t i = 0; i < n; ++i)
    {
        if (mask & kAttrColor)
            a.color.push_back({i == 0 ? 0.0f : float(nextRandom() % 1001) / 1000.0f,
                               i == 0 ? 1.0f : float(nextRandom() % 1001) / 1000.0f,
                               float(nextRandom() % 1001) / 1000.0f, 1.0f});
        if (mask & kAttrNormal)
        {
            std::array<float, 3> v{float(int(nextRandom() % 2001) - 1000), float(int(nextRandom() % 2001) - 1000),
                                   float(int(nextRandom() % 2001) - 1000)};
            const float len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
            for (float& c : v)
                c = i == 1 || len == 0 ? 0.0f : c / len;
            a.normal.push_back(v);
        }
        if (mask & kAttrMaterial)
            a.material.push_back(int32_t(nextRandom() % 7) - 1);
    }
    return a;
}

Metadata testMeta()
{
    Metadata m;
    m.set("mode", "edge");
    return m;
}

// Every file of a folder, by name, with its bytes.
std::vector<std::pair<std::string, std::string>> folderBytes(const fs::path& dir)
{
    std::vector<std::pair<std::string, std::string>> files;
    for (const std::string& name : listDir(dir))
        files.emplace_back(name, readBytes(dir / name));
    return files;
}

struct FormatCase
{
    Format format;
    const char* name;
};
const FormatCase kFormats[] = {{Format::Vdb, "out.vdb"}, {Format::Raw, "out.nhdr"}, {Format::Ply, "out.ply"}};

// What each format promises: .vdb colours and normals exact, .raw and .ply colours through 8-bit sRGB, .raw normals
// through int8 (within half a degree, unit length within 1%), .ply normals exact; materials exact everywhere.
void expectSameAttributes(Format format, const VoxelAttributes& written, const VoxelAttributes& read)
{
    ASSERT_EQ(read.mask, written.mask);
    ASSERT_EQ(read.color.size(), written.color.size());
    ASSERT_EQ(read.normal.size(), written.normal.size());
    ASSERT_EQ(read.material.size(), written.material.size());
    for (size_t i = 0; i < written.color.size(); ++i)
    {
        EXPECT_EQ(read.color[i][3], 1.0f);
        for (size_t c = 0; c < 3; ++c)
            if (format == Format::Vdb)
                ASSERT_EQ(read.color[i][c], written.color[i][c]) << "voxel " << i;
            else
                ASSERT_EQ(linearToSrgb8(read.color[i][c]), linearToSrgb8(written.color[i][c])) << "voxel " << i;
    }
    for (size_t i = 0; i < written.normal.size(); ++i)
    {
        const auto& w = written.normal[i];
        if (format != Format::Raw || (w[0] == 0 && w[1] == 0 && w[2] == 0))
            ASSERT_EQ(read.normal[i], w) << "voxel " << i;
        else
        {
            ASSERT_LT(angleDegrees(read.normal[i], w), 0.5) << "voxel " << i;
            const auto& r = read.normal[i];
            ASSERT_NEAR(std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]), 1.0, 0.01) << "voxel " << i;
        }
    }
    EXPECT_EQ(read.material, written.material);
}

TEST(AttributeIoTest, SrgbCodesRoundTripExactly)
{
    for (int v = 0; v < 256; ++v)
        EXPECT_EQ(linearToSrgb8(srgbToLinear(float(v) / 255.0f)), v) << v;
    EXPECT_EQ(linearToSrgb8(-1.0f), 0);
    EXPECT_EQ(linearToSrgb8(2.0f), 255);
    EXPECT_EQ(linearToSrgb8(std::nanf("")), 0);
    EXPECT_EQ(linearToSrgb8(0.5f), 188); // 0.5 linear is 0.7354 encoded
    for (float x = 0; x < 1.0f; x += 0.001f)
        EXPECT_LE(linearToSrgb8(x), linearToSrgb8(x + 0.001f));
    EXPECT_NEAR(srgbToLinear(0.5f), 0.21404f, 1e-5f);
}

TEST(AttributeIoTest, EveryFormatAndCombinationRoundTrips)
{
    const auto dir = test::scratchDir();
    const VoxelSet set = testSet();
    for (const auto& fc : kFormats)
        for (uint32_t mask = 1; mask <= 7; ++mask)
        {
            SCOPED_TRACE(std::string(fc.name) + " mask " + std::to_string(mask));
            const fs::path sub = dir / (std::to_string(int(fc.format)) + "-" + std::to_string(mask));
            fs::create_directories(sub);
            const VoxelAttributes attrs = testAttributes(set, mask);
            const std::string path = (sub / fc.name).string();
            io::writeVoxels(path, fc.format, set, attrs, testMeta());
            const io::VoxelFile file = io::readVoxels(path);
            EXPECT_EQ(file.format, fc.format);
            EXPECT_EQ(voxelHash(file.set), voxelHash(set));
            EXPECT_EQ(file.meta.entries, testMeta().entries) << "no format-internal key may leak into the metadata";
            expectSameAttributes(fc.format, attrs, file.attrs);
            if (fc.format == Format::Raw)
            {
                std::vector<std::string> names = {"out.nhdr", "out.raw"};
                if (mask & kAttrMaterial)
                    names.insert(names.end(), {"out.material.nhdr", "out.material.raw"});
                if (mask & kAttrNormal)
                    names.insert(names.end(), {"out.normal.nhdr", "out.normal.raw"});
                std::sort(names.begin(), names.end());
                EXPECT_EQ(listDir(sub), names);
                // Through the .raw too.
                expectSameAttributes(fc.format, attrs, io::readVoxels((sub / "out.raw").string()).attrs);
            }
            else
                EXPECT_EQ(listDir(sub), std::vector<std::string>{fc.name});
        }
}

TEST(AttributeIoTest, ReadAndWrittenAgainAFileKeepsItsBytes)
{
    // What a format's reader gives back, its writer stores unchanged (the fuzz targets check the same on any input).
    const auto dir = test::scratchDir();
    const VoxelSet set = testSet();
    const VoxelAttributes attrs = testAttributes(set, 7);
    for (const auto& fc : kFormats)
    {
        SCOPED_TRACE(fc.name);
        fs::create_directories(dir / "a");
        fs::create_directories(dir / "b");
        io::writeVoxels((dir / "a" / fc.name).string(), fc.format, set, attrs, testMeta());
        const io::VoxelFile file = io::readVoxels((dir / "a" / fc.name).string());
        io::writeVoxels((dir / "b" / fc.name).string(), fc.format, file.set, file.attrs, file.meta);
        const io::VoxelFile again = io::readVoxels((dir / "b" / fc.name).string());
        for (size_t i = 0; i < file.attrs.color.size(); ++i)
            ASSERT_EQ(again.attrs.color[i], file.attrs.color[i]) << i;
        for (size_t i = 0; i < file.attrs.normal.size(); ++i)
            ASSERT_EQ(again.attrs.normal[i], file.attrs.normal[i]) << i;
        EXPECT_EQ(again.attrs.material, file.attrs.material);
        EXPECT_EQ(folderBytes(dir / "a"), folderBytes(dir / "b"));
        fs::remove_all(dir / "a");
        fs::remove_all(dir / "b");
    }
}

TEST(AttributeIoTest, EmptySetWithAttributesRoundTrips)
{
    const auto dir = test::scratchDir();
    const VoxelSet empty(testGrid());
    for (const auto& fc : kFormats)
    {
        SCOPED_TRACE(fc.name);
        const std::string path = (dir / fc.name).string();
        io::writeVoxels(path, fc.format, empty, testAttributes(empty, 7), Metadata());
        const io::VoxelFile file = io::readVoxels(path);
        EXPECT_EQ(file.set.count(), 0u);
        EXPECT_EQ(file.attrs.mask, 7u);
        EXPECT_TRUE(file.attrs.color.empty());
    }
}

TEST(AttributeIoTest, EmptyAttributesWriteTodaysBytes)
{
    const auto dir = test::scratchDir();
    const VoxelSet set = testSet();
    for (const auto& fc : kFormats)
    {
        SCOPED_TRACE(fc.name);
        fs::create_directories(dir / "plain");
        fs::create_directories(dir / "attrs");
        io::writeVoxels((dir / "plain" / fc.name).string(), fc.format, set, testMeta());
        io::writeVoxels((dir / "attrs" / fc.name).string(), fc.format, set, VoxelAttributes(), testMeta());
        EXPECT_EQ(folderBytes(dir / "plain"), folderBytes(dir / "attrs"));
        const io::VoxelFile file = io::readVoxels((dir / "plain" / fc.name).string());
        EXPECT_TRUE(file.attrs.empty());
        EXPECT_TRUE(file.attrs.color.empty() && file.attrs.normal.empty() && file.attrs.material.empty());
    }
}

TEST(AttributeIoTest, SameInputGivesSameBytes)
{
    const auto dir = test::scratchDir();
    const VoxelSet set = testSet();
    const VoxelAttributes attrs = testAttributes(set, 7);
    for (const auto& fc : kFormats)
    {
        SCOPED_TRACE(fc.name);
        const fs::path a = dir / (std::string("a-") + fc.name);
        const fs::path b = dir / (std::string("b-") + fc.name);
        fs::create_directories(a);
        fs::create_directories(b);
        io::writeVoxels((a / fc.name).string(), fc.format, set, attrs, testMeta());
        io::writeVoxels((b / fc.name).string(), fc.format, set, attrs, testMeta());
        EXPECT_EQ(folderBytes(a), folderBytes(b));
        // A different colour gives a different file (the .vdb's UUID too).
        VoxelAttributes other = attrs;
        other.color[3][0] = other.color[3][0] > 0.5f ? 0.0f : 1.0f;
        io::writeVoxels((b / fc.name).string(), fc.format, set, other, testMeta());
        EXPECT_NE(folderBytes(a), folderBytes(b));
        if (fc.format == Format::Vdb)
        {
            EXPECT_NE(readBytes(a / fc.name).substr(21, 36), readBytes(b / fc.name).substr(21, 36));
        }
    }
}

TEST(AttributeIoTest, ConsumingOverloadWritesTheSameAndEmptiesBoth)
{
    const auto dir = test::scratchDir();
    const VoxelSet set = testSet();
    const VoxelAttributes attrs = testAttributes(set, 7);
    for (const auto& fc : kFormats)
    {
        SCOPED_TRACE(fc.name);
        fs::create_directories(dir / "copy");
        fs::create_directories(dir / "move");
        io::writeVoxels((dir / "copy" / fc.name).string(), fc.format, set, attrs, testMeta());
        VoxelSet moved = set;
        VoxelAttributes movedAttrs = attrs;
        io::writeVoxels((dir / "move" / fc.name).string(), fc.format, std::move(moved), std::move(movedAttrs),
                        testMeta());
        EXPECT_EQ(folderBytes(dir / "copy"), folderBytes(dir / "move"));
        EXPECT_TRUE(moved.bricks().empty());
        EXPECT_TRUE(movedAttrs.empty() && movedAttrs.color.empty());
    }
}

TEST(AttributeIoTest, SizeMismatchIsRuntimeErrorAndWritesNothing)
{
    const auto dir = test::scratchDir();
    const VoxelSet set = testSet();
    for (const auto& fc : kFormats)
    {
        SCOPED_TRACE(fc.name);
        const std::string path = (dir / fc.name).string();
        VoxelAttributes shortColor = testAttributes(set, kAttrColor);
        shortColor.color.pop_back();
        std::string msg = expectThrows<RuntimeError>([&] { io::writeVoxels(path, fc.format, set, shortColor, {}); });
        EXPECT_NE(msg.find("color"), std::string::npos) << msg;
        VoxelAttributes unmasked = testAttributes(set, kAttrNormal);
        unmasked.mask = 0;
        expectThrows<RuntimeError>([&] { io::writeVoxels(path, fc.format, set, unmasked, {}); });
        VoxelAttributes longMaterial = testAttributes(set, kAttrMaterial);
        longMaterial.material.push_back(0);
        expectThrows<RuntimeError>([&] { io::writeVoxels(path, fc.format, set, longMaterial, {}); });
        VoxelSet moved = set;
        expectThrows<RuntimeError>(
            [&] { io::writeVoxels(path, fc.format, std::move(moved), std::move(longMaterial), {}); });
    }
    EXPECT_TRUE(listDir(dir).empty());
}

TEST(AttributeIoTest, FailedRawWriteLeavesEveryFileAsItWas)
{
    // The material volume cannot be created (its name is a folder): no file of the output may change, no
    // temporary may stay.
    const auto dir = test::scratchDir();
    const VoxelSet set = testSet();
    const std::string path = (dir / "out.nhdr").string();
    io::writeVoxels(path, Format::Raw, set, testAttributes(set, kAttrNormal), testMeta());
    fs::create_directories(dir / "out.material.raw");
    const auto before = folderBytes(dir / ".");
    expectThrows<IoError>([&] { io::writeVoxels(path, Format::Raw, set, testAttributes(set, 7), testMeta()); });
    EXPECT_EQ(folderBytes(dir / "."), before);
    for (const std::string& name : listDir(dir))
        EXPECT_EQ(name.find(".tmp."), std::string::npos) << name;
    expectSameAttributes(Format::Raw, testAttributes(set, kAttrNormal), io::readVoxels(path).attrs);

    // Over the size limit: refused before any file is touched, counting the attribute volumes.
    const uint64_t occupancyOnly = testGrid().voxelCount();
    EXPECT_EQ(io::rawBytes(testGrid(), 7), occupancyOnly * 11);
    expectThrows<UsageError>(
        [&] { io::writeVoxels(path, Format::Raw, set, testAttributes(set, kAttrColor), testMeta(), occupancyOnly); });
    expectThrows<UsageError>([&] { io::checkWritable(path, Format::Raw, testGrid(), occupancyOnly, kAttrColor); });
    EXPECT_NO_THROW(io::checkWritable(path, Format::Raw, testGrid(), occupancyOnly, 0));
    EXPECT_EQ(folderBytes(dir / "."), before);
}

TEST(AttributeIoTest, RawHeadersDescribeColourNormalAndMaterialVolumes)
{
    const auto dir = test::scratchDir();
    const VoxelSet set = VoxelSet::fromVoxels(testGrid(), {{1, 0, 0}});
    VoxelAttributes attrs;
    attrs.mask = 7;
    attrs.color = {{1.0f, 0.5f, 0.0f, 0.25f}};
    attrs.normal = {{0.0f, -1.0f, 0.0f}};
    attrs.material = {3};
    io::writeVoxels((dir / "v.nhdr").string(), Format::Raw, set, attrs, Metadata());
    const std::string main = readBytes(dir / "v.nhdr");
    for (const char* line :
         {"type: uint8\n", "dimension: 4\n", "sizes: 4 37 21 13\n",
          "space directions: none (0.1,0,0) (0,0.1,0) (0,0,0.1)\n", "kinds: RGBA-color domain domain domain\n",
          "normal_file:=v.normal.nhdr\n", "material_file:=v.material.nhdr\n", "data file: v.raw\n"})
        EXPECT_NE(main.find(line), std::string::npos) << line << " in\n" << main;
    const std::string normal = readBytes(dir / "v.normal.nhdr");
    for (const char* line : {"type: int8\n", "dimension: 4\n", "sizes: 3 37 21 13\n",
                             "kinds: 3-normal domain domain domain\n", "data file: v.normal.raw\n"})
        EXPECT_NE(normal.find(line), std::string::npos) << line << " in\n" << normal;
    const std::string material = readBytes(dir / "v.material.nhdr");
    for (const char* line :
         {"type: int32\n", "dimension: 4\n", "sizes: 1 37 21 13\n", "endian: little\n",
          "kinds: scalar domain domain domain\n"})
        EXPECT_NE(material.find(line), std::string::npos) << line << " in\n" << material;

    // Voxel (1,0,0): RGBA 255 188 0 255 (alpha 255 whatever the colour's alpha), empty voxels 0 0 0 0.
    const std::string rgba = readBytes(dir / "v.raw");
    ASSERT_EQ(rgba.size(), testGrid().voxelCount() * 4);
    EXPECT_EQ(rgba.substr(0, 12), std::string("\0\0\0\0\xff\xbc\0\xff\0\0\0\0", 12));
    const std::string n = readBytes(dir / "v.normal.raw");
    ASSERT_EQ(n.size(), testGrid().voxelCount() * 3);
    EXPECT_EQ(n.substr(0, 9), std::string("\0\0\0\0\x81\0\0\0\0", 9)); // -127
    const std::string m = readBytes(dir / "v.material.raw");
    ASSERT_EQ(m.size(), testGrid().voxelCount() * 4);
    EXPECT_EQ(m.substr(0, 12), std::string("\xff\xff\xff\xff\x03\0\0\0\xff\xff\xff\xff", 12));
}

TEST(AttributeIoTest, PlyHeaderListsTheAttributeProperties)
{
    const auto dir = test::scratchDir();
    const VoxelSet set = testSet();
    io::writeVoxels((dir / "p.ply").string(), Format::Ply, set, testAttributes(set, 7), Metadata());
    const std::string bytes = readBytes(dir / "p.ply");
    const std::string expected = "property float x\nproperty float y\nproperty float z\nproperty uchar red\n"
                                 "property uchar green\nproperty uchar blue\nproperty float nx\nproperty float ny\n"
                                 "property float nz\nproperty int material\nend_header\n";
    const size_t at = bytes.find("property float x\n");
    ASSERT_NE(at, std::string::npos);
    EXPECT_EQ(bytes.substr(at, expected.size()), expected);
    EXPECT_EQ(bytes.size() - at - expected.size(), set.count() * (12 + 3 + 12 + 4));
    io::writeVoxels((dir / "c.ply").string(), Format::Ply, set, testAttributes(set, kAttrMaterial), Metadata());
    EXPECT_NE(readBytes(dir / "c.ply").find("property float z\nproperty int material\nend_header\n"),
              std::string::npos);
}

TEST(AttributeIoTest, VdbGridsOpenWithPlainOpenVdb)
{
    const auto dir = test::scratchDir();
    const std::string path = (dir / "out.vdb").string();
    const VoxelSet set = testSet();
    const VoxelAttributes attrs = testAttributes(set, 7);
    io::writeVoxels(path, Format::Vdb, set, attrs, testMeta());
    openvdb::initialize();
    openvdb::io::File file(path);
    file.open(false);
    const openvdb::GridPtrVecPtr grids = file.getGrids();
    file.close();
    ASSERT_EQ(grids->size(), 4u);
    // io::File::getGrids gives them by name.
    const auto density = openvdb::gridPtrCast<openvdb::FloatGrid>(openvdb::findGridByName(*grids, "density"));
    const auto color = openvdb::gridPtrCast<openvdb::Vec3SGrid>(openvdb::findGridByName(*grids, "color"));
    const auto normal = openvdb::gridPtrCast<openvdb::Vec3SGrid>(openvdb::findGridByName(*grids, "normal"));
    const auto material = openvdb::gridPtrCast<openvdb::Int32Grid>(openvdb::findGridByName(*grids, "material"));
    ASSERT_TRUE(density && color && normal && material);
    EXPECT_EQ(density->getName(), "density");
    EXPECT_EQ(color->getName(), "color");
    EXPECT_EQ(normal->getName(), "normal");
    EXPECT_EQ(material->getName(), "material");
    EXPECT_EQ(color->getVectorType(), openvdb::VEC_INVARIANT);
    EXPECT_EQ(normal->getVectorType(), openvdb::VEC_COVARIANT_NORMALIZE);
    EXPECT_EQ(material->background(), -1);
    for (const openvdb::GridBase::Ptr& g : *grids)
    {
        EXPECT_EQ(g->transform(), density->transform()) << g->getName();
        EXPECT_EQ(g->activeVoxelCount(), openvdb::Index64(set.count())) << g->getName();
    }
    EXPECT_TRUE(color->tree().hasSameTopology(density->tree()));
    EXPECT_TRUE(material->tree().hasSameTopology(density->tree()));
    size_t i = 0;
    const auto c = color->getConstAccessor();
    const auto n = normal->getConstAccessor();
    const auto m = material->getConstAccessor();
    set.forEach(
        [&](int x, int y, int z)
        {
            const openvdb::Coord xyz(x, y, z);
            ASSERT_EQ(c.getValue(xyz), openvdb::Vec3s(attrs.color[i][0], attrs.color[i][1], attrs.color[i][2]));
            ASSERT_EQ(n.getValue(xyz), openvdb::Vec3s(attrs.normal[i][0], attrs.normal[i][1], attrs.normal[i][2]));
            ASSERT_EQ(m.getValue(xyz), attrs.material[i]);
            ++i;
        });
}

TEST(AttributeIoTest, VdbWritersGiveTheSameBytesWithAttributes)
{
    // The fast writer appends the attribute grids through Archive::writeGrid after its own density grid; the
    // portable one writes all of them through io::Archive::write: the same file.
    const auto dir = test::scratchDir();
    const VoxelSet set = testSet();
    for (uint32_t mask = 1; mask <= 7; ++mask)
    {
        SCOPED_TRACE(mask);
        const VoxelAttributes attrs = testAttributes(set, mask);
        io::writeVoxels((dir / "default.vdb").string(), Format::Vdb, set, attrs, testMeta());
        io::detail::writeVdbPortable((dir / "portable.vdb").string(), set, attrs, testMeta());
        const std::string a = readBytes(dir / "default.vdb");
        const std::string b = readBytes(dir / "portable.vdb");
        ASSERT_EQ(a.size(), b.size());
        EXPECT_TRUE(a == b) << "first difference at byte "
                            << std::mismatch(a.begin(), a.end(), b.begin()).first - a.begin();
        // And io::File rewriting it gives the same bytes but the UUID.
        openvdb::initialize();
        openvdb::io::File in((dir / "default.vdb").string());
        in.open(false);
        const openvdb::GridPtrVecPtr byName = in.getGrids(); // sorted by name: put them back in the file's order
        in.close();
        openvdb::GridPtrVec grids;
        for (const char* name : {"density", "color", "normal", "material"})
            if (const auto grid = openvdb::findGridByName(*byName, name))
                grids.push_back(grid);
        openvdb::io::File out((dir / "theirs.vdb").string());
        out.write(grids);
        out.close();
        const std::string c = readBytes(dir / "theirs.vdb");
        ASSERT_EQ(a.size(), c.size());
        EXPECT_TRUE(a.substr(57) == c.substr(57));
    }
}

TEST(AttributeIoTest, VdbReaderTakesHalfFloatAndTiledAttributeGridsFromOtherTools)
{
    const auto dir = test::scratchDir();
    openvdb::initialize();
    auto density = openvdb::FloatGrid::create(0.0f);
    density->setName("density");
    auto color = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.0f));
    color->setName("color");
    color->setSaveFloatAsHalf(true);
    auto material = openvdb::Int32Grid::create(-1);
    material->setName("material");
    for (const auto& xyz : {openvdb::Coord(1, 2, 3), openvdb::Coord(9, 2, 3), openvdb::Coord(20, 0, 0)})
    {
        density->tree().setValueOn(xyz, 1.0f);
        color->tree().setValueOn(xyz, openvdb::Vec3s(0.25f, 0.5f, float(xyz.x()) / 32.0f));
    }
    material->tree().setValueOn(openvdb::Coord(9, 2, 3), 4);
    // An active 8^3 tile covering (16..23, 0..7, 0..7): voxel (20, 0, 0) takes its value.
    material->tree().addTile(1, openvdb::Coord(16, 0, 0), 7, true);
    const std::string path = (dir / "foreign.vdb").string();
    openvdb::io::File out(path);
    out.write({density, color, material});
    out.close();

    const io::VoxelFile file = io::readVoxels(path);
    ASSERT_EQ(file.set.count(), 3u);
    ASSERT_EQ(file.attrs.mask, uint32_t(kAttrColor | kAttrMaterial));
    // The set's box starts at (1, 0, 0): canonical order (1,2,3), (9,2,3), (20,0,0).
    EXPECT_EQ(file.attrs.color[0], (std::array<float, 4>{0.25f, 0.5f, 1.0f / 32.0f, 1.0f})); // exact in half
    EXPECT_EQ(file.attrs.color[2], (std::array<float, 4>{0.25f, 0.5f, 20.0f / 32.0f, 1.0f}));
    EXPECT_EQ(file.attrs.material, (std::vector<int32_t>{-1, 4, 7}));
}

TEST(AttributeIoTest, TruncatedOrStaleAttributeDataIsInputError)
{
    const auto dir = test::scratchDir();
    const VoxelSet set = VoxelSet::fromVoxels(testGrid(), {{0, 0, 0}, {36, 20, 12}, {9, 9, 9}});
    const VoxelAttributes attrs = testAttributes(set, 7);

    // .vdb: every truncation of a file with all three attribute grids.
    io::writeVoxels((dir / "a.vdb").string(), Format::Vdb, set, attrs, testMeta());
    const std::string vdb = readBytes(dir / "a.vdb");
    for (size_t n = 0; n < vdb.size(); ++n)
    {
        const std::string msg =
            expectThrows<InputError>([&] { io::detail::readVdbBytes("cut.vdb", std::string_view(vdb).substr(0, n)); });
        ASSERT_EQ(msg.rfind("cut.vdb: ", 0), 0u) << "length " << n << ": " << msg;
    }

    // .ply: cut in the middle of a vertex's attributes.
    io::writeVoxels((dir / "a.ply").string(), Format::Ply, set, attrs, testMeta());
    const std::string ply = readBytes(dir / "a.ply");
    test::writeFile(dir / "cut.ply", ply.substr(0, ply.size() - 5));
    EXPECT_NE(expectThrows<InputError>([&] { io::readVoxels((dir / "cut.ply").string()); }).find("truncated"),
              std::string::npos);

    // .raw: each companion truncated, then replaced by another write's (stale).
    io::writeVoxels((dir / "a.nhdr").string(), Format::Raw, set, attrs, testMeta());
    for (const char* name : {"a.normal.raw", "a.material.raw", "a.raw"})
    {
        SCOPED_TRACE(name);
        const std::string whole = readBytes(dir / name);
        test::writeFile(dir / name, whole.substr(0, whole.size() - 1));
        EXPECT_NE(expectThrows<InputError>([&] { io::readVoxels((dir / "a.nhdr").string()); }).find("truncated"),
                  std::string::npos);
        test::writeFile(dir / name, whole);
    }
    fs::create_directories(dir / "other");
    io::writeVoxels((dir / "other" / "a.nhdr").string(), Format::Raw, set, testAttributes(set, 6), testMeta());
    for (const char* name : {"a.normal.raw", "a.normal.nhdr", "a.material.nhdr"})
    {
        SCOPED_TRACE(name);
        const std::string mine = readBytes(dir / name);
        fs::copy_file(dir / "other" / name, dir / name, fs::copy_options::overwrite_existing);
        if (std::string(name) != "a.material.nhdr" || readBytes(dir / name) != mine)
            expectThrows<InputError>([&] { io::readVoxels((dir / "a.nhdr").string()); });
        test::writeFile(dir / name, mine);
    }
    expectSameAttributes(Format::Raw, attrs, io::readVoxels((dir / "a.nhdr").string()).attrs);
    // A companion the main header names but that is missing.
    fs::remove(dir / "a.material.nhdr");
    expectThrows<IoError>([&] { io::readVoxels((dir / "a.nhdr").string()); });
}

TEST(AttributeIoTest, CompareCountsDifferencesBeyondTheTolerance)
{
    const VoxelSet a = testSet();
    const VoxelAttributes aa = testAttributes(a, 7);
    VoxelAttributes ab = aa;
    // Voxel 2: one sRGB step brighter in red; voxel 3: five steps; voxel 4: its normal turned by 2 degrees about
    // an axis perpendicular to it; voxel 5: another material.
    const auto stepUp = [](float linear, int steps)
    { return srgbToLinear(float(std::min(255, linearToSrgb8(linear) + steps)) / 255.0f); };
    ab.color[2][0] = stepUp(aa.color[2][0] > 0.9f ? 0.5f : aa.color[2][0], 1);
    ab.color[2][0] = aa.color[2][0] > 0.9f ? aa.color[2][0] : ab.color[2][0];
    ab.color[3][1] = aa.color[3][1] > 0.5f ? 0.0f : 1.0f;
    const auto& n = aa.normal[4];
    const std::array<double, 3> p =
        std::abs(n[0]) < 0.9f ? std::array<double, 3>{0, -n[2], n[1]} : std::array<double, 3>{-n[1], n[0], 0};
    const double pl = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    const double t = 2.0 * M_PI / 180.0;
    for (size_t c = 0; c < 3; ++c)
        ab.normal[4][c] = float(std::cos(t) * n[c] + std::sin(t) * p[c] / pl);
    ab.material[5] = aa.material[5] + 1;

    AttributeTolerance tolerance;
    AttributeDiff d = diffAttributes(a, aa, a, ab, tolerance);
    EXPECT_EQ(d.compared, 7u);
    EXPECT_EQ(d.voxels, a.count());
    EXPECT_EQ(d.colorDiffer, 1u);
    EXPECT_GE(d.colorMaxSteps, 100);
    EXPECT_EQ(d.normalDiffer, 1u);
    EXPECT_NEAR(d.normalMaxDegrees, 2.0, 0.01);
    EXPECT_EQ(d.materialDiffer, 1u);
    tolerance.colorSteps = 0;
    tolerance.normalDegrees = 3;
    d = diffAttributes(a, aa, a, ab, tolerance);
    EXPECT_EQ(d.colorDiffer, aa.color[2][0] > 0.9f ? 1u : 2u);
    EXPECT_EQ(d.normalDiffer, 0u);
    EXPECT_EQ(diffAttributes(a, aa, a, aa, {}).differ(), 0u);

    // Only the voxels both sets hold, only the attributes both have.
    const VoxelSet one = VoxelSet::fromVoxels(testGrid(), {{0, 0, 0}});
    VoxelAttributes oneAttrs;
    oneAttrs.mask = kAttrMaterial;
    oneAttrs.material = {aa.material[0] + 1};
    d = diffAttributes(a, aa, one, oneAttrs, {});
    EXPECT_EQ(d.compared, uint32_t(kAttrMaterial));
    EXPECT_EQ(d.voxels, 1u);
    EXPECT_EQ(d.materialDiffer, 1u);

    // Through the formats: a .raw against the .vdb of the same attributes is within the default tolerance.
    const auto dir = test::scratchDir();
    io::writeVoxels((dir / "a.vdb").string(), Format::Vdb, a, aa, Metadata());
    io::writeVoxels((dir / "a.nhdr").string(), Format::Raw, a, aa, Metadata());
    io::writeVoxels((dir / "a.ply").string(), Format::Ply, a, aa, Metadata());
    const io::VoxelFile vdb = io::readVoxels((dir / "a.vdb").string());
    for (const char* other : {"a.nhdr", "a.ply"})
    {
        const io::VoxelFile f = io::readVoxels((dir / other).string());
        const AttributeDiff fd = diffAttributes(vdb.set, vdb.attrs, f.set, f.attrs, {});
        EXPECT_EQ(fd.differ(), 0u) << other;
        EXPECT_EQ(fd.colorMaxSteps, 0) << other;
        EXPECT_EQ(summarize(f.attrs).colorHash, summarize(vdb.attrs).colorHash) << other;
    }
}

TEST(AttributeIoTest, SummaryAndNames)
{
    VoxelAttributes a;
    a.mask = kAttrColor | kAttrMaterial;
    a.color = {{1, 0, 0, 1}, {0, 0, 1, 1}};
    a.material = {2, -1, 2, 0};
    const AttributeSummary s = summarize(a);
    EXPECT_EQ(s.colorMean, (std::array<double, 3>{0.5, 0, 0.5}));
    EXPECT_NE(s.colorHash, 0u);
    EXPECT_EQ(s.materials, (std::vector<std::pair<int32_t, uint64_t>>{{2, 2}, {-1, 1}, {0, 1}}));
    EXPECT_EQ(attributeList(a.mask, ' '), "color material");
    EXPECT_EQ(attributeList(0, ' '), "none");
}

} // namespace
