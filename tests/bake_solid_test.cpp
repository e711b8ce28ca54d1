// --fill solid and --sdf through the bake: every GPU path (raster, hybrid compute, tiled) gives the reference's solid,
// the option rules, and the outputs each writes.
#include "bake/bake.h"
#include "core/draw_plan.h"
#include "core/error.h"
#include "core/solid.h"
#include "io/voxel_io.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>

using namespace vox;

namespace
{
Settings torusSettings(const std::filesystem::path& dir, const char* output)
{
    Settings s;
    s.inputs = {test::writeObj(dir / "torus.obj", test::torusMesh({0.5f, -1.0f, 2.0f}, 2.0f, 0.7f, 36)).string()};
    s.output = (dir / output).string();
    s.grid.resolution = 40;
    return s;
}

void expectUsage(const Settings& s, const char* fragment)
{
    const std::string what = test::expectThrows<UsageError>([&] { bake::validate(s); });
    EXPECT_NE(what.find(fragment), std::string::npos) << what;
}
} // namespace

TEST(BakeSolid, EveryGpuPathFillsAsTheReference)
{
    const auto dir = test::scratchDir();
    Settings ref = torusSettings(dir, "ref.vdb");
    ref.fill = Fill::Solid;
    ref.reference = true;
    const bake::Result r = bake::bake(ref);
    const uint64_t want = voxelHash(io::readVoxels(ref.output).set);
    EXPECT_EQ(r.fillOn, "cpu");
    EXPECT_EQ(*io::readVoxels(ref.output).meta.find("voxelize:fill"), "solid");

    Settings surface = torusSettings(dir, "surface.vdb");
    surface.reference = true;
    const bake::Result rs = bake::bake(surface);
    EXPECT_GT(r.occupied, rs.occupied + 1000); // the torus's tube is 0.7 / (5.4 / 40) ~ 5 voxels in radius

    struct Path
    {
        const char* name;
        int smallArea;
        int maxTile;
    };
    for (const Path& p : {Path{"raster", 0, 0}, Path{"hybrid", kMaxSmallArea, 0}, Path{"tiled", -1, 16}})
    {
        Settings gpu = torusSettings(dir, "gpu.vdb");
        gpu.fill = Fill::Solid;
        if (p.smallArea >= 0)
            gpu.smallTriangleArea = p.smallArea;
        bake::Hooks hooks;
        hooks.maxTileDim = p.maxTile;
        const bake::Result g = bake::bake(gpu, hooks);
        EXPECT_EQ(voxelHash(io::readVoxels(gpu.output).set), want) << p.name;
        EXPECT_EQ(g.occupied, r.occupied) << p.name;
        if (p.maxTile)
        {
            EXPECT_GT(g.tiles, 1u) << p.name;
        }
    }
}

TEST(BakeSolid, OptionRules)
{
    const auto dir = test::scratchDir();
    const Settings base = torusSettings(dir, "t.vdb");
    Settings s = base;
    s.fill = Fill::Solid;
    s.attributes = 1;
    expectUsage(s, "--fill solid and --attributes");
    for (double hw : {0.0, -1.0, kMaxSdfHalfWidth + 1, std::nan("")})
    {
        s = base;
        s.sdfHalfWidth = hw;
        expectUsage(s, "out of range");
    }
    s = base;
    s.sdfHalfWidth = 3;
    EXPECT_NO_THROW(bake::validate(s));
    s.fill = Fill::Solid;
    expectUsage(s, "--sdf and --fill solid");
    s = base;
    s.sdfHalfWidth = 3;
    s.mode = Mode::Edge;
    expectUsage(s, "do not apply");
    s = base;
    s.sdfHalfWidth = 3;
    s.output = (dir / "t.ply").string();
    EXPECT_NE(test::expectThrows<UsageError>([&] { bake::bake(s); }).find("cannot hold"), std::string::npos);
    EXPECT_FALSE(std::filesystem::exists(s.output));
}

TEST(BakeSolid, DistanceOutputsHoldTheField)
{
    // The .raw holds field.at() at every voxel; the .vdb reads back (through OpenVDB in io_tests) elsewhere. Here:
    // the same field from both runs, deterministic bytes, and the figures.
    const auto dir = test::scratchDir();
    Settings s = torusSettings(dir, "d.nhdr");
    s.sdfHalfWidth = 2;
    const bake::Result r = bake::bake(s);
    EXPECT_GT(r.sdfActive, 1000u);
    EXPECT_NE(bake::statsJson(s, r).find("\"half_width\": 2.0"), std::string::npos);
    const std::string raw = test::readBytes(dir / "d.raw");
    const GridSpec& g = r.grid;
    ASSERT_EQ(raw.size(), g.voxelCount() * 4);
    const std::string header = test::readBytes(dir / "d.nhdr");
    EXPECT_NE(header.find("type: float\n"), std::string::npos);
    EXPECT_NE(header.find("endian: little\n"), std::string::npos);
    EXPECT_NE(header.find("voxelize:sdf_half_width:=2\n"), std::string::npos);
    // Negative voxels = the inside voxels, all values within the background.
    const float background = float(2 * g.voxelSize);
    uint64_t negative = 0, band = 0;
    for (size_t i = 0; i < raw.size(); i += 4)
    {
        float v;
        std::memcpy(&v, raw.data() + i, 4);
        ASSERT_LE(std::abs(v), background);
        negative += v < 0;
        band += std::abs(v) < background;
    }
    EXPECT_EQ(negative, r.occupied);
    EXPECT_GE(band, r.sdfActive - r.sdfActive / 1000); // a band voxel at exactly the background is not told apart
    Settings again = s;
    again.output = (dir / "e.nhdr").string();
    bake::bake(again);
    EXPECT_EQ(test::readBytes(dir / "e.raw"), raw);
    Settings vdb = s;
    vdb.output = (dir / "d.vdb").string();
    bake::bake(vdb);
    Settings vdb2 = s;
    vdb2.output = (dir / "e.vdb").string();
    bake::bake(vdb2);
    EXPECT_EQ(test::readBytes(dir / "d.vdb"), test::readBytes(dir / "e.vdb"));
}
