// Surface attributes from the loaders (issue 9): OBJ/MTL and glTF materials, textures, corner UVs and vertex colours.
// The files are written by the tests (hand-built, with exactly known results); real files come from Debian's
// assimp-testmodels (/usr/share/assimp/models).
#include "core/error.h"
#include "io/mesh_loader.h"
#include "log_capture.h"
#include "test_support.h"

#include <gtest/gtest.h>
#include <stb_image_write.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <initializer_list>
#include <string>
#include <vector>

using vox::test::Bin;
using vox::test::LogCapture;

namespace fs = std::filesystem;
using vox::Mesh;
using vox::Wrap;
using vox::io::loadMesh;
using vox::io::LoadOptions;
using Uv = std::array<float, 2>;
using Rgba = std::array<float, 4>;
using Tri = std::array<uint32_t, 3>;

namespace
{

const fs::path kModels = "/usr/share/assimp/models";

LoadOptions withAttributes(bool ignoreBadTextures = false)
{
    LoadOptions options;
    options.attributes = true;
    options.ignoreBadTextures = ignoreBadTextures;
    return options;
}

Mesh load(const fs::path& path, const LoadOptions& options = withAttributes())
{
    return loadMesh(path.string(), options);
}

// Expects loading `path` to throw an E whose message starts with "<path>: " and contains `fragment`.
template <typename E> void expectError(const fs::path& path, const LoadOptions& options, const std::string& fragment)
{
    try
    {
        loadMesh(path.string(), options);
        ADD_FAILURE() << path << ": loaded, expected an error containing '" << fragment << "'";
    }
    catch (const vox::Error& e)
    {
        const std::string message = e.what();
        EXPECT_NE(dynamic_cast<const E*>(&e), nullptr) << "wrong error type: " << message;
        EXPECT_EQ(message.rfind(path.string() + ": ", 0), 0u) << message;
        EXPECT_NE(message.find(fragment), std::string::npos) << message;
        EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    }
}

// A PNG of `width` x `height` texels, `channels` bytes each, rows top to bottom.
std::string png(int width, int height, const std::vector<uint8_t>& texels, int channels = 4)
{
    std::string out;
    stbi_write_png_to_func(
        [](void* context, void* data, int size)
        { static_cast<std::string*>(context)->append(static_cast<const char*>(data), size_t(size)); },
        &out, width, height, channels, texels.data(), width * channels);
    return out;
}

// 2 x 2 RGBA: red, green / blue, half-transparent grey.
const std::vector<uint8_t> kTexels = {255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 128, 128, 128, 64};

// What decoders see first of formats voxelize does not decode.
const std::string kWebp = std::string("RIFF\x1a\0\0\0WEBPVP8L", 16) + std::string(14, '\0');
const std::string kKtx2 = std::string("\xABKTX 20\xBB\r\n\x1A\n", 12) + std::string(68, '\0');

float srgbDecoded(float v)
{
    return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

void expectNear(const Rgba& actual, const Rgba& expected, const std::string& what)
{
    for (size_t c = 0; c < 4; ++c)
        EXPECT_NEAR(actual[c], expected[c], 1e-6) << what << " channel " << c;
}

// ---- OBJ ----

// A unit cube of quads; each face names its material with usemtl, in an order unlike the library's.
const char* kCubeObj = R"(mtllib cube.mtl
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
v 1 0 1
v 1 1 1
v 0 1 1
usemtl blue
f 1 4 3 2
usemtl red
f 5 6 7 8
usemtl green
f 1 5 8 4
usemtl white
f 2 3 7 6
usemtl yellow
f 1 2 6 5
usemtl cyan
f 4 8 7 3
)";

const char* kCubeMtl = R"(newmtl red
Kd 1 0 0
newmtl green
Kd 0 1 0
d 0.5
newmtl blue
Kd 0 0 1
Tr 0.25
newmtl yellow
Kd 1 1 0
newmtl cyan
Kd 0 1 1
newmtl white
Kd 1 1 1
)";

// ---- glTF ----

std::string view(size_t offset, size_t length)
{
    return R"({"buffer":0,"byteOffset":)" + std::to_string(offset) + R"(,"byteLength":)" + std::to_string(length) + "}";
}

std::string accessor(int bufferView, int componentType, size_t count, const std::string& type, bool normalized = false)
{
    return R"({"bufferView":)" + std::to_string(bufferView) + R"(,"componentType":)" + std::to_string(componentType) +
           R"(,"count":)" + std::to_string(count) + R"(,"type":")" + type + "\"" +
           (normalized ? R"(,"normalized":true)" : "") + "}";
}

// A glTF document: `body` holds the top-level members besides asset and buffers; the one buffer is `bin`, as a
// data URI (or, for a .glb, the BIN chunk).
std::string gltf(const std::string& body, const Bin& bin, bool glb = false)
{
    std::string buffer = R"({"byteLength":)" + std::to_string(bin.size());
    if (!glb)
        buffer += R"(,"uri":"data:application/octet-stream;base64,)" + vox::test::base64(bin.bytes()) + "\"";
    buffer += "}";
    const std::string json = R"({"asset":{"version":"2.0"},"buffers":[)" + buffer + "]," + body + "}";
    return glb ? vox::test::glbContainer(json, bin.bytes()) : json;
}

// The quad (0,0,0) (1,0,0) (1,1,0) (0,1,0) as triangles {0,1,2} {0,2,3}, with TEXCOORD_0 at its corners and, when
// asked for, TEXCOORD_1 and COLOR_0; bufferViews 0.. and accessors 0.. in the order added.
struct QuadDoc
{
    Bin bin;
    std::vector<std::string> views;
    std::vector<std::string> accessors;
    std::string attributes;

    QuadDoc()
    {
        add(bin.add<float>({0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0}), 48, accessor(0, 5126, 4, "VEC3"));
        add(bin.add<uint16_t>({0, 1, 2, 0, 2, 3}), 12, accessor(1, 5123, 6, "SCALAR"));
        attributes = R"("POSITION":0)";
        addAttribute("TEXCOORD_0", bin.add<float>({0, 0, 1, 0, 1, 1, 0, 1}), 32, 5126, "VEC2");
    }
    int add(size_t offset, size_t length, const std::string& accessorJson)
    {
        views.push_back(view(offset, length));
        accessors.push_back(accessorJson);
        return int(accessors.size() - 1);
    }
    void addAttribute(const std::string& name, size_t offset, size_t length, int componentType, const std::string& type,
                      bool normalized = false)
    {
        const int index = int(accessors.size());
        add(offset, length, accessor(index, componentType, 4, type, normalized));
        attributes += ",\"" + name + "\":" + std::to_string(index);
    }
    static std::string join(const std::vector<std::string>& items)
    {
        std::string out;
        for (const std::string& item : items)
            out += (out.empty() ? "" : ",") + item;
        return out;
    }
    // `materials`, `rest`: JSON members ("materials":[...],"textures":[...], ...); `primitiveExtra` goes into the
    // primitive (e.g. "\"material\":0").
    std::string body(const std::string& primitiveExtra, const std::string& rest) const
    {
        return R"("bufferViews":[)" + join(views) + R"(],"accessors":[)" + join(accessors) +
               R"(],"meshes":[{"primitives":[{"attributes":{)" + attributes + R"(},"indices":1)" +
               (primitiveExtra.empty() ? "" : "," + primitiveExtra) +
               R"(}]}],"nodes":[{"mesh":0}],"scene":0,"scenes":[{"nodes":[0]}])" + (rest.empty() ? "" : "," + rest);
    }
    std::string json(const std::string& primitiveExtra, const std::string& rest) const
    {
        return gltf(body(primitiveExtra, rest), bin);
    }
};

