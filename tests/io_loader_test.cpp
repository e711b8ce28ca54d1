// Mesh loaders: OBJ and glTF 2.0 (.gltf, .glb). Small meshes are written by the tests themselves, with exactly
// known results; real files come from Debian's assimp-testmodels (/usr/share/assimp/models).
#include "core/error.h"
#include "io/input_file.h"
#include "io/loaders_internal.h"
#include "io/mesh_loader.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <future>
#include <initializer_list>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

using vox::test::Bin;
using vox::test::readBytes;

namespace fs = std::filesystem;
using vox::Mesh;
using vox::Vec3f;
using vox::io::loadMesh;
using Tri = std::array<uint32_t, 3>;
using vox::io::detail::Triangulation;

using vox::test::base64;
using vox::test::glbContainer;

namespace
{

const fs::path kModels = "/usr/share/assimp/models";

std::string model(const std::string& relative)
{
    return (kModels / relative).string();
}

// Expects loadMesh(path) to throw an E whose message is one line, starts with "<path>: " and contains `fragment`.
template <typename E> void expectError(const std::string& path, const std::string& fragment)
{
    try
    {
        loadMesh(path);
        ADD_FAILURE() << path << ": loaded, expected an error containing '" << fragment << "'";
    }
    catch (const vox::Error& e)
    {
        const std::string message = e.what();
        EXPECT_NE(dynamic_cast<const E*>(&e), nullptr) << "wrong error type: " << message;
        EXPECT_EQ(message.rfind(path + ": ", 0), 0u) << message;
        EXPECT_NE(message.find(fragment), std::string::npos) << message;
        EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    }
}

void expectInputError(const std::string& path, const std::string& fragment)
{
    expectError<vox::InputError>(path, fragment);
}

// ---- glTF documents built in the tests ----

enum class Store
{
    DataUri,
    External, // the buffer's uri is given; the test writes the file
    Glb,
};

// A glTF 2.0 document whose one buffer is `bin`; `body` holds the other top-level members.
std::string document(const std::string& body, const Bin& bin, Store store = Store::DataUri, const std::string& uri = "")
{
    std::string buffer = "{\"byteLength\":" + std::to_string(bin.size());
    if (store == Store::DataUri)
        buffer += ",\"uri\":\"data:application/octet-stream;base64," + base64(bin.bytes()) + "\"";
    else if (store == Store::External)
        buffer += ",\"uri\":\"" + uri + "\"";
    buffer += "}";
    const std::string json = "{\"asset\":{\"version\":\"2.0\"},\"buffers\":[" + buffer + "]," + body + "}";
    return store == Store::Glb ? glbContainer(json, bin.bytes()) : json;
}

std::string replaced(std::string text, const std::string& from, const std::string& to)
{
    const size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << "test bug: '" << from << "' not in the document";
    if (at != std::string::npos)
        text.replace(at, from.size(), to);
    return text;
}

// One triangle (0,0,0) (1,0,0) (0,1,0), indexed by UNSIGNED_SHORT `indices`, in one node: the base the error tests
// break in one place each.
struct TriangleDoc
{
    Bin bin;
    std::string body;

    explicit TriangleDoc(std::initializer_list<uint16_t> indices = {0, 1, 2})
    {
        bin.add<float>({0, 0, 0, 1, 0, 0, 0, 1, 0});
        bin.add<uint16_t>(indices);
        body = R"("bufferViews":[{"buffer":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":)" +
               std::to_string(2 * indices.size()) +
               R"(}],)"
               R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"},)"
               R"({"bufferView":1,"componentType":5123,"count":)" +
               std::to_string(indices.size()) +
               R"(,"type":"SCALAR"}],)"
               R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]}],)"
               R"("nodes":[{"mesh":0}],"scene":0,"scenes":[{"nodes":[0]}])";
    }
    std::string json() const { return document(body, bin); }
    std::string with(const std::string& from, const std::string& to) const
    {
        return document(replaced(body, from, to), bin);
    }
};

const std::vector<Vec3f> kTriangle = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};

double signedArea(const Mesh& mesh, const Tri& t, int axis)
{
    const int u = (axis + 1) % 3;
    const int v = (axis + 2) % 3;
    const Vec3f& a = mesh.positions[t[0]];
    const Vec3f& b = mesh.positions[t[1]];
    const Vec3f& c = mesh.positions[t[2]];
    return 0.5 * ((double(b[u]) - a[u]) * (double(c[v]) - a[v]) - (double(b[v]) - a[v]) * (double(c[u]) - a[u]));
}

// A triangulation of a simple polygon is right when every triangle turns the polygon's way and the areas add up.
void expectTriangulates(const Mesh& mesh, double polygonArea, int axis)
{
    double sum = 0;
    for (const Tri& t : mesh.triangles)
    {
        const double area = signedArea(mesh, t, axis);
        EXPECT_GE(area * polygonArea, 0.0) << "a triangle is wound against the polygon";
        sum += area;
    }
    EXPECT_NEAR(sum, polygonArea, 1e-9 * std::fabs(polygonArea) + 1e-12);
}

} // namespace

// ======================================================================= dispatch, I/O errors

TEST(MeshLoader, MissingFileIsIoError)
{
    const std::string path = (vox::test::scratchDir() / "nope.obj").string();
    expectError<vox::IoError>(path, "No such file");
}

TEST(MeshLoader, DirectoryIsIoError)
{
    const fs::path dir = vox::test::scratchDir() / "folder.gltf";
    fs::create_directories(dir);
    expectError<vox::IoError>(dir.string(), "directory");
}

TEST(MeshLoader, DevicesAndFifosAreIoErrors)
{
    // /dev/null reads as an empty file and /dev/zero never ends (16.8 GB read before failing): neither is a mesh.
    expectError<vox::IoError>("/dev/null", "not a regular file");
    // Opening a FIFO without a writer would block forever. Bounded here: if the load has not returned within 10 s,
    // a writer is opened and closed so that it does, and the test fails.
    const fs::path fifo = vox::test::scratchDir() / "pipe.obj";
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    auto load = std::async(std::launch::async, [&] { expectError<vox::IoError>(fifo.string(), "not a regular file"); });
    if (load.wait_for(std::chrono::seconds(10)) != std::future_status::ready)
    {
        ADD_FAILURE() << "loading a FIFO blocked";
        ::close(::open(fifo.c_str(), O_WRONLY | O_NONBLOCK));
    }
    load.get();
}

TEST(MeshLoader, EmptyFilesAreInputErrors)
{
    const fs::path dir = vox::test::scratchDir();
    for (const char* name : {"empty.obj", "empty.gltf", "empty.glb", "empty.stl"})
        expectInputError(vox::test::writeFile(dir / name, "").string(), "empty file");
    expectInputError(model("invalid/empty.obj"), "empty file");
}

