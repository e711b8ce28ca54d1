// Mesh::append and sanitize keep the surface attributes (materials, textures, corner UVs and colours) in step with
// the triangles.
#include "core/mesh.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace vox;

namespace
{

using Uv = std::array<float, 2>;
using Rgba = std::array<float, 4>;

const Uv kNoUv{0, 0};
const Rgba kWhite{1, 1, 1, 1};

// One triangle at x offset `x`, made of fresh vertices.
void addTriangle(Mesh& m, float x)
{
    const auto base = uint32_t(m.positions.size());
    m.positions.push_back({x, 0, 0});
    m.positions.push_back({x + 1, 0, 0});
    m.positions.push_back({x, 1, 0});
    m.triangles.push_back({base, base + 1, base + 2});
}

Material material(const std::string& name, int32_t texture)
{
    Material m;
    m.name = name;
    m.baseColorTexture.texture = texture;
    return m;
}

Texture texture(const std::string& source)
{
    Texture t;
    t.source = source;
    t.width = t.height = 1;
    t.rgba = {1, 2, 3, 4};
    return t;
}

} // namespace

TEST(MeshAppend, WithoutAttributesVectorsStayEmpty)
{
    Mesh a;
    addTriangle(a, 0);
    Mesh b;
    addTriangle(b, 5);
    b.skippedPrimitives = 2;
    a.append(b);
    EXPECT_EQ(a.triangles, (std::vector<std::array<uint32_t, 3>>{{0, 1, 2}, {3, 4, 5}}));
    EXPECT_EQ(a.skippedPrimitives, 2u);
    EXPECT_TRUE(a.materials.empty());
    EXPECT_TRUE(a.textures.empty());
    EXPECT_TRUE(a.triangleMaterial.empty());
    EXPECT_TRUE(a.cornerUv.empty());
    EXPECT_TRUE(a.cornerColor.empty());
}

TEST(MeshAppend, RebasesMaterialAndTextureIndices)
{
    Mesh a;
    addTriangle(a, 0);
    a.textures = {texture("a.png")};
    a.materials = {material("a0", 0), material("a1", -1)};
    a.triangleMaterial = {1};
    Mesh b;
    addTriangle(b, 2);
    addTriangle(b, 4);
    addTriangle(b, 6);
    b.textures = {texture("b0.png"), texture("b1.png")};
    b.materials = {material("b0", 1), material("b1", -1), material("b2", 0)};
    b.triangleMaterial = {2, -1, 0};
    a.append(b);

    ASSERT_EQ(a.textures.size(), 3u);
    EXPECT_EQ(a.textures[1].source, "b0.png");
    EXPECT_EQ(a.textures[2].source, "b1.png");
    ASSERT_EQ(a.materials.size(), 5u);
    EXPECT_EQ(a.materials[0].baseColorTexture.texture, 0);
    EXPECT_EQ(a.materials[1].baseColorTexture.texture, -1);
    EXPECT_EQ(a.materials[2].name, "b0");
    EXPECT_EQ(a.materials[2].baseColorTexture.texture, 2); // b's texture 1
    EXPECT_EQ(a.materials[3].baseColorTexture.texture, -1);
    EXPECT_EQ(a.materials[4].baseColorTexture.texture, 1); // b's texture 0
    EXPECT_EQ(a.triangleMaterial, (std::vector<int32_t>{1, 4, -1, 2}));
}

TEST(MeshAppend, ASideWithoutAVectorIsFilled)
{
    // Ours has UVs and no colours or materials; theirs has colours and materials and no UVs.
    Mesh a;
    addTriangle(a, 0);
    a.cornerUv = {{0.1f, 0.2f}, {0.3f, 0.4f}, {0.5f, 0.6f}};
    Mesh b;
    addTriangle(b, 2);
    b.materials = {material("m", -1)};
    b.triangleMaterial = {0};
    b.cornerColor = {{0.5f, 0, 0, 1}, {0, 0.5f, 0, 1}, {0, 0, 0.5f, 0.25f}};
    a.append(b);
    EXPECT_EQ(a.cornerUv, (std::vector<Uv>{{0.1f, 0.2f}, {0.3f, 0.4f}, {0.5f, 0.6f}, kNoUv, kNoUv, kNoUv}));
    EXPECT_EQ(a.cornerColor,
              (std::vector<Rgba>{kWhite, kWhite, kWhite, {0.5f, 0, 0, 1}, {0, 0.5f, 0, 1}, {0, 0, 0.5f, 0.25f}}));
    EXPECT_EQ(a.triangleMaterial, (std::vector<int32_t>{-1, 0}));

    // And the other way round: appending a mesh without them pads ours.
    Mesh c;
    addTriangle(c, 4);
    a.append(c);
    EXPECT_EQ(a.cornerUv.size(), 9u);
    EXPECT_EQ(a.cornerUv.back(), kNoUv);
    EXPECT_EQ(a.cornerColor.size(), 9u);
    EXPECT_EQ(a.cornerColor.back(), kWhite);
    EXPECT_EQ(a.triangleMaterial, (std::vector<int32_t>{-1, 0, -1}));
}

TEST(MeshAppend, IntoAnEmptyMeshCopies)
{
    Mesh b;
    addTriangle(b, 0);
    b.textures = {texture("t.png")};
    b.materials = {material("m", 0)};
    b.triangleMaterial = {0};
    b.cornerUv = {{0, 0}, {1, 0}, {0, 1}};
    Mesh a;
    a.append(b);
    EXPECT_EQ(a.triangleMaterial, b.triangleMaterial);
    EXPECT_EQ(a.cornerUv, b.cornerUv);
    EXPECT_TRUE(a.cornerColor.empty());
    ASSERT_EQ(a.materials.size(), 1u);
    EXPECT_EQ(a.materials[0].baseColorTexture.texture, 0);
}

TEST(Sanitize, DropsTheAttributesOfDroppedTriangles)
{
    Mesh m;
    for (int i = 0; i < 4; ++i)
        addTriangle(m, float(2 * i));
    m.positions[3][0] = NAN;    // triangle 1: non-finite
    m.triangles[2] = {6, 6, 7}; // triangle 2: degenerate
    m.triangleMaterial = {0, 1, 2, 3};
    for (int t = 0; t < 4; ++t)
        for (int k = 0; k < 3; ++k)
        {
            m.cornerUv.push_back({float(t), float(k)});
            m.cornerColor.push_back({float(t), float(k), 0, 1});
        }
    const SanitizeStats s = sanitize(m);
    EXPECT_EQ(s.kept(), 2u);
    EXPECT_EQ(m.triangleMaterial, (std::vector<int32_t>{0, 3}));
    EXPECT_EQ(m.cornerUv, (std::vector<Uv>{{0, 0}, {0, 1}, {0, 2}, {3, 0}, {3, 1}, {3, 2}}));
    ASSERT_EQ(m.cornerColor.size(), 6u);
    EXPECT_EQ(m.cornerColor[3], (Rgba{3, 0, 0, 1}));
}

TEST(Sanitize, EmptyAttributeVectorsStayEmpty)
{
    Mesh m;
    addTriangle(m, 0);
    addTriangle(m, 2);
    m.triangles[0] = {0, 0, 1};
    sanitize(m);
    EXPECT_EQ(m.triangleCount(), 1u);
    EXPECT_TRUE(m.triangleMaterial.empty());
    EXPECT_TRUE(m.cornerUv.empty());
    EXPECT_TRUE(m.cornerColor.empty());
}
