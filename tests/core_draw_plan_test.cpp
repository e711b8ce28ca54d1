// The GPU pass's work list (core/draw_plan.h), planned without a device: every (tile, triangle) pair the
// binning finds appears exactly once, on the side of the split its box area selects, in runs of one batch.
#include "core/draw_plan.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <map>
#include <set>

using namespace vox;

namespace
{
struct Case
{
    GridSpec grid;
    std::vector<TriSetup> tris;
};

Case makeCase(const Mesh& source, int resolution)
{
    Mesh mesh = source;
    sanitize(mesh);
    GridRequest req;
    req.resolution = resolution;
    Case c;
    c.grid = placeGrid(bounds(mesh), req);
    c.tris = setupTriangles(mesh, c.grid, Surface::Conservative).tris;
    return c;
}

// (tile index, triangle) pairs of a plan's runs, checking each run's batch on the way.
std::multiset<std::pair<size_t, uint32_t>> entries(const DrawPlan& plan, uint64_t batchTris, bool compute)
{
    std::multiset<std::pair<size_t, uint32_t>> out;
    for (size_t i = 0; i < plan.tiles.size(); ++i)
        for (const DrawRun& run : compute ? plan.tiles[i].dispatches : plan.tiles[i].draws)
        {
            EXPECT_GT(run.count, 0u);
            for (uint32_t k = 0; k < run.count; ++k)
            {
                const uint32_t t = plan.list.at(run.listBase + k);
                EXPECT_EQ(t / batchTris, run.batch) << "a run crosses a record batch";
                out.insert({i, t});
            }
        }
    return out;
}
} // namespace

TEST(DrawPlan, EveryBinnedPairOnceOnTheSideItsAreaSelects)
{
    const Case c = makeCase(test::sphereMesh({0, 0, 0}, 1, 24), 96);
    const TileLattice lattice = planTiles(c.grid, {32, 32, 32});
    const auto bins = binTriangles(c.tris, lattice);
    for (const int threshold : {0, 16, kAutoSmallArea})
        for (const uint64_t batchTris : {uint64_t(7), uint64_t(1) << 20})
        {
            const DrawPlan plan = planDraws(c.tris, lattice, threshold, batchTris);
            ASSERT_EQ(plan.tiles.size(), bins.size());
            const auto small = entries(plan, batchTris, true);
            const auto large = entries(plan, batchTris, false);
            EXPECT_EQ(plan.computeEntries, small.size());
            EXPECT_EQ(plan.rasterEntries, large.size());
            uint64_t binned = 0;
            for (size_t i = 0; i < bins.size(); ++i)
            {
                EXPECT_EQ(plan.tiles[i].tile.origin, bins[i].tile.origin);
                for (const uint32_t t : bins[i].tris)
                {
                    const bool isSmall = clippedArea(c.tris[t], bins[i].tile) <= uint64_t(threshold);
                    EXPECT_EQ(small.count({i, t}), isSmall ? 1u : 0u);
                    EXPECT_EQ(large.count({i, t}), isSmall ? 0u : 1u);
                    ++binned;
                }
            }
            EXPECT_EQ(small.size() + large.size(), binned);
            EXPECT_EQ(plan.list.size(), binned);
            if (threshold == 0)
            {
                EXPECT_EQ(plan.computeEntries, 0u);
            }
        }
}

TEST(DrawPlan, ComputeRunsGroupedByAxisThenArea)
{
    const Case c = makeCase(test::torusMesh({0, 0, 0}, 1, 0.4f, 48), 64);
    const TileLattice lattice = planTiles(c.grid, {1024, 1024, 1024});
    const DrawPlan plan = planDraws(c.tris, lattice, kMaxSmallArea, uint64_t(1) << 20);
    ASSERT_EQ(plan.tiles.size(), 1u);
    ASSERT_GT(plan.computeEntries, 0u);
    const Tile& tile = plan.tiles[0].tile;
    for (const DrawRun& run : plan.tiles[0].dispatches)
        for (uint32_t k = 1; k < run.count; ++k)
        {
            const TriSetup& a = c.tris[plan.list[run.listBase + k - 1]];
            const TriSetup& b = c.tris[plan.list[run.listBase + k]];
            const auto key = [&](const TriSetup& t) { return std::pair(t.lo[3], clippedArea(t, tile)); };
            EXPECT_LE(key(a), key(b));
        }
}

TEST(DrawPlan, ThresholdClampedToTheMaximum)
{
    const Case c = makeCase(test::boxMesh({0, 0, 0}, {1, 1, 1}), 40); // faces of 40x40 = 1600 px > kMaxSmallArea
    const TileLattice lattice = planTiles(c.grid, {1024, 1024, 1024});
    const DrawPlan plan = planDraws(c.tris, lattice, 1 << 30, uint64_t(1) << 20);
    EXPECT_EQ(plan.computeEntries, 0u);
    EXPECT_EQ(plan.rasterEntries, c.tris.size());
}

TEST(DrawPlan, ClippedAreaCountsPixelsInsideTheTile)
{
    TriSetup t{};
    t.lo = {{4, 2, 0, 2}}; // dominant axis z: projection (x, y)
    t.hi = {{11, 5, 0, 0}};
    Tile tile;
    tile.origin = {8, 0, 0};
    tile.dims = {8, 8, 8};
    EXPECT_EQ(clippedArea(t, tile), uint64_t(4 * 4)); // x 8..11, y 2..5
    tile.origin = {16, 0, 0};
    EXPECT_EQ(clippedArea(t, tile), 0u);
}