TEST(MeshLoader, ExtensionIsCaseInsensitive)
{
    const fs::path dir = vox::test::scratchDir();
    EXPECT_EQ(loadMesh(vox::test::writeFile(dir / "a.OBJ", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").string()).positions,
              kTriangle);
    const TriangleDoc doc;
    EXPECT_EQ(loadMesh(vox::test::writeFile(dir / "b.GlTf", doc.json()).string()).positions, kTriangle);
    EXPECT_EQ(loadMesh(vox::test::writeFile(dir / "c.GLB", document(doc.body, doc.bin, Store::Glb)).string()).positions,
              kTriangle);
}

TEST(MeshLoader, UnknownExtensionIsSniffed)
{
    const fs::path dir = vox::test::scratchDir();
    const TriangleDoc doc;
    const std::string obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    EXPECT_EQ(loadMesh(vox::test::writeFile(dir / "mesh.dat", obj).string()).triangles, (std::vector<Tri>{{0, 1, 2}}));
    EXPECT_EQ(loadMesh(vox::test::writeFile(dir / "mesh.json", "\xEF\xBB\xBF\n  " + doc.json()).string()).positions,
              kTriangle);
    EXPECT_EQ(loadMesh(vox::test::writeFile(dir / "mesh", document(doc.body, doc.bin, Store::Glb)).string()).positions,
              kTriangle);
    expectInputError(vox::test::writeFile(dir / "broken.data", "{ \"asset\": ").string(), "parse error");
}

TEST(MeshLoader, GltfAndGlbAreToldApartByContent)
{
    const fs::path dir = vox::test::scratchDir();
    const TriangleDoc doc;
    // Misnamed files load by their magic; a .glb that is neither GLB nor JSON says so.
    EXPECT_EQ(
        loadMesh(vox::test::writeFile(dir / "binary.gltf", document(doc.body, doc.bin, Store::Glb)).string()).positions,
        kTriangle);
    EXPECT_EQ(loadMesh(vox::test::writeFile(dir / "json.glb", doc.json()).string()).positions, kTriangle);
    expectInputError(vox::test::writeFile(dir / "text.glb", "solid cube\n").string(), "'glTF' magic");
}

// ======================================================================= OBJ

TEST(ObjLoader, TrianglesQuadsAndPentagonsAreTriangulated)
{
    const fs::path path = vox::test::writeFile(vox::test::scratchDir() / "shapes.obj", R"(# comment
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 3 0 0
v 4 0 0
v 4.5 1 0
v 3.5 2 0
v 2.5 1 0
f 1 2 3
f 1 2 3 4
f 5 6 7 8 9
)");
    const Mesh mesh = loadMesh(path.string());
    const std::vector<Vec3f> positions = {{0, 0, 0}, {1, 0, 0},    {1, 1, 0},    {0, 1, 0},   {3, 0, 0},
                                          {4, 0, 0}, {4.5f, 1, 0}, {3.5f, 2, 0}, {2.5f, 1, 0}};
    EXPECT_EQ(mesh.positions, positions);
    // Convex polygons come out as fans from their first corner, wound like the polygon.
    const std::vector<Tri> triangles = {{0, 1, 2}, {0, 1, 2}, {0, 2, 3}, {4, 5, 6}, {4, 6, 7}, {4, 7, 8}};
    EXPECT_EQ(mesh.triangles, triangles);
    EXPECT_EQ(mesh.skippedPrimitives, 0u);
}

TEST(ObjLoader, NegativeIndicesObjectsAndGroupsAreMerged)
{
    const fs::path path = vox::test::writeFile(vox::test::scratchDir() / "groups.obj", R"(o first
v 0 0 0
v 1 0 0
v 0 1 0
f -3 -2 -1
g second
v 0 0 1
v 1 0 1
v 0 1 1
f -3/-1 -2 -1//-1
o third
g a b
usemtl nowhere
f 1 -2 6
)");
    const Mesh mesh = loadMesh(path.string());
    const std::vector<Vec3f> positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {0, 1, 1}};
    EXPECT_EQ(mesh.positions, positions);
    EXPECT_EQ(mesh.triangles, (std::vector<Tri>{{0, 1, 2}, {3, 4, 5}, {0, 4, 5}}));
}

TEST(ObjLoader, LineEndingsTabsAndByteOrderMarks)
{
    const fs::path dir = vox::test::scratchDir();
    const Mesh crlf = loadMesh(
        vox::test::writeFile(dir / "crlf.obj", "v 0 0 0\r\nv\t1 0 0\rv 0 1 0\n\tf\t1  2\t3 \r\nf 1 2\r\n").string());
    EXPECT_EQ(crlf.positions, kTriangle);
    EXPECT_EQ(crlf.triangles, (std::vector<Tri>{{0, 1, 2}})); // "f 1 2" has two corners: dropped with a warning
    const Mesh bom =
        loadMesh(vox::test::writeFile(dir / "bom.obj", "\xEF\xBB\xBFv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").string());
    EXPECT_EQ(bom.positions, kTriangle);
    // UTF-16 with a byte order mark (the assimp model's twin is below).
    std::string utf16 = "\xFF\xFE";
    for (char c : std::string("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"))
        utf16 += std::string{c, '\0'};
    EXPECT_EQ(loadMesh(vox::test::writeFile(dir / "utf16le.obj", utf16).string()).triangles,
              (std::vector<Tri>{{0, 1, 2}}));
}

TEST(ObjLoader, NoFacesIsAnEmptyMeshNotAnError)
{
    const fs::path dir = vox::test::scratchDir();
    const Mesh vertices = loadMesh(vox::test::writeFile(dir / "cloud.obj", "v 0 0 0\nv 1 2 3\n").string());
    EXPECT_EQ(vertices.positions.size(), 2u);
    EXPECT_TRUE(vertices.triangles.empty());
    EXPECT_TRUE(loadMesh(vox::test::writeFile(dir / "comment.obj", "# nothing\n\n").string()).positions.empty());
}

TEST(ObjLoader, IndexOutOfRangeIsAnInputError)
{
    const fs::path dir = vox::test::scratchDir();
    const std::string head = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    const auto write = [&](const char* name, const std::string& faces)
    { return vox::test::writeFile(dir / name, head + faces).string(); };
    expectInputError(write("tri.obj", "f 1 2 9\n"),
                     "line 4: face refers to vertex 9, but the file defines only 3 vertices");
    // tinyobjloader's own triangulation would drop this quad with only a warning.
    expectInputError(write("quad.obj", "f 1 2 3\nf 1 2 3 4\n"), "line 5: face refers to vertex 4");
    expectInputError(write("pentagon.obj", "f 1 2 3 1 7\n"), "vertex 7");
    expectInputError(write("relative.obj", "f -4 1 2\n"),
                     "line 4: a relative vertex reference points before the first");
    expectInputError(write("zero.obj", "f 0 1 2\n"), "zero value");
}

TEST(ObjLoader, EmptyTextureAndNormalIndicesAndLineContinuations)
{
    // Faces written "1//" and "2/2/" and lines continued with '\\' (trimesh's test models; trimesh, Blender and
    // assimp load them) failed with "zero value for face index", though no index is zero.
    const fs::path dir = vox::test::scratchDir();
    const std::string head = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nvt 0 0\nvn 0 0 1\n";
    const Mesh slashes =
        loadMesh(vox::test::writeFile(dir / "slashes.obj", head + "f 1// 2// 3//\nf 1/1/ 2/1/ 4/1/\nf 1/1/1 3//1 4/1\n")
                     .string());
    EXPECT_EQ(slashes.triangles, (std::vector<Tri>{{0, 1, 2}, {0, 1, 3}, {0, 2, 3}}));
    const Mesh continued =
        loadMesh(vox::test::writeFile(dir / "continued.obj",
                                      "v 0 0 0\nv 1 \\\n 0 0\nv 0 1 0\r\nf 1 2 \\\r\n  3\nf 1 \\  \n2 \\\n3\n")
                     .string());
    EXPECT_EQ(continued.positions, kTriangle);
    EXPECT_EQ(continued.triangles, (std::vector<Tri>{{0, 1, 2}, {0, 1, 2}}));
    // Line numbers stay the file's after a continuation; a comment ending in '\\' does not swallow the next line.
    expectInputError(
        vox::test::writeFile(dir / "numbers.obj", "v 0 0 0\nv 1 0 \\\n0\nv 0 1 0\n# C:\\models\\\nf 1 2 9\n").string(),
        "line 6: face refers to vertex 9");
    // A face of two corners is a line segment and one of one corner a point: skipped and counted.
    const Mesh lines =
        loadMesh(vox::test::writeFile(dir / "lines.obj", head + "f 1 2\nf 1/1 3/1\nf 4\nf 1 2 3\n").string());
    EXPECT_EQ(lines.triangles, (std::vector<Tri>{{0, 1, 2}}));
    EXPECT_EQ(lines.skippedPrimitives, 3u);
    // A reference with no vertex index at all is still an error, as a zero index is.
    expectInputError(vox::test::writeFile(dir / "novertex.obj", head + "f /1 2 3\n").string(), "zero value");
    // trimesh's own regression, a quad with normals only and a CRLF continuation inside the face.
    const Mesh quad =
        loadMesh(vox::test::writeFile(dir / "quad.obj",
                                      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 \\\r\n3//1 4//1\n")
                     .string());
    EXPECT_EQ(quad.triangles, (std::vector<Tri>{{0, 1, 2}, {0, 2, 3}}));
}

TEST(ObjLoader, DeclaredSizeIsCheckedBeforeParsing)
{
    const fs::path dir = vox::test::scratchDir();
    vox::io::LoadOptions small;
    small.maxTriangles = 4;
    const std::string ok = vox::test::writeFile(dir / "ok.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                                                                "f 1 2 3 4\nf 1 2 3\nf 1 3 4\n")
                               .string();
    EXPECT_EQ(loadMesh(ok, small).triangles.size(), 4u);
    // A hexagon is 4 triangles, so one more triangle is over.
    const std::string over = vox::test::writeFile(dir / "over.obj", "v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 2 0\n"
                                                                    "v -1 1 0\nf 1 2 3 4 5 6\nf 1 2 3\n")
                                 .string();
    try
    {
        loadMesh(over, small);
        ADD_FAILURE() << "loaded";
    }
    catch (const vox::UnsupportedError& e)
    {
        EXPECT_EQ(std::string(e.what()),
                  over + ": declares 5 triangles, over the limit of 4; raise it with --max-triangles");
    }
    std::string cloud;
    for (int i = 0; i < 13; ++i)
        cloud += "v " + std::to_string(i) + " 0 0\n";
    vox::test::writeFile(dir / "cloud.obj", cloud + "f 1 2 3\n");
    try
    {
        loadMesh((dir / "cloud.obj").string(), small);
        ADD_FAILURE() << "loaded";
    }
    catch (const vox::UnsupportedError& e)
    {
        EXPECT_NE(std::string(e.what()).find("declares 13 vertices, over the limit of 12"), std::string::npos)
            << e.what();
    }
}

TEST(ObjLoader, PointsAndLinesAreSkippedAndCounted)
{
    const fs::path path = vox::test::writeFile(vox::test::scratchDir() / "mixed.obj", R"(mtllib mixed.mtl
v 0 0 0
v 1 0 0
v 0 1 0
p 1 2 3
l 1 2 3
usemtl red
f 1 2 3
usemtl blue
l 3 1
f 3 2 1
)");
    vox::test::writeFile(path.parent_path() / "mixed.mtl", "newmtl red\nKd 1 0 0\nnewmtl blue\nKd 0 0 1\n");
    const Mesh mesh = loadMesh(path.string());
    EXPECT_EQ(mesh.triangles, (std::vector<Tri>{{0, 1, 2}, {2, 1, 0}}));
    // 3 points, 2 + 1 segments, each once although tinyobjloader repeats them at every material change.
    EXPECT_EQ(mesh.skippedPrimitives, 6u);
}

TEST(ObjLoader, ConcavePolygonIsEarClipped)
{
    // A U shape whose first corner cannot see the bottom of the notch: a fan from it would cover the notch. Moved
    // away from the origin, tinyobjloader's own triangulation returns only 2 of the 6 triangles (one reversed).
    const fs::path dir = vox::test::scratchDir();
    const double corners[8][2] = {{0, 2}, {0, 0}, {3, 0}, {3, 2}, {2, 2}, {2, 1}, {1, 1}, {1, 2}};
    for (double offset : {0.0, -10.0})
    {
        std::ostringstream obj;
        for (const auto& c : corners)
            obj << "v " << c[0] + offset << ' ' << c[1] + offset << " 0\n";
        obj << "f 1 2 3 4 5 6 7 8\n";
        const Mesh mesh = loadMesh(vox::test::writeFile(dir / "u.obj", obj.str()).string());
        EXPECT_EQ(mesh.triangles.size(), 6u) << offset;
        expectTriangulates(mesh, 5.0, 2);
    }
}

TEST(ObjLoader, FaceWithMoreThan255Corners)
{
    // tinyobjloader keeps corner counts in an unsigned char; the loader takes them from the text instead.
    std::ostringstream obj;
    obj.precision(9);
    const int n = 300;
    const double pi = std::acos(-1.0);
    for (int i = 0; i < n; ++i)
        obj << "v " << float(std::cos(2 * pi * i / n)) << ' ' << float(std::sin(2 * pi * i / n)) << " 0\n";
    obj << "f";
    for (int i = 1; i <= n; ++i)
        obj << ' ' << i;
    obj << "\nf 1 2 3\n";
    const Mesh mesh = loadMesh(vox::test::writeFile(vox::test::scratchDir() / "circle.obj", obj.str()).string());
    ASSERT_EQ(mesh.triangles.size(), size_t(n - 2 + 1));
    EXPECT_EQ(mesh.triangles.back(), (Tri{0, 1, 2}));
    Mesh polygon = mesh;
    polygon.triangles.pop_back();
    double area = 0;
    for (int i = 0; i < n; ++i)
    {
        const Vec3f& a = mesh.positions[size_t(i)];
        const Vec3f& b = mesh.positions[size_t((i + 1) % n)];
        area += 0.5 * (double(a[0]) * b[1] - double(b[0]) * a[1]);
    }
    expectTriangulates(polygon, area, 2);
}

TEST(Triangulate, ConvexDegenerateAndFolded)
{
    std::vector<Tri> out;
    const Vec3f square[] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    EXPECT_EQ(vox::io::detail::triangulatePolygon(square, 4, out), Triangulation::Simple);
    EXPECT_EQ(out, (std::vector<Tri>{{0, 1, 2}, {0, 2, 3}}));
    // Clockwise seen from +z (normal -z): still fanned from corner 0 with the polygon's winding.
    out.clear();
    const Vec3f clockwise[] = {{0, 0, 0}, {0, 1, 0}, {1, 1, 0}, {1, 0, 0}};
    EXPECT_EQ(vox::io::detail::triangulatePolygon(clockwise, 4, out), Triangulation::Simple);
    EXPECT_EQ(out, (std::vector<Tri>{{0, 1, 2}, {0, 2, 3}}));
    // In a plane other than z, and non-planar: a tilted square in y-z.
    out.clear();
    const Vec3f tilted[] = {{0, 0, 0}, {0.1f, 1, 0}, {0, 1, 1}, {-0.1f, 0, 1}};
    EXPECT_EQ(vox::io::detail::triangulatePolygon(tilted, 4, out), Triangulation::Simple);
    EXPECT_EQ(out.size(), 2u);
    // Collinear corners: no area, fanned.
    out.clear();
    const Vec3f line[] = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}};
    EXPECT_EQ(vox::io::detail::triangulatePolygon(line, 4, out), Triangulation::Simple);
    EXPECT_EQ(out, (std::vector<Tri>{{0, 1, 2}, {0, 2, 3}}));
    // A pentagram (self-intersecting): every corner is kept, n - 2 triangles.
    out.clear();
    Vec3f star[5];
    for (int i = 0; i < 5; ++i)
    {
        const double a = std::acos(-1.0) * 2 * ((2 * i) % 5) / 5;
        star[i] = {float(std::cos(a)), float(std::sin(a)), 0};
    }
    vox::io::detail::triangulatePolygon(star, 5, out);
    EXPECT_EQ(out.size(), 3u);
    // NaN corners do not hang or crash.
    out.clear();
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const Vec3f broken[] = {{0, 0, 0}, {nan, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0.5f, nan}};
    vox::io::detail::triangulatePolygon(broken, 5, out);
    EXPECT_EQ(out.size(), 3u);
}

namespace
{

// Twice the signed area of a polygon's projection on z (positive counter-clockwise).
double polygonArea(const std::vector<Vec3f>& p)
{
    double area = 0;
    for (size_t i = 0; i < p.size(); ++i)
    {
        const Vec3f& a = p[i];
        const Vec3f& b = p[(i + 1) % p.size()];
        area += double(a[0]) * b[1] - double(b[0]) * a[1];
    }
    return 0.5 * area;
}

// Triangulates `p` with a work allowance of `workPerCorner` a corner; checks winding and total area.
Triangulation triangulateChecked(const std::vector<Vec3f>& p, uint64_t workPerCorner, size_t& triangles)
{
    std::vector<Tri> out;
    uint64_t work = workPerCorner * p.size();
    const Triangulation result = vox::io::detail::triangulatePolygon(p.data(), uint32_t(p.size()), out, &work);
    triangles = out.size();
    if (result == Triangulation::Simple)
    {
        Mesh mesh;
        mesh.positions = p;
        mesh.triangles = out;
        expectTriangulates(mesh, polygonArea(p), 2);
    }
    return result;
}

} // namespace

TEST(Triangulate, RandomSimplePolygons)
{
    // Star-shaped about the origin (simple by construction), concave, with repeated and collinear corners mixed in.
    std::mt19937 rng(3);
    for (int trial = 0; trial < 300; ++trial)
    {
        const int n = 4 + int(rng() % 200);
        std::vector<Vec3f> p;
        for (int i = 0; i < n; ++i)
        {
            const double a = 2 * std::acos(-1.0) * i / n;
            const double r = 0.2 + (rng() % 1000) / 1000.0;
            p.push_back({float(r * std::cos(a)), float(r * std::sin(a)), 0});
            if (rng() % 17 == 0)
                p.push_back(p.back()); // a repeated corner
        }
        if (trial % 2)
            std::reverse(p.begin(), p.end()); // clockwise
        size_t triangles = 0;
        EXPECT_EQ(triangulateChecked(p, 256, triangles), Triangulation::Simple) << trial;
        EXPECT_LE(triangles, p.size() - 2);
    }
}

TEST(Triangulate, LargeFacesInNearLinearWork)
{
    // 262,144 corners on a circle (float rounding makes many of them straight or slightly reflex) took 146 s; 65,536
    // corners cycling through one triangle's three points (131 KB of OBJ) 9 s. Both now fit in 32 steps a corner.
    const double pi = std::acos(-1.0);
    std::vector<Vec3f> circle(262144);
    for (size_t i = 0; i < circle.size(); ++i)
        circle[i] = {float(std::cos(2 * pi * double(i) / double(circle.size()))),
                     float(std::sin(2 * pi * double(i) / double(circle.size()))), 0};
    size_t triangles = 0;
    EXPECT_EQ(triangulateChecked(circle, 32, triangles), Triangulation::Simple);
    std::vector<Vec3f> cycling(65536);
    for (size_t i = 0; i < cycling.size(); ++i)
        cycling[i] = {float(i % 3 == 1), float(i % 3 == 2), 0};
    std::vector<Tri> out;
    uint64_t work = 32 * cycling.size();
    EXPECT_EQ(vox::io::detail::triangulatePolygon(cycling.data(), uint32_t(cycling.size()), out, &work),
              Triangulation::Simple);
    EXPECT_EQ(out.size(), 21845u); // the triangle, once per turn round it
    // Finely sampled concave outlines: a gear (256 teeth of 256 corners) and a U whose edges are split into
    // 8,192 collinear pieces each (those corners bound no area and get no triangle).
    std::vector<Vec3f> gear(65536);
    for (size_t i = 0; i < gear.size(); ++i)
    {
        const double a = 2 * pi * double(i) / double(gear.size());
        const double r = (i / 128) % 2 ? 1.1 : 1.0;
        gear[i] = {float(r * std::cos(a)), float(r * std::sin(a)), 0};
    }
    EXPECT_EQ(triangulateChecked(gear, 32, triangles), Triangulation::Simple);
    const double u[8][2] = {{0, 2}, {0, 0}, {3, 0}, {3, 2}, {2, 2}, {2, 1}, {1, 1}, {1, 2}};
    std::vector<Vec3f> fineU;
    for (int e = 0; e < 8; ++e)
        for (int j = 0; j < 8192; ++j)
        {
            const double t = j / 8192.0;
            fineU.push_back({float(u[e][0] + (u[(e + 1) % 8][0] - u[e][0]) * t),
                             float(u[e][1] + (u[(e + 1) % 8][1] - u[e][1]) * t), 0});
        }
    EXPECT_EQ(triangulateChecked(fineU, 32, triangles), Triangulation::Simple);
    EXPECT_EQ(triangles, 6u);
}

TEST(Triangulate, PathologicalFacesStopAtTheWorkLimit)
{
    // 65,536 long thin spikes: every ear's box holds thousands of reflex corners. Refused within the allowance
    // (well under a second) rather than run for minutes.
    const double pi = std::acos(-1.0);
    std::vector<Vec3f> star(65536);
    for (size_t i = 0; i < star.size(); ++i)
    {
        const double a = 2 * pi * double(i) / double(star.size());
        const double r = i % 2 ? 1.0 : 0.5;
        star[i] = {float(r * std::cos(a)), float(r * std::sin(a)), 0};
    }
    std::vector<Tri> out;
    EXPECT_EQ(vox::io::detail::triangulatePolygon(star.data(), uint32_t(star.size()), out), Triangulation::TooComplex);
    EXPECT_TRUE(out.empty());
    // Through the OBJ loader: an error naming the line.
    std::ostringstream obj;
    obj.precision(9);
    obj << "v 0 0 -1\nv 1 0 -1\nv 0 1 -1\nf 1 2 3\n";
    for (const Vec3f& p : star)
        obj << "v " << p[0] << ' ' << p[1] << " 0\n";
    obj << 'f';
    for (size_t i = 0; i < star.size(); ++i)
        obj << ' ' << i + 4;
    obj << '\n';
    expectInputError(vox::test::writeFile(vox::test::scratchDir() / "star.obj", obj.str()).string(),
                     "line 65541: a face of 65536 corners is too convoluted to triangulate");
}

// ----------------------------------------------------------------------- OBJ models from assimp

TEST(ObjModels, BoxAndItsUtf16Twin)
{
    const Mesh box = loadMesh(model("OBJ/box.obj"));
    EXPECT_EQ(box.positions.size(), 8u);
    EXPECT_EQ(box.triangles.size(), 12u);
    EXPECT_EQ(box.positions[0], (Vec3f{-0.5f, -0.5f, 0.5f}));
    EXPECT_EQ(box.triangles[0], (Tri{3, 2, 1}));
    const Mesh utf16 = loadMesh(model("OBJ/box_UTF16BE.obj"));
    EXPECT_EQ(utf16.positions, box.positions);
    EXPECT_EQ(utf16.triangles, box.triangles);
}

TEST(ObjModels, RealModels)
{
    // Counts from the files: vertices are the "v" lines, triangles the sum of (corners - 2) over the "f" lines.
    const struct
    {
        const char* name;
        size_t vertices;
        size_t triangles;
    } models[] = {{"OBJ/spider.obj", 762, 1368}, {"OBJ/WusonOBJ.obj", 2117, 3732}, {"OBJ/regr01.obj", 2108, 2710}};
    for (const auto& m : models)
    {
        const Mesh mesh = loadMesh(model(m.name));
        EXPECT_EQ(mesh.positions.size(), m.vertices) << m.name;
        EXPECT_EQ(mesh.triangles.size(), m.triangles) << m.name;
    }
}

TEST(ObjModels, PointsLinesAndMixed)
{
    const Mesh points = loadMesh(model("OBJ/testpoints.obj"));
    EXPECT_TRUE(points.triangles.empty());
    EXPECT_EQ(points.skippedPrimitives, 24u); // 6 lines of 4 points
    const Mesh lines = loadMesh(model("OBJ/testline.obj"));
    EXPECT_TRUE(lines.triangles.empty());
    EXPECT_EQ(lines.skippedPrimitives, 18u); // 6 polylines of 4 vertices
    const Mesh mixed = loadMesh(model("OBJ/testmixed.obj"));
    EXPECT_EQ(mixed.triangles.size(), 12u);
    EXPECT_EQ(mixed.skippedPrimitives, 42u);
}

TEST(ObjModels, ConcavePolygonWithBridgedHole)
{
    // One 66-corner face: an outer ring and a hole joined by a doubled edge (corners 31 and 32 appear twice).
    const std::string path = model("OBJ/concave_polygon.obj");
    const Mesh mesh = loadMesh(path);
    ASSERT_EQ(mesh.triangles.size(), 64u);
    // Signed area of the face in the y-z plane (x is constant), straight from the file's corner list.
    std::istringstream in(readBytes(path));
    std::string line;
    double area = 0;
    while (std::getline(in, line))
        if (line.rfind("f ", 0) == 0)
        {
            std::istringstream corners(line.substr(2));
            std::vector<uint32_t> ids;
            std::string token;
            while (corners >> token)
                ids.push_back(uint32_t(std::stoul(token)) - 1);
            for (size_t i = 0; i < ids.size(); ++i)
            {
                const Vec3f& a = mesh.positions[ids[i]];
                const Vec3f& b = mesh.positions[ids[(i + 1) % ids.size()]];
                area += 0.5 * (double(a[1]) * b[2] - double(b[1]) * a[2]);
            }
        }
    EXPECT_GT(std::fabs(area), 0.1);
    expectTriangulates(mesh, area, 0);
}

TEST(ObjModels, InvalidModels)
{
    // malformed.obj has "f 4 12 2 1" (12 > 8 vertices) and, later, "f 0 7 8 5": tinyobjloader rejects the zero
    // index while parsing, before any index is checked.
    expectInputError(model("invalid/malformed.obj"), "zero value for face index");
    // malformed2.obj names a material that does not exist and has an empty "f": warnings only.
    const Mesh mesh = loadMesh(model("invalid/malformed2.obj"));
    EXPECT_EQ(mesh.positions.size(), 8u);
    EXPECT_EQ(mesh.triangles.size(), 10u);
}

// ======================================================================= glTF built in the tests

TEST(GltfLoader, NodeHierarchyWithTrsAndMatrix)
{
    Bin bin;
    bin.add<float>({0, 0, 0, 1, 0, 0, 0, 1, 0});
    // Parent: T(10, 0, 0) R(180 deg about z) S(2); child: a matrix turning 90 deg about z, then up 5 in z.
    const std::string body = R"("bufferViews":[{"buffer":0,"byteLength":36}],)"
                             R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}],)"
                             R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],)"
                             R"("nodes":[{"translation":[10,0,0],"rotation":[0,0,1,0],"scale":[2,2,2],"children":[1]},)"
                             R"({"matrix":[0,1,0,0, -1,0,0,0, 0,0,1,0, 0,0,5,1],"mesh":0}],)"
                             R"("scene":0,"scenes":[{"nodes":[0]}])";
    const fs::path dir = vox::test::scratchDir();
    const Mesh mesh = loadMesh(vox::test::writeFile(dir / "tree.gltf", document(body, bin)).string());
    const std::vector<Vec3f> expected = {{10, 0, 10}, {10, -2, 10}, {12, 0, 10}};
    EXPECT_EQ(mesh.positions, expected);
    EXPECT_EQ(mesh.triangles, (std::vector<Tri>{{0, 1, 2}}));
    // The same JSON as a .glb gives the same mesh.
    const Mesh glb = loadMesh(vox::test::writeFile(dir / "tree.glb", document(body, bin, Store::Glb)).string());
    EXPECT_EQ(glb.positions, expected);
    EXPECT_EQ(glb.triangles, mesh.triangles);
}

