// The GPU distance pass (gpu/distance_pass.h, shaders/distance.comp, distance_pack.comp) against the CPU's band
// (core/distance.h), on the default device (lavapipe in CI), validation layer on: closed and open meshes, slivers,
// segments and points, grid-sized triangles, planes whose centres fall on the band's edge, half widths below a voxel
// and wide, several slabs, windows of a few bricks that split them, and a GPU's staging and read-back path.
#include "core/distance.h"
#include "gpu/context.h"
#include "gpu/distance_pass.h"
#include "test_support.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <cstring>

using namespace vox;

namespace
{
// signedDistance's BandDevice for the tests: always the pass, windows of at most `window` bricks.
class PassDevice final : public BandDevice
{
public:
    PassDevice(gpu::Context& ctx, size_t window, bool staged) : mCtx(ctx), mWindow(window), mStaged(staged) {}
    void run(const BandDeviceInput& in, const Done& done) override
    {
        gpu::DistancePass pass(mCtx, mWindow, mStaged);
        pass.run(in, done);
        windows = pass.timings().windows;
    }
    uint32_t windows = 0;

private:
    gpu::Context& mCtx;
    size_t mWindow;
    bool mStaged;
};

gpu::Context& context()
{
    static gpu::Context ctx(gpu::ContextOptions{"", true});
    return ctx;
}

// The pass's field and the CPU's: the same bricks, band and inside bits; the values the same bits where the device's
// double arithmetic is IEEE (lavapipe), within 1e-6 voxel elsewhere. Returns the windows the pass took.
uint32_t expectPassEqualsCpu(const Mesh& m, const GridSpec& g, double hw, size_t window = 0, bool staged = false)
{
    const DistanceField cpu = signedDistance(m, g, hw);
    PassDevice device(context(), window, staged);
    const DistanceField gpu = signedDistance(m, g, hw, &device);
    EXPECT_EQ(context().validationErrors(), 0u);
    EXPECT_GT(device.windows, 0u);
    EXPECT_GT(cpu.bricks.size(), 0u);
    EXPECT_EQ(gpu.inside.count(), cpu.inside.count());
    EXPECT_EQ(gpu.bricks.size(), cpu.bricks.size());
    EXPECT_EQ(gpu.activeCount(), cpu.activeCount());
    if (gpu.bricks.size() != cpu.bricks.size() || gpu.values.size() != cpu.values.size())
        return device.windows;
    for (size_t i = 0; i < cpu.bricks.size(); ++i)
    {
        const DistanceBrick &a = cpu.bricks[i], &b = gpu.bricks[i];
        EXPECT_EQ(a.coord, b.coord) << i;
        EXPECT_EQ(std::memcmp(a.active, b.active, sizeof a.active), 0) << i;
        EXPECT_EQ(std::memcmp(a.inside, b.inside, sizeof a.inside), 0) << i;
        EXPECT_EQ(a.offset, b.offset) << i;
    }
    const bool ieee = context().info().type == "cpu";
    size_t differ = 0;
    for (size_t i = 0; i < cpu.values.size(); ++i)
    {
        if (std::memcmp(&cpu.values[i], &gpu.values[i], sizeof(float)) != 0)
            ++differ;
        EXPECT_NEAR(cpu.values[i], gpu.values[i], 1e-6 * g.voxelSize) << i;
    }
    if (ieee)
    {
        EXPECT_EQ(differ, 0u) << "of " << cpu.values.size();
    }
    testing::Test::RecordProperty("values_differing_in_bits", int(differ));
    return device.windows;
}
} // namespace

TEST(GpuDistance, ClosedAndOpenMeshesEqualTheCpu)
{
    GridSpec g = test::unitGrid(40);
    g.dims[2] = 37; // a partial tile and partial bricks
    Mesh sphere = test::sphereMesh({20.3f, 19.6f, 18.1f}, 13.5f, 12);
    sanitize(sphere);
    expectPassEqualsCpu(sphere, g, 3);
    Mesh open = test::boxMesh({6.2f, 5.7f, 4.9f}, {30.4f, 29.1f, 31.3f});
    open.triangles.resize(10); // one face removed
    sanitize(open);
    expectPassEqualsCpu(open, g, 1.5);
}

