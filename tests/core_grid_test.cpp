#include "core/budget.h"
#include "core/error.h"
#include "core/grid.h"
#include "core/mesh.h"
#include "core/printable.h"
#include "core/reference.h"
#include "core/tiling.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <optional>
#include <random>

using namespace vox;

namespace
{
Aabb box(double x0, double y0, double z0, double x1, double y1, double z1)
{
    return Aabb{{x0, y0, z0}, {x1, y1, z1}};
}

VoxelSet reference(Mesh mesh, const GridSpec& grid, Surface surface = Surface::Conservative)
{
    sanitize(mesh);
    return voxelizeReference(setupTriangles(mesh, grid, surface).tris, grid);
}

using test::unitGrid;
} // namespace

TEST(GridPlacement, ResolutionIsVoxelsAlongLongestAxis)
{
    GridRequest req;
    req.resolution = 64;
    const GridSpec g = placeGrid(box(-1, 0, 2, 3, 1, 3), req);
    EXPECT_EQ(g.dims[0], 64);
    EXPECT_EQ(g.dims[1], 16); // extent 1 of 4: floor(16 / (1 + 2^-20)) + 1
    EXPECT_EQ(g.dims[2], 16);
    EXPECT_DOUBLE_EQ(g.origin[0], -1);
    // The far face x = 3 falls inside voxel 63, not a voxel past the grid.
    EXPECT_LT(std::floor(g.toVoxel(3.0, 0)), 64);
}

TEST(GridPlacement, LongestAxisHasExactlyNVoxelsUpToTheLimit)
{
    for (int n : {1, 2, 3, 255, 256, 1000, 4096, 65535, 65536, 65537, 100000, 1 << 19, kMaxGridDim})
    {
        GridRequest req;
        req.resolution = n;
        const GridSpec g = placeGrid(box(0.1, -2, 5, 7.3, 1, 5.5), req);
        EXPECT_EQ(g.dims[0], n);
        EXPECT_LT(std::floor(g.toVoxel(7.3, 0)), double(n));
    }
}

TEST(GridPlacement, VoxelSizeAndPad)
{
    GridRequest req;
    req.voxelSize = 0.5;
    req.pad = 2;
    const GridSpec g = placeGrid(box(0, 0, 0, 2, 1, 0), req);
    EXPECT_EQ(g.dims[0], 5 + 4); // cells holding [0, 2]: 0..4
    EXPECT_EQ(g.dims[1], 3 + 4);
    EXPECT_EQ(g.dims[2], 1 + 4); // flat mesh: one layer
    EXPECT_DOUBLE_EQ(g.origin[0], -1.0);
}

TEST(GridPlacement, FixedBoundsAreHalfOpen)
{
    GridRequest req;
    req.voxelSize = 1;
    req.bounds = box(0, 0, 0, 4, 4, 2);
    const GridSpec g = placeGrid(box(0, 0, 0, 1, 1, 1), req);
    EXPECT_EQ(g.dims, (Vec3i{4, 4, 2}));
}

TEST(GridPlacement, RejectsAbsurdRequests)
{
    GridRequest req;
    req.voxelSize = 0;
    EXPECT_THROW(placeGrid(box(0, 0, 0, 1, 1, 1), req), UsageError);
    req.voxelSize = -1;
    EXPECT_THROW(placeGrid(box(0, 0, 0, 1, 1, 1), req), UsageError);
    req.voxelSize = std::nan("");
    EXPECT_THROW(placeGrid(box(0, 0, 0, 1, 1, 1), req), UsageError);
    req.voxelSize = 1e-9;
    EXPECT_THROW(placeGrid(box(0, 0, 0, 1, 1, 1), req), UsageError);
    GridRequest r2;
    r2.resolution = 0;
    EXPECT_THROW(placeGrid(box(0, 0, 0, 1, 1, 1), r2), UsageError);
    GridRequest r3;
    r3.bounds = box(0, 0, 0, 1, -1, 1);
    EXPECT_THROW(placeGrid(box(0, 0, 0, 1, 1, 1), r3), UsageError);
}

