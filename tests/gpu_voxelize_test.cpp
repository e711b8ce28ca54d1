// GPU modes on the default device (lavapipe in CI) against exactly known sets and the CPU reference,
// with the validation layer on: any validation error fails the test.
#include "core/error.h"
#include "core/reference.h"
#include "gpu/voxelizer.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <random>
#include <tuple>

using namespace vox;

namespace
{
struct Prepared
{
    GridSpec grid;
    std::vector<TriSetup> tris;
};

Prepared prepare(Mesh mesh, int resolution, Surface surface = Surface::Conservative, int pad = 1)
{
    sanitize(mesh);
    GridRequest req;
    req.resolution = resolution;
    req.pad = pad;
    Prepared p;
    p.grid = placeGrid(bounds(mesh), req);
    p.tris = setupTriangles(mesh, p.grid, surface).tris;
    return p;
}

// The mesh on a fixed grid with the origin at 0 and unit voxels, conservative surface.
Prepared onGrid(Mesh mesh, const Vec3i& dims)
{
    sanitize(mesh);
    Prepared p;
    p.grid.dims = dims;
    p.tris = setupTriangles(mesh, p.grid, Surface::Conservative).tris;
    return p;
}

// Which half of the hybrid pipeline runs the exact modes' triangles (GpuOptions::smallTriangleArea).
enum class Path
{
    Raster,  // every triangle rasterized
    Hybrid,  // the default split
    Compute, // the largest compute share allowed: every box of up to kMaxSmallArea pixels in the compute pass
};

int smallAreaFor(Path path)
{
    return path == Path::Raster ? 0 : (path == Path::Compute ? (1 << 30) : -1);
}

gpu::GpuResult runGpu(const Prepared& p, Mode mode, int maxTile = 0, Path path = Path::Hybrid)
{
    gpu::GpuOptions o;
    o.mode = mode;
    o.validation = true;
    o.maxTileDim = maxTile;
    o.smallTriangleArea = smallAreaFor(path);
    gpu::GpuResult r = gpu::voxelize(p.tris, p.grid, o);
    EXPECT_EQ(r.validationErrors, 0u);
    if (path == Path::Raster)
    {
        EXPECT_EQ(r.computeEntries, 0u);
    }
    if (path == Path::Compute)
    {
        EXPECT_EQ(r.smallTriangleArea, kMaxSmallArea); // requests beyond the maximum are clamped
        EXPECT_GT(r.computeEntries, 0u);
    }
    EXPECT_GT(r.computeEntries + r.rasterEntries, 0u);
    return r;
}

void expectEqualToReference(const Prepared& p, Mode mode, int maxTile = 0, Path path = Path::Hybrid)
{
    const VoxelSet ref = voxelizeReference(p.tris, p.grid);
    const gpu::GpuResult r = runGpu(p, mode, maxTile, path);
    const SetDiff d = diff(ref, r.set);
    EXPECT_EQ(d.onlyA, 0u) << "voxels the GPU (" << toString(mode) << ") missed";
    EXPECT_EQ(d.onlyB, 0u) << "voxels the GPU (" << toString(mode) << ") added";
    EXPECT_GT(d.both, 0u);
}

Mesh quad(float x0, float y0, float x1, float y1, float z)
{
    Mesh m;
    m.positions = {{x0, y0, z}, {x1, y0, z}, {x1, y1, z}, {x0, y1, z}};
    m.triangles = {{0, 1, 2}, {0, 2, 3}};
    return m;
}
} // namespace

TEST(GpuNone, AxisAlignedQuadOffGridIsExact)
{
    // Edges strictly between voxel centres and faces: plain rasterization hits every touched voxel.
    const Prepared p = onGrid(quad(0.25f, 0.25f, 5.75f, 3.75f, 2.5f), {8, 8, 8});
    const auto r = runGpu(p, Mode::None);
    EXPECT_EQ(r.set.count(), 6u * 4u);
    r.set.forEach([](int x, int y, int z) {
        EXPECT_LT(x, 6);
        EXPECT_LT(y, 4);
        EXPECT_EQ(z, 2);
    });
    const SetDiff d = diff(r.set, voxelizeReference(p.tris, p.grid));
    EXPECT_EQ(d.onlyA + d.onlyB, 0u); // here plain rasterization is exact
}

