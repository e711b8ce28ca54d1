// The --sdf .vdb as OpenVDB itself reads it: a level set named "surface" with the band's values and a signed
// background, what Blender's Volume to Mesh and Houdini's readers look at.
#include "core/distance.h"
#include "io/voxel_io.h"
#include "test_support.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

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
