// The command line in-process (cli::run): the three formats of one run hold the same voxels, and stdout
// carries only the --stats JSON.
#include "cli_support.h"
#include "core/attributes.h"
#include "core/preview.h"
#include "core/voxel_set.h"
#include "io/voxel_io.h"
#include "test_support.h"

#include <stb_image.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace
{
using vox::test::runCli;

std::string writeTorusObj(const std::filesystem::path& dir)
{
    return vox::test::writeObj(dir / "torus.obj", vox::test::torusMesh({0.5f, -1.0f, 2.0f}, 2.0f, 0.7f, 36)).string();
}
} // namespace

TEST(CliRun, AllFormatsHoldTheSameVoxels)
{
    const auto dir = vox::test::scratchDir();
    const std::string mesh = writeTorusObj(dir);
    for (const char* ext : {"vdb", "nhdr", "ply"})
        ASSERT_EQ(runCli({mesh, "-r", "40", "-q", "-o", (dir / (std::string("t.") + ext)).string()}), 0) << ext;
    const auto vdb = vox::io::readVoxels((dir / "t.vdb").string());
    const auto raw = vox::io::readVoxels((dir / "t.raw").string());
    const auto ply = vox::io::readVoxels((dir / "t.ply").string());
    EXPECT_GT(vdb.set.count(), 1000u);
    EXPECT_EQ(vdb.set.grid(), raw.set.grid());
    EXPECT_EQ(vdb.set.grid(), ply.set.grid());
    EXPECT_EQ(vox::voxelHash(vdb.set), vox::voxelHash(raw.set));
    EXPECT_EQ(vox::voxelHash(vdb.set), vox::voxelHash(ply.set));
    EXPECT_EQ(*vdb.meta.find("voxelize:mode"), *ply.meta.find("voxelize:mode"));
    // The outputs of issue 12: .vox and .nvdb on the same grid, .binvox on its padded cube, the same voxels.
    for (const char* ext : {"binvox", "vox", "nvdb"})
    {
        const std::string out = (dir / (std::string("t.") + ext)).string();
        ASSERT_EQ(runCli({mesh, "-r", "40", "-q", "-o", out}), 0) << ext;
        const auto f = vox::io::readVoxels(out);
        EXPECT_EQ(vox::voxelHash(vdb.set), vox::voxelHash(f.set)) << ext;
        if (std::string(ext) != "binvox")
        {
            EXPECT_EQ(runCli({"compare", (dir / "t.vdb").string(), out}), 0) << ext;
        }
    }
}

TEST(CliRun, ReferenceAndEdgeAgreeAndCompareSaysSo)
{
    const auto dir = vox::test::scratchDir();
    const std::string mesh = writeTorusObj(dir);
    ASSERT_EQ(runCli({mesh, "-r", "50", "-q", "--reference", "-o", (dir / "ref.vdb").string()}), 0);
    ASSERT_EQ(runCli({mesh, "-r", "50", "-q", "--conservative", "edge", "-o", (dir / "edge.vdb").string()}), 0);
    ASSERT_EQ(runCli({mesh, "-r", "50", "-q", "--conservative", "none", "-o", (dir / "none.vdb").string()}), 0);
    testing::internal::CaptureStdout();
    EXPECT_EQ(runCli({"compare", (dir / "ref.vdb").string(), (dir / "edge.vdb").string()}), 0);
    EXPECT_EQ(runCli({"compare", (dir / "ref.vdb").string(), (dir / "none.vdb").string()}), 7);
    const std::string out = testing::internal::GetCapturedStdout();
    EXPECT_NE(out.find("only_a: 0"), std::string::npos);
}

TEST(CliRun, StatsJsonIsTheOnlyStdout)
{
    const auto dir = vox::test::scratchDir();
    const std::string mesh = writeTorusObj(dir);
    testing::internal::CaptureStdout();
    ASSERT_EQ(runCli({mesh, "-r", "16", "-o", (dir / "s.vdb").string(), "--stats", "json"}), 0);
    const std::string out = testing::internal::GetCapturedStdout();
    ASSERT_FALSE(out.empty());
    EXPECT_EQ(out.front(), '{');
    for (const char* key : {"\"triangles_read\"", "\"dims\"", "\"voxel_size\"", "\"origin\"", "\"occupied\"",
                            "\"mode\"", "\"samples\"", "\"load\"", "\"upload\"", "\"voxelize\"", "\"readback\"",
                            "\"write\"", "\"bin\"", "\"hybrid\"", "\"small_triangle_area\""})
        EXPECT_NE(out.find(key), std::string::npos) << key;
}

