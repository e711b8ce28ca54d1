// glTF compressed geometry: KHR_draco_mesh_compression and EXT_meshopt_compression (with KHR_mesh_quantization).
// The compressed files are made here, with the encoders of the same Debian libraries (draco's Encoder,
// meshoptimizer's meshopt_encode*), from meshes whose uncompressed glTF is made alongside; each pair must voxelize to
// the same exact voxels. Nothing binary is committed.
#include "core/error.h"
#include "io/mesh_loader.h"
#include "test_support.h"

#include <draco/compression/decode.h>
#include <draco/compression/encode.h>
#include <draco/mesh/mesh.h>
#include <gtest/gtest.h>
#include <meshoptimizer.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using vox::Mesh;
using vox::io::loadMesh;
using vox::io::LoadOptions;

namespace
{

std::string dataUri(const std::string& bytes)
{
    return "data:application/octet-stream;base64," + vox::test::base64(bytes);
}

template <typename T> std::string raw(const std::vector<T>& values)
{
    return std::string(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T));
}

std::vector<uint32_t> flatIndices(const Mesh& mesh)
{
    std::vector<uint32_t> out;
    for (const auto& t : mesh.triangles)
        out.insert(out.end(), t.begin(), t.end());
    return out;
}

std::vector<float> flatPositions(const Mesh& mesh)
{
    std::vector<float> out;
    for (const auto& p : mesh.positions)
        out.insert(out.end(), p.begin(), p.end());
    return out;
}

// A one-node document around `meshes`, `accessors`, `bufferViews` and `buffers` (JSON arrays' contents).
std::string gltf(const std::string& buffers, const std::string& views, const std::string& accessors,
                 const std::string& primitive, const std::string& extensions = "", const std::string& node = "")
{
    return R"({"asset":{"version":"2.0"},)" + extensions + R"("buffers":[)" + buffers + R"(],"bufferViews":[)" + views +
           R"(],"accessors":[)" + accessors + R"(],"meshes":[{"primitives":[)" + primitive +
           R"(]}],"nodes":[{"mesh":0)" + node + R"(}],"scene":0,"scenes":[{"nodes":[0]}]})";
}

std::string positionAccessor(size_t count, const std::string& view, const std::string& componentType = "5126",
                             const std::string& extra = "")
{
    return R"({)" + view + R"("componentType":)" + componentType + R"(,"count":)" + std::to_string(count) +
           R"(,"type":"VEC3")" + extra + "}";
}

std::string indexAccessor(size_t count, const std::string& view)
{
    return R"({)" + view + R"("componentType":5125,"count":)" + std::to_string(count) + R"(,"type":"SCALAR"})";
}

// The plain glTF of a mesh: float positions, uint32 indices, in one data-URI buffer.
std::string plainGltf(const Mesh& mesh)
{
    const std::string positions = raw(flatPositions(mesh));
    const std::string indices = raw(flatIndices(mesh));
    return gltf(R"({"byteLength":)" + std::to_string(positions.size() + indices.size()) + R"(,"uri":")" +
                    dataUri(positions + indices) + R"("})",
                R"({"buffer":0,"byteLength":)" + std::to_string(positions.size()) + R"(},{"buffer":0,"byteOffset":)" +
                    std::to_string(positions.size()) + R"(,"byteLength":)" + std::to_string(indices.size()) + "}",
                positionAccessor(mesh.positions.size(), R"("bufferView":0,)") + "," +
                    indexAccessor(3 * mesh.triangles.size(), R"("bufferView":1,)"),
                R"({"attributes":{"POSITION":0},"indices":1})");
}

// ---- Draco

struct DracoData
{
    std::string bytes;
    uint32_t points = 0;
    uint32_t faces = 0;
    uint32_t positionId = 0;
};

