// STL (binary and ASCII), PLY meshes (ASCII, binary little- and big-endian) and OFF: valid files written here and
// from Debian's assimp-testmodels, malformed ones, limits, truncations; and the same mesh in every format, OBJ
// included, voxelizes to the same voxels.
#include "core/error.h"
#include "io/mesh_loader.h"
#include "test_support.h"

#include <gtest/gtest.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using vox::Mesh;
using vox::Vec3f;
using vox::io::loadMesh;
using vox::io::LoadOptions;
using Tri = std::array<uint32_t, 3>;

namespace
{

const fs::path kModels = "/usr/share/assimp/models";

std::string number(float v)
{
    char text[32];
    std::snprintf(text, sizeof text, "%.9g", double(v)); // round-trips every float
    return text;
}

std::string vertexText(const Vec3f& p)
{
    return number(p[0]) + " " + number(p[1]) + " " + number(p[2]);
}

template <typename T> void putLittle(std::string& out, T value)
{
    char bytes[sizeof(T)];
    std::memcpy(bytes, &value, sizeof(T));
    out.append(bytes, sizeof(T));
}

template <typename T> void putBig(std::string& out, T value)
{
    char bytes[sizeof(T)];
    std::memcpy(bytes, &value, sizeof(T));
    std::reverse(bytes, bytes + sizeof(T));
    out.append(bytes, sizeof(T));
}

std::string objText(const Mesh& mesh)
{
    std::string out;
    for (const Vec3f& p : mesh.positions)
        out += "v " + vertexText(p) + "\n";
    for (const Tri& t : mesh.triangles)
        out += "f " + std::to_string(t[0] + 1) + " " + std::to_string(t[1] + 1) + " " + std::to_string(t[2] + 1) + "\n";
    return out;
}

std::string stlAscii(const Mesh& mesh)
{
    std::string out = "solid test mesh\n";
    for (const Tri& t : mesh.triangles)
    {
        out += "  facet normal 0 0 0\n    outer loop\n";
        for (const uint32_t v : t)
            out += "      vertex " + vertexText(mesh.positions[v]) + "\n";
        out += "    endloop\n  endfacet\n";
    }
    return out + "endsolid test mesh\n";
}

std::string stlBinary(const Mesh& mesh, const std::string& header = "binary")
{
    std::string out = header;
    out.resize(80, '\0');
    putLittle(out, uint32_t(mesh.triangles.size()));
    for (const Tri& t : mesh.triangles)
    {
        for (int k = 0; k < 3; ++k)
            putLittle(out, 0.0f);
        for (const uint32_t v : t)
            for (const float c : mesh.positions[v])
                putLittle(out, c);
        putLittle(out, uint16_t(0));
    }
    return out;
}

enum class PlyForm
{
    Ascii,
    Little,
    Big,
};

// Vertices first or faces first; the faces as `quads` where the mesh's triangles pair up (boxMesh's do) to test
// polygons, else triangles.
std::string plyText(const Mesh& mesh, PlyForm form, bool quads = false)
{
    const size_t faces = quads ? mesh.triangles.size() / 2 : mesh.triangles.size();
    std::string out = std::string("ply\nformat ") +
                      (form == PlyForm::Ascii    ? "ascii"
                       : form == PlyForm::Little ? "binary_little_endian"
                                                 : "binary_big_endian") +
                      " 1.0\ncomment written by io_mesh_formats_test\nelement vertex " +
                      std::to_string(mesh.positions.size()) +
                      "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar extra\nelement face " +
                      std::to_string(faces) + "\nproperty list uchar int vertex_indices\nend_header\n";
    const auto put = [&](auto value)
    {
        if (form == PlyForm::Little)
            putLittle(out, value);
        else
            putBig(out, value);
    };
    for (const Vec3f& p : mesh.positions)
    {
        if (form == PlyForm::Ascii)
            out += vertexText(p) + " 7\n";
        else
        {
            for (const float c : p)
                put(c);
            put(uint8_t(7));
        }
    }
    for (size_t f = 0; f < faces; ++f)
    {
        std::vector<uint32_t> corners(mesh.triangles[quads ? 2 * f : f].begin(),
                                      mesh.triangles[quads ? 2 * f : f].end());
        if (quads) // boxMesh's pair (a b c) (a c d): the quad a b c d
            corners.push_back(mesh.triangles[2 * f + 1][2]);
        if (form == PlyForm::Ascii)
        {
            out += std::to_string(corners.size());
            for (const uint32_t v : corners)
                out.append(" ").append(std::to_string(v)); // not " " + ...: GCC 12's false -Wrestrict
            out += "\n";
        }
        else
        {
            put(uint8_t(corners.size()));
            for (const uint32_t v : corners)
                put(int32_t(v));
        }
    }
    return out;
}

std::string offText(const Mesh& mesh, const std::string& keyword = "OFF\n")
{
    std::string out = keyword + "# a comment\n" + std::to_string(mesh.positions.size()) + " " +
                      std::to_string(mesh.triangles.size()) + " 0\n";
    for (const Vec3f& p : mesh.positions)
        out += vertexText(p) + "\n";
    for (const Tri& t : mesh.triangles)
        out += "3 " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " + std::to_string(t[2]) + "\n";
    return out;
}

std::string replaced(std::string text, const std::string& from, const std::string& to)
{
    const size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << "test bug: '" << from << "' not in the text";
    return at == std::string::npos ? text : text.replace(at, from.size(), to);
}

// Every triangle as its three corner positions, rotated so the smallest corner comes first (the winding kept),
// sorted: the geometry whatever the vertex sharing.
std::vector<std::array<Vec3f, 3>> triangleSoup(const Mesh& mesh)
{
    std::vector<std::array<Vec3f, 3>> out;
    for (const Tri& t : mesh.triangles)
    {
        std::array<Vec3f, 3> c{mesh.positions[t[0]], mesh.positions[t[1]], mesh.positions[t[2]]};
        std::rotate(c.begin(), std::min_element(c.begin(), c.end()), c.end());
        out.push_back(c);
    }
    std::sort(out.begin(), out.end());
    return out;
}

template <typename E>
void expectError(const std::string& path, const std::string& fragment, const LoadOptions& options = {})
{
    const std::string message = vox::test::expectThrows<E>([&] { loadMesh(path, options); });
    EXPECT_EQ(message.rfind(path + ": ", 0), 0u) << message;
    EXPECT_NE(message.find(fragment), std::string::npos) << "expected '" << fragment << "' in: " << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
}

void expectInputError(const fs::path& path, const std::string& fragment)
{
    expectError<vox::InputError>(path.string(), fragment);
}

// Loads `bytes` (written to `path`) and accepts a mesh whose indices are in range or a one-line vox::Error naming
// the file.
void expectGraceful(const fs::path& path, const std::string& bytes, const std::string& what)
{
    vox::test::writeFile(path, bytes);
    for (const bool attributes : {false, true})
    {
        LoadOptions options;
        options.attributes = attributes;
        try
        {
            const Mesh mesh = loadMesh(path.string(), options);
            for (const Tri& t : mesh.triangles)
                for (const uint32_t v : t)
                    ASSERT_LT(v, mesh.positions.size()) << what;
            ASSERT_TRUE(mesh.cornerColor.empty() || mesh.cornerColor.size() == 3 * mesh.triangles.size()) << what;
        }
        catch (const vox::Error& e)
        {
            ASSERT_EQ(std::string(e.what()).rfind(path.string() + ": ", 0), 0u) << what << ": " << e.what();
            ASSERT_EQ(std::string(e.what()).find('\n'), std::string::npos) << what << ": " << e.what();
        }
    }
}

// Every length up to 256 bytes, then about 256 lengths spread over the rest: seconds in all, and every header and
// the first records cut at every byte.
void truncations(const fs::path& path, const std::string& bytes)
{
    const spdlog::level::level_enum level = spdlog::get_level();
    spdlog::set_level(spdlog::level::err); // the warnings of thousands of broken files
    const size_t step = std::max<size_t>(1, (bytes.size() - std::min<size_t>(bytes.size(), 256)) / 256);
    for (size_t length = 0; length < bytes.size(); length += length < 256 ? 1 : step)
        expectGraceful(path, bytes.substr(0, length), "length " + std::to_string(length));
    spdlog::set_level(level);
}

} // namespace