TEST(GpuNone, QuadOnGridPlaneMarksPositiveSide)
{
    const Prepared p = onGrid(quad(1.25f, 1.25f, 3.75f, 2.75f, 4.0f), {8, 8, 8});
    const auto r = runGpu(p, Mode::None);
    EXPECT_EQ(r.set.count(), 3u * 2u);
    r.set.forEach([](int, int, int z) { EXPECT_EQ(z, 4); });
    const SetDiff d = diff(r.set, voxelizeReference(p.tris, p.grid));
    EXPECT_EQ(d.onlyA + d.onlyB, 0u);
}

// The exact modes: edge everywhere, hw where the device has VK_EXT_conservative_rasterization; each through
// the rasterizer alone, the compute pass alone and the default hybrid split, all equal to the reference.
class GpuExact : public ::testing::TestWithParam<std::tuple<Mode, Path>>
{
protected:
    Mode mode() const { return std::get<0>(GetParam()); }
    Path path() const { return std::get<1>(GetParam()); }
    void expectExact(const Prepared& p, int maxTile = 0) { expectEqualToReference(p, mode(), maxTile, path()); }
    gpu::GpuResult run(const Prepared& p, int maxTile = 0) { return runGpu(p, mode(), maxTile, path()); }
    void SetUp() override
    {
        if (mode() == Mode::Hw)
        {
            bool have = false;
            for (const auto& d : gpu::Context::enumerate())
                have = have || d.conservativeRaster;
            if (!have)
                GTEST_SKIP() << "no device with VK_EXT_conservative_rasterization (lavapipe has none)";
        }
    }
};

TEST_P(GpuExact, BoxEqualsReference)
{
    expectExact(prepare(test::boxMesh({0.3f, 0.1f, 0.7f}, {9.1f, 5.3f, 7.7f}), 37));
}

TEST_P(GpuExact, GridAlignedBoxEqualsReference)
{
    const Prepared p = onGrid(test::boxMesh({0, 0, 0}, {4, 4, 4}), {5, 5, 5});
    const auto r = run(p);
    EXPECT_EQ(r.set.count(), 98u);
    expectExact(p);
}

TEST_P(GpuExact, SphereAndTorusEqualReference)
{
    expectExact(prepare(test::sphereMesh({1, 2, 3}, 5, 20), 48));
    expectExact(prepare(test::torusMesh({-3, 0, 1}, 4, 1.3f, 32), 61));
}

TEST_P(GpuExact, ThinSurfaceEqualsReference)
{
    expectExact(prepare(test::sphereMesh({0, 0, 0}, 3, 16), 40, Surface::Thin));
}

TEST_P(GpuExact, RandomSoupWithSliversEqualsReference)
{
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> pos(0.0f, 30.0f), off(-6.0f, 6.0f), tiny(-0.01f, 0.01f);
    Mesh m;
    for (int i = 0; i < 400; ++i)
    {
        const Vec3f a{pos(rng), pos(rng), pos(rng)};
        const Vec3f b{a[0] + off(rng), a[1] + off(rng), a[2] + off(rng)};
        Vec3f c{a[0] + off(rng), a[1] + off(rng), a[2] + off(rng)};
        if (i % 4 == 0) // needle: c almost on segment ab
            c = {0.5f * (a[0] + b[0]) + tiny(rng), 0.5f * (a[1] + b[1]) + tiny(rng), 0.5f * (a[2] + b[2])};
        const auto base = uint32_t(m.positions.size());
        m.positions.insert(m.positions.end(), {a, b, c});
        m.triangles.push_back({base, base + 1, base + 2});
    }
    expectExact(prepare(m, 64));
}

TEST_P(GpuExact, HugeAndTinyTrianglesFarFromOrigin)
{
    // A few triangles spanning the whole grid plus tiny ones inside single voxels, all offset far from
    // the world origin: the setup works in grid-local voxel units.
    Mesh m;
    const float o = 1.0e5f;
    m.positions = {{o, o, o}, {o + 100, o + 3, o + 50}, {o + 7, o + 100, o + 100}, {o + 100, o + 100, o},
                   {o + 50.1f, o + 50.2f, o + 50.3f}, {o + 50.2f, o + 50.25f, o + 50.31f}, {o + 50.15f, o + 50.4f, o + 50.33f}};
    m.triangles = {{0, 1, 2}, {0, 2, 3}, {1, 3, 2}, {4, 5, 6}};
    expectExact(prepare(m, 80));
}

