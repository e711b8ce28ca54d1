// The --sdf .vdb as OpenVDB itself reads it: a level set named "surface" with the band's values and a signed
// background, what Blender's Volume to Mesh and Houdini's readers look at.
#include "core/distance.h"
#include "io/voxel_io.h"
#include "io/voxel_io_internal.h"
#include "test_support.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>

using namespace vox;

TEST(VdbLevelSet, OpenVdbReadsTheLevelSet)
{
    openvdb::initialize();
    const auto dir = test::scratchDir();
    Mesh m = test::sphereMesh({0.1f, -0.2f, 0.05f}, 2.0f, 12);
    sanitize(m);
    GridSpec g;
    g.origin = {-3, -3, -3};
    g.voxelSize = 0.125;
    g.dims = {48, 48, 48};
    const DistanceField f = signedDistance(m, g, 2);
    Metadata meta;
    meta.set("voxelize:test", "1");
    const std::string path = (dir / "s.vdb").string();
    io::writeDistance(path, Format::Vdb, f, meta);

    openvdb::io::File file(path);
    file.open();
    const auto grids = file.getGrids();
    ASSERT_EQ(grids->size(), 1u);
    const auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>((*grids)[0]);
    ASSERT_TRUE(grid);
    EXPECT_EQ(grid->getName(), "surface");
    EXPECT_EQ(grid->getGridClass(), openvdb::GRID_LEVEL_SET);
    EXPECT_FLOAT_EQ(grid->background(), 0.25f);
    EXPECT_EQ(grid->activeVoxelCount(), f.activeCount());
    EXPECT_DOUBLE_EQ(grid->voxelSize()[0], 0.125);
    const auto acc = grid->getConstAccessor();
    // Every voxel: the field's value (the band's distance, the signed background elsewhere, the tiles included).
    for (int x = 0; x < 48; ++x)
        for (int y = 0; y < 48; ++y)
            for (int z = 0; z < 48; ++z)
                ASSERT_EQ(acc.getValue(openvdb::Coord(x, y, z)), f.at(x, y, z)) << x << " " << y << " " << z;
    // The centre is inside, far from the band: -background from the flood-filled tiles.
    EXPECT_FLOAT_EQ(acc.getValue(openvdb::Coord(24, 22, 24)), -0.25f);
    EXPECT_FALSE(acc.isValueOn(openvdb::Coord(24, 22, 24)));
    // World position of a voxel centre: o + (i + 1/2) s, as every output of voxelize.
    EXPECT_DOUBLE_EQ(grid->indexToWorld(openvdb::Vec3d(0, 0, 0))[0], -3 + 0.0625);
}

namespace
{

// The fast writer's file (the default build's) against the portable one's (levelSetOf's tree through io::Archive),
// byte for byte, UUID included; returns the file.
std::string expectSameLevelSetBytes(const DistanceField& f, const std::string& name)
{
    const auto dir = test::scratchDir();
    Metadata meta;
    meta.set("voxelize:test", name);
    const std::string fast = (dir / (name + "-fast.vdb")).string();
    const std::string portable = (dir / (name + "-portable.vdb")).string();
    io::writeDistance(fast, Format::Vdb, f, meta);
    io::detail::writeVdbLevelSetPortable(portable, f, meta);
    const std::string a = test::readBytes(fast);
    const std::string b = test::readBytes(portable);
    EXPECT_EQ(a.size(), b.size()) << name;
    EXPECT_TRUE(a == b) << name << ": first difference at byte "
                        << std::mismatch(a.begin(), a.end(), b.begin(), b.end()).first - a.begin();
    return portable;
}

openvdb::FloatGrid::Ptr readLevelSet(const std::string& path)
{
    openvdb::io::File file(path);
    file.open();
    const auto grids = file.getGrids();
    EXPECT_EQ(grids->size(), 1u);
    return openvdb::gridPtrCast<openvdb::FloatGrid>((*grids)[0]);
}

GridSpec cubeGrid(double lo, double voxelSize, int n)
{
    GridSpec g;
    g.origin = {lo, lo, lo};
    g.voxelSize = voxelSize;
    g.dims = {n, n, n};
    return g;
}

#define SKIP_UNLESS_FAST_WRITER()                                                                                    \
    if (!io::detail::vdbFastWriterEnabled())                                                                           \
    GTEST_SKIP() << "built with VOXELIZE_VDB_FAST_WRITER=OFF: the level set is written by the portable writer only"

} // namespace