// ======================================================================= the same mesh in every format

TEST(MeshFormats, SameCubeAndSphereGiveTheSameVoxelsInEveryFormat)
{
    const fs::path dir = vox::test::scratchDir();
    const Mesh cube = vox::test::boxMesh({0.1f, 0.2f, 0.3f}, {1.3f, 0.9f, 1.7f});
    const Mesh sphere = vox::test::sphereMesh({0.25f, -0.5f, 1}, 0.8f, 12);
    for (const Mesh* mesh : {&cube, &sphere})
    {
        const bool isCube = mesh == &cube;
        const std::vector<std::pair<std::string, std::string>> files = {
            {"m.obj", objText(*mesh)},
            {"ascii.stl", stlAscii(*mesh)},
            {"binary.stl", stlBinary(*mesh)},
            {"solid-header.stl", stlBinary(*mesh, "solid but binary")},
            {"ascii.ply", plyText(*mesh, PlyForm::Ascii, isCube)},
            {"little.ply", plyText(*mesh, PlyForm::Little, isCube)},
            {"big.ply", plyText(*mesh, PlyForm::Big)},
            {"m.off", offText(*mesh)},
            {"glued.off", "OFF" + offText(*mesh, "")}, // ModelNet's "OFF8 12 0"
        };
        const Mesh obj = loadMesh(vox::test::writeFile(dir / files[0].first, files[0].second).string());
        const vox::Aabb box = vox::bounds(obj);
        const auto expected = vox::test::exactVoxels(obj, box, 24);
        EXPECT_GT(expected.first, 100u);
        for (const auto& [name, bytes] : files)
        {
            SCOPED_TRACE(name);
            const Mesh loaded = loadMesh(vox::test::writeFile(dir / name, bytes).string());
            if (name.find("ply") == std::string::npos || !isCube) // the cube's PLY quads split another way
            {
                EXPECT_EQ(triangleSoup(loaded), triangleSoup(obj));
            }
            EXPECT_EQ(vox::test::exactVoxels(loaded, box, 24), expected);
        }
    }
}