TEST(Sanitize, DropsDegenerateAndNonFinite)
{
    Mesh m = test::boxMesh({0, 0, 0}, {1, 1, 1});
    m.positions.push_back({NAN, 0, 0});
    const auto nan = uint32_t(m.positions.size() - 1);
    m.triangles.push_back({0, 1, nan});
    m.triangles.push_back({0, 0, 1}); // repeated vertex
    m.positions.push_back({2, 0, 0});
    m.triangles.push_back({0, 1, uint32_t(m.positions.size() - 1)}); // collinear
    const SanitizeStats s = sanitize(m);
    EXPECT_EQ(s.trianglesRead, 15u);
    EXPECT_EQ(s.nonFinite, 1u);
    EXPECT_EQ(s.degenerate, 2u);
    EXPECT_EQ(m.triangleCount(), 12u);
}

TEST(Reference, GridAlignedBoxIsOneVoxelThick)
{
    // Faces on grid planes mark the voxels on their positive side only: x = 0 -> voxel 0, x = 4 -> voxel 4.
    const VoxelSet s = reference(test::boxMesh({0, 0, 0}, {4, 4, 4}), test::unitGrid(5));
    EXPECT_EQ(s.count(), uint64_t(5 * 5 * 5 - 3 * 3 * 3));
    EXPECT_TRUE(s.contains(0, 2, 2));
    EXPECT_TRUE(s.contains(4, 2, 2));
    EXPECT_FALSE(s.contains(2, 2, 2));
}

TEST(Reference, TriangleOnGridPlaneMarksOneSide)
{
    Mesh m;
    m.positions = {{0.25f, 0.25f, 2.0f}, {3.5f, 0.25f, 2.0f}, {0.25f, 3.5f, 2.0f}};
    m.triangles = {{0, 1, 2}};
    const VoxelSet s = reference(m, test::unitGrid(4));
    s.forEach([](int, int, int z) { EXPECT_EQ(z, 2); });
    // Voxels whose square the triangle touches: x + y <= 3.75 - 0.25 region over 4x4 columns.
    EXPECT_EQ(s.count(), 10u);
}

TEST(Reference, TinyTriangleInsideOneVoxel)
{
    Mesh m;
    m.positions = {{1.1f, 1.2f, 1.3f}, {1.2f, 1.25f, 1.31f}, {1.15f, 1.4f, 1.33f}};
    m.triangles = {{0, 1, 2}};
    const VoxelSet s = reference(m, test::unitGrid(4));
    EXPECT_EQ(s.count(), 1u);
    EXPECT_TRUE(s.contains(1, 1, 1));
}

TEST(Reference, MatchesBruteForceOnRandomSoup)
{
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> pos(0.0f, 24.0f), off(-3.0f, 3.0f);
    Mesh m;
    for (int i = 0; i < 300; ++i)
    {
        const Vec3f a{pos(rng), pos(rng), pos(rng)};
        const auto base = uint32_t(m.positions.size());
        m.positions.push_back(a);
        m.positions.push_back({a[0] + off(rng), a[1] + off(rng), a[2] + off(rng)});
        // Every third triangle a sliver: the third vertex almost on the first edge.
        if (i % 3 == 0)
            m.positions.push_back({a[0] + 0.5f * (m.positions[base + 1][0] - a[0]) + 1e-3f,
                                   a[1] + 0.5f * (m.positions[base + 1][1] - a[1]), m.positions[base + 1][2]});
        else
            m.positions.push_back({a[0] + off(rng), a[1] + off(rng), a[2] + off(rng)});
        m.triangles.push_back({base, base + 1, base + 2});
    }
    sanitize(m);
    const GridSpec grid = test::unitGrid(27);
    for (Surface surface : {Surface::Conservative, Surface::Thin})
    {
        const auto setup = setupTriangles(m, grid, surface);
        std::vector<Vec3i> brute;
        for (const auto& t : setup.tris)
            voxelizeTriangleBruteForce(t, brute);
        const VoxelSet expected = VoxelSet::fromVoxels(grid, brute);
        const VoxelSet got = voxelizeReference(setup.tris, grid);
        const SetDiff d = diff(expected, got);
        EXPECT_EQ(d.onlyA, 0u) << toString(surface);
        EXPECT_EQ(d.onlyB, 0u) << toString(surface);
        EXPECT_GT(d.both, 1000u);
    }
}