TEST(GltfLoader, MirroringTransformKeepsFrontFaces)
{
    Bin bin;
    bin.add<float>({0, 0, 0, 1, 0, 0, 0, 1, 0});
    const std::string body = R"("bufferViews":[{"buffer":0,"byteLength":36}],)"
                             R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}],)"
                             R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"mode":4}]}],)"
                             R"("nodes":[{"mesh":0},{"mesh":0,"scale":[-1,1,1]}],"scene":0,"scenes":[{"nodes":[0,1]}])";
    const Mesh mesh =
        loadMesh(vox::test::writeFile(vox::test::scratchDir() / "mirror.gltf", document(body, bin)).string());
    const std::vector<Vec3f> expected = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 0}, {-1, 0, 0}, {0, 1, 0}};
    EXPECT_EQ(mesh.positions, expected);
    // Both copies face +z in world space: the mirrored one has its winding flipped back, as the spec's determinant rule
    // implies.
    EXPECT_EQ(mesh.triangles, (std::vector<Tri>{{0, 1, 2}, {3, 5, 4}}));
    EXPECT_GT(signedArea(mesh, mesh.triangles[0], 2), 0);
    EXPECT_GT(signedArea(mesh, mesh.triangles[1], 2), 0);
}

TEST(GltfLoader, MeshInstancedByTwoNodes)
{
    Bin bin;
    bin.add<float>({0, 0, 0, 1, 0, 0, 0, 1, 0});
    const std::string body =
        R"("bufferViews":[{"buffer":0,"byteLength":36}],)"
        R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}],)"
        R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],)"
        R"("nodes":[{"mesh":0},{"mesh":0,"translation":[5,0,0]}],"scene":0,"scenes":[{"nodes":[0,1]}])";
    const Mesh mesh =
        loadMesh(vox::test::writeFile(vox::test::scratchDir() / "twice.gltf", document(body, bin)).string());
    const std::vector<Vec3f> expected = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {5, 0, 0}, {6, 0, 0}, {5, 1, 0}};
    EXPECT_EQ(mesh.positions, expected);
    EXPECT_EQ(mesh.triangles, (std::vector<Tri>{{0, 1, 2}, {3, 4, 5}}));
}

