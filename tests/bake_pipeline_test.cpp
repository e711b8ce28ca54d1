// The pipeline as a library call (bake/bake.h): the option rules every front end gets, the result's figures,
// cancellation between tiles (through the real signal handler), and no output left by a failed bake.
#include "bake/bake.h"
#include "core/attributes.h"
#include "core/cancel.h"
#include "core/distance.h"
#include "core/draw_plan.h"
#include "core/error.h"
#include "io/voxel_io.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <cmath>
#include <csignal>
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

template <class E> void expectThrows(const Settings& s, const char* fragment)
{
    try
    {
        bake::validate(s);
        ADD_FAILURE() << "no error; expected one with '" << fragment << "'";
    }
    catch (const E& e)
    {
        EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
}
} // namespace

TEST(BakeRules, OptionsThatDoNotCombineAreUsageErrors)
{
    const auto dir = test::scratchDir();
    const Settings base = torusSettings(dir, "t.vdb");
    EXPECT_NO_THROW(bake::validate(base));
    Settings s = base;
    s.inputs.clear();
    expectThrows<UsageError>(s, "no input");
    s = base;
    s.output.clear();
    expectThrows<UsageError>(s, "no output");
    s = base;
    s.reference = true;
    s.mode = Mode::None;
    expectThrows<UsageError>(s, "mutually exclusive");
    s = base;
    s.reference = true;
    s.smallTriangleArea = 16;
    expectThrows<UsageError>(s, "--reference does not use it");
    s = base;
    s.mode = Mode::Msaa;
    s.smallTriangleArea = 16;
    expectThrows<UsageError>(s, "needs an exact mode");
    s = base;
    s.smallTriangleArea = kMaxSmallArea + 1;
    expectThrows<UsageError>(s, "out of range");
    s = base;
    s.mode = Mode::None;
    s.surface = Surface::Thin;
    expectThrows<UsageError>(s, "--surface thin needs an exact mode");
    s = base;
    s.mode = Mode::Msaa;
    s.attributes = kAttrColor;
    expectThrows<UsageError>(s, "--attributes needs an exact mode");
    s = base;
    s.attributes = kAttrNormal;
    s.ignoreBadTextures = true;
    expectThrows<UsageError>(s, "--ignore-bad-textures applies to --attributes color");
}

TEST(BakeRules, OutputFormatFromTheExtensionOrTheSetting)
{
    Settings s;
    s.output = "a/b.NHDR";
    EXPECT_EQ(bake::outputFormat(s), Format::Raw);
    s.output = "b.stl";
    EXPECT_THROW(bake::outputFormat(s), UsageError);
    s.format = Format::Ply;
    EXPECT_EQ(bake::outputFormat(s), Format::Ply);
}

TEST(Bake, ResultMatchesTheWrittenFile)
{
    const auto dir = test::scratchDir();
    Settings s = torusSettings(dir, "t.vdb");
    s.validation = true;
    const bake::Result r = bake::bake(s);
    const io::VoxelFile f = io::readVoxels(s.output);
    EXPECT_EQ(r.format, Format::Vdb);
    EXPECT_EQ(r.grid, f.set.grid());
    EXPECT_EQ(r.occupied, f.set.count());
    EXPECT_EQ(r.bricks, f.set.bricks().size());
    EXPECT_EQ(r.mode, "edge"); // lavapipe: auto resolves to edge
    EXPECT_EQ(*f.meta.find("voxelize:mode"), r.mode);
    EXPECT_EQ(r.sanitize.trianglesRead, r.computeEntries + r.rasterEntries); // one tile
    EXPECT_TRUE(r.warnings.empty());
    std::vector<std::string> stages;
    for (const auto& [stage, ms] : r.ms)
        stages.push_back(stage);
    EXPECT_EQ(stages, (std::vector<std::string>{"load", "setup", "startup", "startup_context", "startup_pipelines",
                                                 "bin", "upload", "voxelize", "gpu", "readback", "write", "total"}));
    const std::string json = bake::statsJson(s, r);
    EXPECT_NE(json.find("\"occupied\": " + std::to_string(r.occupied)), std::string::npos);
}

TEST(Bake, ReferenceAndGpuGiveTheSameVoxels)
{
    const auto dir = test::scratchDir();
    Settings gpu = torusSettings(dir, "gpu.vdb");
    Settings ref = gpu;
    ref.output = (dir / "ref.vdb").string();
    ref.reference = true;
    const bake::Result a = bake::bake(gpu), b = bake::bake(ref);
    EXPECT_EQ(b.mode, "reference");
    EXPECT_TRUE(b.device.empty());
    EXPECT_EQ(voxelHash(io::readVoxels(gpu.output).set), voxelHash(io::readVoxels(ref.output).set));
    EXPECT_EQ(a.occupied, b.occupied);
}

