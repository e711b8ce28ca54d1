// The outputs of issue 12: .binvox, MagicaVoxel .vox and NanoVDB .nvdb. Round trips through our readers, exact
// bytes where the format is small enough to spell out, files in other tools' shape (built here by hand, or by
// Debian's nanovdb_convert where installed), every truncation of a file, and the palette's determinism.
#include "core/error.h"
#include "core/palette.h"
#include "io/voxel_io.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <random>

namespace
{

using namespace vox;
using vox::test::expectThrows;
using vox::test::listDir;
using vox::test::readBytes;
namespace fs = std::filesystem;

GridSpec grid(Vec3i dims, double size = 0.1)
{
    GridSpec g;
    g.origin = {-1.25, 3.5, 0.125};
    g.voxelSize = size;
    g.dims = dims;
    return g;
}

VoxelSet randomSet(const GridSpec& g, int n, uint32_t seed = 7)
{
    std::mt19937 rng(seed);
    std::vector<Vec3i> v = {{0, 0, 0}, {g.dims[0] - 1, g.dims[1] - 1, g.dims[2] - 1}};
    for (int i = 0; i < n; ++i)
        v.push_back({int(rng() % uint32_t(g.dims[0])), int(rng() % uint32_t(g.dims[1])),
                     int(rng() % uint32_t(g.dims[2]))});
    return VoxelSet::fromVoxels(g, v);
}

// Colours on the 8-bit sRGB lattice (what .vox stores exactly when there are few of them), a handful of values.
VoxelAttributes colors(const VoxelSet& set, int distinct)
{
    VoxelAttributes a;
    a.mask = kAttrColor;
    for (uint64_t i = 0; i < set.count(); ++i)
    {
        const auto k = uint8_t((i * 37) % uint64_t(distinct));
        a.color.push_back({srgbToLinear(float(k * 5 % 256) / 255.0f), srgbToLinear(float(k * 11 % 256) / 255.0f),
                           srgbToLinear(float(k * 23 % 256) / 255.0f), 1.0f});
    }
    return a;
}

void expectSame(const VoxelSet& a, const VoxelSet& b)
{
    const SetDiff d = diff(a, b);
    EXPECT_EQ(d.onlyA + d.onlyB, 0u);
    EXPECT_EQ(voxelHash(a), voxelHash(b));
}

// Every truncation of `bytes` reads as an InputError naming the file (never a crash, never a partial set).
void expectTruncationsRefused(const fs::path& dir, const std::string& name, const std::string& bytes, size_t step = 1)
{
    for (size_t n = 0; n < bytes.size(); n += step)
    {
        const fs::path p = vox::test::writeFile(dir / name, bytes.substr(0, n));
        try
        {
            io::readVoxels(p.string());
            ADD_FAILURE() << name << " truncated to " << n << " of " << bytes.size() << " bytes was accepted";
        }
        catch (const InputError& e)
        {
            EXPECT_EQ(std::string(e.what()).rfind(p.string(), 0), 0u) << e.what();
        }
    }
}

// ---- .binvox ----

TEST(BinvoxTest, ExactBytesOfATinyGrid)
{
    const auto dir = vox::test::scratchDir();
    // 2 x 1 x 1 grid, voxel (1,0,0): padded to 2^3; index x * 4 + z * 2 + y = 4.
    const VoxelSet set = VoxelSet::fromVoxels(grid({2, 1, 1}, 0.5), {{1, 0, 0}});
    io::writeVoxels((dir / "t.binvox").string(), Format::Binvox, set, Metadata());
    EXPECT_EQ(readBytes(dir / "t.binvox"), std::string("#binvox 1\ndim 2 2 2\ntranslate -1.25 3.5 0.125\nscale 1\ndata\n"
                                                       "\x00\x04\x01\x01\x00\x03",
                                                       59 + 6));
}

TEST(BinvoxTest, RoundTripPadsToACube)
{
    const auto dir = vox::test::scratchDir();
    const GridSpec g = grid({37, 21, 13}, 0.1);
    const VoxelSet set = randomSet(g, 900);
    const std::string path = (dir / "r.binvox").string();
    io::writeVoxels(path, Format::Binvox, set, Metadata());
    const io::VoxelFile f = io::readVoxels(path);
    EXPECT_EQ(f.format, Format::Binvox);
    EXPECT_EQ(f.set.grid().dims, (Vec3i{37, 37, 37}));
    EXPECT_EQ(f.set.grid().origin, g.origin);
    EXPECT_EQ(f.set.grid().voxelSize, g.voxelSize); // bit for bit through the long-double scale
    EXPECT_EQ(voxelHash(f.set), voxelHash(set));     // the hash is over coordinates: padding adds none
    EXPECT_EQ(f.set.count(), set.count());
    // Runs longer than 255 are split: an empty 40^3 grid is 64000 / 255 -> 251 pairs.
    io::writeVoxels(path, Format::Binvox, VoxelSet(grid({40, 40, 40})), Metadata());
    const std::string bytes = readBytes(path);
    EXPECT_EQ(bytes.size() - bytes.find("data\n") - 5, 2u * 251);
    EXPECT_EQ(io::readVoxels(path).set.count(), 0u);
}

TEST(BinvoxTest, HugeCubesAreRefusedBeforeWriting)
{
    const auto dir = vox::test::scratchDir();
    // 2000 x 1 x 1 pads to 2000^3: at least 62.7 MB of empty runs, over a 1 MB limit.
    const std::string path = (dir / "h.binvox").string();
    expectThrows<UsageError>([&] { io::checkWritable(path, Format::Binvox, grid({2000, 1, 1}), 1 << 20); });
    expectThrows<UsageError>(
        [&] { io::writeVoxels(path, Format::Binvox, VoxelSet(grid({2000, 1, 1})), Metadata(), 1 << 20); });
    EXPECT_TRUE(listDir(dir).empty());
}

TEST(BinvoxTest, ReadsMinsLayoutFromAnotherWriter)
{
    // As binvox itself writes: 'dim' before 'translate' and 'scale'; 1 at x=0, z=1, y=2 of a 3^3 grid -> index 5.
    const auto dir = vox::test::scratchDir();
    const std::string text = std::string("#binvox 1\ndim 3 3 3\ntranslate 0 0 0\nscale 3\ndata\n") +
                             std::string("\x00\x05\x01\x01\x00\x15", 6);
    const io::VoxelFile f = io::readVoxels(vox::test::writeFile(dir / "m.binvox", text).string());
    EXPECT_EQ(f.set.count(), 1u);
    EXPECT_TRUE(f.set.contains(0, 2, 1));
    EXPECT_EQ(f.set.grid().voxelSize, 1.0);
}

TEST(BinvoxTest, MalformedFilesAreInputErrors)
{
    const auto dir = vox::test::scratchDir();
    const char* bad[] = {
        "#binvox 1\ndim 2 2 2\ndata\n\x01",                      // odd data
        "#binvox 1\ndim 2 2 2\ndata\n\x01\x09",                  // 9 voxels of 8
        "#binvox 1\ndim 2 2 2\ndata\n\x01\x07",                  // 7 of 8
        "#binvox 1\ndim 2 2 -2\ndata\n",                         // negative
        "#binvox 1\ndim 2 2 2000000\ndata\n",                    // over kMaxGridDim
        "#binvox 1\ndim 2 2 2\nscale nan\ndata\n\x00\x08",       // voxel size
        "#binvox 1\ndim 2 2 2\ncolor 1\ndata\n\x00\x08",         // unknown line
        "#binvox 1\ntranslate 0 0 0\ndata\n",                    // no dim
        "#binvox 1\ndim 2 2 2\n",                                // no data line
    };
    for (const char* text : bad)
    {
        SCOPED_TRACE(text);
        const auto p = vox::test::writeFile(dir / "b.binvox", text);
        const std::string msg = expectThrows<InputError>([&] { io::readVoxels(p.string()); });
        EXPECT_EQ(msg.rfind(p.string(), 0), 0u) << msg;
    }
    io::writeVoxels((dir / "ok.binvox").string(), Format::Binvox, randomSet(grid({9, 9, 9}), 60), Metadata());
    expectTruncationsRefused(dir, "t.binvox", readBytes(dir / "ok.binvox"));
}

// ---- .vox ----

TEST(VoxTest, RoundTripKeepsGridMetadataAndColours)
{
    const auto dir = vox::test::scratchDir();
    const GridSpec g = grid({37, 21, 13});
    const VoxelSet set = randomSet(g, 500);
    const VoxelAttributes attrs = colors(set, 40);
    Metadata meta;
    meta.set("voxelize:version", "0.1.0");
    meta.set("inputs", "a b.obj");
    const std::string path = (dir / "c.vox").string();
    io::writeVoxels(path, Format::Vox, set, attrs, meta);
    const io::VoxelFile f = io::readVoxels(path);
    EXPECT_EQ(f.format, Format::Vox);
    EXPECT_EQ(f.set.grid(), g);
    expectSame(set, f.set);
    EXPECT_EQ(f.meta.entries, meta.entries);
    ASSERT_EQ(f.attrs.mask, kAttrColor);
    for (size_t i = 0; i < attrs.color.size(); ++i)
        for (int c = 0; c < 3; ++c)
            ASSERT_EQ(linearToSrgb8(f.attrs.color[i][size_t(c)]), linearToSrgb8(attrs.color[i][size_t(c)])) << i;
    // Deterministic bytes; without colour, no colour comes back.
    const std::string first = readBytes(path);
    io::writeVoxels(path, Format::Vox, set, attrs, meta);
    EXPECT_EQ(readBytes(path), first);
    io::writeVoxels(path, Format::Vox, set, Metadata());
    EXPECT_EQ(io::readVoxels(path).attrs.mask, 0u);
}

TEST(VoxTest, LargeGridsSplitIntoModelsOf256)
{
    const auto dir = vox::test::scratchDir();
    // 300 x 3 x 270: MagicaVoxel volume 300 x 270 x 3 -> 2 x 2 x 1 tiles; voxels in three of them.
    const GridSpec g = grid({300, 3, 270});
    const VoxelSet set = VoxelSet::fromVoxels(g, {{0, 0, 0}, {299, 2, 0}, {299, 1, 269}, {5, 0, 269}, {255, 0, 14}});
    const std::string path = (dir / "big.vox").string();
    io::writeVoxels(path, Format::Vox, set, Metadata());
    const std::string bytes = readBytes(path);
    size_t models = 0;
    for (size_t at = bytes.find("SIZE"); at != std::string::npos; at = bytes.find("SIZE", at + 4))
        ++models;
    EXPECT_EQ(models, 4u);
    const io::VoxelFile f = io::readVoxels(path);
    EXPECT_EQ(f.set.grid(), g);
    expectSame(set, f.set);
}

// A file as MagicaVoxel 0.98 without a scene graph (and as older tools write): one model, its palette.
std::string handmadeVox()
{
    auto u32 = [](uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };
    std::string size = "SIZE" + u32(12) + u32(0) + u32(2) + u32(3) + u32(4);
    std::string xyzi = "XYZI" + u32(12) + u32(0) + u32(2) + std::string("\x01\x02\x03\x05\x00\x00\x00\x01", 8);
    std::string rgba = "RGBA" + u32(1024) + u32(0);
    for (int i = 0; i < 256; ++i)
        rgba += i == 4 ? std::string("\xff\x00\x00\xff", 4) : std::string("\x10\x20\x30\xff", 4);
    const std::string children = size + xyzi + rgba;
    return "VOX " + u32(150) + "MAIN" + u32(0) + u32(uint32_t(children.size())) + children;
}

TEST(VoxTest, ReadsAFileWithoutSceneGraph)
{
    const auto dir = vox::test::scratchDir();
    const io::VoxelFile f = io::readVoxels(vox::test::writeFile(dir / "h.vox", handmadeVox()).string());
    // Bounding box of the two voxels: MagicaVoxel (0,0,0)..(1,2,3) -> ours x 2, y (MagicaVoxel z) 4, z 3.
    EXPECT_EQ(f.set.grid().dims, (Vec3i{2, 4, 3}));
    EXPECT_EQ(f.set.count(), 2u);
    EXPECT_TRUE(f.set.contains(1, 3, 0)); // MagicaVoxel (1,2,3) -> (x, z, Z-1-y) = (1, 3, 0)
    EXPECT_TRUE(f.set.contains(0, 0, 2));
    ASSERT_EQ(f.attrs.mask, kAttrColor);
    const uint64_t red = f.set.contains(1, 3, 0) ? 1 : 0; // canonical order: (0,0,2) first
    EXPECT_EQ(linearToSrgb8(f.attrs.color[red][0]), 255);  // index 5 = RGBA entry 4
    EXPECT_EQ(linearToSrgb8(f.attrs.color[1 - red][2]), 0x30);
}

TEST(VoxTest, MalformedFilesAreInputErrors)
{
    const auto dir = vox::test::scratchDir();
    const std::string good = handmadeVox();
    std::string outside = good;
    outside[8 + 12 + 12 + 12 + 12 + 4] = char(9); // x = 9 in a model 2 wide
    std::string hugeCount = good;
    hugeCount[8 + 12 + 12 + 12 + 12] = char(0x7f);
    std::string badSize = good;
    badSize[8 + 12 + 12] = char(0);
    for (const std::string& text : {outside, hugeCount, badSize})
    {
        const auto p = vox::test::writeFile(dir / "m.vox", text);
        const std::string msg = expectThrows<InputError>([&] { io::readVoxels(p.string()); });
        EXPECT_EQ(msg.rfind(p.string(), 0), 0u) << msg;
    }
    const VoxelSet set = randomSet(grid({9, 9, 9}), 30);
    io::writeVoxels((dir / "ok.vox").string(), Format::Vox, set, colors(set, 5), Metadata());
    expectTruncationsRefused(dir, "t.vox", readBytes(dir / "ok.vox"));
}

TEST(PaletteTest, ExactWhenFewAndOrderIndependent)
{
    std::vector<Rgb8> few = {{1, 2, 3}, {9, 9, 9}, {1, 2, 3}};
    const Palette p = buildPalette(few);
    EXPECT_EQ(p.colors, (std::vector<Rgb8>{{1, 2, 3}, {9, 9, 9}}));
    EXPECT_EQ(p.indices, (std::vector<uint8_t>{0, 1, 0}));

    std::mt19937 rng(3);
    std::vector<Rgb8> many;
    for (int i = 0; i < 5000; ++i)
        many.push_back({uint8_t(rng()), uint8_t(rng()), uint8_t(rng() % 4 * 60)});
    const Palette a = buildPalette(many);
    EXPECT_LE(a.colors.size(), kMaxPaletteColors);
    EXPECT_GT(a.colors.size(), 200u);
    std::vector<Rgb8> shuffled = many;
    std::shuffle(shuffled.begin(), shuffled.end(), rng);
    const Palette b = buildPalette(shuffled);
    EXPECT_EQ(a.colors, b.colors);
    // Each colour maps to the entry nearest it.
    for (size_t i = 0; i < many.size(); i += 97)
    {
        const auto dist = [&](const Rgb8& c)
        {
            int d = 0;
            for (size_t k = 0; k < 3; ++k)
                d += (int(c[k]) - int(many[i][k])) * (int(c[k]) - int(many[i][k]));
            return d;
        };
        for (const Rgb8& c : a.colors)
            EXPECT_LE(dist(a.colors[a.indices[i]]), dist(c));
    }
}

TEST(PaletteTest, MemberPaletteTakesOnlyInputColours)
{
    std::mt19937 rng(5);
    std::vector<Rgb8> texels;
    for (int i = 0; i < 4000; ++i)
        texels.push_back({uint8_t(rng()), uint8_t(rng()), uint8_t(rng())});
    const std::vector<Rgb8> p = memberPalette(texels);
    EXPECT_EQ(p.size(), kMaxPaletteColors);
    for (const Rgb8& c : p)
        EXPECT_NE(std::find(texels.begin(), texels.end(), c), texels.end());
    std::shuffle(texels.begin(), texels.end(), rng);
    EXPECT_EQ(memberPalette(texels), p);
    EXPECT_EQ(nearestEntry(p, p[17]), 17u);
}

// ---- .nvdb ----

TEST(NvdbTest, RoundTripKeepsGridAndColours)
{
    const auto dir = vox::test::scratchDir();
    const GridSpec g = grid({37, 21, 13});
    const VoxelSet set = randomSet(g, 500);
    VoxelAttributes attrs = colors(set, 40);
    attrs.color[3] = {0.0f, 0.0f, 0.0f, 1.0f}; // black: the background colour, still a voxel
    const std::string path = (dir / "d.nvdb").string();
    io::writeVoxels(path, Format::Nvdb, set, attrs, Metadata());
    const io::VoxelFile f = io::readVoxels(path);
    EXPECT_EQ(f.format, Format::Nvdb);
    EXPECT_EQ(f.set.grid(), g);
    expectSame(set, f.set);
    ASSERT_EQ(f.attrs.mask, kAttrColor);
    for (size_t i = 0; i < attrs.color.size(); ++i)
        for (size_t c = 0; c < 3; ++c)
            ASSERT_EQ(f.attrs.color[i][c], attrs.color[i][c]) << i;
    const std::string first = readBytes(path);
    io::writeVoxels(path, Format::Nvdb, set, attrs, Metadata());
    EXPECT_EQ(readBytes(path), first);
}

TEST(NvdbTest, ReadsNanovdbConvertOutput)
{
    // Debian's nanovdb_convert (libnanovdb-tools) turns our .vdb into a NanoVDB file of its own making.
    if (std::system("command -v nanovdb_convert >/dev/null 2>&1") != 0)
        GTEST_SKIP() << "nanovdb_convert (libnanovdb-tools) not installed";
    const auto dir = vox::test::scratchDir();
    const VoxelSet set = randomSet(grid({37, 21, 13}), 500);
    io::writeVoxels((dir / "a.vdb").string(), Format::Vdb, set, Metadata());
    const std::string cmd = "nanovdb_convert -f " + (dir / "a.vdb").string() + " " + (dir / "c.nvdb").string() +
                            " >/dev/null 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    const io::VoxelFile f = io::readVoxels((dir / "c.nvdb").string());
    EXPECT_EQ(voxelHash(f.set), voxelHash(set));
    EXPECT_EQ(f.set.count(), set.count());
}

TEST(NvdbTest, MalformedFilesAreInputErrors)
{
    const auto dir = vox::test::scratchDir();
    io::writeVoxels((dir / "ok.nvdb").string(), Format::Nvdb, randomSet(grid({9, 9, 9}), 30), Metadata());
    const std::string good = readBytes(dir / "ok.nvdb");
    // Truncations every 997 bytes (the file is ~0.9 MB), and flipped bytes in the headers and the first grid.
    expectTruncationsRefused(dir, "t.nvdb", good, 997);
    for (size_t at : {size_t(20), size_t(40), size_t(200), size_t(300), size_t(1000), size_t(2000), size_t(5000)})
    {
        std::string bad = good;
        bad[at] = char(bad[at] ^ 0x5a);
        const auto p = vox::test::writeFile(dir / "f.nvdb", bad);
        try
        {
            const io::VoxelFile f = io::readVoxels(p.string());
            (void)f; // a flip in padding the checksum does not cover may pass; it must not crash
        }
        catch (const Error& e)
        {
            EXPECT_EQ(std::string(e.what()).rfind(p.string(), 0), 0u) << e.what();
        }
    }
}

// fuzz_nvdb: a grid whose own value type differs from the one its segment header gives (which chose how the reader
// reads it) had NanoVDB's handle return no grid, which the checksum's validation then dereferenced
// (tests/fuzz/regressions/nvdb/ubsan-grid-type-differs-from-segment).
TEST(NvdbTest, GridTypeUnlikeItsSegmentHeaderIsAnInputError)
{
    const std::string path = VOXELIZE_SOURCE_DIR "/tests/fuzz/regressions/nvdb/ubsan-grid-type-differs-from-segment";
    const std::string what = expectThrows<InputError>([&] { (void)io::readVoxels(path); });
    EXPECT_EQ(what, path + ": malformed .nvdb: grid's value type differs from its segment header's");
}

// fuzz_nvdb: a grid whose index in its buffer is not 0 had NanoVDB's lookup of the reader's grid walk past the end
// of the buffer the grid was read into (tests/fuzz/regressions/nvdb/asan-grid-index-past-buffer).
TEST(NvdbTest, GridIndexPastItsBufferIsAnInputError)
{
    const auto dir = vox::test::scratchDir();
    io::writeVoxels((dir / "ok.nvdb").string(), Format::Nvdb, randomSet(grid({9, 9, 9}), 30), Metadata());
    std::string bad = readBytes(dir / "ok.nvdb");
    const size_t first = bad.find("NanoVDB0", 8); // the first grid (the file starts with its segment's header)
    ASSERT_NE(first, std::string::npos);
    bad[first + 24] = 1; // GridData::mGridIndex
    const auto p = vox::test::writeFile(dir / "i.nvdb", bad);
    const std::string what = expectThrows<InputError>([&] { (void)io::readVoxels(p.string()); });
    EXPECT_EQ(what, p.string() + ": malformed .nvdb: grid index 1 of 1 in its buffer; only single grids (index 0) are "
                                 "read");
    const std::string path = VOXELIZE_SOURCE_DIR "/tests/fuzz/regressions/nvdb/asan-grid-index-past-buffer";
    expectThrows<InputError>([&] { (void)io::readVoxels(path); });
}

TEST(FormatsTest, FailedWritesLeaveNoFile)
{
    const auto dir = vox::test::scratchDir();
    VoxelSet set(grid({4, 4, 4}));
    Brick b;
    b.coord = {1, 0, 0}; // voxel (8,0,0): outside the 4^3 grid
    b.set(0, 0, 0);
    set.mutableBricks().push_back(b);
    for (const char* name : {"o.binvox", "o.vox", "o.nvdb"})
    {
        const std::string path = (dir / name).string();
        expectThrows<RuntimeError>(
            [&] { io::writeVoxels(path, *io::formatFromPath(path), set, Metadata()); });
    }
    EXPECT_TRUE(listDir(dir).empty());
}

} // namespace