TEST(GltfLoader, WithoutSceneAllRootNodesAreUsed)
{
    Bin bin;
    bin.add<float>({0, 0, 0, 1, 0, 0, 0, 1, 0});
    // Node 1 is node 0's child, so the roots are 0 and 2; node 1 is placed once, under node 0.
    const std::string body =
        R"("bufferViews":[{"buffer":0,"byteLength":36}],)"
        R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}],)"
        R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],)"
        R"("nodes":[{"children":[1],"translation":[1,0,0]},{"mesh":0},{"mesh":0,"translation":[0,0,3]}])";
    const Mesh mesh =
        loadMesh(vox::test::writeFile(vox::test::scratchDir() / "roots.gltf", document(body, bin)).string());
    const std::vector<Vec3f> expected = {{1, 0, 0}, {2, 0, 0}, {1, 1, 0}, {0, 0, 3}, {1, 0, 3}, {0, 1, 3}};
    EXPECT_EQ(mesh.positions, expected);
    EXPECT_EQ(mesh.triangles.size(), 2u);
}

TEST(GltfLoader, StripsAndFans)
{
    Bin bin;
    bin.add<float>({0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0, 0, 2, 0});
    const std::string body = R"("bufferViews":[{"buffer":0,"byteLength":60}],)"
                             R"("accessors":[{"bufferView":0,"componentType":5126,"count":5,"type":"VEC3"}],)"
                             R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"mode":5},)"
                             R"({"attributes":{"POSITION":0},"mode":6}]}],)"
                             R"("nodes":[{"mesh":0}],"scene":0,"scenes":[{"nodes":[0]}])";
    const Mesh mesh =
        loadMesh(vox::test::writeFile(vox::test::scratchDir() / "strips.gltf", document(body, bin)).string());
    EXPECT_EQ(mesh.positions.size(), 10u);
    // Strip: p_i = {v_i, v_(i+1+i%2), v_(i+2-i%2)}; fan: p_i = {v_(i+1), v_(i+2), v_0} (the fan's vertices start at 5).
    const std::vector<Tri> expected = {{0, 1, 2}, {1, 3, 2}, {2, 3, 4}, {6, 7, 5}, {7, 8, 5}, {8, 9, 5}};
    EXPECT_EQ(mesh.triangles, expected);
}

TEST(GltfLoader, IndexComponentTypes)
{
    Bin bin;
    bin.add<float>({0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0});
    const size_t u8 = bin.add<uint8_t>({0, 1, 2});
    const size_t u16 = bin.add<uint16_t>({0, 2, 3});
    const size_t u32 = bin.add<uint32_t>({1, 2, 3});
    const std::string body =
        R"("bufferViews":[{"buffer":0,"byteLength":48},{"buffer":0,"byteOffset":)" + std::to_string(u8) +
        R"(,"byteLength":3},{"buffer":0,"byteOffset":)" + std::to_string(u16) +
        R"(,"byteLength":6},{"buffer":0,"byteOffset":)" + std::to_string(u32) +
        R"(,"byteLength":12}],)"
        R"("accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3"},)"
        R"({"bufferView":1,"componentType":5121,"count":3,"type":"SCALAR"},)"
        R"({"bufferView":2,"componentType":5123,"count":3,"type":"SCALAR"},)"
        R"({"bufferView":3,"componentType":5125,"count":3,"type":"SCALAR"}],)"
        R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1},)"
        R"({"attributes":{"POSITION":0},"indices":2},{"attributes":{"POSITION":0},"indices":3}]}],)"
        R"("nodes":[{"mesh":0}],"scene":0,"scenes":[{"nodes":[0]}])";
    const Mesh mesh =
        loadMesh(vox::test::writeFile(vox::test::scratchDir() / "indices.gltf", document(body, bin)).string());
    EXPECT_EQ(mesh.positions.size(), 12u);
    EXPECT_EQ(mesh.triangles, (std::vector<Tri>{{0, 1, 2}, {4, 6, 7}, {9, 10, 11}}));
}

TEST(GltfLoader, InterleavedBuffer)
{
    Bin bin;
    // position, normal; position, normal; ... with a 24-byte stride.
    bin.add<float>({0, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 1, 0, 1, 0, 0, 0, 1});
    const std::string body = R"("bufferViews":[{"buffer":0,"byteLength":72,"byteStride":24}],)"
                             R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"},)"
                             R"({"bufferView":0,"byteOffset":12,"componentType":5126,"count":3,"type":"VEC3"}],)"
                             R"("meshes":[{"primitives":[{"attributes":{"POSITION":0,"NORMAL":1}}]}],)"
                             R"("nodes":[{"mesh":0}],"scene":0,"scenes":[{"nodes":[0]}])";
    const Mesh mesh =
        loadMesh(vox::test::writeFile(vox::test::scratchDir() / "interleaved.gltf", document(body, bin)).string());
    EXPECT_EQ(mesh.positions, kTriangle);
    EXPECT_EQ(mesh.triangles, (std::vector<Tri>{{0, 1, 2}}));
    // Reading NORMAL as POSITION proves the stride is honoured from a non-zero offset.
    const Mesh normals =
        loadMesh(vox::test::writeFile(vox::test::scratchDir() / "normals.gltf",
                                      document(replaced(body, R"("POSITION":0,"NORMAL":1)", R"("POSITION":1)"), bin))
                     .string());
    EXPECT_EQ(normals.positions, (std::vector<Vec3f>{{0, 0, 1}, {0, 0, 1}, {0, 0, 1}}));
}

TEST(GltfLoader, SparseAccessors)
{
    Bin bin;
    bin.add<float>({0, 0, 0, 1, 0, 0, 0, 1, 0});
    const size_t indices16 = bin.add<uint16_t>({2});
    const size_t values = bin.add<float>({0, 0, 9});
    const size_t indices8 = bin.add<uint8_t>({1, 2});
    const size_t values2 = bin.add<float>({0, 3, 0, 4, 0, 0});
    const std::string body =
        R"("bufferViews":[{"buffer":0,"byteLength":36},)"
        R"({"buffer":0,"byteOffset":)" +
        std::to_string(indices16) +
        R"(,"byteLength":2},)"
        R"({"buffer":0,"byteOffset":)" +
        std::to_string(values) +
        R"(,"byteLength":12},)"
        R"({"buffer":0,"byteOffset":)" +
        std::to_string(indices8) +
        R"(,"byteLength":2},)"
        R"({"buffer":0,"byteOffset":)" +
        std::to_string(values2) +
        R"(,"byteLength":24}],)"
        // Accessor 0 substitutes vertex 2 of real data; accessor 1 has no bufferView, so starts as zeros.
        R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3",)"
        R"("sparse":{"count":1,"indices":{"bufferView":1,"componentType":5123},"values":{"bufferView":2}}},)"
        R"({"componentType":5126,"count":3,"type":"VEC3",)"
        R"("sparse":{"count":2,"indices":{"bufferView":3,"componentType":5121},"values":{"bufferView":4}}}],)"
        R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}},{"attributes":{"POSITION":1}}]}],)"
        R"("nodes":[{"mesh":0}],"scene":0,"scenes":[{"nodes":[0]}])";
    const fs::path dir = vox::test::scratchDir();
    const Mesh mesh = loadMesh(vox::test::writeFile(dir / "sparse.gltf", document(body, bin)).string());
    const std::vector<Vec3f> expected = {{0, 0, 0}, {1, 0, 0}, {0, 0, 9}, {0, 0, 0}, {0, 3, 0}, {4, 0, 0}};
    EXPECT_EQ(mesh.positions, expected);
    EXPECT_EQ(mesh.triangles, (std::vector<Tri>{{0, 1, 2}, {3, 4, 5}}));

    expectInputError(
        vox::test::writeFile(dir / "bad_index.gltf", document(replaced(body, R"("count":1,)", R"("count":2,)"), bin))
            .string(),
        "reads past the end of bufferView 1");
    Bin outOfRange;
    outOfRange.add<float>({0, 0, 0, 1, 0, 0, 0, 1, 0});
    outOfRange.add<uint16_t>({3});
    outOfRange.add<float>({0, 0, 9});
    outOfRange.add<uint8_t>({1, 2});
    outOfRange.add<float>({0, 3, 0, 4, 0, 0});
    expectInputError(vox::test::writeFile(dir / "out_of_range.gltf", document(body, outOfRange)).string(),
                     "accessor 0: sparse index 3 is out of range");
    expectInputError(
        vox::test::writeFile(dir / "signed.gltf",
                             document(replaced(body, R"("componentType":5121},)", R"("componentType":5120},)"), bin))
            .string(),
        "sparse indices are BYTE");
    expectInputError(
        vox::test::writeFile(dir / "too_many.gltf",
                             document(replaced(body, R"("count":2,"indices")", R"("count":4,"indices")"), bin))
            .string(),
        "sparse count of 4, but only 3 elements");
}