// Lossless (no quantization: float positions are kept bit for bit); Edgebreaker may reorder points and faces, so the
// counts are read back from a decode, as an exporter knows them.
DracoData dracoEncode(const Mesh& mesh)
{
    draco::Mesh dm;
    dm.set_num_points(uint32_t(mesh.positions.size()));
    draco::GeometryAttribute ga;
    ga.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32, false, 12, 0);
    const int att = dm.AddAttribute(ga, true, uint32_t(mesh.positions.size()));
    for (uint32_t i = 0; i < mesh.positions.size(); ++i)
        dm.attribute(att)->SetAttributeValue(draco::AttributeValueIndex(i), mesh.positions[i].data());
    for (const auto& t : mesh.triangles)
        dm.AddFace({draco::PointIndex(t[0]), draco::PointIndex(t[1]), draco::PointIndex(t[2])});
    draco::Encoder encoder;
    draco::EncoderBuffer buffer;
    EXPECT_TRUE(encoder.EncodeMeshToBuffer(dm, &buffer).ok());
    DracoData out;
    out.bytes.assign(buffer.data(), buffer.size());
    out.positionId = dm.attribute(att)->unique_id();
    draco::DecoderBuffer in;
    in.Init(out.bytes.data(), out.bytes.size());
    draco::Decoder decoder;
    auto decoded = decoder.DecodeMeshFromBuffer(&in);
    EXPECT_TRUE(decoded.ok());
    if (decoded.ok())
    {
        out.points = decoded.value()->num_points();
        out.faces = decoded.value()->num_faces();
    }
    return out;
}

// `required`: the extension is in extensionsRequired and the accessors have no bufferView; otherwise they point at
// `fallback` data (the mesh uncompressed, or whatever the test gives).
std::string dracoGltf(const DracoData& d, bool required, const Mesh* fallback = nullptr)
{
    std::string bin = d.bytes;
    std::string views = R"({"buffer":0,"byteLength":)" + std::to_string(d.bytes.size()) + "}";
    std::string positionView;
    std::string indexView;
    size_t points = d.points;
    size_t corners = 3 * size_t(d.faces);
    if (fallback != nullptr)
    {
        while (bin.size() % 4 != 0)
            bin += '\0';
        const std::string positions = raw(flatPositions(*fallback));
        const std::string indices = raw(flatIndices(*fallback));
        views += R"(,{"buffer":0,"byteOffset":)" + std::to_string(bin.size()) + R"(,"byteLength":)" +
                 std::to_string(positions.size()) + R"(},{"buffer":0,"byteOffset":)" +
                 std::to_string(bin.size() + positions.size()) + R"(,"byteLength":)" + std::to_string(indices.size()) +
                 "}";
        bin += positions + indices;
        positionView = R"("bufferView":1,)";
        indexView = R"("bufferView":2,)";
        points = fallback->positions.size();
        corners = 3 * fallback->triangles.size();
    }
    const std::string used = R"("extensionsUsed":["KHR_draco_mesh_compression"],)";
    return gltf(R"({"byteLength":)" + std::to_string(bin.size()) + R"(,"uri":")" + dataUri(bin) + R"("})", views,
                positionAccessor(points, positionView) + "," + indexAccessor(corners, indexView),
                R"({"attributes":{"POSITION":0},"indices":1,"extensions":{"KHR_draco_mesh_compression":)"
                R"({"bufferView":0,"attributes":{"POSITION":)" +
                    std::to_string(d.positionId) + "}}}}",
                required ? used + R"("extensionsRequired":["KHR_draco_mesh_compression"],)" : used);
}

// ---- meshopt

struct MeshoptStreams
{
    std::string vertices; // ATTRIBUTES, stride `stride`
    std::string indices;  // TRIANGLES, 4-byte indices
};

MeshoptStreams meshoptEncode(const std::string& vertexBytes, size_t count, size_t stride,
                             const std::vector<uint32_t>& indices)
{
    MeshoptStreams out;
    std::vector<unsigned char> v(meshopt_encodeVertexBufferBound(count, stride));
    v.resize(meshopt_encodeVertexBuffer(v.data(), v.size(), vertexBytes.data(), count, stride));
    std::vector<unsigned char> i(meshopt_encodeIndexBufferBound(indices.size(), count));
    i.resize(meshopt_encodeIndexBuffer(i.data(), i.size(), indices.data(), indices.size()));
    out.vertices.assign(v.begin(), v.end());
    out.indices.assign(i.begin(), i.end());
    return out;
}