TEST(CliRun, InfoAndCompareReportAttributes)
{
    // Files written through the library (the bake's attribute pass has its own tests): info lists what each holds,
    // compare honours --color-tolerance, --normal-tolerance and --max-diff.
    const auto dir = vox::test::scratchDir();
    vox::GridSpec g;
    g.voxelSize = 0.5;
    g.dims = {16, 16, 16};
    const vox::VoxelSet set = vox::VoxelSet::fromVoxels(g, {{1, 2, 3}, {9, 9, 9}, {15, 0, 7}});
    vox::VoxelAttributes attrs;
    attrs.mask = vox::kAttrColor | vox::kAttrNormal | vox::kAttrMaterial;
    attrs.color = {{1, 0, 0, 1}, {0, 1, 0, 1}, {0, 0, 1, 1}};
    attrs.normal = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    attrs.material = {0, 2, 2};
    vox::io::writeVoxels((dir / "a.vdb").string(), vox::Format::Vdb, set, attrs, {});
    vox::io::writeVoxels((dir / "a.nhdr").string(), vox::Format::Raw, set, attrs, {});
    vox::VoxelAttributes other = attrs;
    other.color[1][0] = vox::srgbToLinear(2.0f / 255.0f);         // 2 sRGB steps from 0
    other.normal[2] = {0.0f, std::sin(0.035f), std::cos(0.035f)}; // 2.0 degrees
    vox::io::writeVoxels((dir / "b.vdb").string(), vox::Format::Vdb, set, other, {});
    vox::io::writeVoxels((dir / "plain.vdb").string(), vox::Format::Vdb, set, {});

    testing::internal::CaptureStdout();
    EXPECT_EQ(runCli({"info", (dir / "a.nhdr").string()}), 0);
    EXPECT_EQ(runCli({"info", (dir / "plain.vdb").string()}), 0);
    std::string out = testing::internal::GetCapturedStdout();
    EXPECT_NE(out.find("attributes: color normal material\n"), std::string::npos) << out;
    EXPECT_NE(out.find("material_counts: 2:2 0:1\n"), std::string::npos) << out;
    EXPECT_NE(out.find("attributes: none\n"), std::string::npos) << out;

    testing::internal::CaptureStdout();
    EXPECT_EQ(runCli({"compare", (dir / "a.vdb").string(), (dir / "a.nhdr").string()}), 0);
    EXPECT_EQ(runCli({"compare", (dir / "a.vdb").string(), (dir / "b.vdb").string()}), 7);
    EXPECT_EQ(runCli({"compare", (dir / "a.vdb").string(), (dir / "b.vdb").string(), "--color-tolerance", "2"}), 7);
    EXPECT_EQ(runCli({"compare", (dir / "a.vdb").string(), (dir / "b.vdb").string(), "--color-tolerance", "2",
                      "--normal-tolerance", "2.5"}),
              0);
    EXPECT_EQ(runCli({"compare", (dir / "a.vdb").string(), (dir / "b.vdb").string(), "--max-diff", "1"}), 0);
    // Attributes only one file has are listed, not compared.
    EXPECT_EQ(runCli({"compare", (dir / "a.vdb").string(), (dir / "plain.vdb").string()}), 0);
    out = testing::internal::GetCapturedStdout();
    EXPECT_NE(out.find("attributes_color_differ: 1\n"), std::string::npos) << out;
    EXPECT_NE(out.find("attributes_color_max_steps: 2\n"), std::string::npos) << out;
    EXPECT_NE(out.find("attributes_normal_differ: 1\n"), std::string::npos) << out;
    EXPECT_NE(out.find("attributes_compared: none\n"), std::string::npos) << out;
    EXPECT_EQ(runCli({"compare", (dir / "a.vdb").string(), (dir / "b.vdb").string(), "--color-tolerance", "-1"}), 1);
}

namespace
{
// FNV-1a 64 of a file's bytes: the golden digest of a picture (stb_image_write's output depends only on the pixels).
uint64_t fileDigest(const std::filesystem::path& p)
{
    uint64_t h = 0xcbf29ce484222325ull;
    for (char c : vox::test::readBytes(p))
        h = (h ^ uint8_t(c)) * 0x100000001b3ull;
    return h;
}

struct Picture
{
    int w = 0, h = 0;
    std::vector<uint8_t> rgb;
    const uint8_t* at(int x, int y) const { return rgb.data() + (size_t(y) * size_t(w) + size_t(x)) * 3; }
};

Picture decodePng(const std::filesystem::path& p)
{
    const std::string bytes = vox::test::readBytes(p);
    Picture pic;
    int n = 0;
    unsigned char* data = stbi_load_from_memory(reinterpret_cast<const unsigned char*>(bytes.data()), int(bytes.size()),
                                                &pic.w, &pic.h, &n, 3);
    if (data)
        pic.rgb.assign(data, data + size_t(pic.w) * size_t(pic.h) * 3);
    stbi_image_free(data);
    return pic;
}
} // namespace