TEST(GltfLoader, QuantizedPositions)
{
    Bin bin;
    // KHR_mesh_quantization: attribute strides are padded to 4 bytes.
    const size_t bytes = bin.add<int8_t>({127, 0, 0, 0, -128, 0, 64, 0, 0, 127, -127, 0});
    const size_t ushorts = bin.add<uint16_t>({65535, 0, 0, 0, 0, 65535, 0, 0, 0, 0, 32768, 0});
    const size_t shorts = bin.add<int16_t>({300, -2, 0, 0, 1, 1, 1, 0, 0, 0, -300, 0});
    const size_t ubytes = bin.add<uint8_t>({255, 0, 51, 0, 0, 255, 0, 0, 0, 0, 255, 0});
    auto view = [](size_t offset, int length, int stride)
    {
        return R"({"buffer":0,"byteOffset":)" + std::to_string(offset) + R"(,"byteLength":)" + std::to_string(length) +
               R"(,"byteStride":)" + std::to_string(stride) + "}";
    };
    const std::string body =
        R"("extensionsUsed":["KHR_mesh_quantization"],"extensionsRequired":["KHR_mesh_quantization"],)"
        R"("bufferViews":[)" +
        view(bytes, 12, 4) + "," + view(ushorts, 24, 8) + "," + view(shorts, 24, 8) + "," + view(ubytes, 12, 4) + "]," +
        R"("accessors":[{"bufferView":0,"componentType":5120,"normalized":true,"count":3,"type":"VEC3"},)"
        R"({"bufferView":1,"componentType":5123,"normalized":true,"count":3,"type":"VEC3"},)"
        R"({"bufferView":2,"componentType":5122,"count":3,"type":"VEC3"},)"
        R"({"bufferView":3,"componentType":5121,"normalized":true,"count":3,"type":"VEC3"}],)"
        R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}},{"attributes":{"POSITION":1}},)"
        R"({"attributes":{"POSITION":2}},{"attributes":{"POSITION":3}}]}],)"
        R"("nodes":[{"mesh":0}],"scene":0,"scenes":[{"nodes":[0]}])";
    const Mesh mesh = loadMesh(
        vox::test::writeFile(vox::test::scratchDir() / "quantized.glb", document(body, bin, Store::Glb)).string());
    // Normalized signed: max(c / 127, -1), so -128 and -127 both give -1; unsigned: c / 65535, c / 255.
    const std::vector<Vec3f> expected = {{1, 0, 0},
                                         {-1, 0, float(64 / 127.0)},
                                         {0, 1, -1}, // BYTE, normalized
                                         {1, 0, 0},
                                         {0, 1, 0},
                                         {0, 0, float(32768 / 65535.0)}, // UNSIGNED_SHORT, normalized
                                         {300, -2, 0},
                                         {1, 1, 1},
                                         {0, 0, -300}, // SHORT, plain integers
                                         {1, 0, float(51 / 255.0)},
                                         {0, 1, 0},
                                         {0, 0, 1}}; // UNSIGNED_BYTE, normalized
    EXPECT_EQ(mesh.positions, expected);
    EXPECT_EQ(mesh.triangles.size(), 4u);
}

TEST(GltfLoader, MorphTargetsUseDefaultWeights)
{
    Bin bin;
    bin.add<float>({0, 0, 0, 1, 0, 0, 0, 1, 0});
    const size_t offsets = bin.add<float>({0, 0, 1, 0, 0, 1, 0, 0, 1});
    const std::string body =
        R"("bufferViews":[{"buffer":0,"byteLength":36},{"buffer":0,"byteOffset":)" + std::to_string(offsets) +
        R"(,"byteLength":36}],)"
        R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"},)"
        R"({"bufferView":1,"componentType":5126,"count":3,"type":"VEC3"}],)"
        R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"targets":[{"POSITION":1}]}],"weights":[0.5]}],)"
        R"("nodes":[{"mesh":0},{"mesh":0,"weights":[2]}],"scene":0,"scenes":[{"nodes":[0,1]}])";
    const Mesh mesh =
        loadMesh(vox::test::writeFile(vox::test::scratchDir() / "morph.gltf", document(body, bin)).string());
    const std::vector<Vec3f> expected = {{0, 0, 0.5f}, {1, 0, 0.5f}, {0, 1, 0.5f}, {0, 0, 2}, {1, 0, 2}, {0, 1, 2}};
    EXPECT_EQ(mesh.positions, expected);
}

TEST(GltfLoader, PointsAndLinesAreSkippedAndCounted)
{
    Bin bin;
    bin.add<float>({0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0});
    const std::string body =
        R"("bufferViews":[{"buffer":0,"byteLength":48}],)"
        R"("accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3"}],)"
        R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"mode":0},{"attributes":{"POSITION":0},"mode":1},)"
        R"({"attributes":{"POSITION":0},"mode":2},{"attributes":{"POSITION":0},"mode":3},)"
        R"({"attributes":{"POSITION":0},"mode":4},{"attributes":{"NORMAL":0},"mode":4}]}],)"
        R"("nodes":[{"mesh":0}],"scene":0,"scenes":[{"nodes":[0]}])";
    const Mesh mesh =
        loadMesh(vox::test::writeFile(vox::test::scratchDir() / "lines.gltf", document(body, bin)).string());
    // 4 points, 2 LINES segments, 4 LINE_LOOP segments, 3 LINE_STRIP segments.
    EXPECT_EQ(mesh.skippedPrimitives, 13u);
    // TRIANGLES with 4 vertices: one triangle, the last vertex ignored; the primitive without POSITION is skipped.
    EXPECT_EQ(mesh.triangles, (std::vector<Tri>{{0, 1, 2}}));
    EXPECT_EQ(mesh.positions.size(), 4u);
}

TEST(GltfLoader, NonFiniteCoordinatesPassThrough)
{
    Bin bin;
    bin.add<float>(
        {0, 0, 0, std::numeric_limits<float>::quiet_NaN(), 0, 0, 0, std::numeric_limits<float>::infinity(), 0});
    const std::string body = R"("bufferViews":[{"buffer":0,"byteLength":36}],)"
                             R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}],)"
                             R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],)"
                             R"("nodes":[{"mesh":0}],"scene":0,"scenes":[{"nodes":[0]}])";
    const Mesh mesh =
        loadMesh(vox::test::writeFile(vox::test::scratchDir() / "nan.gltf", document(body, bin)).string());
    ASSERT_EQ(mesh.positions.size(), 3u);
    EXPECT_TRUE(std::isnan(mesh.positions[1][0]));
    EXPECT_TRUE(std::isinf(mesh.positions[2][1]));
    EXPECT_EQ(mesh.triangles.size(), 1u);
}

TEST(GltfLoader, ExternalBufferAndPathsWithSpaces)
{
    const fs::path dir = vox::test::scratchDir() / "with spaces";
    fs::create_directories(dir);
    const TriangleDoc doc;
    vox::test::writeFile(dir / "tri angle.bin", doc.bin.bytes());
    // A percent-encoded URI (as the spec wants) and a raw one with a space (as exporters write).
    for (const char* uri : {"tri%20angle.bin", "tri angle.bin"})
    {
        const fs::path path =
            vox::test::writeFile(dir / "my model.gltf", document(doc.body, doc.bin, Store::External, uri));
        const Mesh mesh = loadMesh(path.string());
        EXPECT_EQ(mesh.positions, kTriangle) << uri;
        EXPECT_EQ(mesh.triangles, (std::vector<Tri>{{0, 1, 2}})) << uri;
    }
    // The same through a .glb whose buffer is external.
    const std::string json =
        "{\"asset\":{\"version\":\"2.0\"},\"buffers\":[{\"byteLength\":" + std::to_string(doc.bin.size()) +
        ",\"uri\":\"tri%20angle.bin\"}]," + doc.body + "}";
    EXPECT_EQ(loadMesh(vox::test::writeFile(dir / "my model.glb", glbContainer(json, "")).string()).positions,
              kTriangle);
}

TEST(GltfLoader, MissingExternalBufferIsAnInputError)
{
    const fs::path dir = vox::test::scratchDir();
    const TriangleDoc doc;
    fs::create_directories(dir / "sub");
    // The buffer exists in the working directory but not next to the glTF file: it must not be found there.
    vox::test::writeFile(dir / "data.bin", doc.bin.bytes());
    const fs::path path =
        vox::test::writeFile(dir / "sub" / "model.gltf", document(doc.body, doc.bin, Store::External, "data.bin"));
    const fs::path cwd = fs::current_path();
    fs::current_path(dir);
    expectInputError("sub/model.gltf", "File not found : data.bin");
    fs::current_path(cwd);
    expectInputError(path.string(), "data.bin");
    // Wrong size is an error too.
    vox::test::writeFile(dir / "sub" / "data.bin", doc.bin.bytes().substr(4));
    expectInputError(path.string(), "File size mismatch");
}

TEST(GltfLoader, RequiredExtensions)
{
    const fs::path dir = vox::test::scratchDir();
    const TriangleDoc doc;
    auto requiring = [&](const std::string& extension)
    {
        return vox::test::writeFile(dir / (extension + ".gltf"),
                                    doc.with(R"("nodes")", R"("extensionsUsed":[")" + extension +
                                                               R"("],"extensionsRequired":[")" + extension +
                                                               R"("],"nodes")"))
            .string();
    };
    for (const char* refused : {"EXT_mesh_gpu_instancing", "VENDOR_something_new"})
        expectInputError(requiring(refused), std::string("requires the glTF extension ") + refused);
    // Decoded (io_gltf_compression_test.cpp), so a file that requires them but compresses nothing loads as it is.
    for (const char* allowed : {"KHR_mesh_quantization", "KHR_materials_clearcoat", "KHR_texture_transform",
                                "KHR_lights_punctual", "KHR_materials_pbrSpecularGlossiness",
                                "KHR_draco_mesh_compression", "EXT_meshopt_compression", "KHR_meshopt_compression"})
        EXPECT_EQ(loadMesh(requiring(allowed)).triangles.size(), 1u) << allowed;
}

TEST(GltfLoader, BrokenAccessorsBufferViewsAndIndices)
{
    const fs::path dir = vox::test::scratchDir();
    const TriangleDoc doc;
    int n = 0;
    auto check = [&](const std::string& json, const std::string& fragment) {
        expectInputError(vox::test::writeFile(dir / ("case" + std::to_string(n++) + ".gltf"), json).string(), fragment);
    };

    check(TriangleDoc({0, 1, 5}).json(),
          "mesh 0 primitive 0: index 5 (element 2 of accessor 1) is out of range: POSITION has 3 vertices");
    check(doc.with(R"("count":3,"type":"VEC3")", R"("count":4,"type":"VEC3")"),
          "accessor 0 (48 bytes at offset 0) reads past the end of bufferView 0 (36 bytes)");
    check(doc.with(R"("bufferView":0,"componentType")", R"("bufferView":0,"byteOffset":4,"componentType")"),
          "accessor 0 (36 bytes at offset 4) reads past the end of bufferView 0");
    check(doc.with(R"("byteOffset":36,"byteLength":6)", R"("byteOffset":40,"byteLength":6)"),
          "bufferView 1 (6 bytes at offset 40) reads past the end of buffer 0 (42 bytes)");
    check(doc.with(R"("byteLength":36})", R"("byteLength":36,"byteStride":4})"),
          "bufferView 0 has byteStride 4, less than the 12 bytes of each element of accessor 0");
    check(doc.with(R"("count":3,"type":"VEC3")", R"("count":4611686018427387904,"type":"VEC3")"),
          "accessor 0 has 4611686018427387904 elements");
    check(doc.with(R"("count":3,"type":"VEC3")", R"("count":1000000000,"type":"VEC3")"), "reads past the end");
    check(doc.with(R"("POSITION":0)", R"("POSITION":7)"),
          "mesh 0 primitive 0's POSITION uses accessor 7, which does not exist");
    check(doc.with(R"({"bufferView":0,)", R"({"bufferView":9,)"), "accessor 0 uses bufferView 9, which does not exist");
    check(doc.with(R"({"buffer":0,"byteLength":36})", R"({"buffer":3,"byteLength":36})"), "bufferView 0 uses buffer 3");
    check(
        doc.with(R"("componentType":5126,"count":3,"type":"VEC3")", R"("componentType":5126,"count":3,"type":"VEC2")"),
        "uses accessor 0 of VEC2 FLOAT; it must be VEC3");
    check(
        doc.with(R"("componentType":5126,"count":3,"type":"VEC3")", R"("componentType":5125,"count":3,"type":"VEC3")"),
        "uses accessor 0 of VEC3 UNSIGNED_INT; it must be VEC3");
    check(doc.with(R"("componentType":5123,)", R"("componentType":5122,)"), "accessor 1 of SCALAR SHORT for indices");
    check(doc.with(R"("componentType":5123,)", R"("componentType":5126,)"), "accessor 1 of SCALAR FLOAT for indices");
    check(doc.with(R"("SCALAR")", R"("VEC3")"), "accessor 1 of VEC3 UNSIGNED_SHORT for indices");
    check(doc.with(R"("indices":1)", R"("indices":1,"mode":7)"), "mesh 0 primitive 0 has mode 7");
}