TEST(Reference, ThinIsSubsetOfConservative)
{
    GridRequest req;
    req.resolution = 40;
    Mesh m = test::sphereMesh({0.1f, 0.2f, 0.3f}, 1.7f, 24);
    const GridSpec g = placeGrid(bounds(m), req);
    const SetDiff d = diff(reference(m, g, Surface::Thin), reference(m, g, Surface::Conservative));
    EXPECT_EQ(d.onlyA, 0u);
    EXPECT_GT(d.onlyB, 0u);
}

TEST(Tiling, TiledReferenceEqualsOneTile)
{
    // planTiles/binTriangles with tiny tiles, each tile's voxels by brute force, against the reference.
    Mesh m = test::boxMesh({0.3f, 0.7f, 1.1f}, {29.6f, 17.2f, 40.9f});
    Mesh sphere = test::sphereMesh({15, 9, 20}, 8, 16);
    m.append(sphere);
    sanitize(m);
    GridRequest req;
    req.resolution = 45;
    const GridSpec g = placeGrid(bounds(m), req);
    const auto setup = setupTriangles(m, g, Surface::Conservative);
    const TileLattice lattice = planTiles(g, {16, 8, 24});
    EXPECT_EQ(lattice.total(), 18u); // 3 x 3 x 2
    const auto bins = binTriangles(setup.tris, lattice);
    EXPECT_LE(bins.size(), lattice.total());
    std::vector<Brick> bricks;
    for (const BinnedTile& bt : bins)
    {
        std::vector<Vec3i> vox;
        for (uint32_t t : bt.tris)
        {
            std::vector<Vec3i> all;
            voxelizeTriangleBruteForce(setup.tris[t], all);
            for (const auto& v : all)
            {
                bool in = true;
                for (int a = 0; a < 3; ++a)
                    in = in && v[a] >= bt.tile.origin[a] && v[a] < bt.tile.origin[a] + bt.tile.dims[a];
                if (in)
                    vox.push_back(v);
            }
        }
        const VoxelSet part = VoxelSet::fromVoxels(g, vox);
        bricks.insert(bricks.end(), part.bricks().begin(), part.bricks().end());
    }
    VoxelSet tiled(g);
    tiled.mutableBricks() = bricks;
    tiled.canonicalize();
    const SetDiff d = diff(tiled, voxelizeReference(setup.tris, g));
    EXPECT_EQ(d.onlyA + d.onlyB, 0u);
}

TEST(Tiling, BinningIsSparseOnHugeGrids)
{
    // Two specks at opposite corners of a 10^5 grid: 2 tiles binned out of ~5e8, in bounded memory.
    Mesh m;
    m.positions = {{0, 0, 0}, {1e-7f, 0, 0}, {0, 1e-7f, 1e-7f}, {1, 1, 1}, {1 - 1e-7f, 1, 1}, {1, 1 - 1e-7f, 1 - 1e-7f}};
    m.triangles = {{0, 1, 2}, {3, 4, 5}};
    sanitize(m);
    GridRequest req;
    req.resolution = 100000;
    const GridSpec g = placeGrid(bounds(m), req);
    const auto setup = setupTriangles(m, g, Surface::Conservative);
    const TileLattice lattice = planTiles(g, {128, 128, 128});
    EXPECT_GT(lattice.total(), uint64_t(400) * 1000 * 1000);
    EXPECT_EQ(binTriangles(setup.tris, lattice).size(), 2u);
    EXPECT_EQ(voxelizeReference(setup.tris, g).count(), 2u);
}

TEST(Tiling, SlantedTriangleIsNotBinnedToItsWholeBox)
{
    Mesh m;
    m.positions = {{0, 0, 0}, {100, 0, 100}, {0, 100, 100}};
    m.triangles = {{0, 1, 2}};
    GridSpec g;
    g.dims = {101, 101, 101};
    const auto setup = setupTriangles(m, g, Surface::Conservative);
    const TileLattice lattice = planTiles(g, {16, 16, 16});
    const auto bins = binTriangles(setup.tris, lattice);
    EXPECT_LT(bins.size(), lattice.total() / 2); // the plane crosses about 2-3 tiles per column of 7
    std::vector<Vec3i> all;
    voxelizeTriangleBruteForce(setup.tris[0], all);
    EXPECT_EQ(voxelizeReference(setup.tris, g).count(), VoxelSet::fromVoxels(g, all).count());
}