// One material whose baseColorTexture is texture 0 of image 0, given by `image` (JSON of the image object).
std::string texturedMaterial(const std::string& image, const std::string& textureInfoExtra = "",
                             const std::string& factor = "[1,1,1,1]")
{
    return R"("materials":[{"name":"tex","pbrMetallicRoughness":{"baseColorFactor":)" + factor +
           R"(,"baseColorTexture":{"index":0)" + textureInfoExtra +
           R"(}}}],"textures":[{"source":0,"sampler":0}],"samplers":[{"wrapS":33071,"wrapT":33648}],"images":[)" +
           image + "]";
}

void expectQuadTexture(const Mesh& mesh, const std::string& source)
{
    ASSERT_EQ(mesh.textures.size(), 1u);
    EXPECT_EQ(mesh.textures[0].source, source);
    EXPECT_EQ(mesh.textures[0].width, 2u);
    EXPECT_EQ(mesh.textures[0].height, 2u);
    EXPECT_EQ(mesh.textures[0].rgba, kTexels);
    ASSERT_EQ(mesh.materials.size(), 1u);
    EXPECT_EQ(mesh.materials[0].name, "tex");
    EXPECT_EQ(mesh.materials[0].baseColorTexture.texture, 0);
    EXPECT_EQ(mesh.materials[0].baseColorTexture.wrapS, Wrap::ClampToEdge);
    EXPECT_EQ(mesh.materials[0].baseColorTexture.wrapT, Wrap::MirroredRepeat);
    EXPECT_EQ(mesh.triangleMaterial, (std::vector<int32_t>{0, 0}));
    EXPECT_EQ(mesh.cornerUv, (std::vector<Uv>{{0, 0}, {1, 0}, {1, 1}, {0, 0}, {1, 1}, {0, 1}}));
}

} // namespace

// ======================================================================= Mesh without attributes

TEST(AttributeLoad, OffTheLoadersFillNothing)
{
    const fs::path dir = vox::test::scratchDir();
    vox::test::writeFile(dir / "cube.mtl", kCubeMtl);
    const fs::path obj = vox::test::writeFile(dir / "cube.obj", kCubeObj);
    const Mesh off = load(obj, LoadOptions{});
    const Mesh on = load(obj);
    EXPECT_EQ(off.positions, on.positions);
    EXPECT_EQ(off.triangles, on.triangles);
    for (const Mesh* m : {&off})
    {
        EXPECT_TRUE(m->materials.empty());
        EXPECT_TRUE(m->textures.empty());
        EXPECT_TRUE(m->triangleMaterial.empty());
        EXPECT_TRUE(m->cornerUv.empty());
        EXPECT_TRUE(m->cornerColor.empty());
    }

    // A glTF whose texture image does not even exist loads as before: nothing of it is read.
    QuadDoc doc;
    doc.addAttribute("COLOR_0", doc.bin.add<float>({1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1}), 48, 5126, "VEC3");
    const fs::path gltfPath =
        vox::test::writeFile(dir / "quad.gltf", doc.json(R"("material":0)", texturedMaterial(R"({"uri":"gone.png"})")));
    const Mesh quad = load(gltfPath, LoadOptions{});
    EXPECT_EQ(quad.triangles, (std::vector<Tri>{{0, 1, 2}, {0, 2, 3}}));
    EXPECT_TRUE(quad.materials.empty());
    EXPECT_TRUE(quad.textures.empty());
    EXPECT_TRUE(quad.triangleMaterial.empty());
    EXPECT_TRUE(quad.cornerUv.empty());
    EXPECT_TRUE(quad.cornerColor.empty());
}

// ======================================================================= OBJ

TEST(ObjAttributes, CubeOfSixMaterialsNumbersThemInLibraryOrder)
{
    const fs::path dir = vox::test::scratchDir();
    vox::test::writeFile(dir / "cube.mtl", kCubeMtl);
    const Mesh mesh = load(vox::test::writeFile(dir / "cube.obj", kCubeObj));
    ASSERT_EQ(mesh.materials.size(), 6u);
    const std::vector<std::string> names = {"red", "green", "blue", "yellow", "cyan", "white"};
    const std::vector<Rgba> colors = {{1, 0, 0, 1}, {0, 1, 0, 0.5f}, {0, 0, 1, 0.75f},
                                      {1, 1, 0, 1}, {0, 1, 1, 1},    {1, 1, 1, 1}};
    for (size_t i = 0; i < 6; ++i)
    {
        EXPECT_EQ(mesh.materials[i].name, names[i]);
        expectNear(mesh.materials[i].baseColor, colors[i], names[i]);
        EXPECT_EQ(mesh.materials[i].baseColorTexture.texture, -1);
    }
    // Faces in file order: blue, red, green, white, yellow, cyan; two triangles each.
    EXPECT_EQ(mesh.triangleMaterial, (std::vector<int32_t>{2, 2, 0, 0, 1, 1, 5, 5, 3, 3, 4, 4}));
    EXPECT_TRUE(mesh.textures.empty());
    EXPECT_TRUE(mesh.cornerUv.empty());
    EXPECT_TRUE(mesh.cornerColor.empty());
}

TEST(ObjAttributes, FacesWithoutAKnownMaterialGetMinusOne)
{
    const fs::path dir = vox::test::scratchDir();
    vox::test::writeFile(dir / "m.mtl", "newmtl a\nKd 0.25 0.5 0.75\n");
    const fs::path path = vox::test::writeFile(dir / "m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"
                                                              "f 1 2 3\nusemtl a\nf 1 2 3\nusemtl nosuch\nf 1 2 3\n");
    const Mesh mesh = load(path);
    ASSERT_EQ(mesh.materials.size(), 1u);
    expectNear(mesh.materials[0].baseColor, {0.25f, 0.5f, 0.75f, 1}, "a");
    EXPECT_EQ(mesh.triangleMaterial, (std::vector<int32_t>{-1, 0, -1}));
}