TEST(GltfLoader, BrokenNodesAndScenes)
{
    const fs::path dir = vox::test::scratchDir();
    const TriangleDoc doc;
    int n = 0;
    auto check = [&](const std::string& json, const std::string& fragment) {
        expectInputError(vox::test::writeFile(dir / ("case" + std::to_string(n++) + ".gltf"), json).string(), fragment);
    };
    const std::string nodes = R"("nodes":[{"mesh":0}])";

    check(doc.with(nodes, R"("nodes":[{"mesh":3}])"), "node 0 uses mesh 3, which does not exist (the file has 1)");
    check(doc.with(nodes, R"("nodes":[{"children":[1]},{"children":[0],"mesh":0}])"),
          "node hierarchy has a cycle: 0 -> 1 -> 0");
    check(doc.with(nodes, R"("nodes":[{"mesh":0,"children":[0]}])"), "node hierarchy has a cycle: 0 -> 0");
    check(doc.with(R"("nodes":[{"mesh":0}],"scene":0,"scenes":[{"nodes":[0]}])",
                   R"("nodes":[{"children":[2]},{"children":[2]},{"mesh":0}],"scene":0,"scenes":[{"nodes":[0,1]}])"),
          "node 2 is reached twice");
    check(doc.with(nodes, R"("nodes":[{"mesh":0,"children":[5]}])"), "node 0 refers to node 5, which does not exist");
    check(doc.with(R"("scenes":[{"nodes":[0]}])", R"("scenes":[{"nodes":[4]}])"), "the scene refers to node 4");
    check(doc.with(R"("scene":0)", R"("scene":3)"), "the default scene 3 does not exist (the file has 1 scenes)");
    check(doc.with(nodes, R"("nodes":[{"mesh":0,"matrix":[1,0,0,0,0,1,0,0,0,0,1,0,0,0,0]}])"),
          "node 0: matrix has 15 numbers, not 16");
    check(doc.with(nodes, R"("nodes":[{"mesh":0,"translation":[1,2]}])"), "node 0: translation has 2 numbers, not 3");
    check(doc.with(nodes, R"("nodes":[{"mesh":0,"rotation":[0,0,0,0]}])"), "node 0: rotation is the zero quaternion");
    // Without a scene, a cycle that no root reaches is never walked: nothing to voxelize, no error.
    const Mesh orphans =
        loadMesh(vox::test::writeFile(dir / "orphans.gltf",
                                      doc.with(R"("nodes":[{"mesh":0}],"scene":0,"scenes":[{"nodes":[0]}])",
                                               R"("nodes":[{"children":[1]},{"children":[0],"mesh":0}])"))
                     .string());
    EXPECT_TRUE(orphans.triangles.empty());
}

TEST(GltfLoader, JsonAndVersionErrors)
{
    const fs::path dir = vox::test::scratchDir();
    const TriangleDoc doc;
    expectInputError(
        vox::test::writeFile(dir / "syntax.gltf", "{\"asset\": {\"version\": \"2.0\"},\n \"nodes\": [\n").string(),
        "parse error");
    expectInputError(vox::test::writeFile(dir / "short.gltf", "{}").string(), "JSON string too short");
    expectInputError(vox::test::writeFile(dir / "noasset.gltf", "{\"nodes\":[]}").string(),
                     "\"asset\" object not found");
    expectInputError(vox::test::writeFile(dir / "v1.gltf", replaced(doc.json(), "\"2.0\"", "\"1.0\"")).string(),
                     "glTF version 1.0 is not supported");
    expectInputError(vox::test::writeFile(dir / "array.gltf", "[1, 2, 3]").string(), "not a JSON object");
}

TEST(GltfLoader, DeeplyNestedJsonIsRefusedBeforeParsing)
{
    // 20,000 nested arrays in "extras" (40 KB) overflowed the stack inside tinygltf's JSON conversion (SIGSEGV).
    const fs::path dir = vox::test::scratchDir();
    const TriangleDoc doc;
    auto nested = [&](size_t depth)
    { return R"("extras":)" + std::string(depth, '[') + std::string(depth, ']') + R"(,"nodes")"; };
    const std::string deep = doc.with(R"("nodes")", nested(20000));
    expectInputError(vox::test::writeFile(dir / "deep.gltf", deep).string(), "nests more than 256 levels deep");
    const std::string deepJson = replaced(
        R"({"asset":{"version":"2.0"},"buffers":[{"byteLength":42}],)" + doc.body + "}", R"("nodes")", nested(20000));
    expectInputError(vox::test::writeFile(dir / "deep.glb", glbContainer(deepJson, doc.bin.bytes())).string(),
                     "nests more than 256 levels deep");
    // Within the limit, and brackets inside strings (escaped quotes too) do not count.
    EXPECT_EQ(loadMesh(vox::test::writeFile(dir / "ok.gltf", doc.with(R"("nodes")", nested(200))).string()).positions,
              kTriangle);
    const std::string quoted = R"("extras":{"s":"\"[[[[)" + std::string(5000, '[') + R"("},"nodes")";
    EXPECT_EQ(loadMesh(vox::test::writeFile(dir / "quoted.gltf", doc.with(R"("nodes")", quoted)).string()).positions,
              kTriangle);
}

TEST(GltfLoader, DeclaredSizeIsCheckedBeforeAllocating)
{
    const fs::path dir = vox::test::scratchDir();
    // 231 bytes: one accessor of 2^26 + 1 zeros (no bufferView: valid glTF, free in the file), placed by 8 nodes.
    // 2^26 elements took 2.7 GB and 17 s; with 8 nodes 5.5 GB, then exit 5 after 57 s.
    auto zeros = [](int nodes, const std::string& sparse)
    {
        std::string list, refs;
        for (int i = 0; i < nodes; ++i)
        {
            list += std::string(i ? "," : "") + R"({"mesh":0})";
            refs += std::string(i ? "," : "") + std::to_string(i);
        }
        return R"({"asset":{"version":"2.0"},)" + sparse +
               R"("accessors":[{"componentType":5126,"count":67108865,"type":"VEC3"}],)"
               R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"nodes":[)" +
               list + R"(],"scene":0,"scenes":[{"nodes":[)" + refs + "]}]}";
    };
    const std::string eight = vox::test::writeFile(dir / "eight.gltf", zeros(8, "")).string();
    try
    {
        loadMesh(eight);
        ADD_FAILURE() << "loaded";
    }
    catch (const vox::UnsupportedError& e)
    {
        EXPECT_EQ(std::string(e.what()), eight + ": declares 178956968 triangles (a mesh counts once for every node "
                                                 "that places it), over the limit of 33554432; raise it with "
                                                 "--max-triangles");
    }
    // One node: within the budget, and all at the origin, so skipped with a warning without reading a vertex.
    EXPECT_TRUE(loadMesh(vox::test::writeFile(dir / "one.gltf", zeros(1, "")).string()).positions.empty());
    // Vertices count too (3 per allowed triangle): a few indices into a huge POSITION accessor.
    vox::io::LoadOptions small;
    small.maxTriangles = 1000;
    const TriangleDoc doc;
    vox::test::writeFile(dir / "vertices.gltf",
                         doc.with(R"({"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"})",
                                  R"({"componentType":5126,"count":3001,"type":"VEC3"})"));
    try
    {
        loadMesh((dir / "vertices.gltf").string(), small);
        ADD_FAILURE() << "loaded";
    }
    catch (const vox::UnsupportedError& e)
    {
        EXPECT_NE(std::string(e.what()).find("declares 3001 vertices (a mesh counts once for every node that places "
                                             "it), over the limit of 3000; raise it with --max-triangles"),
                  std::string::npos)
            << e.what();
    }
    // Malformed counts stay input errors: bytes the file does not have are not a budget matter.
    expectInputError(vox::test::writeFile(dir / "past.gltf",
                                          doc.with(R"("count":3,"type":"VEC3")", R"("count":1000000000,"type":"VEC3")"))
                         .string(),
                     "reads past the end");
}

TEST(GltfLoader, BrokenGlbContainers)
{
    const fs::path dir = vox::test::scratchDir();
    const TriangleDoc doc;
    const std::string good = document(doc.body, doc.bin, Store::Glb);
    auto write = [&](const char* name, const std::string& bytes)
    { return vox::test::writeFile(dir / name, bytes).string(); };

    expectInputError(write("v1.glb", glbContainer(doc.json(), "", 1)), "binary glTF version 1 is not supported");
    expectInputError(write("short.glb", good.substr(0, 10)), "truncated binary glTF: 10 bytes");
    expectInputError(write("cut.glb", good.substr(0, good.size() - 4)), "truncated binary glTF: the header says");
    // A BIN chunk that claims its header's 8 bytes more than there are: tinygltf alone would read past the file.
    std::string overlong = good;
    const uint32_t jsonLength = [&]
    {
        uint32_t v;
        std::memcpy(&v, overlong.data() + 12, 4);
        return v;
    }();
    uint32_t binLength;
    std::memcpy(&binLength, overlong.data() + 20 + jsonLength, 4);
    binLength += 8;
    std::memcpy(overlong.data() + 20 + jsonLength, &binLength, 4);
    expectInputError(write("overlong.glb", overlong), "the BIN chunk (52 bytes) runs past the end");
    // Trailing bytes after the GLB are ignored with a warning.
    EXPECT_EQ(loadMesh(write("trailing.glb", good + "garbage!")).positions, kTriangle);
}

// ======================================================================= files a mesh names (issue 13.2)

namespace
{

// Runs `load` on a thread; if it has not returned after 10 s (blocked opening a FIFO), opens and closes a writer on
// each FIFO so that it does, and fails the test.
template <typename F> void boundedByFifos(const std::vector<fs::path>& fifos, F load)
{
    auto done = std::async(std::launch::async, load);
    if (done.wait_for(std::chrono::seconds(10)) != std::future_status::ready)
    {
        ADD_FAILURE() << "the load blocked on a FIFO";
        for (const fs::path& fifo : fifos)
            ::close(::open(fifo.c_str(), O_WRONLY | O_NONBLOCK));
    }
    done.get();
}

} // namespace