TEST(MeshFormats, FormatsAreSniffedWithoutAnExtension)
{
    const fs::path dir = vox::test::scratchDir();
    const Mesh cube = vox::test::boxMesh({0, 0, 0}, {1, 1, 1});
    for (const std::string& bytes : {stlAscii(cube), stlBinary(cube), stlBinary(cube, "solid x"),
                                     plyText(cube, PlyForm::Big), offText(cube), offText(cube, "COFF\n")})
    {
        const Mesh loaded = loadMesh(vox::test::writeFile(dir / "mesh.dat", bytes).string());
        EXPECT_EQ(triangleSoup(loaded), triangleSoup(cube));
    }
}

// ======================================================================= STL

TEST(StlLoader, AssimpModels)
{
    struct Case
    {
        const char* file;
        size_t triangles;
    };
    for (const Case& c :
         {Case{"triangle.stl", 1}, Case{"triangle_with_two_solids.stl", 2}, Case{"triangle_with_empty_solid.stl", 1},
          Case{"Spider_binary.stl", 1368}, Case{"Spider_ascii.stl", 1368}, Case{"3DSMaxExport.STL", 2000},
          Case{"Wuson.stl", 3732}, Case{"sphereWithHole.stl", 0}, Case{"formatDetection", 1}})
    {
        SCOPED_TRACE(c.file);
        const Mesh mesh = loadMesh((kModels / "STL" / c.file).string());
        if (c.triangles != 0)
        {
            EXPECT_EQ(mesh.triangles.size(), c.triangles);
        }
        EXPECT_GT(mesh.triangles.size(), 0u);
        EXPECT_EQ(mesh.positions.size(), 3 * mesh.triangles.size());
    }
    // The spider's two forms are the same triangles (the ASCII one printed from the binary one).
    const Mesh binary = loadMesh((kModels / "STL/Spider_binary.stl").string());
    const Mesh ascii = loadMesh((kModels / "STL/Spider_ascii.stl").string());
    ASSERT_EQ(binary.positions.size(), ascii.positions.size());
    for (size_t i = 0; i < binary.positions.size(); ++i)
        for (int c = 0; c < 3; ++c)
            ASSERT_NEAR(binary.positions[i][c], ascii.positions[i][c], 1e-4 * (1 + std::fabs(binary.positions[i][c])));
}

