// fuzz_seeds OUT [MODELS...]: writes the seed corpora of the fuzz targets, one folder per target under OUT:
// small meshes of every form the loaders handle (the cases io_loader_test.cpp writes), voxel files written by the
// project's own writers, and the OBJ / glTF / GLB files found under each MODELS folder (assimp-testmodels), each
// bundled with the .mtl / .bin files it names as companion parts (fuzz_support.h). Seeds over kMaxSeedBytes are
// left out: scripts/fuzz.sh runs with -max_len at that size.
#include "fuzz_support.h"

#include "../base64.h"

#include "core/error.h"
#include "core/voxel_set.h"

#include <stb_image_write.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace fs = std::filesystem;
using Companions = std::vector<std::pair<std::string, std::string>>;

namespace
{

constexpr size_t kMaxSeedBytes = 64 * 1024;

fs::path gOut;
std::map<std::string, int> gCount;

void seed(const std::string& target, const std::string& name, const std::string& bytes)
{
    // voxelize's .nvdb files hold a ~300 KB marker grid (io/nvdb_io.cpp): that target takes seeds up to 1 MiB
    // (scripts/fuzz.sh gives it -max_len to match).
    if (bytes.size() > (target == "nvdb" ? size_t(1) << 20 : kMaxSeedBytes))
        return;
    const fs::path dir = gOut / target;
    fs::create_directories(dir);
    std::ofstream(dir / name, std::ios::binary) << bytes;
    ++gCount[target];
}

std::string readFile(const fs::path& path)
{
    std::ifstream in(path, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

template <typename T> void put(std::string& out, T v)
{
    out.append(reinterpret_cast<const char*>(&v), sizeof v);
}

using vox::test::base64;

// ---- OBJ

void objSeeds()
{
    const std::string tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    seed("obj", "triangle.obj", tri);
    seed("obj", "shapes.obj", R"(# comment
o quad
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
vt 0 0
vt 1 0
vt 1 1
vn 0 0 1
f 1/1/1 2/2/1 3/3/1 4//1
g concave
v 0 0 1
v 2 0 1
v 2 2 1
v 1 0.5 1
v 0 2 1
f 5 6 7 8 9
s 1
f -3 -2 -1
l 1 2 3
p 4
)");
    seed("obj", "crlf-bom.obj", "\xEF\xBB\xBFv 0 0 0\r\nv\t1 0 0\rv 0 1 0\n\tf\t1  2\t3 \r\nf 1 2\r\n");
    std::string utf16 = "\xFF\xFE";
    for (char c : tri)
        utf16 += std::string{c, '\0'};
    seed("obj", "utf16le.obj", utf16);
    seed("obj", "colors-numbers.obj",
         "v 0 0 0 1 0 0\nv 1e0 0 0 0 1 0\nv 0 .1E+1 -0 0 0 1\nv nan inf -inf\nf 1 2 3\nf 1 2 4\n");
    seed("obj", "materials.obj",
         vox::fuzz::joinParts("mtllib m.mtl\nusemtl red\n" + tri + "usemtl blue\nusemtl missing\nf 3 2 1\n",
                              {{"m.mtl", "newmtl red\nKd 1 0 0\nmap_Kd red.png\nnewmtl blue\nKd 0 0 1\nd 0.5\n"}}));
    seed("obj", "errors.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\nf 0 1 2\nf -4 1 2\n");
}

// ---- glTF

// One triangle: positions (36 bytes), then indices of `indexType`, padded to 4 bytes.
std::string triangleBin(int indexType)
{
    std::string bin;
    for (float f : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f})
        put(bin, f);
    for (uint32_t i = 0; i < 3; ++i)
    {
        if (indexType == 5121)
            put(bin, uint8_t(i));
        else if (indexType == 5123)
            put(bin, uint16_t(i));
        else
            put(bin, i);
    }
    while (bin.size() % 4)
        bin += '\0';
    return bin;
}

std::string gltfJson(const std::string& body, const std::string& uri, size_t byteLength)
{
    std::string buffer =
        "{\"byteLength\":" + std::to_string(byteLength) + (uri.empty() ? "" : ",\"uri\":\"" + uri + "\"") + "}";
    return "{\"asset\":{\"version\":\"2.0\"},\"buffers\":[" + buffer + "]," + body + "}";
}

std::string triangleBody(int indexType, int indexBytes)
{
    return R"("bufferViews":[{"buffer":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":)" +
           std::to_string(indexBytes) +
           R"(}],"accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},)"
           R"({"bufferView":1,"componentType":)" +
           std::to_string(indexType) +
           R"(,"count":3,"type":"SCALAR"}],"meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]}],)"
           R"("nodes":[{"mesh":0}],"scene":0,"scenes":[{"nodes":[0]}])";
}