TEST(Confinement, ReferencesResolveInsideTheFolder)
{
    using vox::io::detail::resolveReference;
    const fs::path dir = vox::test::scratchDir();
    fs::create_directories(dir / "asset" / "sub");
    fs::create_directories(dir / "elsewhere");
    vox::test::writeFile(dir / "secret.mtl", "newmtl s\n");
    vox::test::writeFile(dir / "asset" / "sub" / "in.bin", "1234");
    vox::test::writeFile(dir / "elsewhere" / "lib.mtl", "newmtl e\n");
    fs::create_symlink("../secret.mtl", dir / "asset" / "link_out.mtl");
    fs::create_symlink("sub/in.bin", dir / "asset" / "link_in.bin");
    const std::string asset = (dir / "asset").string();

    const auto ok = resolveReference(asset, "sub/../sub/in.bin", {});
    EXPECT_EQ(ok.problem, "");
    EXPECT_EQ(ok.size, 4u);
    EXPECT_EQ(ok.resolved, fs::canonical(dir / "asset" / "sub" / "in.bin").string());
    EXPECT_EQ(resolveReference(asset, "link_in.bin", {}).problem, "");
    for (const std::string& name :
         std::vector<std::string>{"../secret.mtl", "link_out.mtl", "/etc/hostname", (dir / "secret.mtl").string()})
    {
        const auto ref = resolveReference(asset, name, {});
        EXPECT_TRUE(ref.found) << name;
        EXPECT_NE(ref.problem.find("outside the folder"), std::string::npos) << name << ": " << ref.problem;
    }
    EXPECT_NE(resolveReference(asset, ".", {}).problem.find("folder, not a file"), std::string::npos);
    EXPECT_NE(resolveReference(asset, "/dev/zero", {dir.string()}).problem, "");
    const auto missing = resolveReference(asset, "nothere.bin", {});
    EXPECT_FALSE(missing.found);
    EXPECT_EQ(missing.problem, "not found");
    // An allowed folder: anything inside it, however named.
    EXPECT_EQ(resolveReference(asset, "../elsewhere/lib.mtl", {(dir / "elsewhere").string()}).problem, "");
    EXPECT_NE(resolveReference(asset, "../secret.mtl", {(dir / "elsewhere").string()}).problem, "");
    // A folder whose name merely starts like the allowed one is not inside it.
    fs::create_directories(dir / "elsewhere2");
    vox::test::writeFile(dir / "elsewhere2" / "x.mtl", "");
    EXPECT_NE(resolveReference(asset, "../elsewhere2/x.mtl", {(dir / "elsewhere").string()}).problem, "");
}

TEST(Confinement, GltfBuffersOutsideTheFolderAreRefused)
{
    const fs::path dir = vox::test::scratchDir();
    fs::create_directories(dir / "asset");
    const TriangleDoc doc;
    vox::test::writeFile(dir / "outside.bin", doc.bin.bytes());
    vox::test::writeFile(dir / "asset" / "inside.bin", doc.bin.bytes());
    fs::create_symlink("../outside.bin", dir / "asset" / "link.bin");
    auto gltf = [&](const std::string& name, const std::string& uri)
    { return vox::test::writeFile(dir / "asset" / name, document(doc.body, doc.bin, Store::External, uri)).string(); };
    EXPECT_EQ(loadMesh(gltf("inside.gltf", "inside.bin")).positions, kTriangle);
    // "../outside.bin" was read and the bake succeeded; percent-encoded dots are decoded before the check.
    expectInputError(gltf("up.gltf", "../outside.bin"), "buffer file '../outside.bin' is refused: it resolves to '" +
                                                            fs::canonical(dir / "outside.bin").string() +
                                                            "', outside the folder");
    expectInputError(gltf("encoded.gltf", "%2e%2e/outside.bin"), "buffer file '../outside.bin' is refused");
    expectInputError(gltf("link.gltf", "link.bin"), "buffer file 'link.bin' is refused: it resolves to");
    expectInputError(gltf("abs.gltf", (dir / "outside.bin").string()), "outside the folder");
    // "." made tinygltf try to allocate 8 EiB (the folder's size through an ifstream).
    expectInputError(gltf("dot.gltf", "."), "buffer file '.' is refused: it is a folder, not a file");
    // With the folder allowed, the same file loads.
    vox::io::LoadOptions allow;
    allow.allowedDirs = {dir.string()};
    EXPECT_EQ(loadMesh(gltf("up.gltf", "../outside.bin"), allow).positions, kTriangle);
    EXPECT_EQ(loadMesh(gltf("link.gltf", "link.bin"), allow).positions, kTriangle);
    // A FIFO buffer blocked tinygltf forever.
    const fs::path fifo = dir / "asset" / "pipe.bin";
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    boundedByFifos({fifo}, [&] { expectInputError(gltf("pipe.gltf", "pipe.bin"), "not a regular file"); });
}

TEST(Confinement, ObjMaterialLibrariesOutsideTheFolderAreIgnored)
{
    const fs::path dir = vox::test::scratchDir();
    fs::create_directories(dir / "asset");
    // FIFOs, so that opening them shows: the old reader opened every name and blocked on these forever.
    const fs::path outside = dir / "outside.mtl";
    const fs::path inside = dir / "asset" / "pipe.mtl";
    ASSERT_EQ(::mkfifo(outside.c_str(), 0600), 0);
    ASSERT_EQ(::mkfifo(inside.c_str(), 0600), 0);
    const std::string obj = vox::test::writeFile(dir / "asset" / "m.obj", "mtllib ../outside.mtl\n"
                                                                          "mtllib " +
                                                                              outside.string() +
                                                                              "\n"
                                                                              "mtllib pipe.mtl\n"
                                                                              "mtllib /dev/zero\n"
                                                                              "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
                                .string();
    boundedByFifos({outside, inside}, [&] { EXPECT_EQ(loadMesh(obj).triangles, (std::vector<Tri>{{0, 1, 2}})); });
}

TEST(Confinement, InputBytesAreCheckedBeforeReading)
{
    const fs::path dir = vox::test::scratchDir();
    const TriangleDoc doc;
    vox::test::writeFile(dir / "data.bin", doc.bin.bytes());
    const std::string json = document(doc.body, doc.bin, Store::External, "data.bin");
    const std::string path = vox::test::writeFile(dir / "m.gltf", json).string();
    vox::io::LoadOptions small;
    small.maxInputBytes = json.size() - 1;
    try
    {
        loadMesh(path, small);
        ADD_FAILURE() << "loaded";
    }
    catch (const vox::UnsupportedError& e)
    {
        EXPECT_EQ(std::string(e.what()), path + ": " + std::to_string(json.size()) + " bytes, over the limit of " +
                                             std::to_string(json.size() - 1) +
                                             " bytes; raise it with --max-input-bytes");
    }
    // The buffer file counts too: the .gltf fits, the two together do not.
    small.maxInputBytes = json.size() + doc.bin.size() - 1;
    EXPECT_THROW(loadMesh(path, small), vox::UnsupportedError);
    small.maxInputBytes = json.size() + doc.bin.size();
    EXPECT_EQ(loadMesh(path, small).positions, kTriangle);
}

// ======================================================================= glTF models from assimp

TEST(GltfModels, BoxTexturedInAllThreeForms)
{
    const Mesh external = loadMesh(model("glTF2/BoxTextured-glTF/BoxTextured.gltf"));
    EXPECT_EQ(external.positions.size(), 24u);
    EXPECT_EQ(external.triangles.size(), 12u);
    // The root's matrix turns the -0.5..0.5 box by -90 degrees about x: still the same box.
    for (const Vec3f& p : external.positions)
        for (float c : p)
            EXPECT_EQ(std::fabs(c), 0.5f);
    for (const char* other :
         {"glTF2/BoxTextured-glTF-Binary/BoxTextured.glb", "glTF2/BoxTextured-glTF-Embedded/BoxTextured.gltf",
          "glTF2/BoxTextured-glTF-pbrSpecularGlossiness/BoxTextured.gltf",
          "glTF2/BoxTextured-glTF-techniqueWebGL/BoxTextured.gltf"})
    {
        const Mesh mesh = loadMesh(model(other));
        EXPECT_EQ(mesh.positions, external.positions) << other;
        EXPECT_EQ(mesh.triangles, external.triangles) << other;
    }
}

TEST(GltfModels, TwoCylinderEngine)
{
    // 82 nodes, 29 meshes; counts from the file's accessors walked down the scene.
    const Mesh mesh = loadMesh(model("glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb"));
    EXPECT_EQ(mesh.triangles.size(), 121496u);
    EXPECT_EQ(mesh.positions.size(), 84657u);
    EXPECT_EQ(mesh.skippedPrimitives, 0u);
}

TEST(GltfModels, BoxWithInfinites)
{
    const Mesh mesh = loadMesh(model("glTF2/BoxWithInfinites-glTF-Binary/BoxWithInfinites.glb"));
    EXPECT_EQ(mesh.triangles.size(), 12u);
    size_t nonFinite = 0;
    for (const Vec3f& p : mesh.positions)
        nonFinite += !(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]));
    EXPECT_GT(nonFinite, 0u);
}

TEST(GltfModels, PrimitiveModes)
{
    const std::string folder = "glTF2/glTF-Asset-Generator/Mesh_PrimitiveMode/Mesh_PrimitiveMode_";
    const uint64_t skipped[16] = {1024, 4, 4, 4, 0, 0, 0, 1024, 4, 4, 4, 0, 0, 0, 0, 0};
    for (int i = 0; i < 16; ++i)
    {
        const std::string name = model(folder + (i < 10 ? "0" : "") + std::to_string(i) + ".gltf");
        const Mesh mesh = loadMesh(name);
        EXPECT_EQ(mesh.skippedPrimitives, skipped[i]) << name;
        EXPECT_EQ(mesh.triangles.size(), skipped[i] ? 0u : 2u) << name;
        if (skipped[i] == 0)
        {
            // Every triangle mode draws the same square [-0.5, 0.5]^2, facing +z.
            double area = 0;
            for (const Tri& t : mesh.triangles)
            {
                EXPECT_GT(signedArea(mesh, t, 2), 0) << name;
                area += signedArea(mesh, t, 2);
            }
            EXPECT_DOUBLE_EQ(area, 1.0) << name;
        }
    }
}

TEST(GltfModels, OtherValidModels)
{
    const Mesh morph = loadMesh(model("glTF2/glTF-Sample-Models/AnimatedMorphCube-glTF/AnimatedMorphCube.gltf"));
    EXPECT_EQ(morph.triangles.size(), 12u);
    EXPECT_FALSE(loadMesh(model("glTF2/simple_skin/simple_skin.gltf")).triangles.empty());
    EXPECT_FALSE(loadMesh(model("glTF2/ClearCoat-glTF/ClearCoatTest.gltf")).triangles.empty());
    EXPECT_FALSE(loadMesh(model("glTF2/textureTransform/TextureTransformTest.gltf")).triangles.empty());
    EXPECT_FALSE(loadMesh(model("glTF2/cameras/Cameras.gltf")).triangles.empty());
    // Wrongly typed material properties do not matter to geometry.
    for (const char* name : {"badExtension", "badNumber", "badObject", "badString", "badUint"})
        EXPECT_EQ(loadMesh(model(std::string("glTF2/wrongTypes/") + name + ".gltf")).triangles.size(), 12u) << name;
    // "primitives" is an object, not an array: tinygltf ignores it, leaving a mesh without primitives (a warning).
    EXPECT_TRUE(loadMesh(model("glTF2/wrongTypes/badArray.gltf")).triangles.empty());
}

TEST(GltfModels, IncorrectVertexArrays)
{
    // Eight meshes: triangles of 36 and 35 vertices and indices, lines likewise. The counts that are not a multiple
    // of the mode's size lose their remainder (with a warning); the bufferViews past the end of the 514-byte
    // buffer are never read.
    const Mesh mesh = loadMesh(model("glTF2/IncorrectVertexArrays/Cube.gltf"));
    EXPECT_EQ(mesh.triangles.size(), 12u + 11u + 12u + 11u);
    EXPECT_EQ(mesh.skippedPrimitives, 18u + 17u + 18u + 17u);
}