TEST(StlLoader, KeywordsInAnyCaseAndEmptyFiles)
{
    const fs::path dir = vox::test::scratchDir();
    const Mesh upper = loadMesh(
        vox::test::writeFile(dir / "upper.stl", "SOLID X\r\nFACET NORMAL 0 0 1\r\nOUTER LOOP\r\nVERTEX 0 0 0\r\n"
                                                "VERTEX 1 0 0\r\nVERTEX 0 1 0\r\nENDLOOP\r\nENDFACET\r\nENDSOLID X")
            .string());
    EXPECT_EQ(upper.positions, (std::vector<Vec3f>{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}));
    // No facets at all: an empty mesh (the run then fails with "no usable triangles").
    EXPECT_TRUE(loadMesh(vox::test::writeFile(dir / "none.stl", "solid\nendsolid\n").string()).triangles.empty());
    EXPECT_TRUE(loadMesh(vox::test::writeFile(dir / "none-binary.stl", stlBinary(Mesh{})).string()).triangles.empty());
}

TEST(StlLoader, MalformedFiles)
{
    const fs::path dir = vox::test::scratchDir();
    const std::string facet = "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\n"
                              "endfacet\n";
    struct Case
    {
        std::string text;
        std::string fragment;
    };
    const std::vector<Case> cases = {
        {"solid a\n" + facet, "line 9: expected 'facet' or 'endsolid' (the file ends inside a solid)"},
        {"solid a\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\n",
         "line 6: expected 'vertex' (a facet has three), found 'endloop'"},
        {"solid a\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nvertex 1 1 0\n",
         "line 7: expected 'endloop' (a facet has three vertices, this one more), found 'vertex'"},
        {"solid a\nfacet normal 0 0 1\nouter loop\nvertex 0 zero 0\n", "line 4: expected a number (a vertex "
                                                                       "coordinate), found 'zero'"},
        {"solid a\nfacet normal 0 0\nouter loop\n", "line 3: expected a number (a normal coordinate), found 'outer'"},
        {"solid a\n" + facet + "endsolid a\ngarbage\n", "expected 'solid' or the end of the file after 'endsolid'"},
        {"solid\n", "the file ends inside a solid"},
        {"no solid here", "truncated: a binary STL starts with an 84-byte header, and the file has 13 bytes"},
    };
    for (size_t i = 0; i < cases.size(); ++i)
        expectInputError(vox::test::writeFile(dir / ("bad" + std::to_string(i) + ".stl"), cases[i].text),
                         cases[i].fragment);
    // A binary body shorter than its count; a binary STL with bytes past its triangles loads (with a warning).
    const Mesh one = vox::test::boxMesh({0, 0, 0}, {1, 1, 1});
    std::string binary = stlBinary(one);
    expectInputError(vox::test::writeFile(dir / "short.stl", binary.substr(0, binary.size() - 1)),
                     "truncated: the binary STL header declares 12 triangles, 684 bytes, and the file has 683");
    EXPECT_EQ(loadMesh(vox::test::writeFile(dir / "long.stl", binary + "padding").string()).triangles.size(), 12u);
}

TEST(StlLoader, TriangleLimitIsCheckedBeforeAllocating)
{
    const fs::path dir = vox::test::scratchDir();
    std::string header(80, ' ');
    putLittle(header, uint32_t(4000000000u)); // 200 GB of triangles declared in 84 bytes
    LoadOptions options;
    expectError<vox::UnsupportedError>(vox::test::writeFile(dir / "huge.stl", header).string(),
                                       "declares 4000000000 triangles (binary STL header), over the limit of 33554432; "
                                       "raise it with --max-triangles");
    options.maxTriangles = 11;
    const Mesh cube = vox::test::boxMesh({0, 0, 0}, {1, 1, 1});
    expectError<vox::UnsupportedError>(vox::test::writeFile(dir / "cube.stl", stlBinary(cube)).string(),
                                       "declares 12 triangles", options);
    expectError<vox::UnsupportedError>(vox::test::writeFile(dir / "cube-ascii.stl", stlAscii(cube)).string(),
                                       "has more than 11 facets, over the limit of 11", options);
    options.maxTriangles = 12;
    EXPECT_EQ(loadMesh((dir / "cube-ascii.stl").string(), options).triangles.size(), 12u);
}