TEST(ObjAttributes, AMissingLibraryStaysAWarning)
{
    const fs::path dir = vox::test::scratchDir();
    const fs::path path =
        vox::test::writeFile(dir / "m.obj", "mtllib gone.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n");
    const LogCapture log;
    const Mesh mesh = load(path);
    EXPECT_EQ(mesh.triangleCount(), 1u);
    EXPECT_TRUE(mesh.materials.empty());
    EXPECT_TRUE(mesh.triangleMaterial.empty()); // no material at all: every triangle has none
    EXPECT_NE(log.text().find("material library 'gone.mtl' ignored: not found"), std::string::npos) << log.text();
}

TEST(ObjAttributes, MapKdTextureAndFlippedTexCoords)
{
    // The library in a subfolder names its texture relative to itself; map_Kd options clamp, scale and offset.
    const fs::path dir = vox::test::scratchDir();
    fs::create_directories(dir / "materials");
    vox::test::writeFile(dir / "materials" / "tex.png", png(2, 2, kTexels));
    vox::test::writeFile(dir / "materials" / "quad.mtl", "newmtl tinted\nKd 0.5 0.25 1\nmap_Kd tex.png\n"
                                                         "newmtl plain\nd 0.5\nmap_Kd -clamp on -s 2 3 1 -o 0.25 "
                                                         "0.5 0 tex.png\n");
    const fs::path path = vox::test::writeFile(dir / "quad.obj", R"(mtllib materials/quad.mtl
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
vt 0 0
vt 1 0
vt 1 1
vt 0.25 0.75
usemtl plain
f 1/1/1 2/2/1 3/3/1 4/4/1
usemtl tinted
f 1/1 3/3 4/-1
vn 0 0 1
)");
    const Mesh mesh = load(path);
    ASSERT_EQ(mesh.textures.size(), 1u); // one file, decoded once for both materials
    EXPECT_EQ(mesh.textures[0].source, "materials/tex.png");
    EXPECT_EQ(mesh.textures[0].width, 2u);
    EXPECT_EQ(mesh.textures[0].height, 2u);
    EXPECT_EQ(mesh.textures[0].rgba, kTexels);
    ASSERT_EQ(mesh.materials.size(), 2u);
    const vox::Material& tinted = mesh.materials[0];
    expectNear(tinted.baseColor, {0.5f, 0.25f, 1, 1}, "tinted");
    EXPECT_EQ(tinted.baseColorTexture.texture, 0);
    EXPECT_EQ(tinted.baseColorTexture.wrapS, Wrap::Repeat);
    EXPECT_EQ(tinted.baseColorTexture.transform, (std::array<float, 6>{1, 0, 0, 0, 1, 0}));
    // No Kd of its own (after a material with one): white, not tinyobjloader's black.
    const vox::Material& plain = mesh.materials[1];
    expectNear(plain.baseColor, {1, 1, 1, 0.5f}, "plain");
    EXPECT_EQ(plain.baseColorTexture.texture, 0);
    EXPECT_EQ(plain.baseColorTexture.wrapS, Wrap::ClampToEdge);
    EXPECT_EQ(plain.baseColorTexture.wrapT, Wrap::ClampToEdge);
    // u' = 2 u + 0.25; in glTF's v (1 - v): v' = 3 v + (1 - 3 - 0.5).
    EXPECT_EQ(plain.baseColorTexture.transform, (std::array<float, 6>{2, 0, 0.25f, 0, 3, -2.5f}));

    EXPECT_EQ(mesh.triangleMaterial, (std::vector<int32_t>{1, 1, 0}));
    // The quad fans from its first corner: {1,2,3} {1,3,4}; v flipped.
    const std::vector<Uv> uvs = {{0, 1},         {1, 1}, {1, 0}, {0, 1},        {1, 0},
                                 {0.25f, 0.25f}, {0, 1}, {1, 0}, {0.25f, 0.25f}};
    EXPECT_EQ(mesh.cornerUv, uvs);
    EXPECT_TRUE(mesh.cornerColor.empty());
}