TEST(CliPreview, PicturesAreDeterministicAndShowTheVoxels)
{
    const auto dir = vox::test::scratchDir();
    // A 4 x 4 x 4 grid with one voxel at (3, 0, 0): in the z view it is the bottom-right quarter of each axis.
    vox::GridSpec g;
    g.dims = {4, 4, 4};
    vox::io::writeVoxels((dir / "one.vdb").string(), vox::Format::Vdb, vox::VoxelSet::fromVoxels(g, {{3, 0, 0}}),
                         vox::Metadata());
    ASSERT_EQ(runCli({"preview", (dir / "one.vdb").string(), "-o", (dir / "z.png").string(), "--view", "z", "--size",
                      "64"}),
              0);
    const Picture z = decodePng(dir / "z.png");
    ASSERT_EQ(z.w, 64);
    ASSERT_EQ(z.h, 64);
    EXPECT_EQ(z.at(56, 56)[0], uint8_t(std::lround(215 * 0.4f))); // the voxel, at the far depth (z = 0 of 0..3)
    EXPECT_EQ(z.at(8, 8)[0], vox::kPreviewBackground[0]);
    EXPECT_EQ(z.at(40, 56)[0], vox::kPreviewBackground[0]);

    // Every view of a torus: the same bytes twice, and golden digests.
    const std::string mesh = writeTorusObj(dir);
    ASSERT_EQ(runCli({mesh, "-r", "40", "-q", "--reference", "-o", (dir / "t.vdb").string()}), 0);
    std::vector<uint64_t> digests;
    for (const char* view : {"x", "y", "z", "iso"})
    {
        const auto out = dir / (std::string(view) + ".png");
        ASSERT_EQ(runCli({"preview", (dir / "t.vdb").string(), "-o", out.string(), "--view", view, "--size", "128"}), 0);
        const uint64_t d = fileDigest(out);
        ASSERT_EQ(runCli({"preview", (dir / "t.vdb").string(), "-o", out.string(), "--view", view, "--size", "128"}), 0);
        EXPECT_EQ(fileDigest(out), d) << view;
        digests.push_back(d);
    }
    // Golden: regenerate (print fileDigest of each picture) only when the renderer changes on purpose.
    EXPECT_EQ(digests, (std::vector<uint64_t>{0x788b930d7fc259baull, 0x0391cb197e7129c5ull, 0x2ca4e3f9c2ffe975ull,
                                              0xfbfd9cb9ef4fcf70ull}));
}

TEST(CliPreview, DiffImageColoursWhatOnlyOneFileHas)
{
    const auto dir = vox::test::scratchDir();
    vox::GridSpec g;
    g.dims = {4, 4, 4};
    vox::io::writeVoxels((dir / "a.vdb").string(), vox::Format::Vdb, vox::VoxelSet::fromVoxels(g, {{0, 0, 0}, {3, 3, 3}}),
                         vox::Metadata());
    vox::io::writeVoxels((dir / "b.vdb").string(), vox::Format::Vdb, vox::VoxelSet::fromVoxels(g, {{0, 0, 0}, {3, 0, 3}}),
                         vox::Metadata());
    const auto png = dir / "d.png";
    EXPECT_EQ(runCli({"compare", (dir / "a.vdb").string(), (dir / "b.vdb").string(), "--diff-image", png.string(),
                      "--view", "z", "--size", "64"}),
              7);
    const Picture d = decodePng(png);
    ASSERT_EQ(d.w, 64);
    EXPECT_EQ(d.at(8, 56)[0], uint8_t(std::lround(215 * 0.4f))); // (0,0,0) in both: grey, at the far depth
    EXPECT_GT(d.at(56, 8)[0], d.at(56, 8)[2]);   // (3,3,3) only in A: red
    EXPECT_GT(d.at(56, 56)[2], d.at(56, 56)[0]); // (3,0,3) only in B: blue
}

TEST(CliPreview, BadInputsWriteNothing)
{
    const auto dir = vox::test::scratchDir();
    EXPECT_EQ(runCli({"preview", (dir / "missing.vdb").string(), "-o", (dir / "p.png").string()}), 2);
    vox::test::writeFile(dir / "junk.vdb", "not a voxel file");
    EXPECT_EQ(runCli({"preview", (dir / "junk.vdb").string(), "-o", (dir / "p.png").string()}), 3);
    EXPECT_EQ(runCli({"preview", (dir / "junk.vdb").string(), "-o", (dir / "p.png").string(), "--view", "w"}), 1);
    EXPECT_EQ(runCli({"preview", (dir / "junk.vdb").string(), "-o", (dir / "p.png").string(), "--size", "9"}), 1);
    EXPECT_FALSE(std::filesystem::exists(dir / "p.png"));
}