TEST(StlLoader, NonFiniteCoordinatesPassThrough)
{
    const fs::path dir = vox::test::scratchDir();
    const Mesh mesh =
        loadMesh(vox::test::writeFile(dir / "nan.stl", "solid\nfacet normal 0 0 0\nouter loop\nvertex nan 0 0\n"
                                                       "vertex 1e999 0 0\nvertex +1 -inf 1e-999\nendloop\nendfacet\n"
                                                       "endsolid\n")
                     .string());
    ASSERT_EQ(mesh.positions.size(), 3u);
    EXPECT_TRUE(std::isnan(mesh.positions[0][0]));
    EXPECT_TRUE(std::isinf(mesh.positions[1][0]));
    EXPECT_EQ(mesh.positions[2][0], 1.0f);
    EXPECT_TRUE(std::isinf(mesh.positions[2][1]) && mesh.positions[2][1] < 0);
    EXPECT_EQ(mesh.positions[2][2], 0.0f);
}

// ======================================================================= PLY

TEST(PlyLoader, AssimpModels)
{
    struct Case
    {
        const char* file;
        size_t triangles;
    };
    // cube.ply and cube_binary.ply: 6 quads, 12 triangles; Wuson.ply: Blender 2.47's header line without "comment";
    // points.ply: vertices only.
    for (const Case& c : {Case{"cube.ply", 12}, Case{"cube_binary.ply", 12}, Case{"cube_uv.ply", 12},
                          Case{"float-color.ply", 1}, Case{"Wuson.ply", 3732}})
    {
        SCOPED_TRACE(c.file);
        LoadOptions options;
        options.attributes = true;
        const Mesh mesh = loadMesh((kModels / "PLY" / c.file).string(), options);
        if (c.triangles != 0)
        {
            EXPECT_EQ(mesh.triangles.size(), c.triangles);
        }
        EXPECT_GT(mesh.triangles.size(), 0u);
    }
    // issue623.ply (assimp issue 623) lost its "element face" line: the faces' list is declared as a vertex property.
    expectInputError(kModels / "PLY/issue623.ply",
                     "vertex 0, property 'vertex_indices' (its count) is 7.941797, not an integer");
    // pond.0.ply, a point cloud, ends 69 bytes short of its 70051 vertices of 31 bytes.
    expectInputError(kModels / "PLY/pond.0.ply",
                     "truncated: element 'vertex' declares 70051 items, which need at least 31 bytes each, and "
                     "2171512 bytes are left");
    const Mesh points = loadMesh((kModels / "PLY/points.ply").string());
    EXPECT_TRUE(points.triangles.empty());
    EXPECT_EQ(points.skippedPrimitives, 4u);
}

TEST(PlyLoader, VertexColorsBecomeCornerColors)
{
    LoadOptions options;
    options.attributes = true;
    // float-color.ply: float colours (0, 0, 1, 1), read as they are.
    const Mesh floats = loadMesh((kModels / "PLY/float-color.ply").string(), options);
    ASSERT_EQ(floats.cornerColor.size(), 3u);
    EXPECT_EQ(floats.cornerColor[0], (std::array<float, 4>{0, 0, 1, 1}));
    EXPECT_TRUE(loadMesh((kModels / "PLY/float-color.ply").string()).cornerColor.empty());

    const fs::path dir = vox::test::scratchDir();
    const std::string ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\n"
                            "property double z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
                            "element face 1\nproperty list uchar uint vertex_indices\nend_header\n"
                            "0 0 0 255 0 0\n1 0 0 0 255 0\n0 1 0 188 188 188\n3 0 1 2\n";
    const Mesh bytes = loadMesh(vox::test::writeFile(dir / "c.ply", ply).string(), options);
    ASSERT_EQ(bytes.cornerColor.size(), 3u);
    EXPECT_EQ(bytes.cornerColor[0], (std::array<float, 4>{1, 0, 0, 1}));
    EXPECT_EQ(bytes.cornerColor[1], (std::array<float, 4>{0, 1, 0, 1}));
    EXPECT_NEAR(bytes.cornerColor[2][0], 0.5, 0.003); // sRGB 188 is linear 0.5
}