TEST(VoxelSetTest, CanonicalOrderAndHash)
{
    GridSpec g = test::unitGrid(32);
    const VoxelSet a = VoxelSet::fromVoxels(g, {{9, 1, 1}, {1, 2, 3}, {1, 2, 3}, {31, 0, 8}});
    const VoxelSet b = VoxelSet::fromVoxels(g, {{31, 0, 8}, {1, 2, 3}, {9, 1, 1}});
    EXPECT_EQ(a.count(), 3u);
    EXPECT_EQ(voxelHash(a), voxelHash(b));
    std::vector<Vec3i> order;
    a.forEach([&](int x, int y, int z) { order.push_back({x, y, z}); });
    EXPECT_EQ(order, (std::vector<Vec3i>{{1, 2, 3}, {9, 1, 1}, {31, 0, 8}}));
    EXPECT_NE(voxelHash(a), voxelHash(VoxelSet::fromVoxels(g, {{1, 2, 3}})));
}

namespace
{
// Empty voxels reachable from the grid's boundary through 6-connected steps.
std::vector<char> outside6(const VoxelSet& s)
{
    const Vec3i d = s.grid().dims;
    std::vector<char> seen(size_t(d[0]) * d[1] * d[2], 0);
    auto idx = [&](int x, int y, int z) { return (size_t(z) * d[1] + y) * d[0] + x; };
    std::vector<Vec3i> stack;
    for (int z = 0; z < d[2]; ++z)
        for (int y = 0; y < d[1]; ++y)
            for (int x = 0; x < d[0]; ++x)
                if ((x == 0 || y == 0 || z == 0 || x == d[0] - 1 || y == d[1] - 1 || z == d[2] - 1) &&
                    !s.contains(x, y, z))
                {
                    seen[idx(x, y, z)] = 1;
                    stack.push_back({x, y, z});
                }
    const int step[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    while (!stack.empty())
    {
        const Vec3i v = stack.back();
        stack.pop_back();
        for (const auto& st : step)
        {
            const int x = v[0] + st[0], y = v[1] + st[1], z = v[2] + st[2];
            if (x < 0 || y < 0 || z < 0 || x >= d[0] || y >= d[1] || z >= d[2] || seen[idx(x, y, z)] ||
                s.contains(x, y, z))
                continue;
            seen[idx(x, y, z)] = 1;
            stack.push_back({x, y, z});
        }
    }
    return seen;
}
} // namespace

TEST(Reference, ThinSurfaceIsSixSeparating)
{
    // Closed meshes: no 6-connected path of empty voxels leads from outside to a voxel inside, and the thin
    // surface has no voxel the conservative one lacks.
    struct Case
    {
        Mesh mesh;
        Vec3d inside;
        int n;
    };
    std::vector<Case> cases;
    cases.push_back({test::sphereMesh({0.2f, -0.1f, 0.3f}, 2.0f, 40), {0.2, -0.1, 0.3}, 48});
    cases.push_back({test::torusMesh({0, 0, 0}, 3.0f, 1.2f, 64), {3.0, 0.0, 0.0}, 64});
    cases.push_back({test::boxMesh({0.13f, 0.21f, 0.37f}, {2.9f, 1.7f, 2.2f}), {1.5, 1.0, 1.2}, 33});
    for (auto& c : cases)
    {
        GridRequest req;
        req.resolution = c.n;
        req.pad = 1;
        sanitize(c.mesh);
        const GridSpec g = placeGrid(bounds(c.mesh), req);
        const VoxelSet thin = reference(c.mesh, g, Surface::Thin);
        const VoxelSet full = reference(c.mesh, g, Surface::Conservative);
        EXPECT_EQ(diff(thin, full).onlyA, 0u);
        EXPECT_LE(thin.count(), full.count()); // equal for the axis-aligned box
        const auto seen = outside6(thin);
        const int x = int(g.toVoxel(c.inside[0], 0)), y = int(g.toVoxel(c.inside[1], 1)),
                  z = int(g.toVoxel(c.inside[2], 2));
        ASSERT_FALSE(thin.contains(x, y, z));
        EXPECT_FALSE(seen[(size_t(z) * g.dims[1] + y) * g.dims[0] + x]) << "6-connected leak into the inside";
    }
}

// ======================================================================= printable (issue 13.6)

TEST(Printable, EscapesTerminalControls)
{
    EXPECT_EQ(printable("plain name.bin"), "plain name.bin");
    // ESC ] 0 ; title BEL would retitle the terminal; ESC [ 2 J would clear it; DEL and NUL are controls too.
    EXPECT_EQ(printable("a\x1b]0;pwned\x07z"), "a\\x1b]0;pwned\\x07z");
    EXPECT_EQ(printable(std::string("\x1b[2J\x7f\0x", 7)), "\\x1b[2J\\x7f\\x00x");
    EXPECT_EQ(printable("two\nlines\r\tend"), "two\\nlines\\r\\tend");
    // Well-formed UTF-8 stays readable; C1 controls (U+009B is CSI to xterm), bidirectional overrides and line
    // separators are escaped byte by byte, as are bytes that are not UTF-8 at all.
    EXPECT_EQ(printable("caf\xc3\xa9 \xe6\x97\xa5\xf0\x9f\x99\x82"), "caf\xc3\xa9 \xe6\x97\xa5\xf0\x9f\x99\x82");
    EXPECT_EQ(printable("\xc2\x9b"
                        "31m"),
              "\\xc2\\x9b31m");
    EXPECT_EQ(printable("abc\xe2\x80\xae"
                        "cba"),
              "abc\\xe2\\x80\\xaecba");
    EXPECT_EQ(printable("x\xe2\x80\xa8y"), "x\\xe2\\x80\\xa8y");
    EXPECT_EQ(printable("\xff\xfe\xc3"), "\\xff\\xfe\\xc3");
    EXPECT_EQ(printable("\xc0\xaf"), "\\xc0\\xaf");          // overlong '/'
    EXPECT_EQ(printable("\xed\xa0\x80"), "\\xed\\xa0\\x80"); // a UTF-16 surrogate
    EXPECT_EQ(printable("C:\\models\\a.mtl"), "C:\\models\\a.mtl");
}

TEST(Printable, CutsLongTextAndSaysHowMuch)
{
    const std::string uri = "data:application/octet-stream;base64," + std::string(1000000, 'A');
    const std::string out = printable(uri, 100);
    EXPECT_EQ(out, uri.substr(0, 100) + "... (" + std::to_string(uri.size() - 100) + " more bytes)");
    EXPECT_LE(printable(uri).size(), kPrintableBytes + 32);
    // Never inside a character: the 3-byte character at bytes 9..11 does not fit in 10 bytes and is left out whole.
    EXPECT_EQ(printable("123456789\xe2\x82\xac", 10), "123456789... (3 more bytes)");
    EXPECT_EQ(printable("12345", 5), "12345");
}

// ======================================================================= output budget (issue 13.3)

TEST(OutputBudget, EstimateBoundsTheReferenceFromAbove)
{
    struct Case
    {
        const char* name;
        Mesh mesh;
        int resolution;
        double maxRatio; // estimate / exact count; measured 1.02 (large slanted) to 6.5 (the sphere at 32)
    };
    Mesh slanted;
    slanted.positions = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    slanted.triangles = {{0, 1, 2}};
    Mesh onPlane; // a right triangle lying on a grid plane: one layer of voxels
    onPlane.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 0.25f}};
    onPlane.triangles = {{0, 1, 2}, {0, 1, 3}};
    Mesh soup;
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(0, 1);
    for (int i = 0; i < 200; ++i)
    {
        const uint32_t b = uint32_t(soup.positions.size());
        const Vec3f c{u(rng), u(rng), u(rng)};
        const float r = 0.02f + 0.3f * u(rng) * u(rng);
        for (int k = 0; k < 3; ++k)
            soup.positions.push_back(
                {c[0] + r * (u(rng) - 0.5f), c[1] + r * (u(rng) - 0.5f), c[2] + r * (u(rng) - 0.5f)});
        soup.triangles.push_back({b, b + 1, b + 2});
    }
    const Case cases[] = {
        {"slanted", slanted, 64, 1.3},
        {"slanted", slanted, 256, 1.1},
        {"on plane", onPlane, 128, 1.4},
        {"sphere", test::sphereMesh({0, 0, 0}, 1, 24), 32, 8},
        {"sphere", test::sphereMesh({0, 0, 0}, 1, 24), 256, 2},
        {"sphere", test::sphereMesh({0, 0, 0}, 1, 24), 1024, 1.3},
        {"torus", test::torusMesh({0, 0, 0}, 1, 0.3f, 48), 200, 2.5},
        {"box", test::boxMesh({0, 0, 0}, {1, 2, 3}), 96, 1.3},
        {"soup", soup, 128, 2},
    };
    for (const Case& c : cases)
    {
        Mesh mesh = c.mesh;
        sanitize(mesh);
        GridRequest request;
        request.resolution = c.resolution;
        const GridSpec grid = placeGrid(bounds(mesh), request);
        const uint64_t exact = reference(mesh, grid).count();
        const uint64_t estimate = estimateSurfaceVoxels(mesh, grid);
        EXPECT_GE(estimate, exact) << c.name << " at " << c.resolution;
        EXPECT_LE(double(estimate), c.maxRatio * double(exact)) << c.name << " at " << c.resolution;
        EXPECT_LE(estimate, grid.voxelCount());
    }
}