TEST(GpuDistance, DegenerateTrianglesAndHalfWidthsEqualTheCpu)
{
    int run = 0;
    for (const double hw : {0.4, 2.5, 7.0})
    {
        GridSpec g;
        g.voxelSize = 0.5;
        g.origin = {-1.25, 0.5, 2};
        g.dims = {37, 21, 30};
        Mesh m = test::randomSoup(uint32_t(41 + run++), 40, 50);
        for (auto& p : m.positions)
            for (int a = 0; a < 3; ++a)
                p[a] = float(g.origin[a] + p[a] * g.voxelSize);
        SCOPED_TRACE(hw);
        expectPassEqualsCpu(m, g, hw);
    }
}

// Quads on planes of rational normals through voxel centres: some centres lie exactly a half width from the plane,
// where the frame's arithmetic lands just below hw^2 and the CPU's column bound drops them; the pass drops the same.
TEST(GpuDistance, CentresOnTheBandsEdgeAreTheCpus)
{
    const GridSpec g = test::unitGrid(32);
    const int planes[][2][3] = {{{4, -3, 0}, {0, 0, 1}}, {{12, -5, 0}, {0, 0, 1}}, {{3, -2, 0}, {6, 0, -2}},
                                {{4, -1, 0}, {8, 0, -1}}, {{1, -1, 0}, {7, 0, -4}}, {{-4, 0, 3}, {0, 1, 0}}};
    for (const auto& e : planes)
        for (const double off : {0.5, 0.0})
            for (const double hw : {1.0, 2.5, 3.0})
            {
                const double a[3] = {16 + off, 16, 16 + off};
                const auto at = [&](double s, double t)
                {
                    return Vec3f{float(a[0] + s * e[0][0] + t * e[1][0]), float(a[1] + s * e[0][1] + t * e[1][1]),
                                 float(a[2] + s * e[0][2] + t * e[1][2])};
                };
                Mesh m;
                m.positions = {at(-3, -3), at(3, -3), at(-3, 3), at(3, 3)};
                m.triangles = {{0, 1, 3}, {0, 3, 2}};
                SCOPED_TRACE(testing::Message() << e[0][0] << " " << e[0][1] << " " << e[0][2] << " off " << off
                                                << " hw " << hw);
                expectPassEqualsCpu(m, g, hw);
            }
}

TEST(GpuDistance, WindowsOfAFewBricksEqualOne)
{
    GridSpec g = test::unitGrid(48);
    Mesh m = test::sphereMesh({23.7f, 22.2f, 24.4f}, 17.0f, 10);
    sanitize(m);
    EXPECT_EQ(expectPassEqualsCpu(m, g, 2, 5), 8u); // a tile a window (each holds more than 5 bricks)
    EXPECT_EQ(expectPassEqualsCpu(m, g, 2), 1u);
}

// Several slabs (one thread: a slab is 16 tiles or more), each appended while the next is made, with windows that
// end inside slabs; and the staging and read-back path a GPU takes.
TEST(GpuDistance, SlabsWindowsAndStagingEqualTheCpu)
{
    GridSpec g = test::unitGrid(128);
    g.dims[2] = 64; // 4 x 4 x 2 tiles: two slabs of 16 at one thread
    Mesh m = test::randomSoup(7, 128, 400);
    tbb::task_arena one(1);
    one.execute(
        [&]
        {
            EXPECT_GT(expectPassEqualsCpu(m, g, 2.5, 40), 20u);
            EXPECT_EQ(expectPassEqualsCpu(m, g, 2.5, 0, true), 1u);
        });
}