TEST(PlyLoader, FacesBeforeVerticesAndOtherElements)
{
    const fs::path dir = vox::test::scratchDir();
    const std::string ply = "ply\r\nformat ascii 1.0\r\nobj_info made by hand\r\nelement nothing 99999999999999\r\n"
                            "element material 1\r\n"
                            "property list uchar float values\r\nelement face 2\r\nproperty uchar flags\r\n"
                            "property list uint16 int8 vertex_index\r\nproperty float quality\r\n"
                            "element vertex 4\r\nproperty int16 z\r\nproperty int8 y\r\nproperty float x\r\n"
                            "element edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\nend_header\r\n"
                            "3 0.5 0.5 0.5\r\n0 4 0 1 2 3 0.5\r\n1 2 0 1 9\r\n"
                            "0 0 0\r\n0 0 1\r\n0 1 1\r\n0 1 0\r\n0 1\r\n";
    const Mesh mesh = loadMesh(vox::test::writeFile(dir / "order.ply", ply).string());
    EXPECT_EQ(mesh.positions, (std::vector<Vec3f>{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}));
    EXPECT_EQ(mesh.triangles.size(), 2u);
    EXPECT_EQ(mesh.skippedPrimitives, 1u); // the two-corner face
}

TEST(PlyLoader, MalformedFiles)
{
    const fs::path dir = vox::test::scratchDir();
    const std::string head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                             "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    const std::string vertices = "0 0 0\n1 0 0\n0 1 0\n";
    struct Case
    {
        std::string text;
        std::string fragment;
    };
    const std::vector<Case> cases = {
        {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "the header has no 'end_header' line"},
        {"ply\nelement vertex 0\nend_header\n", "the header has no 'format' line"},
        {"ply\nformat ascii 2.0\nend_header\n", "line 2: expected 'format ascii|binary_little_endian|"},
        {"ply\nformat binary 1.0\nend_header\n", "line 2: unknown format 'binary'"},
        {"ply\nformat ascii 1.0\nproperty float x\nend_header\n", "line 3: a property before any element"},
        {"ply\nformat ascii 1.0\nelement vertex -1\nend_header\n", "line 3: expected 'element NAME COUNT'"},
        {"ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n", "unknown property type 'quad'"},
        {"ply\nformat ascii 1.0\nelement face 1\nproperty list float int vertex_indices\nend_header\n",
         "a list's count must be of an integer type, not float"},
        {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n",
         "the vertex element has no property 'z'"},
        {head + vertices + "3 0 1 3\n", "face 0 refers to vertex 3, but the file defines only 3 vertices"},
        {head + vertices + "3 0 -1 2\n", "face 0, property 'vertex_indices' item 1 is -1, negative"},
        {head + vertices + "3 0 1.5 2\n", "item 1 is 1.500000, not an integer"},
        {head + vertices + "3 0 1\n", "line 14: face 0, property 'vertex_indices' item 2: expected a number, found "
                                      "the end of the file"},
        {head + "0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n", "line 11: vertex 1, property 'y': expected a number, found 'x'"},
        {head, "truncated: element 'vertex' declares 3 items, which need at least 6 bytes each, and 1 bytes are left"},
    };
    for (size_t i = 0; i < cases.size(); ++i)
        expectInputError(vox::test::writeFile(dir / ("bad" + std::to_string(i) + ".ply"), cases[i].text),
                         cases[i].fragment);
    expectInputError(vox::test::writeFile(dir / "notply.ply", "solid\n"), "not a PLY file");
}