// A meshopt glTF: buffer 0 holds the compressed streams; buffer 1 is the fallback, without data ({"fallback":true})
// unless `fallbackData` is given. `extension` names EXT_ or KHR_meshopt_compression; `positions` describes the
// position accessor's componentType and extra members (quantized positions), `node` the node's extra members.
struct MeshoptDoc
{
    std::string extension = "EXT_meshopt_compression";
    bool required = true;
    std::string fallbackData; // empty: a fallback buffer without data
    std::string componentType = "5126";
    std::string positionExtra;
    std::string node;
    std::string mode = "ATTRIBUTES";
};

std::string meshoptGltf(const MeshoptStreams& s, size_t count, size_t stride, size_t indexCount, const MeshoptDoc& doc)
{
    std::string bin = s.vertices;
    while (bin.size() % 4 != 0)
        bin += '\0';
    const size_t indexAt = bin.size();
    bin += s.indices;
    const size_t vertexBytes = count * stride;
    const size_t fallbackSize = vertexBytes + 4 * indexCount;
    std::string fallback = R"({"byteLength":)" + std::to_string(fallbackSize);
    if (doc.fallbackData.empty())
        fallback += R"(,"extensions":{")" + doc.extension + R"(":{"fallback":true}}})";
    else
        fallback += R"(,"uri":")" + dataUri(doc.fallbackData) + R"("})";
    const auto view = [&](size_t offset, size_t length, const std::string& strideText, size_t compressedAt,
                          size_t compressedLength, size_t elementStride, size_t elements, const std::string& mode)
    {
        return R"({"buffer":1,"byteOffset":)" + std::to_string(offset) + R"(,"byteLength":)" + std::to_string(length) +
               strideText + R"(,"extensions":{")" + doc.extension + R"(":{"buffer":0,"byteOffset":)" +
               std::to_string(compressedAt) + R"(,"byteLength":)" + std::to_string(compressedLength) +
               R"(,"byteStride":)" + std::to_string(elementStride) + R"(,"count":)" + std::to_string(elements) +
               R"(,"mode":")" + mode + R"("}}})";
    };
    const std::string views =
        view(0, vertexBytes, R"(,"byteStride":)" + std::to_string(stride), 0, s.vertices.size(), stride, count,
             doc.mode) +
        "," + view(vertexBytes, 4 * indexCount, "", indexAt, s.indices.size(), 4, indexCount, "TRIANGLES");
    std::string used = R"("extensionsUsed":[")" + doc.extension + R"(")";
    std::string required = R"("extensionsRequired":[")" + doc.extension + R"(")";
    if (doc.componentType != "5126")
    {
        used += R"(,"KHR_mesh_quantization")";
        required += R"(,"KHR_mesh_quantization")";
    }
    const std::string extensions = used + "]," + (doc.required ? required + "]," : std::string());
    return gltf(R"({"byteLength":)" + std::to_string(bin.size()) + R"(,"uri":")" + dataUri(bin) + R"("},)" + fallback,
                views,
                positionAccessor(count, R"("bufferView":0,)", doc.componentType, doc.positionExtra) + "," +
                    indexAccessor(indexCount, R"("bufferView":1,)"),
                R"({"attributes":{"POSITION":0},"indices":1})", extensions, doc.node);
}

template <typename E> std::string expectError(const fs::path& path, const std::string& fragment)
{
    const std::string message = vox::test::expectThrows<E>([&] { loadMesh(path.string()); });
    EXPECT_EQ(message.rfind(path.string() + ": ", 0), 0u) << message;
    EXPECT_NE(message.find(fragment), std::string::npos) << "expected '" << fragment << "' in: " << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    return message;
}

const Mesh& testMesh()
{
    static const Mesh mesh = vox::test::torusMesh({0.2f, -0.1f, 0.3f}, 1.0f, 0.35f, 24);
    return mesh;
}

} // namespace