std::string glb(const std::string& json, const std::string& bin)
{
    std::string j = json;
    while (j.size() % 4)
        j += ' ';
    std::string b = bin;
    while (b.size() % 4)
        b += '\0';
    std::string out = "glTF";
    put(out, uint32_t(2));
    put(out, uint32_t(12 + 8 + j.size() + (b.empty() ? 0 : 8 + b.size())));
    put(out, uint32_t(j.size()));
    out += "JSON" + j;
    if (!b.empty())
    {
        put(out, uint32_t(b.size()));
        out += std::string("BIN\0", 4) + b;
    }
    return out;
}

void gltfSeeds()
{
    for (int type : {5121, 5123, 5125})
    {
        const int bytes = 3 * (type == 5121 ? 1 : type == 5123 ? 2 : 4);
        const std::string bin = triangleBin(type);
        const std::string body = triangleBody(type, bytes);
        const std::string t = std::to_string(type);
        seed("gltf", "external-" + t + ".gltf",
             vox::fuzz::joinParts(gltfJson(body, "b.bin", bin.size()), {{"b.bin", bin}}));
        seed("gltf", "data-uri-" + t + ".gltf",
             gltfJson(body, "data:application/octet-stream;base64," + base64(bin), bin.size()));
        seed("glb", "triangle-" + t + ".glb", glb(gltfJson(body, "", bin.size()), bin));
    }
    const std::string bin = triangleBin(5123);
    seed("glb", "external.glb",
         vox::fuzz::joinParts(glb(gltfJson(triangleBody(5123, 6), "b.bin", bin.size()), ""), {{"b.bin", bin}}));

    // Node graph: TRS, matrix, children, an instanced mesh, several scenes.
    const std::string positions = R"("bufferViews":[{"buffer":0,"byteLength":36}],)"
                                  R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}],)";
    const std::string tree =
        positions + R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],)"
                    R"("nodes":[{"translation":[10,0,0],"rotation":[0,0,1,0],"scale":[2,2,2],"children":[1,2]},)"
                    R"({"matrix":[0,1,0,0, -1,0,0,0, 0,0,1,0, 0,0,5,1],"mesh":0},{"mesh":0,"scale":[-1,1,1]}],)"
                    R"("scene":1,"scenes":[{"nodes":[]},{"nodes":[0]}])";
    const std::string pos = triangleBin(5123).substr(0, 36);
    seed("gltf", "tree.gltf", vox::fuzz::joinParts(gltfJson(tree, "b.bin", 36), {{"b.bin", pos}}));
    seed("glb", "tree.glb", glb(gltfJson(tree, "", 36), pos));

    // Every primitive mode on six vertices, no indices.
    std::string six;
    for (int v = 0; v < 6; ++v)
        for (float f : {float(v % 2), float(v / 2), float(v % 3) * 0.5f})
            put(six, f);
    for (int mode = 0; mode <= 6; ++mode)
    {
        const std::string body = R"("bufferViews":[{"buffer":0,"byteLength":72}],)"
                                 R"("accessors":[{"bufferView":0,"componentType":5126,"count":6,"type":"VEC3"}],)"
                                 R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"mode":)" +
                                 std::to_string(mode) + R"(}]}],"nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}])";
        seed("gltf", "mode-" + std::to_string(mode) + ".gltf",
             vox::fuzz::joinParts(gltfJson(body, "b.bin", six.size()), {{"b.bin", six}}));
    }

    // Interleaved positions (byteStride 16) and a sparse accessor over a zero-filled base.
    std::string strided;
    for (float f : {0.f, 0.f, 0.f, 9.f, 1.f, 0.f, 0.f, 9.f, 0.f, 1.f, 0.f, 9.f})
        put(strided, f);
    std::string sparse = strided;
    for (uint16_t i : {uint16_t(1), uint16_t(2)})
        put(sparse, i);
    for (float f : {2.f, 0.f, 0.f, 0.f, 2.f, 0.f})
        put(sparse, f);
    const std::string sparseBody =
        R"("bufferViews":[{"buffer":0,"byteLength":48,"byteStride":16},{"buffer":0,"byteOffset":48,"byteLength":4},)"
        R"({"buffer":0,"byteOffset":52,"byteLength":24}],)"
        R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"},)"
        R"({"componentType":5126,"count":3,"type":"VEC3","sparse":{"count":2,)"
        R"("indices":{"bufferView":1,"componentType":5123},"values":{"bufferView":2}}}],)"
        R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}},{"attributes":{"POSITION":1}}]}],)"
        R"("nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}],"scene":0)";
    seed("gltf", "strided-sparse.gltf",
         vox::fuzz::joinParts(gltfJson(sparseBody, "b.bin", sparse.size()), {{"b.bin", sparse}}));
    seed("glb", "strided-sparse.glb", glb(gltfJson(sparseBody, "", sparse.size()), sparse));

    // KHR_mesh_quantization: normalized shorts, stride 8.
    std::string quant;
    for (int16_t s : {int16_t(0), int16_t(0), int16_t(0), int16_t(0), int16_t(32767), int16_t(0), int16_t(0),
                      int16_t(0), int16_t(0), int16_t(-32767), int16_t(0), int16_t(0)})
        put(quant, s);
    const std::string quantBody =
        R"("extensionsUsed":["KHR_mesh_quantization","KHR_materials_unlit"],)"
        R"("extensionsRequired":["KHR_mesh_quantization"],)"
        R"("bufferViews":[{"buffer":0,"byteLength":24,"byteStride":8}],)"
        R"("accessors":[{"bufferView":0,"componentType":5122,"normalized":true,"count":3,"type":"VEC3"}],)"
        R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}])";
    seed("gltf", "quantized.gltf",
         vox::fuzz::joinParts(gltfJson(quantBody, "b.bin", quant.size()), {{"b.bin", quant}}));
}