TEST(PlyLoader, DeclaredSizesAreCheckedBeforeAllocating)
{
    const fs::path dir = vox::test::scratchDir();
    const std::string header = "ply\nformat binary_little_endian 1.0\nelement vertex 100000000000\n"
                               "property float x\nproperty float y\nproperty float z\nend_header\n";
    expectError<vox::UnsupportedError>(vox::test::writeFile(dir / "huge.ply", header).string(),
                                       "declares 100000000000 vertices (PLY header; a face is at least one triangle)");
    // Within the limits but not the file: refused before the vertices are allocated.
    expectInputError(vox::test::writeFile(dir / "short.ply", replaced(header, "100000000000", "1000000")),
                     "truncated: element 'vertex' declares 1000000 items, which need at least 12 bytes each, and 0");
    // A list count past the bytes left.
    std::string faces = "ply\nformat binary_big_endian 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
                        "property float z\nelement face 1\nproperty list uint uint vertex_indices\nend_header\n";
    putBig(faces, uint32_t(4000000000u));
    expectInputError(vox::test::writeFile(dir / "list.ply", faces),
                     "truncated: the file ends in face 0, property 'vertex_indices' item 0");
    // The real triangle count, once the polygons are read: one 200-corner face is 198 triangles.
    std::string polygon = "ply\nformat ascii 1.0\nelement vertex 200\nproperty float x\nproperty float y\n"
                          "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    for (int i = 0; i < 200; ++i)
        polygon += std::to_string(std::cos(i * 0.0314159)) + " " + std::to_string(std::sin(i * 0.0314159)) + " 0\n";
    polygon += "200";
    for (int i = 0; i < 200; ++i)
        polygon.append(" ").append(std::to_string(i));
    LoadOptions options;
    options.maxTriangles = 100;
    expectError<vox::UnsupportedError>(vox::test::writeFile(dir / "polygon.ply", polygon + "\n").string(),
                                       "declares 198 triangles (its faces split into triangles), over the limit of 100",
                                       options);
    EXPECT_EQ(loadMesh((dir / "polygon.ply").string()).triangles.size(), 198u);
}

// ======================================================================= OFF

TEST(OffLoader, AssimpModels)
{
    EXPECT_EQ(loadMesh((kModels / "OFF/Cube.off").string()).triangles.size(), 12u);
    EXPECT_EQ(loadMesh((kModels / "OFF/formatDetection").string()).triangles.size(), 12u);
    EXPECT_EQ(loadMesh((kModels / "OFF/Wuson.off").string()).triangles.size(), 3732u);
    // invalid.off: "3 4", three vertices, then faces "0", "2" (2 corners, none given; a lone CR ends the line), ...
    expectInputError(kModels / "OFF/invalid.off", "line 7: face 1 has 0 of its 2 vertex indices");
}

TEST(OffLoader, HeaderVariantsCommentsAndColors)
{
    const fs::path dir = vox::test::scratchDir();
    const std::string body = "3 1\n0 0 0 255 0 0\n1 0 0 0 255 0 255\n0 1 0 0 0 255\n3 0 1 2 9 9 9\n";
    LoadOptions options;
    options.attributes = true;
    const Mesh colored = loadMesh(vox::test::writeFile(dir / "c.off", "COFF\n" + body).string(), options);
    ASSERT_EQ(colored.cornerColor.size(), 3u);
    EXPECT_EQ(colored.cornerColor[0], (std::array<float, 4>{1, 0, 0, 1}));
    EXPECT_EQ(colored.cornerColor[1], (std::array<float, 4>{0, 1, 0, 1}));
    // Without C the values after x y z are not colours, and without attributes nothing is read.
    EXPECT_TRUE(loadMesh(vox::test::writeFile(dir / "p.off", "OFF\n" + body).string(), options).cornerColor.empty());
    EXPECT_TRUE(loadMesh((dir / "c.off").string()).cornerColor.empty());
    // Normals before the colour (CNOFF), a keyword on the counts' line, no keyword, comments, blank lines.
    const Mesh cn =
        loadMesh(vox::test::writeFile(dir / "cn.off", "CNOFF 3 1 0\n# c\n\n0 0 0 0 0 1 0.5 0.5 0.5\n"
                                                      "1 0 0 0 0 1 1 1 1 # end\n0 1 0 0 0 1 0 0 0\n3 0 1 2\n")
                     .string(),
                 options);
    ASSERT_EQ(cn.cornerColor.size(), 3u);
    EXPECT_NEAR(cn.cornerColor[0][0], 0.214, 0.001); // sRGB 0.5
    EXPECT_EQ(loadMesh(vox::test::writeFile(dir / "bare.off", "3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").string())
                  .triangles.size(),
              1u);
    // Quads and pentagons are ear-clipped.
    EXPECT_EQ(
        loadMesh(vox::test::writeFile(dir / "pent.off", "OFF\n5 1 0\n0 0 0\n2 0 0\n2 1 0\n1 2 0\n0 1 0\n5 0 1 2 3 4\n")
                     .string())
            .triangles.size(),
        3u);
}