TEST(GltfCompression, DracoGivesTheSameVoxelsAsTheOriginal)
{
    const fs::path dir = vox::test::scratchDir();
    const Mesh& mesh = testMesh();
    const Mesh plain = loadMesh(vox::test::writeFile(dir / "plain.gltf", plainGltf(mesh)).string());
    const DracoData d = dracoEncode(mesh);
    ASSERT_GT(d.faces, 0u);
    const Mesh draco = loadMesh(vox::test::writeFile(dir / "draco.gltf", dracoGltf(d, true)).string());
    EXPECT_EQ(draco.triangles.size(), d.faces);
    const vox::Aabb box = vox::bounds(plain);
    const auto expected = vox::test::exactVoxels(plain, box, 32);
    EXPECT_GT(expected.first, 500u);
    EXPECT_EQ(vox::test::exactVoxels(draco, box, 32), expected);
    // The same in a .glb (data URI buffer kept; the JSON chunk is patched and the container rebuilt).
    const Mesh glb =
        loadMesh(vox::test::writeFile(dir / "draco.glb", vox::test::glbContainer(dracoGltf(d, true), "")).string());
    EXPECT_EQ(vox::test::exactVoxels(glb, box, 32), expected);
}

TEST(GltfCompression, DracoFallbackIsUsedWhenTheExtensionIsOptional)
{
    const fs::path dir = vox::test::scratchDir();
    const Mesh& mesh = testMesh();
    DracoData d = dracoEncode(mesh);
    // Optional, with uncompressed accessors: those are read (a box here, so that the source is plain to see), and the
    // Draco data, made garbage, is never decoded.
    const Mesh box = vox::test::boxMesh({0, 0, 0}, {1, 1, 1});
    DracoData garbage = d;
    garbage.bytes.assign(d.bytes.size(), '\x55');
    const Mesh fallback =
        loadMesh(vox::test::writeFile(dir / "fallback.gltf", dracoGltf(garbage, false, &box)).string());
    EXPECT_EQ(fallback.triangles.size(), 12u);
    // Optional without fallback data: decoded.
    const Mesh decoded = loadMesh(vox::test::writeFile(dir / "optional.gltf", dracoGltf(d, false)).string());
    EXPECT_EQ(decoded.triangles.size(), d.faces);
    // Required, with fallback data: decoded (a reader that does not decode may not load it at all).
    const Mesh bad = vox::test::boxMesh({0, 0, 0}, {1, 1, 1});
    expectError<vox::InputError>(vox::test::writeFile(dir / "required.gltf", dracoGltf(garbage, true, &bad)),
                                 "the Draco data cannot be decoded");
}

TEST(GltfCompression, MalformedDraco)
{
    const fs::path dir = vox::test::scratchDir();
    const DracoData d = dracoEncode(testMesh());
    DracoData wrongCount = d;
    wrongCount.points += 1;
    expectError<vox::InputError>(vox::test::writeFile(dir / "count.gltf", dracoGltf(wrongCount, true)),
                                 "mesh 0 primitive 0 (KHR_draco_mesh_compression) POSITION: the Draco data has " +
                                     std::to_string(d.points) + " points, and accessor 0 declares " +
                                     std::to_string(d.points + 1));
    DracoData wrongId = d;
    wrongId.positionId = 7;
    expectError<vox::InputError>(vox::test::writeFile(dir / "id.gltf", dracoGltf(wrongId, true)),
                                 "the Draco data has no attribute with id 7");
    std::string text = dracoGltf(d, true);
    // A Draco bufferView that does not exist: the index accessor, pointed at it for tinygltf, makes tinygltf refuse.
    text.replace(text.find(R"("bufferView":0,"attributes")"), 14, R"("bufferView":9)");
    expectError<vox::InputError>(vox::test::writeFile(dir / "view.gltf", text), "accessor[1] invalid bufferView");
    // Every truncation of the Draco stream (its bufferView's byteLength cut): an error or, where Draco still decodes
    // a mesh, a load; never a crash.
    for (size_t length = 0; length < d.bytes.size(); length += 1 + length / 8)
    {
        DracoData cut = d;
        cut.bytes.resize(length);
        const fs::path path = vox::test::writeFile(dir / "cut.gltf", dracoGltf(cut, true));
        try
        {
            const Mesh mesh = loadMesh(path.string());
            for (const auto& t : mesh.triangles)
                for (const uint32_t v : t)
                    ASSERT_LT(v, mesh.positions.size());
        }
        catch (const vox::Error& e)
        {
            ASSERT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
        }
    }
}