TEST(Bake, AttributesFromEveryExactPathAgreeAndAreReported)
{
    // A torus whose vertex colours run around it: the GPU mode and the reference give the same voxels, the same
    // attributes (--attributes-on auto: the CPU rule on lavapipe; gpu: the attribute pass, forced), and say where
    // they were computed; the pass gives the same bytes run twice.
    const auto dir = test::scratchDir();
    Mesh torus = test::torusMesh({0.5f, -1.0f, 2.0f}, 2.0f, 0.7f, 36);
    std::string obj;
    for (const auto& p : torus.positions)
    {
        const float hue = 0.5f + 0.5f * std::atan2(p[1] + 1.0f, p[0] - 0.5f) / 3.14159265f;
        obj += "v " + std::to_string(p[0]) + " " + std::to_string(p[1]) + " " + std::to_string(p[2]) + " " +
               std::to_string(hue) + " " + std::to_string(1.0f - hue) + " 0.5\n";
    }
    for (const auto& t : torus.triangles)
        obj += "f " + std::to_string(t[0] + 1) + " " + std::to_string(t[1] + 1) + " " + std::to_string(t[2] + 1) + "\n";
    Settings gpu = torusSettings(dir, "gpu.vdb");
    gpu.inputs = {test::writeFile(dir / "coloured.obj", obj).string()};
    gpu.attributes = kAttrColor | kAttrNormal | kAttrMaterial;
    Settings ref = gpu;
    ref.output = (dir / "ref.vdb").string();
    ref.reference = true;
    const bake::Result a = bake::bake(gpu), b = bake::bake(ref);
    EXPECT_EQ(a.attributesOn, "cpu");
    EXPECT_NE(bake::statsJson(gpu, a).find("\"attributes\": \"color,normal,material\""), std::string::npos);
    const io::VoxelFile fa = io::readVoxels(gpu.output), fb = io::readVoxels(ref.output);
    ASSERT_EQ(voxelHash(fa.set), voxelHash(fb.set));
    EXPECT_EQ(fa.attrs.mask, gpu.attributes);
    EXPECT_EQ(fa.attrs.color, fb.attrs.color);
    EXPECT_EQ(fa.attrs.normal, fb.attrs.normal);
    EXPECT_EQ(fa.attrs.material, fb.attrs.material);
    EXPECT_EQ(*fa.meta.find("voxelize:attributes"), "color,normal,material");
    // Colours lie within the range the vertices span; no material: -1 everywhere.
    for (const auto& c : fa.attrs.color)
    {
        EXPECT_GE(c[0], 0.0f);
        EXPECT_LE(c[0], 1.0f);
        EXPECT_NEAR(c[2], 0.2140f, 1e-3); // sRGB 0.5 in linear
    }
    for (const int32_t m : fa.attrs.material)
        EXPECT_EQ(m, -1);

    Settings pass = gpu;
    pass.attributesOn = AttributeDevice::Gpu;
    pass.output = (dir / "pass.vdb").string();
    const bake::Result c = bake::bake(pass);
    EXPECT_EQ(c.attributesOn, "gpu");
    const io::VoxelFile fc = io::readVoxels(pass.output);
    ASSERT_EQ(voxelHash(fc.set), voxelHash(fb.set));
    EXPECT_EQ(fc.attrs.color, fb.attrs.color); // bit-identical on lavapipe (README "Attributes": the bound)
    EXPECT_EQ(fc.attrs.normal, fb.attrs.normal);
    EXPECT_EQ(fc.attrs.material, fb.attrs.material);
    const auto bytes = test::readBytes(pass.output);
    bake::bake(pass);
    EXPECT_EQ(test::readBytes(pass.output), bytes);
}

TEST(Bake, OutputThatIsAnInputIsRefusedBeforeAnyWork)
{
    const auto dir = test::scratchDir();
    Settings s = torusSettings(dir, "unused.vdb");
    s.output = s.inputs[0];
    s.format = Format::Ply;
    const auto before = std::filesystem::file_size(s.inputs[0]);
    EXPECT_THROW(bake::bake(s), UsageError);
    EXPECT_EQ(std::filesystem::file_size(s.inputs[0]), before);
}