// ---- surface attributes (checkMeshLoads loads every mesh seed with attributes too)

// A 2 x 2 RGBA PNG, written by stb_image_write.
std::string tinyPng()
{
    const uint8_t texels[16] = {255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 128, 128, 128, 64};
    std::string out;
    stbi_write_png_to_func(
        [](void* context, void* data, int size)
        { static_cast<std::string*>(context)->append(static_cast<const char*>(data), size_t(size)); },
        &out, 2, 2, 4, texels, 8);
    return out;
}

void attributeSeeds()
{
    const std::string png = tinyPng();
    seed(
        "obj", "textured.obj",
        vox::fuzz::joinParts("mtllib m.mtl\nv 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 1 1 0 0 0 1\nv 0 1 0 0.5 0.5 0.5\n"
                             "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl t\nf 1/1/1 2/2/1 3/3/1 4/4/1\nusemtl c\nf 1/1 3/3 "
                             "4/-1\n",
                             {{"m.mtl", "newmtl c\nKd 0.5 0.25 1\nTr 0.5\nmap_Kd t.png\nnewmtl t\nmap_Kd -clamp on "
                                        "-s 2 2 1 -o 0.5 0 0 t.png\n"},
                              {"t.png", png}}));

    // A quad with TEXCOORD_0 (float), TEXCOORD_1 (normalized u8) and COLOR_0 (normalized u16); its image external, a
    // data URI or (.glb) in a bufferView.
    std::string bin;
    for (float f : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 1.f, 1.f, 0.f, 0.f, 1.f, 0.f})
        put(bin, f);
    for (uint16_t i : {0, 1, 2, 0, 2, 3})
        put(bin, i);
    for (float f : {0.f, 0.f, 1.f, 0.f, 1.f, 1.f, 0.f, 1.f})
        put(bin, f);
    for (uint8_t b : {0, 0, 255, 0, 255, 255, 0, 255})
        put(bin, b);
    for (uint16_t c : {65535, 0, 0, 65535, 0, 65535, 0, 65535, 0, 0, 65535, 0, 0, 0, 0, 65535})
        put(bin, c);
    const std::string views =
        R"({"buffer":0,"byteLength":48},{"buffer":0,"byteOffset":48,"byteLength":12},)"
        R"({"buffer":0,"byteOffset":60,"byteLength":32},{"buffer":0,"byteOffset":92,"byteLength":8},)"
        R"({"buffer":0,"byteOffset":100,"byteLength":32})";
    const auto body = [&](const std::string& image, const std::string& extraViews)
    {
        return R"("bufferViews":[)" + views + extraViews +
               R"(],"accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3"},)"
               R"({"bufferView":1,"componentType":5123,"count":6,"type":"SCALAR"},)"
               R"({"bufferView":2,"componentType":5126,"count":4,"type":"VEC2"},)"
               R"({"bufferView":3,"componentType":5121,"normalized":true,"count":4,"type":"VEC2"},)"
               R"({"bufferView":4,"componentType":5123,"normalized":true,"count":4,"type":"VEC4"}],)"
               R"("meshes":[{"primitives":[{"attributes":{"POSITION":0,"TEXCOORD_0":2,"TEXCOORD_1":3,"COLOR_0":4},)"
               R"("indices":1,"material":0},{"attributes":{"POSITION":0},"indices":1}]}],)"
               R"("materials":[{"pbrMetallicRoughness":{"baseColorFactor":[1,0.5,0.5,1],"baseColorTexture":{"index":0,)"
               R"("texCoord":1,"extensions":{"KHR_texture_transform":{"offset":[0,1],"rotation":1.5708,)"
               R"("scale":[0.5,0.5],"texCoord":0}}}}}],)"
               R"("textures":[{"source":0,"sampler":0}],"samplers":[{"wrapS":33071,"wrapT":33648}],"images":[)" +
               image + R"(],"nodes":[{"mesh":0}],"scene":0,"scenes":[{"nodes":[0]}])";
    };
    seed("gltf", "textured-external.gltf",
         vox::fuzz::joinParts(gltfJson(body(R"({"uri":"t.png"})", ""), "b.bin", bin.size()),
                              {{"b.bin", bin}, {"t.png", png}}));
    seed("gltf", "textured-data-uri.gltf",
         vox::fuzz::joinParts(
             gltfJson(body(R"({"uri":"data:image/png;base64,)" + base64(png) + "\"}", ""), "b.bin", bin.size()),
             {{"b.bin", bin}}));
    std::string glbBin = bin;
    while (glbBin.size() % 4)
        glbBin += '\0';
    const size_t imageAt = glbBin.size();
    glbBin += png;
    const std::string imageView = R"(,{"buffer":0,"byteOffset":)" + std::to_string(imageAt) + R"(,"byteLength":)" +
                                  std::to_string(png.size()) + "}";
    seed("glb", "textured.glb",
         glb(gltfJson(body(R"({"bufferView":5,"mimeType":"image/png"})", imageView), "", glbBin.size()), glbBin));
}