TEST_P(GpuExact, TrianglesOnGridPlanes)
{
    // Axis-aligned and slanted triangles whose vertices and edges lie on voxel faces.
    Mesh m;
    m.positions = {{0, 0, 2}, {8, 0, 2}, {0, 8, 2}, {3, 0, 0}, {3, 8, 0}, {3, 0, 8}, {0, 0, 0}, {8, 8, 8}, {8, 0, 8}};
    m.triangles = {{0, 1, 2}, {3, 4, 5}, {6, 7, 8}};
    expectExact(onGrid(m, {10, 10, 10}));
}

TEST_P(GpuExact, TiledEqualsSinglePass)
{
    const Prepared p = prepare(test::torusMesh({0, 0, 0}, 4, 1.5f, 40), 70);
    const auto single = run(p);
    const auto tiled = run(p, 24);
    EXPECT_EQ(single.tiles, 1u);
    EXPECT_GT(tiled.tiles, 8u);
    const SetDiff d = diff(single.set, tiled.set);
    EXPECT_EQ(d.onlyA + d.onlyB, 0u);
}

TEST_P(GpuExact, FullTileReadbackEqualsCompacted)
{
    // Tiles with more bricks than the compaction may list come back whole; both paths give the same set.
    const Prepared p = prepare(test::sphereMesh({0, 0, 0}, 4, 30), 90);
    gpu::GpuOptions o;
    o.mode = mode();
    o.smallTriangleArea = smallAreaFor(path());
    o.validation = true;
    o.compaction = gpu::GpuOptions::Compaction::Off;
    const auto scanned = gpu::voxelize(p.tris, p.grid, o);
    o.compaction = gpu::GpuOptions::Compaction::On;
    const auto compacted = gpu::voxelize(p.tris, p.grid, o);
    EXPECT_EQ(diff(scanned.set, compacted.set).onlyA + diff(scanned.set, compacted.set).onlyB, 0u);
    o.initialReadbackBricks = 2; // the compacted readback grows
    const auto grown = gpu::voxelize(p.tris, p.grid, o);
    EXPECT_EQ(diff(compacted.set, grown.set).onlyA + diff(compacted.set, grown.set).onlyB, 0u);
    o.maxCompactBricks = 3;
    o.maxTileDim = 48;
    const auto whole = gpu::voxelize(p.tris, p.grid, o);
    EXPECT_EQ(whole.validationErrors, 0u);
    const SetDiff d = diff(compacted.set, whole.set);
    EXPECT_EQ(d.onlyA + d.onlyB, 0u);
    EXPECT_EQ(diff(compacted.set, voxelizeReference(p.tris, p.grid)).onlyA, 0u);
}

INSTANTIATE_TEST_SUITE_P(Modes, GpuExact,
                         ::testing::Combine(::testing::Values(Mode::Edge, Mode::Hw),
                                            ::testing::Values(Path::Raster, Path::Hybrid, Path::Compute)),
                         [](const auto& info) {
                             const Path p = std::get<1>(info.param);
                             return std::string(toString(std::get<0>(info.param))) + "_" +
                                    (p == Path::Raster ? "raster" : (p == Path::Hybrid ? "hybrid" : "compute"));
                         });

TEST(GpuHybrid, DefaultSplitsHugeAndSmallTriangles)
{
    // Two triangles spanning a 200^3 grid stay on the rasterizer, the small ones go to the compute pass.
    Mesh m = test::sphereMesh({20, 20, 20}, 3, 12);
    const auto base = uint32_t(m.positions.size());
    m.positions.insert(m.positions.end(), {{0, 0, 0}, {200, 10, 190}, {5, 200, 100}, {200, 200, 0}});
    m.triangles.push_back({base, base + 1, base + 2});
    m.triangles.push_back({base + 1, base + 3, base + 2});
    const Prepared p = prepare(m, 200);
    const auto r = runGpu(p, Mode::Edge);
    EXPECT_EQ(r.rasterEntries, 2u);
    EXPECT_EQ(r.computeEntries, p.tris.size() - 2);
    const SetDiff d = diff(r.set, voxelizeReference(p.tris, p.grid));
    EXPECT_EQ(d.onlyA + d.onlyB, 0u);
}

