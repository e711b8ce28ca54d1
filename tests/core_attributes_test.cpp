// The reference attribute rule (core/attributes.h): uniform colours stay exact, mixes stay within range, normals
// and materials follow the area weights, textures sample bilinearly, and the order of triangles is irrelevant.
#include "core/attributes.h"
#include "core/reference.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

namespace vox
{
namespace
{

struct Baked
{
    VoxelSet set;
    VoxelAttributes attrs;
};

Baked bake(const Mesh& mesh, const GridSpec& grid, uint32_t mask = kAttrColor | kAttrNormal | kAttrMaterial)
{
    const SetupResult setup = setupTriangles(mesh, grid, Surface::Conservative);
    Baked b{voxelizeReference(setup.tris, grid), {}};
    b.attrs = computeAttributes(mesh, setup.tris, setup.source, grid, b.set, mask);
    return b;
}

// The box [2, 10]^3 on a 12^3 grid, each face a material of its own colour.
Mesh sixColourBox()
{
    Mesh m = test::boxMesh({2.25f, 2.25f, 2.25f}, {9.75f, 9.75f, 9.75f});
    const std::array<float, 4> colours[6] = {{1, 0, 0, 1}, {0, 1, 0, 1}, {0, 0, 1, 1},
                                             {1, 1, 0, 1}, {0, 1, 1, 1}, {1, 0, 1, 1}};
    for (int f = 0; f < 6; ++f)
    {
        Material mat;
        mat.name = "face" + std::to_string(f);
        mat.baseColor = colours[f];
        m.materials.push_back(mat);
    }
    for (size_t t = 0; t < m.triangles.size(); ++t)
        m.triangleMaterial.push_back(int32_t(t / 2));
    return m;
}

TEST(Attributes, SrgbRoundTripsEveryByte)
{
    for (int i = 0; i < 256; ++i)
        EXPECT_EQ(linearToSrgb8(srgbToLinear(float(i) / 255.0f)), i) << i;
    EXPECT_EQ(linearToSrgb8(-1.0f), 0);
    EXPECT_EQ(linearToSrgb8(2.0f), 255);
}

TEST(Attributes, FacesKeepTheirMaterialAndColourEdgesMix)
{
    const Mesh mesh = sixColourBox();
    const Baked b = bake(mesh, test::unitGrid(12));
    ASSERT_EQ(b.attrs.color.size(), b.set.count());
    size_t i = 0;
    int faceVoxels = 0, edgeVoxels = 0;
    b.set.forEach([&](int x, int y, int z) {
        const auto& c = b.attrs.color[i];
        const int32_t mat = b.attrs.material[i];
        const auto& n = b.attrs.normal[i];
        ++i;
        const bool onX = x == 2 || x == 9, onY = y == 2 || y == 9, onZ = z == 2 || z == 9;
        if (onX + onY + onZ == 1)
        {
            // Inside one face: exactly that face's colour, material and normal.
            const int face = onX ? (x == 2 ? 0 : 1) : onY ? (y == 2 ? 2 : 3) : (z == 2 ? 4 : 5);
            const int axis = face / 2;
            ++faceVoxels;
            EXPECT_EQ(mat, face) << x << " " << y << " " << z;
            for (int k = 0; k < 4; ++k)
                EXPECT_NEAR(c[k], mesh.materials[face].baseColor[k], 1e-5) << x << " " << y << " " << z;
            EXPECT_NEAR(std::fabs(n[axis]), 1.0f, 1e-6);
            return;
        }
        // An edge or corner voxel: each channel within the range of the faces there, alpha 1.
        ++edgeVoxels;
        for (int k = 0; k < 3; ++k)
        {
            EXPECT_GE(c[k], 0.0f);
            EXPECT_LE(c[k], 1.0f);
        }
        EXPECT_NEAR(c[3], 1.0f, 1e-5);
        EXPECT_GE(mat, 0);
    });
    EXPECT_EQ(faceVoxels, 6 * 6 * 6);
    EXPECT_GT(edgeVoxels, 0);
}

TEST(Attributes, EqualAreasTieToTheLowestMaterial)
{
    // An edge voxel of the box holds equal areas of two faces: the lower material index wins.
    const Mesh mesh = sixColourBox();
    const Baked b = bake(mesh, test::unitGrid(12));
    size_t i = 0;
    b.set.forEach([&](int x, int y, int z) {
        if (x == 2 && y == 2 && z > 2 && z < 9) // the edge of faces 0 (-x) and 2 (-y), 0.75 voxel each
        {
            EXPECT_EQ(b.attrs.material[i], 0);
        }
        if (x == 9 && z == 9 && y > 2 && y < 9) // faces 1 (+x) and 5 (+z)
        {
            EXPECT_EQ(b.attrs.material[i], 1);
        }
        ++i;
    });
}

TEST(Attributes, MixIsTheAreaWeightedAverage)
{
    // Two quads of different colours crossing one voxel column: 1/4 of the voxel's slice red, 3/4 blue.
    Mesh m;
    m.positions = {{0, 0, 0.5f}, {1.25f, 0, 0.5f}, {1.25f, 4, 0.5f}, {0, 4, 0.5f},
                   {1.25f, 0, 0.5f}, {4, 0, 0.5f}, {4, 4, 0.5f}, {1.25f, 4, 0.5f}};
    m.triangles = {{0, 1, 2}, {0, 2, 3}, {4, 5, 6}, {4, 6, 7}};
    Material red, blue;
    red.baseColor = {1, 0, 0, 1};
    blue.baseColor = {0, 0, 1, 1};
    m.materials = {red, blue};
    m.triangleMaterial = {0, 0, 1, 1};
    const Baked b = bake(m, test::unitGrid(4));
    size_t i = 0;
    b.set.forEach([&](int x, int, int) {
        const auto& c = b.attrs.color[i];
        if (x == 1)
        {
            EXPECT_NEAR(c[0], 0.25f, 1e-4);
            EXPECT_NEAR(c[2], 0.75f, 1e-4);
            EXPECT_EQ(b.attrs.material[i], 1);
        }
        else
            EXPECT_EQ(b.attrs.material[i], x == 0 ? 0 : 1);
        ++i;
    });
}

TEST(Attributes, VertexColoursInterpolateAtThePartCentroid)
{
    Mesh m;
    m.positions = {{0, 0, 0.5f}, {8, 0, 0.5f}, {0, 8, 0.5f}};
    m.triangles = {{0, 1, 2}};
    m.cornerColor = {{1, 0, 0, 1}, {0, 1, 0, 1}, {0, 0, 1, 1}};
    const Baked b = bake(m, test::unitGrid(8), kAttrColor);
    size_t i = 0;
    b.set.forEach([&](int x, int y, int) {
        const auto& c = b.attrs.color[i++];
        EXPECT_NEAR(c[0] + c[1] + c[2], 1.0f, 1e-4); // barycentric weights sum to one
        if (x + y <= 6) // a full voxel square inside the triangle: the centroid is the square's centre
        {
            EXPECT_NEAR(c[1], (x + 0.5f) / 8, 1e-4);
            EXPECT_NEAR(c[2], (y + 0.5f) / 8, 1e-4);
        }
    });
}

TEST(Attributes, TextureSamplesBilinearlyWithWrapModes)
{
    Texture t;
    t.width = 2;
    t.height = 1;
    t.rgba = {255, 0, 0, 255, 0, 0, 255, 128};
    TextureRef ref;
    ref.texture = 0;
    auto c = sampleTexture(t, ref, {0.25f, 0.5f}); // texel 0's centre
    EXPECT_FLOAT_EQ(c[0], 1.0f);
    EXPECT_FLOAT_EQ(c[2], 0.0f);
    c = sampleTexture(t, ref, {0.5f, 0.5f}); // halfway, blended in linear space
    EXPECT_NEAR(c[0], 0.5f, 1e-6);
    EXPECT_NEAR(c[2], 0.5f, 1e-6);
    EXPECT_NEAR(c[3], (1.0f + 128.0f / 255) / 2, 1e-6);
    c = sampleTexture(t, ref, {1.0f, 0.5f}); // repeat: the right edge blends with the left texel
    EXPECT_NEAR(c[0], 0.5f, 1e-6);
    ref.wrapS = Wrap::ClampToEdge;
    c = sampleTexture(t, ref, {1.0f, 0.5f});
    EXPECT_FLOAT_EQ(c[2], 1.0f);
    ref.wrapS = Wrap::MirroredRepeat;
    c = sampleTexture(t, ref, {1.25f, 0.5f}); // mirrored: texel 1 again
    EXPECT_FLOAT_EQ(c[2], 1.0f);
    ref.wrapS = Wrap::Repeat;
    ref.transform = {0.5f, 0, 0.5f, 0, 1, 0}; // u' = u / 2 + 1/2: the right half
    c = sampleTexture(t, ref, {0.5f, 0.5f});
    EXPECT_FLOAT_EQ(c[2], 1.0f);
}

TEST(Attributes, TriangleOrderDoesNotChangeABit)
{
    Mesh m = test::sphereMesh({8, 8, 8}, 6.3f, 12);
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(0, 1);
    for (size_t t = 0; t < m.triangles.size(); ++t)
        for (int k = 0; k < 3; ++k)
            m.cornerColor.push_back({u(rng), u(rng), u(rng), 1});
    m.materials.resize(3);
    for (size_t t = 0; t < m.triangles.size(); ++t)
        m.triangleMaterial.push_back(int32_t(t % 3));
    const Baked a = bake(m, test::unitGrid(16));

    Mesh shuffled = m;
    std::vector<size_t> order(m.triangles.size());
    for (size_t i = 0; i < order.size(); ++i)
        order[i] = i;
    std::shuffle(order.begin(), order.end(), rng);
    for (size_t i = 0; i < order.size(); ++i)
    {
        shuffled.triangles[i] = m.triangles[order[i]];
        shuffled.triangleMaterial[i] = m.triangleMaterial[order[i]];
        for (int k = 0; k < 3; ++k)
            shuffled.cornerColor[3 * i + k] = m.cornerColor[3 * order[i] + k];
    }
    const Baked b = bake(shuffled, test::unitGrid(16));
    ASSERT_EQ(voxelHash(a.set), voxelHash(b.set));
    EXPECT_EQ(a.attrs.color, b.attrs.color);
    EXPECT_EQ(a.attrs.normal, b.attrs.normal);
    EXPECT_EQ(a.attrs.material, b.attrs.material);
}

TEST(Attributes, OutsideTrianglesKeepTheMeshIndex)
{
    // With a grid that misses the first triangle, records skip it; colours must still come from the right one.
    Mesh m;
    m.positions = {{-10, -10, 0.5f}, {-9, -10, 0.5f}, {-10, -9, 0.5f}, {0, 0, 0.5f}, {4, 0, 0.5f}, {0, 4, 0.5f}};
    m.triangles = {{0, 1, 2}, {3, 4, 5}};
    m.cornerColor = {{1, 0, 0, 1}, {1, 0, 0, 1}, {1, 0, 0, 1}, {0, 1, 0, 1}, {0, 1, 0, 1}, {0, 1, 0, 1}};
    const SetupResult setup = setupTriangles(m, test::unitGrid(4), Surface::Conservative);
    ASSERT_EQ(setup.outside, 1u);
    ASSERT_EQ(setup.source, (std::vector<uint32_t>{1}));
    const Baked b = bake(m, test::unitGrid(4), kAttrColor);
    for (const auto& c : b.attrs.color)
        EXPECT_NEAR(c[1], 1.0f, 1e-5);
}

} // namespace
} // namespace vox