TEST(GltfModels, InvalidModels)
{
    expectInputError(model("glTF2/IndexOutOfRange/IndexOutOfRange.gltf"), "is out of range: POSITION has 24 vertices");
    expectInputError(model("glTF2/IndexOutOfRange/AllIndicesOutOfRange.gltf"),
                     "is out of range: POSITION has 24 vertices");
    expectInputError(model("glTF2/MissingBin/BoxTextured.gltf"), "File not found : BoxTextured0.bin");
    expectInputError(model("glTF2/RecursiveNodes/RecursiveNodes.gltf"), "node hierarchy has a cycle: 0 -> 1 -> 0");
    expectInputError(model("glTF2/TestNoRootNode/NoScene.gltf"), "the default scene 0 does not exist");
    // "scene": "hello" is ignored by tinygltf; the folder lacks the buffer the file names.
    expectInputError(model("glTF2/SchemaFailures/sceneWrongType.gltf"), "File not found : BoxTextured0.bin");
    const Mesh empty = loadMesh(model("glTF2/TestNoRootNode/SceneWithoutNodes.gltf"));
    EXPECT_TRUE(empty.positions.empty());
}

// ======================================================================= robustness

namespace
{

// Loads `bytes` (written to `path`) and accepts a mesh or a vox::Error whose message starts with the path.
void expectGraceful(const fs::path& path, const std::string& bytes, const std::string& what)
{
    vox::test::writeFile(path, bytes);
    try
    {
        const Mesh mesh = loadMesh(path.string());
        for (const Tri& t : mesh.triangles)
            for (uint32_t v : t)
                ASSERT_LT(v, mesh.positions.size()) << what;
    }
    catch (const vox::Error& e)
    {
        ASSERT_EQ(std::string(e.what()).rfind(path.string() + ": ", 0), 0u) << what << ": " << e.what();
        ASSERT_EQ(std::string(e.what()).find('\n'), std::string::npos) << what << ": " << e.what();
    }
}

void truncations(const fs::path& path, const std::string& bytes, size_t step)
{
    for (size_t length = 0; length < bytes.size(); length += step)
        expectGraceful(path, bytes.substr(0, length), "length " + std::to_string(length));
}

} // namespace

TEST(Robustness, TruncatedGlb)
{
    const fs::path dir = vox::test::scratchDir();
    truncations(dir / "box.glb", readBytes(model("glTF2/BoxTextured-glTF-Binary/BoxTextured.glb")), 1);
}

TEST(Robustness, TruncatedGltfAndBin)
{
    const fs::path dir = vox::test::scratchDir();
    const fs::path source = kModels / "glTF2/BoxTextured-glTF";
    const std::string gltf = readBytes(source / "BoxTextured.gltf");
    const std::string bin = readBytes(source / "BoxTextured0.bin");
    vox::test::writeFile(dir / "BoxTextured0.bin", bin);
    truncations(dir / "BoxTextured.gltf", gltf, 1);
    vox::test::writeFile(dir / "BoxTextured.gltf", gltf);
    for (size_t length = 0; length < bin.size(); ++length)
    {
        vox::test::writeFile(dir / "BoxTextured0.bin", bin.substr(0, length));
        expectGraceful(dir / "BoxTextured.gltf", gltf, "bin length " + std::to_string(length));
    }
}

TEST(Robustness, TruncatedObj)
{
    const fs::path dir = vox::test::scratchDir();
    truncations(dir / "box.obj", readBytes(model("OBJ/box.obj")), 1);
    truncations(dir / "spider.obj", readBytes(model("OBJ/spider.obj")), 97);
    truncations(dir / "mixed.obj",
                "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4 -3 -2 -1\no b\nf 1/1/1 2//1 3\nl 1 2\np 3\n", 1);
}

TEST(Robustness, CorruptedGlbBytes)
{
    // Every byte of a GLB that uses strides, sparse accessors, several index types and a node tree, overwritten in
    // turn with a few values: JSON damage, wrong counts and offsets, indices out of range.
    Bin bin;
    bin.add<float>({0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0});
    const size_t indices = bin.add<uint16_t>({0, 1, 2, 2, 1, 3});
    const size_t sparseIndices = bin.add<uint8_t>({1});
    const size_t sparseValues = bin.add<float>({5, 5, 5});
    const std::string body =
        R"("bufferViews":[{"buffer":0,"byteLength":48,"byteStride":12},{"buffer":0,"byteOffset":)" +
        std::to_string(indices) + R"(,"byteLength":12},{"buffer":0,"byteOffset":)" + std::to_string(sparseIndices) +
        R"(,"byteLength":1},{"buffer":0,"byteOffset":)" + std::to_string(sparseValues) +
        R"(,"byteLength":12}],)"
        R"("accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3",)"
        R"("sparse":{"count":1,"indices":{"bufferView":2,"componentType":5121},"values":{"bufferView":3}}},)"
        R"({"bufferView":1,"componentType":5123,"count":6,"type":"SCALAR"}],)"
        R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1},)"
        R"({"attributes":{"POSITION":0},"mode":5}]}],)"
        R"("nodes":[{"children":[1],"scale":[1,2,3]},{"mesh":0,"matrix":[1,0,0,0,0,1,0,0,0,0,1,0,1,2,3,1]}],)"
        R"("scene":0,"scenes":[{"nodes":[0]}])";
    const std::string good = document(body, bin, Store::Glb);
    const fs::path dir = vox::test::scratchDir();
    ASSERT_EQ(loadMesh(vox::test::writeFile(dir / "good.glb", good).string()).triangles.size(), 4u);
    for (size_t i = 0; i < good.size(); ++i)
        for (char value : {'\0', '9', '\xff', '-'})
        {
            std::string bytes = good;
            bytes[i] = value;
            expectGraceful(dir / "corrupt.glb", bytes, "byte " + std::to_string(i));
        }
}

TEST(Robustness, ArbitraryTextIsNotACrash)
{
    const fs::path dir = vox::test::scratchDir();
    for (const char* text : {"\x00\x01\x02", "f", "f \n", "v\nf 1 1 1\n", "vt 1 2\nvn 0 0 1\nf 1/1/1 1/1/1 1/1/1\n",
                             "f 1/ 2/ 3/\n", "v 0 0 0\nf 1 1 1 1 1 1 1\n", "glTF", "{", "{\"asset\":{\"version\":2}}"})
        expectGraceful(dir / "text.bin", text, text);
}

namespace
{

// True when `text` holds no byte a terminal acts on (C0 controls, DEL, ESC sequences start with 0x1b).
bool terminalSafe(const std::string& text)
{
    for (unsigned char c : text)
        if (c < 0x20 || c == 0x7f)
            return false;
    return true;
}

} // namespace

TEST(Robustness, FileTextInErrorsIsEscapedAndCut)
{
    const fs::path dir = vox::test::scratchDir();
    // A corrupt data: URI of a million bytes: tinygltf echoes it whole in its error.
    const std::string corrupt = R"({"asset":{"version":"2.0"},"buffers":[{"byteLength":4,"uri":)"
                                R"("data:application/octet-stream;base64,)" +
                                std::string(1000000, '!') + R"("}]})";
    const std::string path = vox::test::writeFile(dir / "corrupt.gltf", corrupt).string();
    try
    {
        loadMesh(path);
        ADD_FAILURE() << "loaded";
    }
    catch (const vox::InputError& e)
    {
        const std::string message = e.what();
        EXPECT_LT(message.size(), 2500u);
        EXPECT_NE(message.find("more bytes)"), std::string::npos) << message.substr(0, 300);
        EXPECT_TRUE(terminalSafe(message));
    }
    // A required extension whose name (JSON escapes) holds ESC ] 0 ; ... BEL, the sequence that retitles a terminal.
    const TriangleDoc doc;
    const std::string evil = R"(EVIL_\u001b]0;pwned\u0007)";
    const std::string escaped =
        vox::test::writeFile(dir / "evil.gltf",
                             doc.with(R"("nodes")", R"("extensionsRequired":[")" + evil + R"("],"nodes")"))
            .string();
    try
    {
        loadMesh(escaped);
        ADD_FAILURE() << "loaded";
    }
    catch (const vox::InputError& e)
    {
        EXPECT_TRUE(terminalSafe(e.what())) << e.what();
        EXPECT_NE(std::string(e.what()).find("EVIL_\\x1b]0;pwned\\x07"), std::string::npos) << e.what();
    }
}

TEST(Robustness, WarningsAreEscapedCutAndBounded)
{
    vox::io::detail::Warnings warnings("odd\x1bname.obj");
    warnings.add("material [ '\x1b[31mred\x07' ] not found in .mtl");
    warnings.add("material [ '\x1b[31mred\x07' ] not found in .mtl");
    // 100000 different names: kept to the first 64 kinds and a count, in linear time (this was quadratic).
    for (int i = 0; i < 100000; ++i)
        warnings.add("material [ 'm" + std::to_string(i) + "' ] not found in .mtl");
    warnings.add(std::string(100000, 'x'));
    const std::vector<std::string> lines = warnings.lines();
    ASSERT_EQ(lines.size(), vox::io::detail::Warnings::kMaxDistinct + 1);
    EXPECT_EQ(lines[0], "odd\\x1bname.obj: material [ '\\x1b[31mred\\x07' ] not found in .mtl (2 times)");
    EXPECT_EQ(lines.back(), "odd\\x1bname.obj: 99938 more warning(s) of other kinds not shown");
    for (const std::string& line : lines)
        EXPECT_TRUE(terminalSafe(line)) << line;
}

TEST(ObjLoader, NanAndInfCoordinatesStayNonFinite)
{
    // tinyobjloader reads "nan" as 0; the loader keeps it non-finite so sanitize() can skip the triangle.
    const auto dir = vox::test::scratchDir();
    const auto path =
        vox::test::writeFile(dir / "nan.obj", "v 0 0 0\nv 1 0 0\nv NaN 0 -inf\nv 0 1 3.5\nf 1 2 3\nf 1 2 4\n");
    const vox::Mesh m = loadMesh(path.string());
    ASSERT_EQ(m.positions.size(), 4u);
    EXPECT_TRUE(std::isnan(m.positions[2][0]));
    EXPECT_EQ(m.positions[2][1], 0.0f);
    EXPECT_TRUE(std::isnan(m.positions[2][2]));
    EXPECT_EQ(m.positions[3][2], 3.5f);
    vox::Mesh copy = m;
    const auto stats = vox::sanitize(copy);
    EXPECT_EQ(stats.nonFinite, 1u);
    EXPECT_EQ(copy.triangleCount(), 1u);
}

TEST(ObjLoader, VertexWithTwoCoordinatesIsAnError)
{
    // tinyobjloader would make the missing z a silent 0.
    const auto dir = vox::test::scratchDir();
    const auto path = vox::test::writeFile(dir / "short.obj", "v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n");
    try
    {
        loadMesh(path.string());
        FAIL() << "expected an InputError";
    }
    catch (const vox::InputError& e)
    {
        EXPECT_EQ(std::string(e.what()), path.string() + ": line 2: vertex has fewer than 3 coordinates");
    }
}

// fuzz_obj: tinyobjloader converts a skin weight's joint id with int(float), undefined past int's range; the
// loader turns vw lines into comments before it parses (tests/fuzz/regressions/obj/ubsan-tinyobj-vw-joint-id).
TEST(MeshLoader, SkinWeightLinesAreIgnored)
{
    const auto dir = vox::test::scratchDir();
    const std::string obj = "v 0 0 0\nvw 1 1e38 1\nv 1 0 0\n  vw 2 -1e38 0.5\nv 0 1 0\nf 1 2 3\n";
    const Mesh mesh = loadMesh(vox::test::writeFile(dir / "weights.obj", obj).string());
    EXPECT_EQ(mesh.positions, kTriangle);
    EXPECT_EQ(mesh.triangles, (std::vector<Tri>{{0, 1, 2}}));
}