TEST(OutputBudget, AHugeGridIsRefusedBeforeVoxelizing)
{
    // 48 bytes of OBJ at -r 100000: ~5 * 10^9 voxels, 3-5 minutes and 3-5 GB before failing with exit 5.
    Mesh tri;
    tri.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    tri.triangles = {{0, 1, 2}};
    GridRequest request;
    request.resolution = 100000;
    const GridSpec grid = placeGrid(bounds(tri), request);
    const uint64_t estimate = estimateSurfaceVoxels(tri, grid);
    EXPECT_GT(estimate, uint64_t(4900000000));
    EXPECT_LT(estimate, uint64_t(5100000000));
    try
    {
        checkOutputBudget(tri, grid);
        ADD_FAILURE() << "accepted";
    }
    catch (const UnsupportedError& e)
    {
        const std::string message = e.what();
        EXPECT_NE(message.find("about " + std::to_string(estimate) + " voxels"), std::string::npos) << message;
        EXPECT_NE(message.find("100000x100000x1 grid"), std::string::npos) << message;
        EXPECT_NE(message.find("--max-voxels"), std::string::npos) << message;
    }
    EXPECT_NO_THROW(checkOutputBudget(tri, grid, estimate));
    request.resolution = 4096;
    EXPECT_NO_THROW(checkOutputBudget(tri, placeGrid(bounds(tri), request)));
    // Triangles outside the grid (clipped by --bounds) cost nothing.
    request.bounds = box(5, 5, 5, 6, 6, 6);
    EXPECT_EQ(estimateSurfaceVoxels(tri, placeGrid(bounds(tri), request)), 0u);
}