TEST(VdbLevelSet, FastWriterGivesTheTreesBytes)
{
    SKIP_UNLESS_FAST_WRITER();
    openvdb::initialize();
    Mesh sphere = test::sphereMesh({0.1f, -0.2f, 0.05f}, 2.0f, 12);
    sanitize(sphere);
    const GridSpec g = cubeGrid(-3, 0.125, 48);
    for (const double hw : {1.0, 2.0, 5.0})
        expectSameLevelSetBytes(signedDistance(sphere, g, hw), "sphere-" + std::to_string(int(hw)));
    // A box filling the grid: its faces on the grid's faces, the band cut by them.
    Mesh box = test::boxMesh({-2, -2, -2}, {2, 2, 2});
    sanitize(box);
    expectSameLevelSetBytes(signedDistance(box, cubeGrid(-2, 0.125, 32), 3), "box-at-faces");
    // No voxel within the band: no leaves, no nodes (the flood fill leaves the background alone).
    Mesh far = test::sphereMesh({40, 40, 40}, 1.0f, 6);
    sanitize(far);
    const DistanceField empty = signedDistance(far, g, 2);
    ASSERT_TRUE(empty.bricks.empty());
    expectSameLevelSetBytes(empty, "empty");
}

TEST(VdbLevelSet, FastWriterGivesTheTreesBytesForAnOpenMesh)
{
    // A box without its top face: the flood fill signs the tiles from the leaves' boundary values, which along the
    // opening need not agree with the inside rule the leaves hold.
    SKIP_UNLESS_FAST_WRITER();
    openvdb::initialize();
    const Vec3f lo{-1.5f, -1.3f, -1.1f}, hi{1.4f, 1.2f, 1.3f};
    Mesh open = test::boxMesh(lo, hi);
    // Drop the two triangles whose corners all lie on z = hi.
    std::erase_if(open.triangles, [&](const std::array<uint32_t, 3>& t) {
        return std::all_of(t.begin(), t.end(), [&](uint32_t v) { return open.positions[v][2] == hi[2]; });
    });
    ASSERT_EQ(open.triangles.size(), 10u);
    sanitize(open);
    const GridSpec g = cubeGrid(-2.5, 0.0625, 80);
    const DistanceField f = signedDistance(open, g, 3);
    const auto grid = readLevelSet(expectSameLevelSetBytes(f, "open-box"));
    ASSERT_TRUE(grid);
    uint64_t differ = 0;
    const auto acc = grid->getConstAccessor();
    for (int x = 0; x < 80; ++x)
        for (int y = 0; y < 80; ++y)
            for (int z = 0; z < 80; ++z)
                differ += acc.getValue(openvdb::Coord(x, y, z)) != f.at(x, y, z);
    // The case this is for: some voxels outside the band where the tree's tiles and the inside rule disagree.
    EXPECT_GT(differ, 0u);
}

TEST(VdbLevelSet, FastWriterGivesTheTreesBytesAcrossRootChildren)
{
    SKIP_UNLESS_FAST_WRITER();
    openvdb::initialize();
    // Two small spheres ~8200 voxels apart along z: leaves in root children 0 and 2, none in 1.
    Mesh spheres = test::sphereMesh({0, 0, 0}, 0.5f, 6);
    spheres.append(test::sphereMesh({0, 0, 1026}, 0.5f, 6));
    sanitize(spheres);
    GridSpec g = cubeGrid(-1, 0.125, 16);
    g.dims[2] = 8240;
    const DistanceField f = signedDistance(spheres, g, 2);
    ASSERT_FALSE(f.bricks.empty());
    ASSERT_LT(f.bricks.front().coord[2] * 8, 4096);
    ASSERT_GE(f.bricks.back().coord[2] * 8, 8192);
    expectSameLevelSetBytes(f, "two-spheres");
}