TEST(GltfCompression, MeshoptGivesTheSameVoxelsAsTheOriginal)
{
    const fs::path dir = vox::test::scratchDir();
    const Mesh& mesh = testMesh();
    const Mesh plain = loadMesh(vox::test::writeFile(dir / "plain.gltf", plainGltf(mesh)).string());
    const std::vector<uint32_t> indices = flatIndices(mesh);
    const std::string vertices = raw(flatPositions(mesh));
    const MeshoptStreams s = meshoptEncode(vertices, mesh.positions.size(), 12, indices);
    const vox::Aabb box = vox::bounds(plain);
    const auto expected = vox::test::exactVoxels(plain, box, 32);
    for (const char* name : {"EXT_meshopt_compression", "KHR_meshopt_compression"})
    {
        SCOPED_TRACE(name);
        MeshoptDoc doc;
        doc.extension = name;
        const std::string text = meshoptGltf(s, mesh.positions.size(), 12, indices.size(), doc);
        const Mesh gltf = loadMesh(vox::test::writeFile(dir / "meshopt.gltf", text).string());
        EXPECT_EQ(gltf.positions, plain.positions); // lossless
        EXPECT_EQ(gltf.triangles.size(), plain.triangles.size());
        EXPECT_EQ(vox::test::exactVoxels(gltf, box, 32), expected);
        const Mesh glb =
            loadMesh(vox::test::writeFile(dir / "meshopt.glb", vox::test::glbContainer(text, "")).string());
        EXPECT_EQ(vox::test::exactVoxels(glb, box, 32), expected);
    }
}

TEST(GltfCompression, MeshoptWithQuantizedPositionsAndANodeTransform)
{
    // KHR_mesh_quantization: int16 positions (stride 8, the glTF alignment), dequantized by the node's scale and
    // translation, as gltfpack writes them; the same file without meshopt is the original.
    const fs::path dir = vox::test::scratchDir();
    const Mesh& mesh = testMesh();
    const vox::Aabb b = vox::bounds(mesh);
    const double scale = std::max({b.max[0] - b.min[0], b.max[1] - b.min[1], b.max[2] - b.min[2]}) / 32767.0;
    std::string quantized;
    for (const auto& p : mesh.positions)
    {
        for (int c = 0; c < 3; ++c)
        {
            const auto q = int16_t(std::lround((p[c] - b.min[c]) / scale));
            quantized.append(reinterpret_cast<const char*>(&q), 2);
        }
        quantized.append(2, '\0');
    }
    const std::vector<uint32_t> indices = flatIndices(mesh);
    const MeshoptStreams s = meshoptEncode(quantized, mesh.positions.size(), 8, indices);
    MeshoptDoc doc;
    doc.componentType = "5122";
    char node[256];
    std::snprintf(node, sizeof node, R"(,"scale":[%.17g,%.17g,%.17g],"translation":[%.17g,%.17g,%.17g])", scale, scale,
                  scale, b.min[0], b.min[1], b.min[2]);
    doc.node = node;
    const Mesh compressed = loadMesh(
        vox::test::writeFile(dir / "q.gltf", meshoptGltf(s, mesh.positions.size(), 8, indices.size(), doc)).string());
    // The original: the same document with the fallback buffer holding the uncompressed data, the extension optional.
    doc.required = false;
    doc.fallbackData = quantized + raw(indices);
    MeshoptStreams garbage = s;
    garbage.vertices.assign(s.vertices.size(), '\x13'); // never decoded: the fallback is used
    const Mesh original = loadMesh(
        vox::test::writeFile(dir / "o.gltf", meshoptGltf(garbage, mesh.positions.size(), 8, indices.size(), doc))
            .string());
    EXPECT_EQ(compressed.positions, original.positions);
    const vox::Aabb box = vox::bounds(original);
    EXPECT_NEAR(box.max[0] - box.min[0], b.max[0] - b.min[0], 1e-3);
    EXPECT_EQ(vox::test::exactVoxels(compressed, box, 32), vox::test::exactVoxels(original, box, 32));
}

