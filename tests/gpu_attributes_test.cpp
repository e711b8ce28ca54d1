// The GPU attribute pass (gpu/attribute_pass.h, shaders/attributes.comp) against the CPU reference rule, on the
// default device (lavapipe in CI, where --attributes-on auto would use the CPU rule: these force the pass), through
// every path that makes the voxels it numbers: the rasterizer, the compute pass, the hybrid split, small tiles,
// and tiles whose voxels take several windows. Validation layer on.
#include "core/attribute_diff.h"
#include "core/attributes.h"
#include "core/reference.h"
#include "gpu/attribute_pass.h"
#include "gpu/voxelizer.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace vox;

namespace
{
enum class Path
{
    Raster,
    Compute,
    Hybrid,
    Tiled,   // 16^3 tiles
    Windows, // 100 voxels a window: a tile's pass runs several times
    Staged,  // as on a GPU on any device: uploads through staging buffers, 100 voxels read back at a time
};

const char* name(Path p)
{
    switch (p)
    {
    case Path::Raster: return "raster";
    case Path::Compute: return "compute";
    case Path::Hybrid: return "hybrid";
    case Path::Tiled: return "tiled";
    case Path::Windows: return "windows";
    case Path::Staged: return "staged";
    }
    return "?";
}

struct Case
{
    Mesh mesh;
    GridSpec grid;
};

// The GPU pass's attributes and the reference's for the same voxels; the pass's must be within the documented
// bound (README "Attributes": 1 step of 8-bit sRGB per channel, normals within 0.01 degrees, the same material).
void expectPassEqualsReference(const Case& c, Path path, uint32_t mask = kAttrColor | kAttrNormal | kAttrMaterial,
                               uint64_t* recomputed = nullptr)
{
    SCOPED_TRACE(name(path));
    const SetupResult setup = setupTriangles(c.mesh, c.grid, Surface::Conservative);
    const VoxelSet ref = voxelizeReference(setup.tris, c.grid);
    const VoxelAttributes want = computeAttributes(c.mesh, setup.tris, setup.source, c.grid, ref, mask);
    gpu::GpuOptions o;
    o.mode = Mode::Edge;
    o.validation = true;
    o.attributes = {&c.mesh, &setup.source, mask};
    o.attributeDevice = AttributeDevice::Gpu;
    o.smallTriangleArea = path == Path::Raster ? 0 : path == Path::Compute ? kMaxSmallArea : -1;
    o.maxTileDim = path == Path::Tiled ? 16 : 0;
    o.maxAttributeSlots = path == Path::Windows ? 100 : 0;
    o.attributeStaging = path == Path::Staged;
    o.attributeReadbackBytes = path == Path::Staged ? 100 * sizeof(shader::AttrFinished) : 0;
    const gpu::GpuResult r = gpu::voxelize(setup.tris, c.grid, o);
    EXPECT_EQ(r.validationErrors, 0u);
    ASSERT_EQ(diff(ref, r.set).onlyA + diff(ref, r.set).onlyB, 0u);
    ASSERT_EQ(r.attributes.mask, mask) << r.attributeObstacle;
    if (path == Path::Raster)
    {
        EXPECT_EQ(r.computeEntries, 0u);
    }
    if (path == Path::Compute)
    {
        EXPECT_GT(r.computeEntries, 0u);
    }
    if (path == Path::Windows)
    {
        EXPECT_GT(r.attributeWindows, 1u);
    }
    if (recomputed)
        *recomputed = r.attributeRecomputed;
    const VoxelAttributes& got = r.attributes;
    uint64_t exact = 0;
    for (size_t i = 0; i < ref.count(); ++i)
    {
        bool same = true;
        if (mask & kAttrColor)
            for (int k = 0; k < 4; ++k)
            {
                const int a = k < 3 ? linearToSrgb8(want.color[i][k]) : int(std::lround(want.color[i][k] * 255));
                const int b = k < 3 ? linearToSrgb8(got.color[i][k]) : int(std::lround(got.color[i][k] * 255));
                EXPECT_LE(std::abs(a - b), 1) << "voxel " << i << " channel " << k;
                same = same && want.color[i][k] == got.color[i][k];
            }
        if (mask & kAttrNormal)
        {
            EXPECT_LE(angleDegrees(want.normal[i], got.normal[i]), 0.01) << "voxel " << i;
            same = same && want.normal[i] == got.normal[i];
        }
        if (mask & kAttrMaterial)
        {
            EXPECT_EQ(got.material[i], want.material[i]) << "voxel " << i;
            same = same && got.material[i] == want.material[i];
        }
        exact += same;
    }
    // The pass evaluates the reference's expressions in the same order in double precision: on lavapipe (IEEE
    // double, no contraction) every voxel is bit-identical.
    ::testing::Test::RecordProperty(std::string("exact_") + name(path),
                                    std::to_string(exact) + "/" + std::to_string(ref.count()));
    EXPECT_GT(ref.count(), 0u);
}

// The box [2.25, 9.75]^3 on a 12^3 grid, each face a material of its own colour (edges mix, corners tie).
Case sixColourBox()
{
    Case c{test::boxMesh({2.25f, 2.25f, 2.25f}, {9.75f, 9.75f, 9.75f}), test::unitGrid(12)};
    const std::array<float, 4> colours[6] = {{1, 0, 0, 1}, {0, 1, 0, 1}, {0, 0, 1, 1},
                                             {1, 1, 0, 1}, {0, 1, 1, 1}, {1, 0, 1, 1}};
    for (int f = 0; f < 6; ++f)
    {
        Material mat;
        mat.baseColor = colours[f];
        c.mesh.materials.push_back(mat);
    }
    for (size_t t = 0; t < c.mesh.triangles.size(); ++t)
        c.mesh.triangleMaterial.push_back(int32_t(t / 2));
    return c;
}

// A slanted quad with a 5x3 gradient texture, `wrap` on both axes, a KHR_texture_transform scale and offset, and
// texture coordinates beyond [0, 1] so the wrap matters.
Case texturedQuad(Wrap wrap)
{
    Case c{{}, test::unitGrid(20)};
    c.mesh.positions = {{1.3f, 1.1f, 2.2f}, {18.6f, 1.4f, 6.1f}, {18.2f, 18.7f, 15.3f}, {1.6f, 18.1f, 9.9f}};
    c.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
    Texture t;
    t.width = 5;
    t.height = 3;
    for (uint32_t y = 0; y < t.height; ++y)
        for (uint32_t x = 0; x < t.width; ++x)
            t.rgba.insert(t.rgba.end(), {uint8_t(x * 60), uint8_t(y * 120), uint8_t(255 - x * 50), uint8_t(200 + y)});
    c.mesh.textures = {t};
    Material m;
    m.baseColor = {0.9f, 0.8f, 1.0f, 1.0f};
    m.baseColorTexture.texture = 0;
    m.baseColorTexture.wrapS = m.baseColorTexture.wrapT = wrap;
    m.baseColorTexture.transform = {1.5f, 0.2f, -0.3f, -0.1f, 1.25f, 0.4f};
    c.mesh.materials = {m};
    c.mesh.triangleMaterial = {0, 0};
    const std::array<float, 2> uv[4] = {{-0.6f, -0.2f}, {1.7f, -0.4f}, {1.9f, 1.6f}, {-0.4f, 1.3f}};
    for (const auto& tri : c.mesh.triangles)
        for (uint32_t v : tri)
            c.mesh.cornerUv.push_back(uv[v]);
    return c;
}

// A torus with vertex colours running around it, on a grid whose origin is off the lattice.
Case colouredTorus()
{
    Case c{test::torusMesh({16.3f, 15.7f, 16.1f}, 9.0f, 3.2f, 40), test::unitGrid(32)};
    for (const auto& tri : c.mesh.triangles)
        for (uint32_t v : tri)
        {
            const auto& p = c.mesh.positions[v];
            const float hue = 0.5f + 0.5f * std::atan2(p[1] - 15.7f, p[0] - 16.3f) / 3.14159265f;
            c.mesh.cornerColor.push_back({hue, 1.0f - hue, 0.5f, 1.0f});
        }
    return c;
}

class GpuAttributes : public ::testing::TestWithParam<Path>
{
};

TEST_P(GpuAttributes, SixColourBoxEqualsReference)
{
    expectPassEqualsReference(sixColourBox(), GetParam());
}

TEST_P(GpuAttributes, TexturedQuadEqualsReferenceInEveryWrapMode)
{
    for (Wrap w : {Wrap::Repeat, Wrap::ClampToEdge, Wrap::MirroredRepeat})
        expectPassEqualsReference(texturedQuad(w), GetParam(), kAttrColor | kAttrNormal);
}

TEST_P(GpuAttributes, VertexColouredTorusEqualsReference)
{
    expectPassEqualsReference(colouredTorus(), GetParam(), kAttrColor | kAttrNormal);
}

INSTANTIATE_TEST_SUITE_P(Paths, GpuAttributes,
                         ::testing::Values(Path::Raster, Path::Compute, Path::Hybrid, Path::Tiled, Path::Windows,
                                           Path::Staged),
                         [](const auto& info) { return std::string(name(info.param)); });

TEST(GpuAttributesPass, TouchOnlyAndManyMaterialVoxelsAreRecomputedByTheRule)
{
    // A fan of eight thin triangles of eight materials around one voxel's centre (more than the four a voxel's
    // sums hold), and a triangle whose edge runs along the voxel faces x = 6 (parts of zero area: touch-only
    // voxels on the far side). Both kinds are flagged by the pass and finished by the CPU rule.
    Case c{{}, test::unitGrid(12)};
    const float cx = 3.5f, cy = 3.5f, z = 3.5f;
    for (int k = 0; k < 8; ++k)
    {
        const float a0 = float(k) * 0.785398f, a1 = a0 + 0.785398f;
        const auto base = uint32_t(c.mesh.positions.size());
        c.mesh.positions.push_back({cx, cy, z});
        c.mesh.positions.push_back({cx + 2.7f * std::cos(a0), cy + 2.7f * std::sin(a0), z + 0.1f * float(k)});
        c.mesh.positions.push_back({cx + 2.7f * std::cos(a1), cy + 2.7f * std::sin(a1), z + 0.1f * float(k)});
        c.mesh.triangles.push_back({base, base + 1, base + 2});
        Material m;
        m.baseColor = {float(k) / 8, 1.0f - float(k) / 8, 0.5f, 1.0f};
        c.mesh.materials.push_back(m);
        c.mesh.triangleMaterial.push_back(k);
    }
    const auto base = uint32_t(c.mesh.positions.size());
    c.mesh.positions.insert(c.mesh.positions.end(), {{6.0f, 7.5f, 8.5f}, {6.0f, 10.5f, 8.5f}, {2.5f, 9.0f, 8.5f}});
    c.mesh.triangles.push_back({base, base + 1, base + 2});
    c.mesh.triangleMaterial.push_back(2);
    uint64_t recomputed = 0;
    expectPassEqualsReference(c, Path::Hybrid, kAttrColor | kAttrNormal | kAttrMaterial, &recomputed);
    EXPECT_GT(recomputed, 0u);
}

TEST(GpuAttributesPass, GroupsCutEachBoxIntoPiecesInOrder)
{
    // Three records projected along z (boxes in x and y) on a tile of 64^3 at (64, 0, 0): a 10 x 10 box (one piece
    // of 100 pixels), a 30 x 10 box (three), and a box reaching past the tile's end (only its part inside counts).
    std::vector<TriSetup> tris(4);
    const auto box = [&](int r, Vec3i lo, Vec3i hi) {
        tris[size_t(r)].lo = {lo[0], lo[1], lo[2], 2};
        tris[size_t(r)].hi = {hi[0], hi[1], hi[2], 0};
    };
    box(0, {64, 0, 0}, {73, 9, 3});
    box(1, {70, 20, 5}, {99, 29, 5});
    box(2, {120, 60, 0}, {140, 70, 9}); // x 120..127, y 60..63 inside: 32 pixels
    box(3, {0, 0, 0}, {9, 9, 0});       // not in the lists
    TilePlan plan;
    plan.tile = Tile{{64, 0, 0}, {64, 64, 64}};
    plan.dispatches = {{0, 2, 0}};
    plan.draws = {{2, 1, 0}};
    const std::vector<uint32_t> list = {1, 0, 2};
    const gpu::AttrGroups g = gpu::attributeGroups(plan, list, tris, 100);
    EXPECT_EQ(g.runStart, (std::vector<uint32_t>{0, 4, 5}));
    EXPECT_EQ(g.words, (std::vector<uint32_t>{0, 0, 0, 100, 0, 200, 1, 0, 2, 0}));
}

TEST(GpuAttributesPass, LargeTrianglesKeepEveryPart)
{
    // A vertex-coloured box whose twelve triangles each cover ~7000 voxels of one tile: when one workgroup walked a
    // triangle's whole box, llvmpipe's loop limit (65535 iterations of a loop in one invocation) cut the clip short
    // on the last pixels of each box in tiles of 120 or more, so their voxels lost those parts (0 area: recomputed;
    // or a colour off by up to 50 steps). The boxes now come in pieces of a few pixels an invocation (attributeGroups)
    // on tiles of 128. Every voxel has a part of area, so the pass finishes all of them itself.
    Case c{test::boxMesh({0.5f, 0.5f, 0.5f}, {119.5f, 119.5f, 119.5f}), test::unitGrid(120)};
    for (const auto& tri : c.mesh.triangles)
        for (uint32_t v : tri)
        {
            const auto& p = c.mesh.positions[v];
            c.mesh.cornerColor.push_back({p[0] / 120, p[1] / 120, p[2] / 120, 1.0f});
        }
    uint64_t recomputed = 1;
    expectPassEqualsReference(c, Path::Raster, kAttrColor | kAttrNormal, &recomputed);
    EXPECT_EQ(recomputed, 0u);
}

TEST(GpuAttributesPass, AutoLeavesACpuDeviceToTheRule)
{
    const Case c = sixColourBox();
    const SetupResult setup = setupTriangles(c.mesh, c.grid, Surface::Conservative);
    gpu::GpuOptions o;
    o.mode = Mode::Edge;
    o.attributes = {&c.mesh, &setup.source, kAttrColor};
    const gpu::GpuResult r = gpu::voxelize(setup.tris, c.grid, o);
    const bool cpuDevice = r.deviceDriver.find("llvmpipe") != std::string::npos;
    EXPECT_EQ(r.attributes.empty(), cpuDevice);
    EXPECT_TRUE(r.attributeObstacle.empty());
    o.attributeDevice = AttributeDevice::Cpu;
    EXPECT_TRUE(gpu::voxelize(setup.tris, c.grid, o).attributes.empty());
}

} // namespace
