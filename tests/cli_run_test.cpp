// The command line in-process (cli::run): the three formats of one run hold the same voxels, and stdout
// carries only the --stats JSON.
#include "cli_support.h"
#include "core/attributes.h"
#include "core/voxel_set.h"
#include "io/voxel_io.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <cmath>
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