TEST(ObjAttributes, CornersWithoutTexCoordsGetZeroAndAWarning)
{
    const fs::path dir = vox::test::scratchDir();
    vox::test::writeFile(dir / "tex.png", png(2, 2, kTexels));
    vox::test::writeFile(dir / "m.mtl", "newmtl t\nmap_Kd tex.png\n");
    // "2/0" and "3/x" would fail the whole file in tinyobjloader; "1//1" has none; vt 9 is out of range.
    const fs::path path = vox::test::writeFile(
        dir / "m.obj",
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.5 0.5\nusemtl t\nf 1//1 2/0 3/x\nf 1/1 2/9 3/1\n");
    const LogCapture log;
    const Mesh mesh = load(path);
    EXPECT_EQ(mesh.cornerUv, (std::vector<Uv>{{0, 0}, {0, 0}, {0, 0}, {0.5f, 0.5f}, {0, 0}, {0.5f, 0.5f}}));
    EXPECT_NE(log.text().find("4 corners of textured faces have no usable texture coordinate"), std::string::npos)
        << log.text();
}

TEST(ObjAttributes, VertexColoursAreDecodedFromSrgb)
{
    const fs::path dir = vox::test::scratchDir();
    const fs::path path = vox::test::writeFile(dir / "c.obj", "v 0 0 0 1 0 0\nv 1 0 0 0 0.5 0\nv 1 1 0 0 0 1\n"
                                                              "v 0 1 0 0.5 0.5 0.5\nf 1 2 3 4\n");
    const Mesh mesh = load(path);
    const float half = srgbDecoded(0.5f);
    EXPECT_NEAR(half, 0.2140411f, 1e-6);
    const Rgba red{1, 0, 0, 1}, green{0, half, 0, 1}, blue{0, 0, 1, 1}, grey{half, half, half, 1};
    const std::vector<Rgba> expected = {red, green, blue, red, blue, grey};
    ASSERT_EQ(mesh.cornerColor.size(), expected.size());
    for (size_t i = 0; i < expected.size(); ++i)
        expectNear(mesh.cornerColor[i], expected[i], "corner " + std::to_string(i));
    EXPECT_TRUE(mesh.cornerUv.empty());
    EXPECT_TRUE(mesh.materials.empty());
    EXPECT_TRUE(mesh.triangleMaterial.empty());

    // Texture coordinates without a textured material are not kept.
    const fs::path uvs = vox::test::writeFile(dir / "uv.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\n");
    EXPECT_TRUE(load(uvs).cornerUv.empty());

    // Off: nothing; with a vertex without colour: none at all (tinyobjloader keeps them only when all have one).
    EXPECT_TRUE(load(path, LoadOptions{}).cornerColor.empty());
    const fs::path partial = vox::test::writeFile(dir / "p.obj", "v 0 0 0 1 0 0\nv 1 0 0\nv 0 1 0 0 0 1\nf 1 2 3\n");
    EXPECT_TRUE(load(partial).cornerColor.empty());
}

TEST(ObjAttributes, VertexColoursPastOneAreRead0To255)
{
    const fs::path dir = vox::test::scratchDir();
    const fs::path path =
        vox::test::writeFile(dir / "c.obj", "v 0 0 0 255 0 0\nv 1 0 0 0 255 0\nv 0 1 0 0 0 51\nf 1 2 3\n");
    const LogCapture log;
    const Mesh mesh = load(path);
    ASSERT_EQ(mesh.cornerColor.size(), 3u);
    expectNear(mesh.cornerColor[0], {1, 0, 0, 1}, "red");
    expectNear(mesh.cornerColor[2], {0, 0, srgbDecoded(0.2f), 1}, "blue");
    EXPECT_NE(log.text().find("read as 0..255"), std::string::npos) << log.text();
}

TEST(ObjAttributes, AMissingOrRefusedTextureIsAnInputError)
{
    const fs::path dir = vox::test::scratchDir();
    vox::test::writeFile(dir / "m.mtl", "newmtl t\nmap_Kd gone.png\n");
    const fs::path path = vox::test::writeFile(dir / "m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl t\n"
                                                              "f 1 2 3\n");
    expectError<vox::InputError>(path, withAttributes(),
                                 "texture 'gone.png' (map_Kd of material 't') cannot be "
                                 "read: not found");
    expectError<vox::InputError>(path, withAttributes(true), "not found"); // missing is not a decoding matter
    EXPECT_EQ(load(path, LoadOptions{}).triangleCount(), 1u);

    // Outside the OBJ's folder unless allowed.
    const fs::path other = dir.parent_path() / (dir.filename().string() + ".elsewhere");
    fs::create_directories(other);
    vox::test::writeFile(other / "t.png", png(2, 2, kTexels));
    vox::test::writeFile(dir / "m.mtl", "newmtl t\nmap_Kd " + (other / "t.png").string() + "\n");
    expectError<vox::InputError>(path, withAttributes(), "outside the folder");
    LoadOptions allowed = withAttributes();
    allowed.allowedDirs = {other.string()};
    EXPECT_EQ(load(path, allowed).textures.size(), 1u);
}

TEST(ObjAttributes, UndecodableTexturesAreUnsupportedUnlessIgnored)
{
    const fs::path dir = vox::test::scratchDir();
    vox::test::writeFile(dir / "bad.png", "\x89PNG\r\n\x1A\n this is not a PNG stream");
    vox::test::writeFile(dir / "t.webp", kWebp);
    vox::test::writeFile(dir / "m.mtl", "newmtl a\nKd 0.5 0.5 0.5\nmap_Kd bad.png\nnewmtl b\nmap_Kd t.webp\n");
    const fs::path path = vox::test::writeFile(dir / "m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\n"
                                                              "f 1 2 3\nusemtl b\nf 1 2 3\n");
    expectError<vox::UnsupportedError>(path, withAttributes(), "texture 'bad.png' cannot be used");
    vox::test::writeFile(dir / "m.mtl", "newmtl b\nmap_Kd t.webp\n");
    expectError<vox::UnsupportedError>(path, withAttributes(), "it is a WebP image");
    expectError<vox::UnsupportedError>(path, withAttributes(), "--ignore-bad-textures");

    vox::test::writeFile(dir / "m.mtl", "newmtl a\nKd 0.5 0.5 0.5\nmap_Kd bad.png\nnewmtl b\nmap_Kd t.webp\n");
    const LogCapture log;
    const Mesh mesh = load(path, withAttributes(true));
    ASSERT_EQ(mesh.materials.size(), 2u);
    EXPECT_TRUE(mesh.textures.empty());
    EXPECT_EQ(mesh.materials[0].baseColorTexture.texture, -1);
    expectNear(mesh.materials[0].baseColor, {0.5f, 0.5f, 0.5f, 1}, "a keeps its Kd");
    EXPECT_EQ(mesh.materials[1].baseColorTexture.texture, -1);
    EXPECT_NE(log.text().find("texture 'bad.png' cannot be used: its header is corrupt"), std::string::npos)
        << log.text();
    EXPECT_NE(log.text().find("texture 't.webp' cannot be used: it is a WebP image"), std::string::npos) << log.text();
}

TEST(ObjAttributes, DecodedTexelsCountAgainstTheInputBudget)
{
    const fs::path dir = vox::test::scratchDir();
    // 256 x 256 of one colour: a few hundred bytes of PNG, 256 KiB of RGBA.
    const std::string big = png(256, 256, std::vector<uint8_t>(256 * 256 * 4, 200));
    vox::test::writeFile(dir / "big.png", big);
    vox::test::writeFile(dir / "m.mtl", "newmtl t\nmap_Kd big.png\n");
    const fs::path path = vox::test::writeFile(dir / "m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl t\n"
                                                              "f 1 2 3\n");
    LoadOptions options = withAttributes(true); // a budget is not a bad texture: not ignored
    options.maxInputBytes = 100000;
    expectError<vox::UnsupportedError>(path, options, "decodes to 262144 bytes of RGBA");
    expectError<vox::UnsupportedError>(path, options, "--max-input-bytes");
    options.maxInputBytes = 300000;
    EXPECT_EQ(load(path, options).textures.at(0).width, 256u);
}

TEST(ObjAttributes, AssimpSpiderWithItsJpegTextures)
{
    // Its library names textures as ".\wal67ar_small.jpg" (Windows separators).
    const Mesh mesh = load(kModels / "OBJ/spider.obj");
    EXPECT_EQ(mesh.triangleMaterial.size(), mesh.triangleCount());
    EXPECT_EQ(mesh.cornerUv.size(), 3 * mesh.triangleCount());
    EXPECT_FALSE(mesh.textures.empty());
    for (const vox::Texture& t : mesh.textures)
    {
        EXPECT_GT(t.width, 0u);
        EXPECT_EQ(t.rgba.size(), size_t(t.width) * t.height * 4) << t.source;
    }
    for (const int32_t m : mesh.triangleMaterial)
        EXPECT_LT(m, int32_t(mesh.materials.size()));
    const Mesh plain = load(kModels / "OBJ/spider.obj", LoadOptions{});
    EXPECT_EQ(plain.triangles, mesh.triangles);
    EXPECT_EQ(plain.positions, mesh.positions);
}

// ======================================================================= glTF

TEST(GltfAttributes, CubeOfSixMaterials)
{
    // Six primitives, one face each, with materials 0..5 in the order 5, 0, 1, 2, 3, 4; one without a material.
    Bin bin;
    std::vector<std::string> views, accessors;
    std::vector<float> positions;
    const float corner[6][4][3] = {
        {{0, 0, 0}, {0, 1, 0}, {1, 1, 0}, {1, 0, 0}}, {{0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}},
        {{0, 0, 0}, {0, 0, 1}, {0, 1, 1}, {0, 1, 0}}, {{1, 0, 0}, {1, 1, 0}, {1, 1, 1}, {1, 0, 1}},
        {{0, 0, 0}, {1, 0, 0}, {1, 0, 1}, {0, 0, 1}}, {{0, 1, 0}, {0, 1, 1}, {1, 1, 1}, {1, 1, 0}},
    };
    std::string primitives;
    std::string materials;
    for (int face = 0; face < 6; ++face)
    {
        const size_t at =
            bin.add<float>({corner[face][0][0], corner[face][0][1], corner[face][0][2], corner[face][1][0],
                            corner[face][1][1], corner[face][1][2], corner[face][2][0], corner[face][2][1],
                            corner[face][2][2], corner[face][3][0], corner[face][3][1], corner[face][3][2]});
        views.push_back(view(at, 48));
        accessors.push_back(accessor(int(views.size() - 1), 5126, 4, "VEC3"));
        const size_t indices = bin.add<uint16_t>({0, 1, 2, 0, 2, 3});
        views.push_back(view(indices, 12));
        accessors.push_back(accessor(int(views.size() - 1), 5123, 6, "SCALAR"));
        const int material = (face + 5) % 6;
        primitives += std::string(face ? "," : "") + R"({"attributes":{"POSITION":)" + std::to_string(2 * face) +
                      R"(},"indices":)" + std::to_string(2 * face + 1) + R"(,"material":)" + std::to_string(material) +
                      "}";
        materials += std::string(face ? "," : "") + R"({"name":"m)" + std::to_string(face) +
                     R"(","pbrMetallicRoughness":{"baseColorFactor":[)" + std::to_string(face / 5.0) + ",0.5," +
                     std::to_string(1 - face / 5.0) + ",1]}}";
    }
    primitives += R"(,{"attributes":{"POSITION":0},"indices":1})";
    const std::string body = R"("bufferViews":[)" + QuadDoc::join(views) + R"(],"accessors":[)" +
                             QuadDoc::join(accessors) + R"(],"meshes":[{"primitives":[)" + primitives +
                             R"(]}],"materials":[)" + materials +
                             R"(],"nodes":[{"mesh":0}],"scene":0,"scenes":[{"nodes":[0]}])";
    const fs::path dir = vox::test::scratchDir();
    for (const bool glb : {false, true})
    {
        const Mesh mesh = load(vox::test::writeFile(dir / (glb ? "cube.glb" : "cube.gltf"), gltf(body, bin, glb)));
        ASSERT_EQ(mesh.materials.size(), 6u);
        for (int i = 0; i < 6; ++i)
        {
            EXPECT_EQ(mesh.materials[size_t(i)].name, "m" + std::to_string(i));
            expectNear(mesh.materials[size_t(i)].baseColor, {float(i / 5.0), 0.5f, float(1 - i / 5.0), 1},
                       "m" + std::to_string(i));
        }
        EXPECT_EQ(mesh.triangleMaterial, (std::vector<int32_t>{5, 5, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, -1, -1}));
        EXPECT_TRUE(mesh.textures.empty());
        EXPECT_TRUE(mesh.cornerUv.empty()); // no material reads a texture
        EXPECT_TRUE(mesh.cornerColor.empty());
    }
}

TEST(GltfAttributes, ExternalPngTexture)
{
    const fs::path dir = vox::test::scratchDir();
    vox::test::writeFile(dir / "my tex.png", png(2, 2, kTexels));
    const QuadDoc doc;
    const Mesh mesh = load(vox::test::writeFile(
        dir / "quad.gltf", doc.json(R"("material":0)", texturedMaterial(R"({"uri":"my%20tex.png"})"))));
    expectQuadTexture(mesh, "my tex.png");
    EXPECT_EQ(mesh.materials[0].baseColorTexture.transform, (std::array<float, 6>{1, 0, 0, 0, 1, 0}));
    EXPECT_TRUE(mesh.cornerColor.empty());
}

TEST(GltfAttributes, GreyAndRgbImagesBecomeRgba)
{
    const fs::path dir = vox::test::scratchDir();
    vox::test::writeFile(dir / "grey.png", png(2, 1, {10, 200}, 1));
    vox::test::writeFile(dir / "rgb.png", png(1, 2, {1, 2, 3, 4, 5, 6}, 3));
    const QuadDoc doc;
    Mesh mesh = load(
        vox::test::writeFile(dir / "a.gltf", doc.json(R"("material":0)", texturedMaterial(R"({"uri":"grey.png"})"))));
    EXPECT_EQ(mesh.textures.at(0).rgba, (std::vector<uint8_t>{10, 10, 10, 255, 200, 200, 200, 255}));
    mesh = load(
        vox::test::writeFile(dir / "b.gltf", doc.json(R"("material":0)", texturedMaterial(R"({"uri":"rgb.png"})"))));
    EXPECT_EQ(mesh.textures.at(0).width, 1u);
    EXPECT_EQ(mesh.textures.at(0).height, 2u);
    EXPECT_EQ(mesh.textures.at(0).rgba, (std::vector<uint8_t>{1, 2, 3, 255, 4, 5, 6, 255}));
}

TEST(GltfAttributes, DataUriAndGlbBufferViewImages)
{
    const fs::path dir = vox::test::scratchDir();
    const std::string image = png(2, 2, kTexels);
    const QuadDoc doc;
    const std::string uri = R"({"uri":"data:image/png;base64,)" + vox::test::base64(image) + "\"}";
    expectQuadTexture(load(vox::test::writeFile(dir / "quad.gltf", doc.json(R"("material":0)", texturedMaterial(uri)))),
                      "quad.gltf image 0 (data URI)");

    QuadDoc glb;
    const size_t at = glb.bin.addBytes(image);
    glb.views.push_back(view(at, image.size()));
    const std::string viewImage =
        R"({"bufferView":)" + std::to_string(glb.views.size() - 1) + R"(,"mimeType":"image/png"})";
    const std::string body = glb.body(R"("material":0)", texturedMaterial(viewImage));
    expectQuadTexture(load(vox::test::writeFile(dir / "quad.glb", gltf(body, glb.bin, true))), "quad.glb image 0");
}