TEST(GpuHybrid, BoxesAtTheMaximumAreaAreExactInTheComputePass)
{
    // Triangles whose boxes cover up to kMaxSmallArea pixels, each walked by one invocation (llvmpipe ends an
    // invocation after 65535 loop iterations: the cap keeps a box well inside that).
    Mesh m;
    m.positions = {{0, 0, 0}, {31.9f, 3, 7}, {2, 31.9f, 20}, {0, 0, 31.9f}, {31.9f, 31.9f, 0}, {5, 31.9f, 31.9f}};
    m.triangles = {{0, 1, 2}, {3, 4, 5}};
    const Prepared p = onGrid(m, {32, 32, 32});
    const auto r = runGpu(p, Mode::Edge, 0, Path::Compute); // threshold kMaxSmallArea, validation on
    EXPECT_EQ(r.rasterEntries, 0u);
    EXPECT_EQ(r.computeEntries, 2u);
    const SetDiff d = diff(r.set, voxelizeReference(p.tris, p.grid));
    EXPECT_EQ(d.onlyA + d.onlyB, 0u);
    EXPECT_GT(d.both, 1000u);
}

TEST(GpuHybrid, MeshOverOneRecordBatchEqualsReference)
{
    // More triangles than one storage-buffer range of records holds on lavapipe (128 MiB / 256 B = 524288):
    // the records are bound a batch at a time, the last batch's range inside the buffer (validation on).
    Mesh m;
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> pos(0.0f, 20.0f), off(-0.2f, 0.2f);
    const int n = 530000;
    m.positions.reserve(size_t(n) * 3);
    for (int i = 0; i < n; ++i)
    {
        const Vec3f a{pos(rng), pos(rng), pos(rng)};
        const auto base = uint32_t(m.positions.size());
        m.positions.insert(m.positions.end(), {a, {a[0] + off(rng), a[1] + off(rng), a[2]}, {a[0], a[1] + off(rng), a[2] + off(rng)}});
        m.triangles.push_back({base, base + 1, base + 2});
    }
    const Prepared p = prepare(m, 40);
    ASSERT_GT(p.tris.size(), 524288u);
    for (const Path path : {Path::Raster, Path::Hybrid})
        expectEqualToReference(p, Mode::Edge, 0, path);
}

TEST(GpuHybrid, SamplingModesAlwaysRasterize)
{
    // none and msaa are defined by the rasterizer's coverage: a requested split does not apply to them.
    const Prepared p = prepare(test::sphereMesh({0, 0, 0}, 3, 12), 32);
    for (const Mode mode : {Mode::None, Mode::Msaa})
    {
        gpu::GpuOptions o;
        o.mode = mode;
        o.smallTriangleArea = 1 << 20;
        const auto r = gpu::voxelize(p.tris, p.grid, o);
        EXPECT_EQ(r.computeEntries, 0u) << toString(mode);
        EXPECT_EQ(r.rasterEntries, p.tris.size()) << toString(mode);
        EXPECT_EQ(r.smallTriangleArea, 0);
    }
}

TEST(GpuMsaa, MissesFewerThanNone)
{
    const Prepared p = prepare(test::sphereMesh({0, 0, 0}, 4, 24), 64);
    const VoxelSet ref = voxelizeReference(p.tris, p.grid);
    const auto none = runGpu(p, Mode::None);
    const auto msaa = runGpu(p, Mode::Msaa);
    EXPECT_GE(msaa.samples, 2u);
    const SetDiff dn = diff(ref, none.set), dm = diff(ref, msaa.set);
    EXPECT_EQ(dn.onlyB, 0u); // plain samples lie on the triangle: never outside the exact set
    EXPECT_EQ(dm.onlyB, 0u);
    EXPECT_LT(dm.onlyA, dn.onlyA);
    EXPECT_GT(dn.onlyA, 0u);
}

TEST(GpuModes, HwWithoutExtensionIsUnsupported)
{
    const Prepared p = prepare(test::boxMesh({0, 0, 0}, {1, 1, 1}), 8);
    gpu::GpuOptions o;
    o.mode = Mode::Hw;
    try
    {
        const auto r = gpu::voxelize(p.tris, p.grid, o);
        // A device with the extension (a real GPU): then hw must be exact too.
        EXPECT_EQ(diff(r.set, voxelizeReference(p.tris, p.grid)).onlyA, 0u);
    }
    catch (const Error& e)
    {
        EXPECT_EQ(e.code(), ExitCode::Unsupported);
        EXPECT_NE(std::string(e.what()).find("VK_EXT_conservative_rasterization"), std::string::npos);
    }
}

TEST(GpuModes, AutoResolvesToEdgeOrHw)
{
    const Prepared p = prepare(test::boxMesh({0, 0, 0}, {1, 1, 1}), 8);
    const auto r = runGpu(p, Mode::Auto);
    EXPECT_TRUE(r.mode == Mode::Edge || r.mode == Mode::Hw);
}