TEST(VdbLevelSet, FastWriterGivesTheTreesRootTiles)
{
    // signedFloodFill's root tiles: between two root children of one z column whose facing values (the first one's
    // last, the second one's first) are both inside. Built by hand: leaves whose first voxel is inside, in root
    // children (0, 0, 0) and (0, 0, 3) (tiles at z = 4096 and 8192), (4096, 0, 0) and (4096, 0, 1) (adjacent: none),
    // and (0, 4096, 0) and (0, 4096, 2) where the first one's last value is outside (none).
    SKIP_UNLESS_FAST_WRITER();
    openvdb::initialize();
    DistanceField f;
    f.grid.origin = {0, 0, 0};
    f.grid.voxelSize = 0.5;
    f.grid.dims = {4200, 4200, 12808};
    f.halfWidth = 2;
    f.background = 1.0f;
    // A brick of random values as its leaf holds them (inactive ones the signed background), stored compactly: the
    // active values onto f.values, the inactive ones' signs as the inside bits.
    const auto brick = [&](int x, int y, int z, bool firstInside, bool lastInside) {
        DistanceBrick b;
        b.coord = {x, y, z};
        b.offset = f.values.size();
        float value[kBrickVoxels];
        uint64_t h = uint64_t(x * 73856093 ^ y * 19349663 ^ z * 83492791);
        for (int i = 0; i < kBrickVoxels; ++i)
        {
            h = h * 6364136223846793005ull + 1442695040888963407ull;
            const bool on = (h >> 33) % 5 == 0;
            const float sign = (h >> 40) & 1 ? 1.0f : -1.0f;
            value[i] = on ? sign * float((h >> 45) % 1000) / 1000.0f : sign * f.background;
            if (on)
                b.active[i / 64] |= uint64_t(1) << (i % 64);
        }
        b.active[0] |= 1; // at least one active voxel
        value[0] = firstInside ? -0.25f : 0.25f;
        value[511] = lastInside ? -f.background : f.background;
        for (int i = 0; i < kBrickVoxels; ++i)
            if ((b.active[i / 64] >> (i % 64)) & 1u)
                f.values.push_back(value[i]);
            else if (value[i] < 0)
                b.inside[i / 64] |= uint64_t(1) << (i % 64);
        float expanded[kBrickVoxels];
        f.expand(b, expanded);
        EXPECT_TRUE(std::equal(value, value + kBrickVoxels, expanded));
        return b;
    };
    // Canonical (x, y, z) brick order; their values pooled in that order (the list's elements run left to right).
    f.bricks = {brick(0, 0, 3, true, true),       brick(0, 0, 1600, true, false),    brick(0, 512, 5, false, false),
                brick(0, 513, 1030, true, true),  brick(3, 0, 7, true, true),        brick(520, 0, 511, true, true),
                brick(520, 0, 512, true, true),   brick(520, 7, 600, false, true)};
    const std::string path = expectSameLevelSetBytes(f, "root-tiles");
    const auto grid = readLevelSet(path);
    ASSERT_TRUE(grid);
    int rootTiles = 0;
    for (auto it = grid->tree().root().cbeginValueAll(); it; ++it)
        rootTiles += 1;
    EXPECT_EQ(rootTiles, 2);
    const auto acc = grid->getConstAccessor();
    EXPECT_EQ(acc.getValue(openvdb::Coord(100, 100, 5000)), -1.0f);
    EXPECT_EQ(acc.getValue(openvdb::Coord(100, 100, 9000)), -1.0f);
    EXPECT_EQ(acc.getValue(openvdb::Coord(100, 4200, 5000)), 1.0f);
}