TEST(GltfAttributes, TexCoordSetsAndNormalizedTexCoords)
{
    const fs::path dir = vox::test::scratchDir();
    vox::test::writeFile(dir / "t.png", png(2, 2, kTexels));
    QuadDoc doc;
    // TEXCOORD_1 as normalized u8, TEXCOORD_2 as normalized u16.
    doc.addAttribute("TEXCOORD_1", doc.bin.add<uint8_t>({0, 255, 51, 0, 255, 255, 0, 102}), 8, 5121, "VEC2", true);
    doc.addAttribute("TEXCOORD_2", doc.bin.add<uint16_t>({0, 0, 65535, 0, 65535, 65535, 0, 13107}), 16, 5123, "VEC2",
                     true);
    const std::string image = R"({"uri":"t.png"})";
    Mesh mesh = load(
        vox::test::writeFile(dir / "a.gltf", doc.json(R"("material":0)", texturedMaterial(image, R"(,"texCoord":1)"))));
    EXPECT_EQ(mesh.cornerUv, (std::vector<Uv>{{0, 1}, {0.2f, 0}, {1, 1}, {0, 1}, {1, 1}, {0, 0.4f}}));
    mesh = load(
        vox::test::writeFile(dir / "b.gltf", doc.json(R"("material":0)", texturedMaterial(image, R"(,"texCoord":2)"))));
    EXPECT_EQ(mesh.cornerUv, (std::vector<Uv>{{0, 0}, {1, 0}, {1, 1}, {0, 0}, {1, 1}, {0, 0.2f}}));

    // A set the primitive does not have: (0, 0), with a warning; as no primitive has UVs, cornerUv stays empty,
    // which means (0, 0) at every corner.
    const LogCapture log;
    mesh = load(
        vox::test::writeFile(dir / "c.gltf", doc.json(R"("material":0)", texturedMaterial(image, R"(,"texCoord":7)"))));
    EXPECT_TRUE(mesh.cornerUv.empty());
    EXPECT_NE(log.text().find("has no TEXCOORD_7"), std::string::npos) << log.text();

    // A wrong type is malformed.
    QuadDoc wrong;
    wrong.addAttribute("TEXCOORD_1", wrong.bin.add<uint32_t>({0, 0, 0, 0, 0, 0, 0, 0}), 32, 5125, "VEC2");
    expectError<vox::InputError>(
        vox::test::writeFile(dir / "d.gltf",
                             wrong.json(R"("material":0)", texturedMaterial(image, R"(,"texCoord":1)"))),
        withAttributes(), "TEXCOORD_1 uses accessor 3 of VEC2 UNSIGNED_INT");
}