// ---- voxel files, through the project's writers

void voxelSeeds(const fs::path& scratch)
{
    struct Case
    {
        std::string name;
        vox::GridSpec grid;
        std::vector<vox::Vec3i> voxels;
        vox::Metadata meta;
    };
    std::vector<Case> cases;
    cases.push_back({"empty", {{0, 0, 0}, 1.0, {4, 4, 4}}, {}, {}});
    cases.push_back({"one", {{-1.5, 2, 0.25}, 0.5, {3, 2, 1}}, {{2, 1, 0}}, {}});
    Case spread{"spread", {{-10, -10, -10}, 0.25, {20, 9, 17}}, {}, {}};
    for (int x : {0, 7, 8, 19})
        for (int y : {0, 8})
            for (int z : {0, 9, 16})
                spread.voxels.push_back({x, y, z});
    spread.meta.set("mode", "edge");
    spread.meta.set("inputs", "a b.obj");
    spread.meta.set("note", "line one\nline two \\ backslash\r");
    cases.push_back(spread);
    Case brick{"brick", {{0, 0, 0}, 1e-3, {9, 8, 8}}, {}, {}};
    for (int x = 0; x < 8; ++x)
        for (int y = 0; y < 8; ++y)
            for (int z = 0; z < 8; ++z)
                if ((x + y + z) % 3 != 0)
                    brick.voxels.push_back({x + 1, y, z});
    brick.meta.set("samples", "4");
    cases.push_back(brick);

    fs::create_directories(scratch);
    for (const Case& c : cases)
    {
        const vox::VoxelSet set = vox::VoxelSet::fromVoxels(c.grid, c.voxels);
        vox::io::writeVoxels((scratch / "in.vdb").string(), vox::Format::Vdb, set, c.meta);
        seed("vdb", c.name + ".vdb", readFile(scratch / "in.vdb"));
        vox::io::writeVoxels((scratch / "in.ply").string(), vox::Format::Ply, set, c.meta);
        seed("ply", c.name + ".ply", readFile(scratch / "in.ply"));
        // The formats of issue 12; .vox and .nvdb also with colour (below, with the other attributes).
        for (const auto& [format, ext] : {std::pair{vox::Format::Binvox, std::string("binvox")},
                                          std::pair{vox::Format::Vox, std::string("vox")},
                                          std::pair{vox::Format::Nvdb, std::string("nvdb")}})
        {
            vox::io::writeVoxels((scratch / ("in." + ext)).string(), format, set, c.meta);
            seed(ext, c.name + "." + ext, readFile(scratch / ("in." + ext)));
        }
        vox::io::writeVoxels((scratch / "in.nhdr").string(), vox::Format::Raw, set, c.meta);
        seed("nhdr", c.name + ".nhdr",
             vox::fuzz::joinParts(readFile(scratch / "in.nhdr"), {{"in.raw", readFile(scratch / "in.raw")}}));

        // The same with every attribute (issue 9): the .vdb's colour, normal and material grids, the .ply's extra
        // properties, the RGBA .raw with its normal and material volumes.
        vox::VoxelAttributes attrs;
        attrs.mask = vox::kAttrColor | vox::kAttrNormal | vox::kAttrMaterial;
        for (uint64_t i = 0; i < set.count(); ++i)
        {
            const float t = float(i % 17) / 16.0f;
            attrs.color.push_back({t, 1.0f - t, 0.5f, 1.0f});
            attrs.normal.push_back({i % 3 == 0 ? 1.0f : 0.0f, i % 3 == 1 ? -1.0f : 0.0f, i % 3 == 2 ? 1.0f : 0.0f});
            attrs.material.push_back(int32_t(i % 4) - 1);
        }
        vox::io::writeVoxels((scratch / "in.vdb").string(), vox::Format::Vdb, set, attrs, c.meta);
        seed("vdb", c.name + "-attributes.vdb", readFile(scratch / "in.vdb"));
        vox::io::writeVoxels((scratch / "in.ply").string(), vox::Format::Ply, set, attrs, c.meta);
        seed("ply", c.name + "-attributes.ply", readFile(scratch / "in.ply"));
        vox::io::writeVoxels((scratch / "in.vox").string(), vox::Format::Vox, set, attrs, c.meta);
        seed("vox", c.name + "-attributes.vox", readFile(scratch / "in.vox"));
        vox::io::writeVoxels((scratch / "in.nvdb").string(), vox::Format::Nvdb, set, attrs, c.meta);
        seed("nvdb", c.name + "-attributes.nvdb", readFile(scratch / "in.nvdb"));
        vox::io::writeVoxels((scratch / "in.nhdr").string(), vox::Format::Raw, set, attrs, c.meta);
        seed("nhdr", c.name + "-attributes.nhdr",
             vox::fuzz::joinParts(readFile(scratch / "in.nhdr"),
                                  {{"in.raw", readFile(scratch / "in.raw")},
                                   {"in.normal.nhdr", readFile(scratch / "in.normal.nhdr")},
                                   {"in.normal.raw", readFile(scratch / "in.normal.raw")},
                                   {"in.material.nhdr", readFile(scratch / "in.material.nhdr")},
                                   {"in.material.raw", readFile(scratch / "in.material.raw")}}));
    }
    // Headers from other tools: no grid_* keys, spacings instead of space directions, a second data file name.
    std::string raw(2 * 3 * 4, '\0');
    raw[5] = raw[17] = char(255);
    seed("nhdr", "foreign.nhdr",
         vox::fuzz::joinParts("NRRD0005\n# other tool\ntype: unsigned char\ndimension: 3\nsizes: 2 3 4\n"
                              "spacings: 0.5 0.5 0.5\nendian: little\nencoding: raw\ndatafile: data.bin\n",
                              {{"data.bin", raw}}));
    seed("nhdr", "directions.nhdr",
         vox::fuzz::joinParts("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 3 4\nspace: left-posterior-superior\n"
                              "space directions: (2, 0, 0) (0,2,0) (0,0,2)\nspace origin: (1,2,3)\nencoding: raw\n"
                              "data file: in.raw\nkey:=value\n",
                              {{"in.raw", raw}}));
}