TEST(OffLoader, MalformedFiles)
{
    const fs::path dir = vox::test::scratchDir();
    struct Case
    {
        std::string text;
        std::string fragment;
    };
    const std::vector<Case> cases = {
        {"# only a comment\n", "no OFF header"},
        {"OFF\n3\n", "line 2: expected the counts 'NVERTICES NFACES [NEDGES]'"},
        {"OFF\n3 1 0\n0 0 0\n1 0\n0 1 0\n3 0 1 2\n", "line 4: vertex 1 has fewer than 3 coordinates"},
        {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 y 0\n3 0 1 2\n", "line 5: expected a vertex coordinate, found 'y'"},
        {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", "face 0 refers to vertex 3, but the file defines only 3"},
        {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", "line 6: face 0: expected a vertex index, found '-1'"},
        {"OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "the file ends after 1 of its 2 faces"},
        {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\nthree 0 1 2\n", "face 0: expected its corner count, found 'three'"},
        {"OFF\n1000 1000 0\n0 0 0\n", "truncated: the header declares 1000 vertices and 1000 faces, more than"},
        {"OFFICE\n", "expected the counts"},
        {"MESH\n", "expected the header keyword OFF (or COFF, NOFF, STOFF...), found 'MESH'"},
    };
    for (size_t i = 0; i < cases.size(); ++i)
        expectInputError(vox::test::writeFile(dir / ("bad" + std::to_string(i) + ".off"), cases[i].text),
                         cases[i].fragment);
    expectError<vox::UnsupportedError>(vox::test::writeFile(dir / "b.off", "OFF BINARY\n").string(),
                                       "binary OFF is not supported");
    expectError<vox::UnsupportedError>(vox::test::writeFile(dir / "4.off", "4OFF\n1 0 0\n0 0 0 0\n").string(),
                                       "4OFF (4D or n-dimensional vertices) is not supported");
    expectError<vox::UnsupportedError>(
        vox::test::writeFile(dir / "huge.off", "OFF\n10 100000000 0\n").string(),
        "declares 100000000 triangles (OFF header; a face is at least one triangle), over the limit of 33554432");
}

// ======================================================================= robustness

TEST(MeshFormatsRobustness, TruncatedFiles)
{
    const fs::path dir = vox::test::scratchDir();
    const Mesh cube = vox::test::boxMesh({0, 0, 0}, {1, 1, 1});
    truncations(dir / "cube.stl", stlBinary(cube));
    truncations(dir / "cube-ascii.stl", stlAscii(cube));
    truncations(dir / "cube-ascii.ply", plyText(cube, PlyForm::Ascii, true));
    truncations(dir / "cube-little.ply", plyText(cube, PlyForm::Little, true));
    truncations(dir / "cube-big.ply", plyText(cube, PlyForm::Big));
    truncations(dir / "cube.off", offText(cube, "COFF\n"));
    truncations(dir / "binary.ply", vox::test::readBytes(kModels / "PLY/cube_binary.ply"));
    truncations(dir / "wuson.off", vox::test::readBytes(kModels / "OFF/Wuson.off"));
}

TEST(MeshFormatsRobustness, CorruptedBytes)
{
    // Bytes of small binary and ASCII files overwritten in turn with values that break structure: counts, types,
    // separators (every byte of the headers, every third of the bodies).
    const spdlog::level::level_enum level = spdlog::get_level();
    spdlog::set_level(spdlog::level::err);
    const fs::path dir = vox::test::scratchDir();
    const Mesh cube = vox::test::boxMesh({0, 0, 0}, {1, 1, 1});
    const std::vector<std::pair<std::string, std::string>> files = {{"c.stl", stlBinary(cube)},
                                                                    {"c.ply", plyText(cube, PlyForm::Little, true)},
                                                                    {"a.ply", plyText(cube, PlyForm::Ascii)},
                                                                    {"c.off", offText(cube)},
                                                                    {"a.stl", stlAscii(cube)}};
    for (const auto& [name, bytes] : files)
        for (size_t i = 0; i < bytes.size(); i += i < 200 ? 1 : 3)
            for (const char value : {'\xff', '9', '\n'})
            {
                std::string corrupt = bytes;
                corrupt[i] = value;
                expectGraceful(dir / name, corrupt, name + " byte " + std::to_string(i));
            }
    spdlog::set_level(level);
}