TEST(GltfAttributes, KhrTextureTransformIsTRS)
{
    const fs::path dir = vox::test::scratchDir();
    vox::test::writeFile(dir / "t.png", png(2, 2, kTexels));
    QuadDoc doc;
    doc.addAttribute("TEXCOORD_1", doc.bin.add<float>({0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f}), 32, 5126,
                     "VEC2");
    // The extension's own example: "only the lower left quadrant of the source image, rotated clockwise 90°".
    const std::string extension =
        R"(,"extensions":{"KHR_texture_transform":{"offset":[0,1],"rotation":1.57079632679,"scale":[0.5,0.5]}})";
    const Mesh mesh = load(vox::test::writeFile(
        dir / "a.gltf", doc.json(R"("material":0)", texturedMaterial(R"({"uri":"t.png"})", extension))));
    const std::array<float, 6>& m = mesh.materials.at(0).baseColorTexture.transform;
    auto apply = [&](float u, float v) { return Uv{m[0] * u + m[1] * v + m[2], m[3] * u + m[4] * v + m[5]}; };
    const std::vector<std::pair<Uv, Uv>> cases = {
        {{0, 0}, {0, 1}}, {{1, 0}, {0, 0.5f}}, {{0, 1}, {0.5f, 1}}, {{1, 1}, {0.5f, 0.5f}}};
    for (const auto& [in, out] : cases)
    {
        const Uv got = apply(in[0], in[1]);
        EXPECT_NEAR(got[0], out[0], 1e-6) << in[0] << "," << in[1];
        EXPECT_NEAR(got[1], out[1], 1e-6) << in[0] << "," << in[1];
    }
    // Scale, then rotate, then offset, exactly: sx cos, sy sin, ox / -sx sin, sy cos, oy.
    const double c = std::cos(0.3), s = std::sin(0.3);
    const std::string all =
        R"(,"extensions":{"KHR_texture_transform":{"offset":[-0.2,-0.1],"rotation":0.3,"scale":[1.5,2],"texCoord":1}})";
    const Mesh second = load(
        vox::test::writeFile(dir / "b.gltf", doc.json(R"("material":0)", texturedMaterial(R"({"uri":"t.png"})", all))));
    EXPECT_EQ(second.materials.at(0).baseColorTexture.transform,
              (std::array<float, 6>{float(c * 1.5), float(s * 2), -0.2f, float(-s * 1.5), float(c * 2), -0.1f}));
    // Its texCoord overrides the textureInfo's (0).
    EXPECT_EQ(second.cornerUv, std::vector<Uv>(6, Uv{0.5f, 0.5f}));

    expectError<vox::InputError>(
        vox::test::writeFile(
            dir / "c.gltf",
            doc.json(R"("material":0)", texturedMaterial(R"({"uri":"t.png"})",
                                                         R"(,"extensions":{"KHR_texture_transform":{"scale":[1]}})"))),
        withAttributes(), "KHR_texture_transform scale is not an array of 2 numbers");
}

TEST(GltfAttributes, VertexColoursFloatAndNormalized)
{
    const fs::path dir = vox::test::scratchDir();
    struct Case
    {
        const char* name;
        std::function<size_t(Bin&)> add;
        size_t bytes;
        int componentType;
        const char* type;
        bool normalized;
        std::vector<Rgba> perVertex;
    };
    const std::vector<Case> cases = {
        {"float3",
         [](Bin& b) {
             return b.add<float>({1, 0, 0, 0, 0.5f, 0, 0, 0, 1, 0.25f, 0.25f, 0.25f});
         },
         48,
         5126,
         "VEC3",
         false,
         {{1, 0, 0, 1}, {0, 0.5f, 0, 1}, {0, 0, 1, 1}, {0.25f, 0.25f, 0.25f, 1}}},
        {"u8x4",
         [](Bin& b) {
             return b.add<uint8_t>({255, 0, 0, 255, 0, 51, 0, 102, 0, 0, 255, 0, 0, 0, 0, 255});
         },
         16,
         5121,
         "VEC4",
         true,
         {{1, 0, 0, 1}, {0, 0.2f, 0, 0.4f}, {0, 0, 1, 0}, {0, 0, 0, 1}}},
        {"u16x4",
         [](Bin& b) {
             return b.add<uint16_t>({65535, 0, 0, 65535, 0, 13107, 0, 26214, 0, 0, 65535, 0, 0, 0, 0, 65535});
         },
         32,
         5123,
         "VEC4",
         true,
         {{1, 0, 0, 1}, {0, 0.2f, 0, 0.4f}, {0, 0, 1, 0}, {0, 0, 0, 1}}},
    };
    for (const Case& c : cases)
    {
        QuadDoc doc;
        doc.addAttribute("COLOR_0", c.add(doc.bin), c.bytes, c.componentType, c.type, c.normalized);
        const Mesh mesh = load(vox::test::writeFile(dir / (std::string(c.name) + ".gltf"), doc.json("", "")));
        const std::vector<size_t> corners = {0, 1, 2, 0, 2, 3};
        ASSERT_EQ(mesh.cornerColor.size(), 6u) << c.name;
        for (size_t i = 0; i < 6; ++i)
            expectNear(mesh.cornerColor[i], c.perVertex[corners[i]], std::string(c.name) + " " + std::to_string(i));
        EXPECT_TRUE(mesh.materials.empty());
        EXPECT_TRUE(mesh.triangleMaterial.empty());
        EXPECT_TRUE(mesh.cornerUv.empty()); // no texture reads them
    }

    // Non-normalized integers are not colours.
    QuadDoc bad;
    bad.addAttribute("COLOR_0", bad.bin.add<uint8_t>({0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0}), 16, 5121,
                     "VEC4");
    expectError<vox::InputError>(vox::test::writeFile(dir / "bad.gltf", bad.json("", "")), withAttributes(),
                                 "COLOR_0 uses accessor 3 of VEC4 UNSIGNED_BYTE");
}