// ---- STL, PLY meshes, OFF: a quad and a triangle in each form, with colours where the format has them

void faceFormatSeeds()
{
    const float corners[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 1}};
    const int triangles[2][3] = {{0, 1, 2}, {0, 2, 3}};
    std::string ascii = "solid seed\n";
    std::string binary(80, '\0');
    put(binary, uint32_t(2));
    for (const auto& t : triangles)
    {
        ascii += " facet normal 0 0 1\n  outer loop\n";
        for (int k = 0; k < 3; ++k)
            put(binary, 0.0f);
        for (const int v : t)
        {
            ascii += "   vertex " + std::to_string(corners[v][0]) + " " + std::to_string(corners[v][1]) + " " +
                     std::to_string(corners[v][2]) + "\n";
            for (const float c : corners[v])
                put(binary, c);
        }
        put(binary, uint16_t(0));
        ascii += "  endloop\n endfacet\n";
    }
    seed("stl", "quad-ascii.stl", ascii + "endsolid seed\nsolid two\nendsolid\n");
    seed("stl", "quad-binary.stl", binary);
    seed("stl", "quad-binary-solid.stl", "solid" + binary.substr(5));

    const std::string plyHead = "element vertex 4\nproperty float x\nproperty double y\nproperty short z\n"
                                "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty float alpha\n"
                                "element face 2\nproperty list uchar int vertex_indices\nproperty ushort flags\n"
                                "element edge 1\nproperty list int uint vertex_indices\nend_header\n";
    std::string plyAscii = "ply\nformat ascii 1.0\ncomment seed\n" + plyHead;
    std::string plyBinary = "ply\nformat binary_little_endian 1.0\n" + plyHead;
    for (const auto& c : corners)
    {
        plyAscii += std::to_string(c[0]) + " " + std::to_string(c[1]) + " " + std::to_string(int(c[2])) +
                    " 255 128 0 0.5\n";
        put(plyBinary, c[0]);
        put(plyBinary, double(c[1]));
        put(plyBinary, int16_t(c[2]));
        plyBinary += "\xff\x80";
        plyBinary += '\0';
        put(plyBinary, 0.5f);
    }
    plyAscii += "4 0 1 2 3 7\n3 0 2 3 0\n2 0 1\n";
    for (const int n : {4, 3})
    {
        plyBinary += char(n);
        for (int k = 0; k < n; ++k)
            put(plyBinary, int32_t(k));
        put(plyBinary, uint16_t(7));
    }
    put(plyBinary, int32_t(2));
    put(plyBinary, uint32_t(0));
    put(plyBinary, uint32_t(1));
    seed("ply_mesh", "quad-ascii.ply", plyAscii);
    seed("ply_mesh", "quad-little.ply", plyBinary);
    seed("ply_mesh", "points.ply", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                                   "property float z\nend_header\n0 0 0\n1 1 1\n");

    seed("off", "quad.off", "OFF\n# seed\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 1\n4 0 1 2 3\n2 0 1\n");
    seed("off", "quad-color.off",
         "COFF\n4 1 0\n0 0 0 255 0 0\n1 0 0 0 255 0 255\n1 1 0 0 0 255\n0 1 1 9 9 9\n4 0 1 2 3 1 1 1\n");
    seed("off", "modelnet.off", "OFF4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 1\n3 0 1 2\n");
    seed("off", "cnoff.off", "CNOFF 3 1\n0 0 0 0 0 1 0.5 0.5 0.5 1\n1 0 0 0 0 1 1 1 1 1\n0 1 0 0 0 1 0 0 0 1\n3 0 1 2\n");
}

