// The distance field of core/distance.h against a brute force over every triangle (Ericson's closest point,
// pointTriangleDistance2) on random triangle soups with the degenerate cases the band pass treats apart (slivers,
// segments, points, triangles larger than the grid or outside it), and its signs against the fill's inside rule.
#include "core/distance.h"
#include "core/solid.h"

#include "test_support.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <random>

namespace vox
{
namespace
{
using test::randomSoup;
using test::sphereMesh;


TEST(SignedDistance, RandomSoupsWithDegenerateTrianglesEqualTheBruteForce)
{
    // Dims not a multiple of the tiles, a non-unit voxel and an offset origin; half widths below a voxel, fractional
    // and wide.
    int run = 0;
    for (const double hw : {0.4, 1.7, 3.0, 5.5})
    {
        GridSpec g;
        g.voxelSize = 0.5;
        g.origin = {-1.25, 0.5, 2};
        g.dims = {37, 21, 30};
        Mesh m = randomSoup(uint32_t(17 + run++), 40, 60);
        for (auto& p : m.positions)
            for (int a = 0; a < 3; ++a)
                p[a] = float(g.origin[a] + p[a] * g.voxelSize);
        test::expectDistanceBruteForce(m, g, hw);
    }
}

TEST(SignedDistance, AClosedMeshIsSignedByTheFill)
{
    GridSpec g = test::unitGrid(40);
    Mesh m = sphereMesh({20.3f, 19.6f, 20.1f}, 13.5f, 14);
    sanitize(m);
    test::expectDistanceBruteForce(m, g, 3);
}

// The same bytes with one thread as with several, and with the inside rule before the band or beside it: each voxel's
// minimum is over a fixed set of triangles, and the bricks are sorted by coordinate.
TEST(SignedDistance, BytesDoNotDependOnTheThreadCount)
{
    GridSpec g = test::unitGrid(64);
    Mesh m = sphereMesh({31.7f, 32.2f, 30.9f}, 24.0f, 24);
    m.append(randomSoup(5, 64, 200));
    m.append(test::boxMesh({40.5f, 40.5f, 40.5f}, {60.5f, 58.5f, 61.5f})); // centres on its faces: distance 0, +0
    const auto run = [&](int threads)
    {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
        return signedDistance(m, g, 3);
    };
    // An arena of 16 threads takes the path of many cores: the inside rule beside the band, the signs applied after.
    tbb::task_arena sixteen(16);
    const DistanceField one = run(1), four = run(4), beside = sixteen.execute([&] { return signedDistance(m, g, 3); });
    for (const DistanceField* other : {&four, &beside})
    {
        ASSERT_EQ(one.bricks.size(), other->bricks.size());
        ASSERT_GT(one.bricks.size(), 100u);
        for (size_t i = 0; i < one.bricks.size(); ++i)
        {
            const DistanceBrick &a = one.bricks[i], &b = other->bricks[i];
            ASSERT_EQ(a.coord, b.coord) << i;
            ASSERT_TRUE(std::equal(std::begin(a.active), std::end(a.active), std::begin(b.active))) << i;
            ASSERT_TRUE(std::equal(std::begin(a.inside), std::end(a.inside), std::begin(b.inside))) << i;
            ASSERT_EQ(a.offset, b.offset) << i;
        }
        ASSERT_EQ(one.values.size(), other->values.size());
        EXPECT_EQ(std::memcmp(one.values.data(), other->values.data(), one.values.size() * sizeof(float)), 0);
        EXPECT_EQ(one.inside.bricks().size(), other->inside.bricks().size());
    }
}

// The compact bricks: offsets run through the pool brick after brick, the inside bits are the inside rule's, and each
// brick's expanded leaf is the field's value at each of its voxels (in the band or not).
TEST(SignedDistance, BricksExpandToTheirLeaves)
{
    GridSpec g = test::unitGrid(48);
    g.dims[1] = 45; // partial bricks on the far y face
    Mesh m = sphereMesh({23.7f, 22.2f, 24.4f}, 15.0f, 20);
    sanitize(m);
    const DistanceField f = signedDistance(m, g, 2.5);
    ASSERT_GT(f.bricks.size(), 50u);
    uint64_t offset = 0;
    for (const DistanceBrick& b : f.bricks)
    {
        ASSERT_EQ(b.offset, offset);
        float leaf[kBrickVoxels];
        f.expand(b, leaf);
        for (int x = 0; x < kBrickDim; ++x)
            for (int y = 0; y < kBrickDim; ++y)
                for (int z = 0; z < kBrickDim; ++z)
                {
                    const int gx = b.coord[0] * kBrickDim + x, gy = b.coord[1] * kBrickDim + y,
                              gz = b.coord[2] * kBrickDim + z;
                    const uint32_t bit = brickBit(x, y, z);
                    ASSERT_EQ(bool((b.inside[bit >> 6] >> (bit & 63)) & 1u), f.inside.contains(gx, gy, gz));
                    ASSERT_EQ(std::bit_cast<uint32_t>(leaf[bit]), std::bit_cast<uint32_t>(f.value(b, bit)));
                    ASSERT_EQ(std::bit_cast<uint32_t>(leaf[bit]), std::bit_cast<uint32_t>(f.at(gx, gy, gz)));
                }
        for (uint64_t w : b.active)
            offset += uint64_t(std::popcount(w));
    }
    EXPECT_EQ(offset, f.values.size());
    EXPECT_EQ(f.activeCount(), f.values.size());
}

} // namespace
} // namespace vox