TEST(GltfAttributes, PrimitivesWithoutColoursAreWhiteBesideOnesWith)
{
    // Two nodes place the quad: first a mesh without COLOR_0, then one with it (a mirrored placement, whose winding
    // is flipped: the colours follow their vertices).
    QuadDoc doc;
    const size_t at = doc.bin.add<float>({1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0});
    doc.views.push_back(view(at, 48));
    doc.accessors.push_back(accessor(int(doc.views.size() - 1), 5126, 4, "VEC3"));
    const std::string colorAccessor = std::to_string(doc.accessors.size() - 1);
    const std::string body = R"("bufferViews":[)" + QuadDoc::join(doc.views) + R"(],"accessors":[)" +
                             QuadDoc::join(doc.accessors) +
                             R"(],"meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]},)"
                             R"({"primitives":[{"attributes":{"POSITION":0,"COLOR_0":)" +
                             colorAccessor +
                             R"(},"indices":1}]}],"nodes":[{"mesh":0},{"mesh":1,"scale":[-1,1,1]}],)"
                             R"("scene":0,"scenes":[{"nodes":[0,1]}])";
    const Mesh mesh = load(vox::test::writeFile(vox::test::scratchDir() / "two.gltf", gltf(body, doc.bin)));
    ASSERT_EQ(mesh.triangleCount(), 4u);
    EXPECT_EQ(mesh.triangles[2], (Tri{4, 6, 5})); // mirrored: {0, 2, 1} rebased
    const Rgba white{1, 1, 1, 1}, red{1, 0, 0, 1}, green{0, 1, 0, 1}, blue{0, 0, 1, 1}, black{0, 0, 0, 1};
    EXPECT_EQ(mesh.cornerColor,
              (std::vector<Rgba>{white, white, white, white, white, white, red, blue, green, red, black, blue}));
}

TEST(GltfAttributes, BadTexturesAreUnsupportedUnlessIgnored)
{
    const fs::path dir = vox::test::scratchDir();
    vox::test::writeFile(dir / "t.webp", kWebp);
    vox::test::writeFile(dir / "t.ktx2", kKtx2);
    vox::test::writeFile(dir / "corrupt.png", "\x89PNG\r\n\x1A\n garbage");
    // A valid header, then an image-data chunk whose length claims 2^30 + 23 bytes: stb_image had grown its buffer
    // to that before reading (fuzz_obj finding); refused before it decodes.
    std::string overlong = png(2, 2, kTexels);
    const size_t idat = overlong.find("IDAT");
    ASSERT_NE(idat, std::string::npos);
    overlong[idat - 4] = '\x40';
    vox::test::writeFile(dir / "overlong.png", overlong);
    const QuadDoc doc;
    const std::string factor = "[0.5,0.25,1,1]";
    struct Case
    {
        const char* file;
        std::string rest;
        const char* problem;
    };
    const std::string basisu =
        R"("materials":[{"name":"tex","pbrMetallicRoughness":{"baseColorFactor":[0.5,0.25,1,1],)"
        R"("baseColorTexture":{"index":0}}}],"textures":[{"extensions":{"KHR_texture_basisu":{"source":0}}}],)"
        R"("images":[{"uri":"t.ktx2","mimeType":"image/ktx2"}],"extensionsUsed":["KHR_texture_basisu"],)"
        R"("extensionsRequired":["KHR_texture_basisu"])";
    const std::vector<Case> cases = {
        {"webp.gltf", texturedMaterial(R"({"uri":"t.webp","mimeType":"image/webp"})", "", factor),
         "texture 't.webp' cannot be used: it is a WebP image"},
        {"ktx2.gltf", texturedMaterial(R"({"uri":"t.ktx2","mimeType":"image/ktx2"})", "", factor),
         "texture 't.ktx2' cannot be used: it is a KTX2 image"},
        {"basisu.gltf", basisu,
         "texture 'material 0's baseColorTexture' cannot be used: texture 0 has only a KTX2 (Basis Universal) image "
         "(KHR_texture_basisu) and no PNG or JPEG fallback"},
        {"corrupt.gltf", texturedMaterial(R"({"uri":"corrupt.png"})", "", factor),
         "texture 'corrupt.png' cannot be used: its header is corrupt"},
        {"overlong.gltf", texturedMaterial(R"({"uri":"overlong.png"})", "", factor),
         "texture 'overlong.png' cannot be used: its 'IDAT' chunk claims 1073741"},
        {"mime.gltf", texturedMaterial(R"({"uri":"t.webp","mimeType":"image/x-unknown"})", "", factor),
         "it is a WebP image"},
    };
    for (const Case& c : cases)
    {
        const fs::path path = vox::test::writeFile(dir / c.file, doc.json(R"("material":0)", c.rest));
        expectError<vox::UnsupportedError>(path, withAttributes(), c.problem);
        const LogCapture log;
        const Mesh mesh = load(path, withAttributes(true));
        EXPECT_TRUE(mesh.textures.empty()) << c.file;
        ASSERT_EQ(mesh.materials.size(), 1u) << c.file;
        EXPECT_EQ(mesh.materials[0].baseColorTexture.texture, -1) << c.file;
        expectNear(mesh.materials[0].baseColor, {0.5f, 0.25f, 1, 1}, c.file);
        EXPECT_NE(log.text().find(c.problem), std::string::npos) << log.text();
        EXPECT_NE(log.text().find("ignored (--ignore-bad-textures)"), std::string::npos) << log.text();
        EXPECT_EQ(load(path, LoadOptions{}).triangleCount(), 2u) << c.file;
    }
}

TEST(GltfAttributes, AMissingImageIsAnInputErrorLikeAMissingBuffer)
{
    const fs::path dir = vox::test::scratchDir();
    const QuadDoc doc;
    const fs::path path =
        vox::test::writeFile(dir / "quad.gltf", doc.json(R"("material":0)", texturedMaterial(R"({"uri":"gone.png"})")));
    expectError<vox::InputError>(path, withAttributes(), "image 0 file 'gone.png' cannot be read: not found");
    expectError<vox::InputError>(path, withAttributes(true), "not found");
    const fs::path outside = vox::test::writeFile(
        dir / "outside.gltf", doc.json(R"("material":0)", texturedMaterial(R"({"uri":"../elsewhere.png"})")));
    vox::test::writeFile(dir.parent_path() / "elsewhere.png", png(2, 2, kTexels));
    expectError<vox::InputError>(outside, withAttributes(), "outside the folder");
}