// ======================================================================= non-finite grids (issue 13.5)

TEST(GridPlacement, NonFiniteOrUnrepresentableGridsAreUsageErrors)
{
    auto message = [](const Aabb& mesh, const GridRequest& request)
    {
        try
        {
            placeGrid(mesh, request);
        }
        catch (const UsageError& e)
        {
            return std::string(e.what());
        }
        return std::string("accepted");
    };
    const Aabb unit = box(0, 0, 0, 1, 1, 1);
    // Exited 4 ("cannot create std::vector larger than max_size()") after a signed overflow in tiling.
    GridRequest huge;
    huge.bounds = box(-1e308, -1e308, -1e308, 1e308, 1e308, 1e308);
    EXPECT_NE(message(unit, huge).find("--bounds span -1e+308 .. 1e+308 on axis x"), std::string::npos)
        << message(unit, huge);
    // Exited 0 with a .vdb whose origin was -inf.
    GridRequest padded;
    padded.voxelSize = 1e306;
    padded.pad = 1000;
    EXPECT_NE(message(unit, padded).find("-inf on axis x"), std::string::npos) << message(unit, padded);
    EXPECT_NE(message(unit, padded).find("--pad"), std::string::npos);
    // Far from the origin, a voxel that a double cannot place; the same voxel nearer is fine.
    GridRequest fine;
    fine.voxelSize = 1e-3;
    EXPECT_NE(message(box(1e10, 1e10, 1e10, 1e10 + 1, 1e10 + 1, 1e10 + 1), fine).find("too small"), std::string::npos);
    EXPECT_EQ(message(box(6e6, 0, 0, 6e6 + 1, 1, 1), fine), "accepted");
}