// ---- assimp-testmodels (or any folder of models)

std::string lower(std::string s)
{
    for (char& c : s)
        if (c >= 'A' && c <= 'Z')
            c = char(c - 'A' + 'a');
    return s;
}

// Companion files a model names: OBJ "mtllib" lines, glTF buffer uris (images are never read).
std::vector<std::string> companionNames(const std::string& text, bool obj)
{
    std::vector<std::string> names;
    std::istringstream lines(text);
    std::string line;
    if (obj)
    {
        while (std::getline(lines, line))
        {
            std::istringstream words(line);
            std::string word;
            if (words >> word && word == "mtllib")
                while (words >> word)
                    names.push_back(word);
        }
        return names;
    }
    for (size_t at = text.find("\"uri\""); at != std::string::npos; at = text.find("\"uri\"", at + 5))
    {
        const size_t open = text.find('"', text.find(':', at + 5));
        const size_t close = open == std::string::npos ? open : text.find('"', open + 1);
        if (close == std::string::npos)
            break;
        const std::string uri = text.substr(open + 1, close - open - 1);
        if (lower(uri).ends_with(".bin"))
            names.push_back(uri);
    }
    return names;
}

void modelSeeds(const fs::path& root)
{
    std::error_code ec;
    for (auto it = fs::recursive_directory_iterator(root, ec); !ec && it != fs::recursive_directory_iterator();
         it.increment(ec))
    {
        if (!it->is_regular_file(ec) || it->file_size(ec) > kMaxSeedBytes)
            continue;
        const std::string ext = lower(it->path().extension().string());
        const std::string target = ext == ".obj"    ? "obj"
                                   : ext == ".gltf" ? "gltf"
                                   : ext == ".glb"  ? "glb"
                                   : ext == ".stl"  ? "stl"
                                   : ext == ".ply"  ? "ply_mesh"
                                   : ext == ".off"  ? "off"
                                                    : "";
        if (target.empty())
            continue;
        const std::string text = readFile(it->path());
        Companions companions;
        for (const std::string& name :
             target == "obj" || target == "gltf" || target == "glb" ? companionNames(text, target == "obj")
                                                                    : std::vector<std::string>())
        {
            const fs::path file = it->path().parent_path() / name;
            if (vox::fuzz::validPartName(name) && fs::is_regular_file(file, ec) &&
                fs::file_size(file, ec) <= kMaxSeedBytes)
                companions.emplace_back(name, readFile(file));
        }
        std::string name = fs::relative(it->path(), root, ec).string();
        for (char& c : name)
            if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-'))
                c = '_';
        seed(target, "model_" + name, vox::fuzz::joinParts(text, companions));
    }
}

} // namespace

int main(int argc, char** argv)
{
    if (argc < 2)
    {
        std::fprintf(stderr, "usage: fuzz_seeds OUT [MODELS...]\n");
        return 1;
    }
    try
    {
        gOut = argv[1];
        objSeeds();
        gltfSeeds();
        attributeSeeds();
        faceFormatSeeds();
        voxelSeeds(gOut / ".scratch");
        fs::remove_all(gOut / ".scratch");
        for (int i = 2; i < argc; ++i)
            modelSeeds(argv[i]);
    }
    catch (const std::exception& e)
    {
        std::fprintf(stderr, "fuzz_seeds: %s\n", e.what());
        return 1;
    }
    for (const auto& [target, n] : gCount)
        std::fprintf(stderr, "fuzz_seeds: %s: %d seeds\n", target.c_str(), n);
    return 0;
}