TEST(GltfAttributes, OnlyTexturesOfUsedMaterialsAreDecoded)
{
    // Material 1 (unused) names a missing image: no error, and its texture stays -1.
    const fs::path dir = vox::test::scratchDir();
    vox::test::writeFile(dir / "t.png", png(2, 2, kTexels));
    const QuadDoc doc;
    const std::string rest =
        R"("materials":[{"pbrMetallicRoughness":{"baseColorTexture":{"index":0}}},)"
        R"({"pbrMetallicRoughness":{"baseColorTexture":{"index":1}}}],"textures":[{"source":0},{"source":1}],)"
        R"("images":[{"uri":"t.png"},{"uri":"gone.png"}])";
    const Mesh mesh = load(vox::test::writeFile(dir / "q.gltf", doc.json(R"("material":0)", rest)));
    ASSERT_EQ(mesh.materials.size(), 2u);
    EXPECT_EQ(mesh.textures.size(), 1u);
    EXPECT_EQ(mesh.materials[0].baseColorTexture.texture, 0);
    EXPECT_EQ(mesh.materials[1].baseColorTexture.texture, -1);
    EXPECT_EQ(mesh.triangleMaterial, (std::vector<int32_t>{0, 0}));
}

TEST(GltfAttributes, TextureLimits)
{
    const fs::path dir = vox::test::scratchDir();
    const QuadDoc doc;
    // Over the side limit (only the header is read): a bad texture.
    std::string wide = png(1, 1, {1, 2, 3, 4});
    const uint32_t side = 20000;
    for (int i = 0; i < 4; ++i)
        wide[16 + i] = char((side >> (24 - 8 * i)) & 0xFF); // IHDR width, big-endian (its CRC is then wrong)
    vox::test::writeFile(dir / "wide.png", wide);
    const fs::path widePath =
        vox::test::writeFile(dir / "wide.gltf", doc.json(R"("material":0)", texturedMaterial(R"({"uri":"wide.png"})")));
    // stb_image checks the chunk CRC only when asked to; either way the image is refused before any decoding.
    expectError<vox::UnsupportedError>(widePath, withAttributes(),
                                       "texture 'wide.png' cannot be used: it is 20000 x 1 texels, over the limit of "
                                       "16384 a side");

    // The budget: the texels of a 256 x 256 image (256 KiB) do not fit in 100 kB.
    vox::test::writeFile(dir / "big.png", png(256, 256, std::vector<uint8_t>(256 * 256 * 4, 7)));
    const fs::path bigPath =
        vox::test::writeFile(dir / "big.gltf", doc.json(R"("material":0)", texturedMaterial(R"({"uri":"big.png"})")));
    LoadOptions options = withAttributes(true);
    options.maxInputBytes = 100000;
    expectError<vox::UnsupportedError>(bigPath, options, "raise it with --max-input-bytes");
}

TEST(GltfAttributes, MalformedMaterialReferencesAreInputErrors)
{
    const fs::path dir = vox::test::scratchDir();
    const QuadDoc doc;
    expectError<vox::InputError>(vox::test::writeFile(dir / "a.gltf", doc.json(R"("material":3)", "")),
                                 withAttributes(), "uses material 3, which does not exist");
    expectError<vox::InputError>(
        vox::test::writeFile(
            dir / "b.gltf",
            doc.json(R"("material":0)", R"("materials":[{"pbrMetallicRoughness":{"baseColorTexture":{"index":4}}}])")),
        withAttributes(), "uses texture 4, which does not exist");
    // Off, none of it is read.
    EXPECT_EQ(load(dir / "a.gltf", LoadOptions{}).triangleCount(), 2u);
}

TEST(GltfAttributes, AssimpBoxTexturedInAllThreeStorages)
{
    // The same box and CesiumLogoFlat.png (211 x 211, a palette PNG), as an external file, a data URI and a .glb
    // (only the first has a sampler of other wrap modes than REPEAT).
    const Mesh external = load(kModels / "glTF2/BoxTextured-glTF/BoxTextured.gltf");
    const Mesh embedded = load(kModels / "glTF2/BoxTextured-glTF-Embedded/BoxTextured.gltf");
    const Mesh binary = load(kModels / "glTF2/BoxTextured-glTF-Binary/BoxTextured.glb");
    for (const Mesh* mesh : {&external, &embedded, &binary})
    {
        ASSERT_EQ(mesh->textures.size(), 1u);
        EXPECT_EQ(mesh->textures[0].width, 211u);
        EXPECT_EQ(mesh->textures[0].height, 211u);
        EXPECT_EQ(mesh->textures[0].rgba, external.textures[0].rgba);
        ASSERT_EQ(mesh->materials.size(), 1u);
        EXPECT_EQ(mesh->materials[0].baseColorTexture.texture, 0);
        EXPECT_EQ(mesh->triangleMaterial, std::vector<int32_t>(12, 0));
        EXPECT_EQ(mesh->cornerUv, external.cornerUv);
        EXPECT_EQ(mesh->cornerUv.size(), 36u);
    }
    EXPECT_EQ(external.materials[0].baseColorTexture.wrapS, Wrap::MirroredRepeat);
    EXPECT_EQ(external.materials[0].baseColorTexture.wrapT, Wrap::ClampToEdge);
    EXPECT_EQ(binary.materials[0].baseColorTexture.wrapS, Wrap::Repeat);
    EXPECT_EQ(external.textures[0].source, "CesiumLogoFlat.png");
    EXPECT_EQ(embedded.textures[0].source, "BoxTextured.gltf image 0 (data URI)");
    EXPECT_EQ(binary.textures[0].source, "BoxTextured.glb image 0");
}

TEST(GltfAttributes, AssimpTextureTransformTest)
{
    const Mesh mesh = load(kModels / "glTF2/textureTransform/TextureTransformTest.gltf");
    ASSERT_EQ(mesh.materials.size(), 9u);
    EXPECT_EQ(mesh.textures.size(), 5u);
    EXPECT_EQ(mesh.materials[0].baseColorTexture.transform, (std::array<float, 6>{1, 0, 0.5f, 0, 1, 0}));
    const float c = float(std::cos(0.39269908169872414)), s = float(std::sin(0.39269908169872414));
    EXPECT_EQ(mesh.materials[3].baseColorTexture.transform, (std::array<float, 6>{c, s, 0, -s, c, 0}));
    EXPECT_EQ(mesh.materials[4].baseColorTexture.transform, (std::array<float, 6>{1.5f, 0, 0, 0, 1.5f, 0}));
    EXPECT_EQ(mesh.materials[6].baseColorTexture.wrapS, Wrap::Repeat); // no sampler
}