TEST(GridPlacement, EveryExtremeRequestGivesAUsableGridOrAUsageError)
{
    const double tiny = std::numeric_limits<double>::denorm_min();
    const std::optional<Aabb> boundsCases[] = {std::nullopt, box(-1e308, 0, 0, 1e308, 1, 1),
                                               box(1e300, 1e300, 1e300, 1.5e300, 1.5e300, 1.5e300),
                                               box(-1e-300, 0, 0, 1e-300, 1e-300, 1e-300), box(0, 0, 0, tiny, 1, 1)};
    const Aabb meshCases[] = {box(0, 0, 0, 1, 1, 1), box(-3e38, -3e38, -3e38, 3e38, 3e38, 3e38),
                              box(1e30, 0, 0, 1e30, 1, 1)};
    const std::optional<double> sizes[] = {std::nullopt, 1e-300, 1e-9, 1, 1e300, 1e306, 1e308, tiny};
    const std::optional<int> resolutions[] = {std::nullopt, 1, kMaxGridDim};
    int accepted = 0;
    for (const auto& bounds : boundsCases)
        for (const Aabb& mesh : meshCases)
            for (const auto& size : sizes)
                for (const auto& resolution : resolutions)
                    for (int pad : {0, 4096})
                    {
                        if (size && resolution)
                            continue;
                        GridRequest request;
                        request.bounds = bounds;
                        request.voxelSize = size;
                        request.resolution = resolution;
                        request.pad = pad;
                        GridSpec grid;
                        try
                        {
                            grid = placeGrid(mesh, request);
                        }
                        catch (const UsageError&)
                        {
                            continue;
                        }
                        catch (const InputError&)
                        {
                            continue; // zero extent without --voxel-size
                        }
                        ++accepted;
                        EXPECT_NO_THROW(checkGrid(grid));
                        const TileLattice lattice = planTiles(grid, {1024, 1024, 1024});
                        EXPECT_GE(lattice.total(), 1u);
                        for (int a = 0; a < 3; ++a)
                            EXPECT_TRUE(std::isfinite(grid.origin[a] + grid.dims[a] * grid.voxelSize));
                    }
    EXPECT_GT(accepted, 10);
}

TEST(Tiling, UnusableGridsAndRecordsStayInsideTheLattice)
{
    GridSpec inf;
    inf.voxelSize = std::numeric_limits<double>::infinity();
    inf.dims = {1, 1, 1};
    EXPECT_THROW(planTiles(inf, {64, 64, 64}), UsageError);
    GridSpec tooLarge = test::unitGrid(8);
    tooLarge.dims[1] = kMaxGridDim + 1;
    EXPECT_THROW(planTiles(tooLarge, {64, 64, 64}), UsageError);
    // A record whose plane is NaN (its depth range unknown) is binned to its whole box, never to tiles outside the
    // lattice nor to none (int(NaN) once dropped it).
    const GridSpec g = test::unitGrid(64);
    const TileLattice lattice = planTiles(g, {16, 16, 16});
    TriSetup t{};
    t.lo[0] = 3, t.lo[1] = 3, t.lo[2] = 3, t.lo[3] = 2;
    t.hi[0] = 40, t.hi[1] = 5, t.hi[2] = 60;
    const float nan = std::numeric_limits<float>::quiet_NaN();
    for (float& f : t.normal)
        f = nan;
    for (float& f : t.plane)
        f = nan;
    const auto bins = binTriangles({t}, lattice);
    EXPECT_EQ(bins.size(), 3u * 1u * 4u);
    for (const BinnedTile& b : bins)
        for (int a = 0; a < 3; ++a)
        {
            EXPECT_GE(b.tile.origin[a], 0);
            EXPECT_LT(b.tile.origin[a], g.dims[a]);
        }
}