TEST(GltfCompression, MalformedMeshopt)
{
    const fs::path dir = vox::test::scratchDir();
    const Mesh& mesh = testMesh();
    const std::vector<uint32_t> indices = flatIndices(mesh);
    const MeshoptStreams s = meshoptEncode(raw(flatPositions(mesh)), mesh.positions.size(), 12, indices);
    const std::string good = meshoptGltf(s, mesh.positions.size(), 12, indices.size(), MeshoptDoc{});
    const auto broken = [&](const std::string& from, const std::string& to)
    {
        std::string text = good;
        const size_t at = text.find(from);
        EXPECT_NE(at, std::string::npos) << from;
        return at == std::string::npos ? text : text.replace(at, from.size(), to);
    };
    expectError<vox::InputError>(
        vox::test::writeFile(dir / "mode.gltf", broken(R"("mode":"ATTRIBUTES")", R"("mode":"VERTICES")")),
        "bufferView 0 (EXT_meshopt_compression): unknown mode VERTICES");
    expectError<vox::InputError>(
        vox::test::writeFile(dir / "stride.gltf", broken(R"("byteStride":12,"count")", R"("byteStride":6,"count")")),
        "byteStride 6 is not allowed in mode ATTRIBUTES");
    expectError<vox::InputError>(
        vox::test::writeFile(dir / "range.gltf",
                             broken(R"({"buffer":0,"byteOffset":0,)", R"({"buffer":0,"byteOffset":999999,)")),
        "compressed bytes at offset 999999 run past the end of buffer 0");
    expectError<vox::InputError>(
        vox::test::writeFile(dir / "count.gltf",
                             broken(R"("count":)" + std::to_string(mesh.positions.size()), R"("count":100000000)")),
        "100000000 elements of 12 bytes are more than its");
    expectError<vox::UnsupportedError>(
        vox::test::writeFile(dir / "filter.gltf",
                             broken(R"("mode":"ATTRIBUTES")", R"("mode":"ATTRIBUTES","filter":"COLOR")")),
        "meshopt filter COLOR is not decoded");
    expectError<vox::InputError>(vox::test::writeFile(dir / "buffer.gltf", broken(R"({"buffer":0,"byteOffset":0,)",
                                                                                  R"({"buffer":1,"byteOffset":0,)")),
                                 "its compressed data is in buffer 1, which is a fallback buffer without data");
    // Every truncation of the vertex stream: meshoptimizer refuses each cut stream; never a crash.
    for (size_t length = 0; length < s.vertices.size(); length += 1 + length / 16)
    {
        MeshoptStreams cut = s;
        cut.vertices.resize(length);
        expectError<vox::InputError>(
            vox::test::writeFile(dir / "cut.gltf", meshoptGltf(cut, mesh.positions.size(), 12, indices.size(), {})),
            "the meshopt data is malformed");
    }
}

TEST(GltfCompression, AssimpsDracoEngine)
{
    // assimp-testmodels' Draco 2CylinderEngine (quantized, and re-meshed by its encoder, so neither the positions nor
    // the triangle count are the uncompressed .glb's) against that .glb: voxels within a percent.
    const fs::path models = "/usr/share/assimp/models/glTF2";
    const Mesh draco = loadMesh((models / "draco/2CylinderEngine.gltf").string());
    const Mesh plain = loadMesh((models / "2CylinderEngine-glTF-Binary/2CylinderEngine.glb").string());
    EXPECT_GT(draco.triangles.size(), 100000u);
    const vox::Aabb box = vox::bounds(plain);
    const auto a = vox::test::exactVoxels(draco, box, 64);
    const auto b = vox::test::exactVoxels(plain, box, 64);
    EXPECT_NEAR(double(a.first), double(b.first), 0.01 * double(b.first));
}
