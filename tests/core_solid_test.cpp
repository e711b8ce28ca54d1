// The inside rule and the distance field of core/solid.h against independent oracles: the parity of a ray in a
// generic direction (Moller & Trumbore 1997) for watertight meshes, and brute-force point-triangle distances.
#include "core/distance.h"
#include "core/solid.h"

#include "test_support.h"

#include <bit>
#include <gtest/gtest.h>

#include <cmath>
#include <tuple>

namespace vox
{
namespace
{
using test::boxMesh;
using test::sphereMesh;
using test::torusMesh;

using test::unitGrid;

Mesh reversed(Mesh m)
{
    for (auto& t : m.triangles)
        std::swap(t[1], t[2]);
    return m;
}

Mesh sanitized(Mesh m)
{
    sanitize(m);
    return m;
}

// Crossings of the ray p + t d (t > 0) with the mesh, any facing: odd <=> inside by parity.
bool parityInside(const Mesh& m, const Vec3d& p)
{
    const Vec3d d{0.1234567, 0.5678901, 0.8135791}; // generic: hits no edge or vertex of these meshes
    int hits = 0;
    for (const auto& tri : m.triangles)
    {
        Vec3d v[3];
        for (int i = 0; i < 3; ++i)
            for (int a = 0; a < 3; ++a)
                v[i][a] = m.positions[tri[i]][a];
        const Vec3d e1{v[1][0] - v[0][0], v[1][1] - v[0][1], v[1][2] - v[0][2]};
        const Vec3d e2{v[2][0] - v[0][0], v[2][1] - v[0][1], v[2][2] - v[0][2]};
        const Vec3d h{d[1] * e2[2] - d[2] * e2[1], d[2] * e2[0] - d[0] * e2[2], d[0] * e2[1] - d[1] * e2[0]};
        const double det = e1[0] * h[0] + e1[1] * h[1] + e1[2] * h[2];
        if (det == 0)
            continue;
        const Vec3d s{p[0] - v[0][0], p[1] - v[0][1], p[2] - v[0][2]};
        const double u = (s[0] * h[0] + s[1] * h[1] + s[2] * h[2]) / det;
        const Vec3d q{s[1] * e1[2] - s[2] * e1[1], s[2] * e1[0] - s[0] * e1[2], s[0] * e1[1] - s[1] * e1[0]};
        const double w = (d[0] * q[0] + d[1] * q[1] + d[2] * q[2]) / det;
        const double t = (e2[0] * q[0] + e2[1] * q[1] + e2[2] * q[2]) / det;
        if (u >= 0 && w >= 0 && u + w <= 1 && t > 0)
            ++hits;
    }
    return hits % 2 == 1;
}

// Every voxel of the grid: the parity interior of `m` (unit grid: voxel centre = index + 1/2).
void expectParityInterior(const Mesh& m, const VoxelSet& set, uint64_t* inside = nullptr)
{
    const Vec3i& n = set.grid().dims;
    uint64_t wrong = 0, count = 0;
    for (int x = 0; x < n[0]; ++x)
        for (int y = 0; y < n[1]; ++y)
            for (int z = 0; z < n[2]; ++z)
            {
                const bool want = parityInside(m, {x + 0.5, y + 0.5, z + 0.5});
                count += want;
                if (want != set.contains(x, y, z) && wrong++ < 5)
                    ADD_FAILURE() << "voxel " << x << " " << y << " " << z << ": parity " << want;
            }
    EXPECT_EQ(wrong, 0u);
    EXPECT_GT(count, 0u);
    if (inside)
        *inside = count;
}

TEST(SolidFill, CubeSphereTorusAreTheParityInterior)
{
    const GridSpec g = unitGrid(32);
    for (const Mesh& m :
         {boxMesh({3.3f, 4.1f, 5.7f}, {20.7f, 27.2f, 18.9f}), sanitized(sphereMesh({16.1f, 15.9f, 16.05f}, 13.37f, 16)),
          sanitized(torusMesh({16.2f, 15.8f, 16.1f}, 9.3f, 4.1f, 32))})
        expectParityInterior(m, insideVoxels(m, g));
}

TEST(SolidFill, InvertedMeshFillsTheSame)
{
    const GridSpec g = unitGrid(32);
    const Mesh m = sanitized(sphereMesh({16.1f, 15.9f, 16.05f}, 13.37f, 16));
    const VoxelSet out = insideVoxels(m, g), in = insideVoxels(reversed(m), g);
    EXPECT_EQ(voxelHash(out), voxelHash(in));
    EXPECT_GT(out.count(), 0u);
}

TEST(SolidFill, NestedSpheresOfOppositeOrientationGiveTheParityShell)
{
    Mesh m = sanitized(sphereMesh({16.1f, 15.9f, 16.05f}, 13.37f, 16));
    m.append(reversed(sanitized(sphereMesh({16.1f, 15.9f, 16.05f}, 6.71f, 12))));
    expectParityInterior(m, insideVoxels(m, unitGrid(32)));
    // Both inverted: the same shell.
    expectParityInterior(m, insideVoxels(reversed(m), unitGrid(32)));
}

TEST(SolidFill, NestedAndOverlappingShellsOfOneOrientationFillTheirUnion)
{
    const GridSpec g = unitGrid(32);
    const Mesh outer = sanitized(sphereMesh({16.1f, 15.9f, 16.05f}, 13.37f, 16));
    Mesh nested = outer;
    nested.append(sanitized(sphereMesh({16.1f, 15.9f, 16.05f}, 6.71f, 12)));
    EXPECT_EQ(voxelHash(insideVoxels(nested, g)), voxelHash(insideVoxels(outer, g)));

    const Mesh a = boxMesh({3.3f, 4.1f, 5.7f}, {20.7f, 17.2f, 18.9f});
    const Mesh b = boxMesh({10.6f, 9.4f, 2.2f}, {28.1f, 25.3f, 24.6f});
    Mesh both = a;
    both.append(b);
    const VoxelSet sa = insideVoxels(a, g), sb = insideVoxels(b, g), sab = insideVoxels(both, g);
    for (int x = 0; x < 32; ++x)
        for (int y = 0; y < 32; ++y)
            for (int z = 0; z < 32; ++z)
                ASSERT_EQ(sab.contains(x, y, z), sa.contains(x, y, z) || sb.contains(x, y, z))
                    << x << " " << y << " " << z;
}

TEST(SolidFill, ACentreOnAFaceFollowsTheHalfOpenConvention)
{
    // Faces on the voxel-centre planes 2.5 and 10.5: the solid is the centres c with 2.5 <= c < 10.5 on each axis.
    const GridSpec g = unitGrid(16);
    for (const Mesh& m : {boxMesh({2.5f, 2.5f, 2.5f}, {10.5f, 10.5f, 10.5f}),
                          reversed(boxMesh({2.5f, 2.5f, 2.5f}, {10.5f, 10.5f, 10.5f}))})
    {
        const VoxelSet s = insideVoxels(m, g);
        EXPECT_EQ(s.count(), 8u * 8u * 8u);
        for (int x = 0; x < 16; ++x)
            for (int y = 0; y < 16; ++y)
                for (int z = 0; z < 16; ++z)
                {
                    const auto in = [](int i) { return i >= 2 && i < 10; };
                    ASSERT_EQ(s.contains(x, y, z), in(x) && in(y) && in(z)) << x << " " << y << " " << z;
                }
    }
}

// The two triangles of boxMesh's face at +z (its normal), found by their vertices.
Mesh withoutTopFace(const Mesh& box, float top)
{
    Mesh m = box;
    m.triangles.clear();
    for (const auto& t : box.triangles)
        if (!(box.positions[t[0]][2] == top && box.positions[t[1]][2] == top && box.positions[t[2]][2] == top))
            m.triangles.push_back(t);
    EXPECT_EQ(m.triangles.size(), box.triangles.size() - 2);
    return m;
}

TEST(SolidFill, AnOpenBoxFillsAsTheClosedBox)
{
    // The rays through the missing face see nothing; the other five still vote inside, and outside no centre gets
    // more than one vote (README: an open box with one face removed keeps its interior, nothing leaks).
    const GridSpec g = unitGrid(32);
    const Mesh closed = boxMesh({3.3f, 4.1f, 5.7f}, {20.7f, 27.2f, 18.9f});
    const Mesh open = withoutTopFace(closed, 18.9f);
    EXPECT_EQ(voxelHash(insideVoxels(open, g)), voxelHash(insideVoxels(closed, g)));
    EXPECT_EQ(voxelHash(insideVoxels(reversed(open), g)), voxelHash(insideVoxels(closed, g)));
}

TEST(SolidFill, AHoleOfAFewVoxelsNeitherEmptiesNorFloods)
{
    // A sphere without its north cap (the fan of the first ring: a hole ~4.7 voxels across). Nothing outside the
    // closed sphere fills; everything of it below the hole's rim stays; only centres in the missing cap's cone can
    // go (every horizontal ray of theirs leaves through the hole).
    const GridSpec g = unitGrid(32);
    const Vec3f c{16.1f, 15.9f, 16.05f};
    const float r = 12.37f;
    const int rings = 16;
    const Mesh closed = sanitized(sphereMesh(c, r, rings));
    Mesh holed = sphereMesh(c, r, rings);
    holed.triangles.erase(holed.triangles.begin(), holed.triangles.begin() + 2 * (2 * rings)); // ring 0
    holed = sanitized(holed);
    const double rim = c[2] + r * std::cos(M_PI / rings);
    const VoxelSet want = insideVoxels(closed, g), got = insideVoxels(holed, g);
    uint64_t lost = 0;
    for (int x = 0; x < 32; ++x)
        for (int y = 0; y < 32; ++y)
            for (int z = 0; z < 32; ++z)
            {
                if (got.contains(x, y, z))
                    ASSERT_TRUE(want.contains(x, y, z)) << "flooded " << x << " " << y << " " << z;
                else if (want.contains(x, y, z))
                {
                    ASSERT_GT(z + 0.5, rim) << "emptied " << x << " " << y << " " << z;
                    ++lost;
                }
            }
    EXPECT_LT(lost, 10u);
    EXPECT_GT(got.count(), 6000u);
}

TEST(SolidFill, TiledColumnsEqualTheBruteForceVote)
{
    // A grid of more than one 64^3 tile on x, a closed torus and an open box: every voxel's vote by brute force.
    GridSpec g = unitGrid(20);
    g.dims = {70, 20, 20};
    g.origin = {-0.25, 0.125, -0.375};
    Mesh m = sanitized(torusMesh({55.2f, 9.8f, 10.1f}, 6.3f, 2.9f, 16));
    m.append(withoutTopFace(boxMesh({3.3f, 4.1f, 5.7f}, {60.7f, 14.2f, 12.9f}), 12.9f));
    const VoxelSet s = insideVoxels(m, g);
    for (int x = 0; x < g.dims[0]; ++x)
        for (int y = 0; y < g.dims[1]; ++y)
            for (int z = 0; z < g.dims[2]; ++z)
            {
                const int v = insideVote(m, g, {x, y, z});
                ASSERT_EQ(s.contains(x, y, z), v >= 3 || v <= -3) << x << " " << y << " " << z << " vote " << v;
            }
}

TEST(SolidFill, HugeTrianglesAndManyStackedSheetsEqualTheBruteForceVote)
{
    // Triangles wider than 2048 voxels take the 128-bit edge functions, the rest 64 bits; 40 stacked sheets (80
    // crossings a column, more than the row sort's insertion sort takes) and a box through them.
    GridSpec g = unitGrid(24);
    g.dims = {24, 20, 22};
    Mesh m = sanitized(boxMesh({-3000.5f, 3.25f, 4.75f}, {3100.25f, 15.5f, 17.125f}));
    for (int i = 0; i < 40; ++i)
    {
        const float z = 1.0f + 0.5f * float(i);
        m.append(boxMesh({2.3f, 2.1f, z}, {21.7f, 17.9f, z + 0.125f}));
    }
    const VoxelSet s = insideVoxels(m, g);
    uint64_t inside = 0;
    for (int x = 0; x < g.dims[0]; ++x)
        for (int y = 0; y < g.dims[1]; ++y)
            for (int z = 0; z < g.dims[2]; ++z)
            {
                const int v = insideVote(m, g, {x, y, z});
                inside += s.contains(x, y, z);
                ASSERT_EQ(s.contains(x, y, z), v >= 3 || v <= -3) << x << " " << y << " " << z << " vote " << v;
            }
    EXPECT_GT(inside, 1000u);
}

TEST(SolidFill, WholeAndEmptyTilesEqualTheVoxelRule)
{
    // Several 64^3 tiles on every axis, the last ones cut by the grid: tiles deep inside the box (whole, from their
    // columns' votes alone), tiles beside it with votes but outside (empty), tiles the surfaces pass through (voxel by
    // voxel), and a sphere overlapping the box's corner and the outside. The box's interior is known exactly, the
    // rest is checked against the brute-force vote; the bricks come out canonical (sorted, none empty).
    GridSpec g = unitGrid(20);
    g.dims = {200, 140, 133};
    const Vec3f lo{3.3f, 4.1f, 5.7f}, hi{176.7f, 135.2f, 120.9f};
    Mesh m = boxMesh(lo, hi);
    m.append(sanitized(sphereMesh({170.2f, 20.3f, 118.1f}, 17.9f, 12)));
    const VoxelSet s = insideVoxels(m, g);
    const auto& bricks = s.bricks();
    for (size_t i = 0; i < bricks.size(); ++i)
    {
        ASSERT_FALSE(bricks[i].empty());
        if (i > 0)
        {
            ASSERT_LT(std::tie(bricks[i - 1].coord[0], bricks[i - 1].coord[1], bricks[i - 1].coord[2]),
                      std::tie(bricks[i].coord[0], bricks[i].coord[1], bricks[i].coord[2]));
        }
    }
    const auto inBox = [&](int x, int y, int z) {
        const int v[3] = {x, y, z};
        for (int a = 0; a < 3; ++a)
            if (!(v[a] + 0.5 > lo[a] && v[a] + 0.5 < hi[a]))
                return false;
        return true;
    };
    const auto nearSphere = [](int x, int y, int z) {
        const double dx = x + 0.5 - 170.2, dy = y + 0.5 - 20.3, dz = z + 0.5 - 118.1;
        return dx * dx + dy * dy + dz * dz < 19.0 * 19.0;
    };
    uint64_t checked = 0;
    for (int x = 0; x < g.dims[0]; ++x)
        for (int y = 0; y < g.dims[1]; ++y)
            for (int z = 0; z < g.dims[2]; ++z)
            {
                if (!nearSphere(x, y, z))
                {
                    ASSERT_EQ(s.contains(x, y, z), inBox(x, y, z)) << x << " " << y << " " << z;
                    continue;
                }
                if ((x + y + z) % 3 != 0)
                    continue;
                const int v = insideVote(m, g, {x, y, z});
                ASSERT_EQ(s.contains(x, y, z), v >= 3 || v <= -3) << x << " " << y << " " << z << " vote " << v;
                ++checked;
            }
    EXPECT_GT(checked, 5000u);
}

TEST(SolidFill, FillIsTheSurfaceAndTheInside)
{
    const GridSpec g = unitGrid(16);
    const Mesh m = boxMesh({2.2f, 3.3f, 4.4f}, {12.6f, 11.1f, 10.9f});
    const VoxelSet surface = VoxelSet::fromVoxels(g, {{0, 0, 0}, {5, 5, 5}, {15, 15, 15}});
    const VoxelSet inside = insideVoxels(m, g), fill = fillSolid(m, surface);
    EXPECT_EQ(fill.count(), inside.count() + 2); // (5,5,5) is inside already
    EXPECT_TRUE(fill.contains(0, 0, 0) && fill.contains(15, 15, 15) && fill.contains(5, 5, 5));
    EXPECT_EQ(voxelHash(fillSolid(inside, surface)), voxelHash(fill)); // the bake's way: inside first, then the union
}

// The in-place union over many parts (brick x slabs): every voxel of either set and no other, in canonical order,
// with surface bricks before, inside, between and after the inside set's (the merge runs back to front).
TEST(SolidFill, UnionInPlaceIsTheVoxelUnion)
{
    const GridSpec g = unitGrid(200);
    const Mesh m = boxMesh({20.5f, 30.5f, 40.5f}, {150.2f, 120.7f, 170.1f});
    const VoxelSet inside = insideVoxels(m, g);
    std::vector<Vec3i> points;
    uint32_t state = 12345;
    const auto next = [&] { return int((state = state * 1664525u + 1013904223u) >> 8) % 200; };
    for (int i = 0; i < 20000; ++i)
        points.push_back({next(), next(), next()});
    for (int x = 0; x < 200; x += 3) // a sheet through the box's faces and beyond it
        for (int y = 0; y < 200; y += 7)
            points.push_back({x, y, 40});
    const VoxelSet surface = VoxelSet::fromVoxels(g, points);
    uint64_t added = 0;
    for (const Brick& b : surface.bricks())
        for (int w = 0; w < 8; ++w)
            for (uint64_t bits = b.bits[w]; bits; bits &= bits - 1)
            {
                const int bit = w * 64 + std::countr_zero(bits);
                const int x = b.coord[0] * 8 + w, y = b.coord[1] * 8 + (bit & 63) / 8, z = b.coord[2] * 8 + bit % 8;
                ASSERT_TRUE(surface.contains(x, y, z));
                added += !inside.contains(x, y, z);
            }
    const VoxelSet fill = fillSolid(inside, surface);
    EXPECT_EQ(fill.count(), inside.count() + added);
    for (size_t i = 1; i < fill.bricks().size(); ++i)
        ASSERT_LT(fill.bricks()[i - 1].coord, fill.bricks()[i].coord);
    for (const Vec3i& p : points)
        ASSERT_TRUE(fill.contains(p[0], p[1], p[2]));
    for (int i = 0; i < 20000; ++i)
    {
        const int x = next(), y = next(), z = next();
        ASSERT_EQ(fill.contains(x, y, z), inside.contains(x, y, z) || surface.contains(x, y, z))
            << x << " " << y << " " << z;
    }
}

TEST(PointTriangleDistance, VoronoiRegions)
{
    const Vec3d a{0, 0, 0}, b{4, 0, 0}, c{0, 4, 0};
    EXPECT_DOUBLE_EQ(pointTriangleDistance2({1, 1, 3}, a, b, c), 9);      // face
    EXPECT_DOUBLE_EQ(pointTriangleDistance2({-3, -4, 0}, a, b, c), 25);   // vertex a
    EXPECT_DOUBLE_EQ(pointTriangleDistance2({2, -2, 1}, a, b, c), 5);     // edge ab
    EXPECT_DOUBLE_EQ(pointTriangleDistance2({3, 3, 0}, a, b, c), 2);      // edge bc
    EXPECT_DOUBLE_EQ(pointTriangleDistance2({7, 0, 4}, a, b, c), 9 + 16); // vertex b
}

TEST(SignedDistance, BandEqualsBruteForceAndSignsEqualTheFill)
{
    GridSpec g = unitGrid(28);
    g.voxelSize = 0.25;
    g.origin = {-3.5, -3.5, -3.5};
    const double hw = 3;
    Mesh m = sanitized(sphereMesh({0.05f, -0.1f, 0.02f}, 2.4f, 10));
    m.append(withoutTopFace(boxMesh({-1.1f, -0.6f, -0.8f}, {2.9f, 0.9f, 0.3f}), 0.3f));
    const DistanceField f = signedDistance(m, g, hw);
    EXPECT_FLOAT_EQ(f.background, 0.75f);
    EXPECT_GT(f.inside.count(), 0u);
    uint64_t band = 0;
    test::expectDistanceBruteForce(m, g, hw, &band);
    EXPECT_GT(band, 1000u);
}

} // namespace
} // namespace vox