// SIGINT during the tile loop, delivered through the handlers the CLI installs: the bake stops at the next tile
// with CancelledError and leaves no output or temporary behind. (The reference's polling: core_cancel_test.cpp.)
TEST(Bake, SignalBetweenTilesCancelsAndWritesNothing)
{
    const auto dir = test::scratchDir();
    io::removeTemporariesOnSignal();
    Settings s = torusSettings(dir, "gpu.vdb");
    s.grid.resolution = 64;
    bake::Hooks hooks;
    hooks.maxTileDim = 16;
    uint32_t tilesSeen = 0, tilesTotal = 0;
    hooks.tileProgress = [&](uint32_t done, uint32_t total) {
        tilesSeen = done;
        tilesTotal = total;
        if (done == 2)
            std::raise(SIGINT);
    };
    try
    {
        bake::bake(s, hooks);
        ADD_FAILURE() << "the bake was not cancelled";
    }
    catch (const CancelledError& e)
    {
        EXPECT_EQ(e.signal, SIGINT);
        EXPECT_EQ(e.code(), ExitCode::Cancelled);
    }
    clearCancel();
    std::signal(SIGINT, SIG_DFL);
    EXPECT_EQ(tilesSeen, 2u);
    EXPECT_GT(tilesTotal, 2u);
    EXPECT_FALSE(std::filesystem::exists(s.output));
    for (const auto& entry : std::filesystem::directory_iterator(dir))
        EXPECT_EQ(entry.path().extension(), ".obj") << entry.path();
}

// --fill solid and --sdf through the bake: every GPU path (raster, hybrid compute, tiled) gives the reference's solid,
// the option rules, and the outputs each writes.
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
    expectThrows<UsageError>(s, "--fill solid and --attributes");
    for (double hw : {0.0, -1.0, kMaxSdfHalfWidth + 1, std::nan("")})
    {
        s = base;
        s.sdfHalfWidth = hw;
        expectThrows<UsageError>(s, "out of range");
    }
    s = base;
    s.sdfHalfWidth = 3;
    EXPECT_NO_THROW(bake::validate(s));
    s.fill = Fill::Solid;
    expectThrows<UsageError>(s, "--sdf and --fill solid");
    s = base;
    s.sdfHalfWidth = 3;
    s.mode = Mode::Edge;
    expectThrows<UsageError>(s, "do not apply");
    s = base;
    s.sdfHalfWidth = 3;
    s.output = (dir / "t.ply").string();
    EXPECT_NE(test::expectThrows<UsageError>([&] { bake::bake(s); }).find("cannot hold"), std::string::npos);
    EXPECT_FALSE(std::filesystem::exists(s.output));
}

// --sdf-on gpu: the distance pass on the device (lavapipe here, which auto leaves to the CPU) gives the CPU's field;
// bit for bit where the device's double arithmetic is IEEE, as lavapipe's is.
TEST(BakeSolid, GpuDistancesAreTheCpus)
{
    const auto dir = test::scratchDir();
    Settings s = torusSettings(dir, "cpu.nhdr");
    s.sdfHalfWidth = 2.5;
    s.sdfOn = AttributeDevice::Cpu;
    const bake::Result cpu = bake::bake(s);
    s.output = (dir / "gpu.nhdr").string();
    s.sdfOn = AttributeDevice::Gpu;
    const bake::Result gpu = bake::bake(s);
    EXPECT_EQ(cpu.sdfOn, "cpu");
    EXPECT_EQ(gpu.sdfOn, "gpu");
    EXPECT_NE(bake::statsJson(s, gpu).find("\"sdf_on\": \"gpu\""), std::string::npos);
    EXPECT_EQ(gpu.sdfActive, cpu.sdfActive);
    EXPECT_EQ(gpu.occupied, cpu.occupied);
    const std::string a = test::readBytes(dir / "cpu.raw"), b = test::readBytes(dir / "gpu.raw");
    ASSERT_EQ(a.size(), b.size());
    size_t differ = 0;
    for (size_t i = 0; i < a.size(); i += 4)
    {
        float x, y;
        std::memcpy(&x, a.data() + i, 4);
        std::memcpy(&y, b.data() + i, 4);
        differ += std::memcmp(&x, &y, 4) != 0;
        ASSERT_NEAR(x, y, 1e-6 * gpu.grid.voxelSize) << i / 4;
    }
    if (gpu.device.find("llvmpipe") != std::string::npos)
    {
        EXPECT_EQ(differ, 0u);
    }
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
