// glTF 2.0: .gltf (JSON with external or data: buffers) and .glb, through tinygltf (Debian's 2.7.0).
//
// tinygltf parses the JSON and loads the buffers, but checks almost nothing it does not need itself: no accessor or
// bufferView range, no index range, no node graph, and it neither applies sparse accessors nor refuses required
// extensions. Everything read here is validated first, so bad input is an InputError and never an out-of-bounds read.
//
// Surface attributes (LoadOptions::attributes, issue 9; core/attributes.h has the colour rules):
// - Mesh::materials are the file's materials, index for index (a primitive without one: -1). baseColor is
//   pbrMetallicRoughness.baseColorFactor (linear); baseColorTexture keeps its sampler's wrapS/wrapT (the filters are
//   not read: sampling is always bilinear, core/attributes.h) and KHR_texture_transform folded into
//   TextureRef::transform, whose texCoord, when given, overrides the textureInfo's.
// - cornerUv is the TEXCOORD_n set the primitive's material reads (FLOAT, or normalized UNSIGNED_BYTE/UNSIGNED_SHORT,
//   and with KHR_mesh_quantization the other 8- and 16-bit types); cornerColor is COLOR_0 (VEC3 or VEC4 of FLOAT or
//   normalized UNSIGNED_BYTE/UNSIGNED_SHORT, linear as glTF defines it; VEC3 gets alpha 1). Morph targets do not
//   change them. A mesh where no primitive has them leaves the vector empty; otherwise corners without get (0, 0) or
//   white.
// - Images are decoded here (io/texture_decode.cpp), never by tinygltf, and only those that the baseColorTexture of a
//   material some placed triangle uses samples; other materials keep texture -1. An image comes from a bufferView
//   (.glb), a data URI (tinygltf decodes the base64; the bytes are kept only with attributes) or an external file
//   (read like a buffer: confined, budgeted; missing or refused is an InputError). A texture whose image is only in
//   a format voxelize does not decode (KHR_texture_basisu, EXT_texture_webp, ... without a PNG/JPEG fallback
//   `source`), or whose bytes are not a decodable PNG or JPEG, is an UnsupportedError, or with
//   LoadOptions::ignoreBadTextures a warning (its material keeps its factor). The bytes decide the format, not the
//   mimeType. A WebP data URI fails earlier, in tinygltf, which decodes only JPEG, PNG, BMP and GIF data URIs.
#include "core/error.h"
#include "core/printable.h"
#include "io/gltf_compression.h"
#include "io/input_file.h"
#include "io/loaders_internal.h"

// The same configuration as io/extern.cpp, which compiles the implementation: TinyGLTF's default members name the
// stb image callbacks unless these are defined, and every translation unit must see the same class.
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <exception>
#include <filesystem>
#include <limits>

namespace vox::io::detail
{

namespace
{

static_assert(std::endian::native == std::endian::little, "GLB headers and buffers are read as little-endian");

constexpr uint32_t kChunkJson = 0x4E4F534A;
constexpr uint32_t kMaxVertices = std::numeric_limits<uint32_t>::max();
// tinygltf converts JSON values (extras, extensions) to tinygltf::Value recursively, some 400-800 bytes of stack per
// level in a release build and more under sanitizers: 20,000 nested arrays in 40 KB of "extras" overflow an 8 MiB
// stack. Real glTF nests about 10 levels (extras and JSON-LD a few more); 256 keeps the parser under ~0.5 MiB of
// stack even in a sanitizer build or on a thread with a small stack.
constexpr size_t kMaxJsonDepth = 256;

// Extensions that may be required without changing the geometry read here: materials, textures, lights, metadata.
// Anything else that is required and not decoded (EXT_mesh_gpu_instancing, unknown ones) is refused: ignoring it
// would voxelize the wrong shape or none.
constexpr std::string_view kGeometryNeutralExtensions[] = {
    "KHR_materials_anisotropy",
    "KHR_materials_clearcoat",
    "KHR_materials_diffuse_transmission",
    "KHR_materials_dispersion",
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_iridescence",
    "KHR_materials_pbrSpecularGlossiness",
    "KHR_materials_sheen",
    "KHR_materials_specular",
    "KHR_materials_transmission",
    "KHR_materials_unlit",
    "KHR_materials_variants",
    "KHR_materials_volume",
    "KHR_techniques_webgl",
    "KHR_technique_webgl", // the draft's name, still found in files (assimp's BoxTextured-glTF-techniqueWebGL)
    "KHR_texture_basisu",
    "KHR_texture_transform",
    "EXT_texture_avif",
    "EXT_texture_webp",
    "MSFT_texture_dds",
    "KHR_lights_punctual",
    "EXT_lights_image_based",
    "KHR_xmp",
    "KHR_xmp_json_ld",
};
// Compressed geometry is decoded by io/gltf_compression.cpp before the model is read.
constexpr std::string_view kDecodedExtensions[] = {"KHR_mesh_quantization", "KHR_draco_mesh_compression",
                                                   "EXT_meshopt_compression", "KHR_meshopt_compression"};

using Mat4 = std::array<double, 16>; // column-major, as glTF stores it
constexpr Mat4 kIdentity = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

Mat4 multiply(const Mat4& a, const Mat4& b)
{
    Mat4 r{};
    for (int col = 0; col < 4; ++col)
        for (int row = 0; row < 4; ++row)
        {
            double sum = 0;
            for (int k = 0; k < 4; ++k)
                sum += a[k * 4 + row] * b[col * 4 + k];
            r[col * 4 + row] = sum;
        }
    return r;
}

double determinant3(const Mat4& m)
{
    return m[0] * (m[5] * m[10] - m[9] * m[6]) - m[4] * (m[1] * m[10] - m[9] * m[2]) +
           m[8] * (m[1] * m[6] - m[5] * m[2]);
}

// tinygltf's image callback: images are never decoded by tinygltf. It is called with the bytes of a data URI (which
// tinygltf decodes from base64 before the call; `keep`, with attributes, keeps them as Image::image, as_is), and for a
// bufferView image with a pointer into its buffer that tinygltf never bounds-checks (never read here: the reader
// takes the bufferView itself, checked). External files are not read by tinygltf at all (TINYGLTF_NO_EXTERNAL_IMAGE).
bool keepImageBytes(tinygltf::Image* image, const int, std::string*, std::string*, int, int, const unsigned char* bytes,
                    int size, void* keep)
{
    if (keep != nullptr && *static_cast<const bool*>(keep) && image->bufferView < 0 && image->uri.empty() && size > 0)
    {
        image->image.assign(bytes, bytes + size);
        image->as_is = true;
    }
    return true;
}

// A URI reference's path with its %XX escapes decoded, as tinygltf decodes buffer URIs before it looks for them.
std::string percentDecoded(const std::string& uri)
{
    auto hex = [](char c) -> int
    {
        if (c >= '0' && c <= '9')
            return c - '0';
        if (c >= 'a' && c <= 'f')
            return c - 'a' + 10;
        if (c >= 'A' && c <= 'F')
            return c - 'A' + 10;
        return -1;
    };
    std::string out;
    for (size_t i = 0; i < uri.size(); ++i)
    {
        if (uri[i] == '%' && i + 2 < uri.size() && hex(uri[i + 1]) >= 0 && hex(uri[i + 2]) >= 0)
        {
            out += char(hex(uri[i + 1]) * 16 + hex(uri[i + 2]));
            i += 2;
        }
        else
            out += uri[i];
    }
    return out;
}

// tinygltf's file callbacks, bound to one load. tinygltf looks for an external buffer as JoinPath(base_dir, uri)
// (after percent-decoding the uri) and then in the working directory; only the former is where the glTF file is, so
// anything else is reported missing rather than silently read from wherever voxelize runs. A buffer found there is
// read through LoadContext::readReference: confined to the file's folder (or an allowed one), a regular file,
// within the input's byte budget. tinygltf's own ReadWholeFile would read "../outside.bin", or try to allocate
// 8 EiB for the folder "." (its size through an ifstream).
struct BufferFiles
{
    const std::string& path;  // the glTF file, for messages
    std::string folderPrefix; // the base_dir candidates start with this
    LoadContext& context;
    std::exception_ptr error; // the first refusal, thrown once tinygltf returns (never thrown through it)

    // The buffer's name as the file spells it (decoded), or empty for a candidate outside base_dir.
    std::string nameOf(const std::string& candidate) const
    {
        return candidate.compare(0, folderPrefix.size(), folderPrefix) == 0 ? candidate.substr(folderPrefix.size())
                                                                            : std::string();
    }
    void refuse(const std::string& name, const std::string& problem, bool overBudget)
    {
        if (error)
            return;
        const std::string message =
            printable(path) + ": buffer file '" + printable(name, 300) + "' is refused: " + printable(problem);
        error = overBudget ? std::make_exception_ptr(UnsupportedError(message))
                           : std::make_exception_ptr(InputError(message));
    }
};

bool bufferFileExists(const std::string& candidate, void* user)
{
    auto& files = *static_cast<BufferFiles*>(user);
    const std::string name = files.nameOf(candidate);
    if (name.empty())
        return false;
    const Reference ref = resolveReference(std::filesystem::path(files.path).parent_path().string(), name,
                                           files.context.options.allowedDirs);
    if (!ref.found)
        return false; // tinygltf says "File not found : <uri>"
    if (!ref.problem.empty())
    {
        files.refuse(name, ref.problem, false);
        return false;
    }
    return true;
}

bool readBufferFile(std::vector<unsigned char>* out, std::string* err, const std::string& candidate, void* user)
{
    auto& files = *static_cast<BufferFiles*>(user);
    const std::string name = files.nameOf(candidate);
    std::string problem;
    try
    {
        const LoadContext::Read read = files.context.readReference(files.path, name, *out, problem);
        if (read == LoadContext::Read::Ok)
            return true;
        files.refuse(name, problem, read == LoadContext::Read::OverBudget);
    }
    catch (const Error&)
    {
        if (!files.error)
            files.error = std::current_exception();
    }
    if (err)
        *err += "refused";
    return false;
}

bool noWrite(std::string*, const std::string&, const std::vector<unsigned char>&, void*)
{
    return false; // a loader writes nothing
}

const char* componentName(int componentType)
{
    switch (componentType)
    {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
        return "BYTE";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        return "UNSIGNED_BYTE";
    case TINYGLTF_COMPONENT_TYPE_SHORT:
        return "SHORT";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
        return "UNSIGNED_SHORT";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
        return "UNSIGNED_INT";
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
        return "FLOAT";
    default:
        return "an invalid component type";
    }
}

int componentCount(int type)
{
    switch (type)
    {
    case TINYGLTF_TYPE_SCALAR:
        return 1;
    case TINYGLTF_TYPE_VEC2:
        return 2;
    case TINYGLTF_TYPE_VEC3:
        return 3;
    case TINYGLTF_TYPE_VEC4:
    case TINYGLTF_TYPE_MAT2:
        return 4;
    case TINYGLTF_TYPE_MAT3:
        return 9;
    case TINYGLTF_TYPE_MAT4:
        return 16;
    default:
        return 0;
    }
}

const char* typeName(int type)
{
    switch (type)
    {
    case TINYGLTF_TYPE_SCALAR:
        return "SCALAR";
    case TINYGLTF_TYPE_VEC2:
        return "VEC2";
    case TINYGLTF_TYPE_VEC3:
        return "VEC3";
    case TINYGLTF_TYPE_VEC4:
        return "VEC4";
    case TINYGLTF_TYPE_MAT2:
        return "MAT2";
    case TINYGLTF_TYPE_MAT3:
        return "MAT3";
    case TINYGLTF_TYPE_MAT4:
        return "MAT4";
    default:
        return "an invalid type";
    }
}

// Dequantization as the glTF 2.0 spec and KHR_mesh_quantization define it: normalized signed values map
// to [-1, 1] with the most negative one clamped, unsigned ones to [0, 1]; others are plain numbers.
double readComponent(const uint8_t* p, int componentType, bool normalized)
{
    switch (componentType)
    {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    {
        int8_t c;
        std::memcpy(&c, p, 1);
        return normalized ? std::max(c / 127.0, -1.0) : double(c);
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        return normalized ? *p / 255.0 : double(*p);
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    {
        int16_t c;
        std::memcpy(&c, p, 2);
        return normalized ? std::max(c / 32767.0, -1.0) : double(c);
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
    {
        uint16_t c;
        std::memcpy(&c, p, 2);
        return normalized ? c / 65535.0 : double(c);
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    {
        uint32_t c;
        std::memcpy(&c, p, 4);
        return normalized ? c / 4294967295.0 : double(c);
    }
    default:
    {
        float c;
        std::memcpy(&c, p, 4);
        return double(c);
    }
    }
}

uint32_t readIndex(const uint8_t* p, int componentType)
{
    switch (componentType)
    {
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        return *p;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
    {
        uint16_t c;
        std::memcpy(&c, p, 2);
        return c;
    }
    default:
    {
        uint32_t c;
        std::memcpy(&c, p, 4);
        return c;
    }
    }
}

bool isIndexComponent(int componentType)
{
    return componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
           componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ||
           componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
}

// POSITION and its morph displacements: float, or (KHR_mesh_quantization) 8- and 16-bit integers, normalized or not.
bool isPositionComponent(int componentType)
{
    return componentType == TINYGLTF_COMPONENT_TYPE_FLOAT || componentType == TINYGLTF_COMPONENT_TYPE_BYTE ||
           componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE || componentType == TINYGLTF_COMPONENT_TYPE_SHORT ||
           componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
}

// first + length <= limit, without overflow.
bool fits(size_t first, size_t length, size_t limit)
{
    return first <= limit && length <= limit - first;
}

std::string bytes(size_t n)
{
    return std::to_string(n) + (n == 1 ? " byte" : " bytes");
}

// A checked window of an accessor's elements: element i starts at data + i * stride; data is null when the accessor
// has no bufferView (its values start as zeros).
struct ElementView
{
    const uint8_t* data = nullptr;
    size_t stride = 0;
    size_t count = 0;
};

class GltfReader
{
public:
    GltfReader(const std::string& path, const tinygltf::Model& model, LoadContext& context, Warnings& warnings)
        : mPath(path), mModel(model), mContext(context), mOptions(context.options), mWarnings(warnings)
    {
    }

    Mesh run();

private:
    [[noreturn]] void fail(const std::string& message) const { throwInput(mPath, message); }

    const tinygltf::Accessor& accessor(int index, const std::string& user) const;
    // The bytes [first, first + length) of a bufferView, checked against the view and its buffer.
    const uint8_t* viewBytes(int viewIndex, size_t first, size_t length, const std::string& what) const;
    ElementView elements(int index, const tinygltf::Accessor& a) const;
    // Calls apply(element, valueBytes) for each sparse substitution, after checking every index and range.
    template <typename Apply> void forEachSparse(int index, const tinygltf::Accessor& a, Apply apply) const;

    // The accessor, checked to be VEC3 positions (or displacements) / SCALAR indices.
    const tinygltf::Accessor& vec3Accessor(int index, const std::string& user) const;
    const tinygltf::Accessor& indexAccessor(int index, const std::string& user) const;
    std::vector<Vec3d> readVec3(int index, const std::string& user) const;
    std::vector<uint32_t> readIndices(int index, const std::string& user) const;

    struct Placement
    {
        int node; // a node with a mesh
        Mat4 world;
    };
    // The nodes of the scene that place a mesh, with their world matrices, in depth-first order.
    std::vector<Placement> placements() const;
    const tinygltf::Mesh& meshOf(int nodeIndex) const;
    std::string primitiveName(int nodeIndex, size_t primitive) const;
    // The triangles and vertices placing `primitive` once reads, from its accessors' counts alone.
    void countDeclared(const tinygltf::Primitive& primitive, const std::string& name, uint64_t& triangles,
                       uint64_t& vertices) const;

    Mat4 localMatrix(int nodeIndex) const;
    // POSITION in the primitive's own space, morphed by the default weights; false (with a warning) when it has no
    // data at all.
    bool readPositions(const tinygltf::Primitive& primitive, const std::string& name,
                       const std::vector<double>& weights, int positionAccessor, std::vector<Vec3d>& local) const;
    void placeMesh(int nodeIndex, const Mat4& world, Mesh& out);
    void placePrimitive(const tinygltf::Primitive& primitive, const std::string& name,
                        const std::vector<double>& weights, const Mat4& world, Mesh& out);
    std::vector<int> rootNodes() const;

    // Surface attributes (LoadOptions::attributes).
    // What placing a primitive needs of its material before any image is decoded.
    struct MaterialSource
    {
        int texCoord = 0;     // the TEXCOORD_n set its baseColorTexture reads
        int image = -1;       // the glTF image it samples; -1: none, or none voxelize can decode (`unusable`)
        std::string unusable; // why its texture cannot be used, when no image of it can be decoded
        bool used = false;    // some placed triangle has this material
    };
    // Mesh::materials, and mSources for them.
    void readMaterials(Mesh& out);
    TextureRef textureReference(const tinygltf::TextureInfo& info, const std::string& user,
                                MaterialSource& source) const;
    std::array<float, 6> textureTransform(const tinygltf::Value& extension, const std::string& user,
                                          int& texCoord) const;
    // An accessor of vertex attributes (TEXCOORD_n: VEC2; COLOR_n: VEC3 or VEC4), checked to have one element per
    // vertex, as up to four floats each (unused ones 0, alpha 1), dequantized.
    std::vector<std::array<float, 4>> readVertexAttribute(int index, const std::string& user, size_t vertexCount,
                                                          bool color) const;
    // triangleMaterial, cornerUv and cornerColor of the triangles [first, end) that placePrimitive just added,
    // whose corners are the primitive's vertices from `base` on.
    void addCornerAttributes(const tinygltf::Primitive& primitive, const std::string& name, uint32_t base, size_t first,
                             size_t vertexCount, Mesh& out);
    // Decodes the images of the materials placed triangles use, and sets their TextureRef::texture.
    void resolveTextures(Mesh& out);
    // The Mesh::textures index of glTF image `index`, decoded once; -1 when it cannot be and ignoreBadTextures lets
    // it go.
    int32_t decodeImage(int index, Mesh& out);

    const std::string& mPath;
    const tinygltf::Model& mModel;
    LoadContext& mContext;
    const LoadOptions& mOptions;
    Warnings& mWarnings;
    uint64_t mSkippedPoints = 0;
    uint64_t mSkippedSegments = 0;
    std::vector<MaterialSource> mSources; // per glTF material, with attributes
    std::vector<int32_t> mImageTextures;  // per glTF image: its Mesh::textures index, -1 unusable, kNotDecoded
    static constexpr int32_t kNotDecoded = -2;
};

const tinygltf::Accessor& GltfReader::accessor(int index, const std::string& user) const
{
    if (index < 0 || size_t(index) >= mModel.accessors.size())
        fail(user + " uses accessor " + std::to_string(index) + ", which does not exist (the file has " +
             std::to_string(mModel.accessors.size()) + ")");
    return mModel.accessors[size_t(index)];
}

const uint8_t* GltfReader::viewBytes(int viewIndex, size_t first, size_t length, const std::string& what) const
{
    if (viewIndex < 0 || size_t(viewIndex) >= mModel.bufferViews.size())
        fail(what + " uses bufferView " + std::to_string(viewIndex) + ", which does not exist (the file has " +
             std::to_string(mModel.bufferViews.size()) + ")");
    const tinygltf::BufferView& view = mModel.bufferViews[size_t(viewIndex)];
    const std::string viewName = "bufferView " + std::to_string(viewIndex);
    if (view.buffer < 0 || size_t(view.buffer) >= mModel.buffers.size())
        fail(viewName + " uses buffer " + std::to_string(view.buffer) + ", which does not exist (the file has " +
             std::to_string(mModel.buffers.size()) + ")");
    const std::vector<unsigned char>& data = mModel.buffers[size_t(view.buffer)].data;
    if (!fits(view.byteOffset, view.byteLength, data.size()))
        fail(viewName + " (" + bytes(view.byteLength) + " at offset " + std::to_string(view.byteOffset) +
             ") reads past the end of buffer " + std::to_string(view.buffer) + " (" + bytes(data.size()) + ")");
    if (!fits(first, length, view.byteLength))
        fail(what + " (" + bytes(length) + " at offset " + std::to_string(first) + ") reads past the end of " +
             viewName + " (" + bytes(view.byteLength) + ")");
    return data.data() + view.byteOffset + first;
}

ElementView GltfReader::elements(int index, const tinygltf::Accessor& a) const
{
    const std::string name = "accessor " + std::to_string(index);
    const size_t elementSize = size_t(componentSize(a.componentType)) * size_t(componentCount(a.type));
    ElementView view;
    view.count = a.count;
    if (a.count > kMaxVertices)
        fail(name + " has " + std::to_string(a.count) + " elements; at most 4294967295 are supported");
    // An accessor without a bufferView starts as zeros and costs no bytes in the file, so only the declared-size
    // check (GltfReader::run, before anything is read) bounds what its count asks for.
    if (a.bufferView < 0)
        return view;
    if (size_t(a.bufferView) >= mModel.bufferViews.size())
        fail(name + " uses bufferView " + std::to_string(a.bufferView) + ", which does not exist (the file has " +
             std::to_string(mModel.bufferViews.size()) + ")");
    const tinygltf::BufferView& bufferView = mModel.bufferViews[size_t(a.bufferView)];
    view.stride = bufferView.byteStride != 0 ? bufferView.byteStride : elementSize;
    if (view.stride < elementSize)
        fail("bufferView " + std::to_string(a.bufferView) + " has byteStride " + std::to_string(view.stride) +
             ", less than the " + bytes(elementSize) + " of each element of " + name);
    if (a.count == 0)
        return view;
    // The spec's bound: byteOffset + stride * (count - 1) + elementSize must fit in the bufferView (the last element
    // needs no full stride after it).
    size_t span = 0;
    if (__builtin_mul_overflow(view.stride, a.count - 1, &span) || __builtin_add_overflow(span, elementSize, &span))
        fail(name + " is too large (" + std::to_string(a.count) + " elements of stride " + std::to_string(view.stride) +
             ")");
    view.data = viewBytes(a.bufferView, a.byteOffset, span, name);
    return view;
}

template <typename Apply> void GltfReader::forEachSparse(int index, const tinygltf::Accessor& a, Apply apply) const
{
    if (!a.sparse.isSparse)
        return;
    const std::string name = "accessor " + std::to_string(index);
    const auto& sparse = a.sparse;
    if (sparse.count < 1 || size_t(sparse.count) > a.count)
        fail(name + " has a sparse count of " + std::to_string(sparse.count) + ", but only " + std::to_string(a.count) +
             " elements");
    if (!isIndexComponent(sparse.indices.componentType))
        fail(name + ": sparse indices are " + componentName(sparse.indices.componentType) +
             "; they must be UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT");
    if (sparse.indices.byteOffset < 0 || sparse.values.byteOffset < 0)
        fail(name + ": a sparse byteOffset is negative");
    const size_t count = size_t(sparse.count);
    const size_t indexSize = size_t(componentSize(sparse.indices.componentType));
    const size_t valueSize = size_t(componentSize(a.componentType)) * size_t(componentCount(a.type));
    // Sparse indices and values are tightly packed whatever the bufferView's byteStride says.
    const uint8_t* indices = viewBytes(sparse.indices.bufferView, size_t(sparse.indices.byteOffset), count * indexSize,
                                       name + "'s sparse indices");
    const uint8_t* values = viewBytes(sparse.values.bufferView, size_t(sparse.values.byteOffset), count * valueSize,
                                      name + "'s sparse values");
    for (size_t i = 0; i < count; ++i)
    {
        const uint32_t element = readIndex(indices + i * indexSize, sparse.indices.componentType);
        if (element >= a.count)
            fail(name + ": sparse index " + std::to_string(element) + " is out of range (the accessor has " +
                 std::to_string(a.count) + " elements)");
        apply(element, values + i * valueSize);
    }
}

const tinygltf::Accessor& GltfReader::vec3Accessor(int index, const std::string& user) const
{
    const tinygltf::Accessor& a = accessor(index, user);
    if (a.type != TINYGLTF_TYPE_VEC3 || !isPositionComponent(a.componentType))
        fail(user + " uses accessor " + std::to_string(index) + " of " + typeName(a.type) + " " +
             componentName(a.componentType) +
             "; it must be VEC3 of FLOAT, or (KHR_mesh_quantization) of BYTE, "
             "UNSIGNED_BYTE, SHORT or UNSIGNED_SHORT");
    return a;
}

const tinygltf::Accessor& GltfReader::indexAccessor(int index, const std::string& user) const
{
    const tinygltf::Accessor& a = accessor(index, user);
    if (a.type != TINYGLTF_TYPE_SCALAR || !isIndexComponent(a.componentType))
        fail(user + " uses accessor " + std::to_string(index) + " of " + typeName(a.type) + " " +
             componentName(a.componentType) +
             " for indices; they must be SCALAR of UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT");
    return a;
}

std::vector<Vec3d> GltfReader::readVec3(int index, const std::string& user) const
{
    const tinygltf::Accessor& a = vec3Accessor(index, user);
    const ElementView view = elements(index, a);
    const size_t size = size_t(componentSize(a.componentType));
    auto read = [&](const uint8_t* p) -> Vec3d
    {
        return {readComponent(p, a.componentType, a.normalized), readComponent(p + size, a.componentType, a.normalized),
                readComponent(p + 2 * size, a.componentType, a.normalized)};
    };
    std::vector<Vec3d> out(view.count, Vec3d{0, 0, 0});
    if (view.data)
        for (size_t i = 0; i < view.count; ++i)
            out[i] = read(view.data + i * view.stride);
    forEachSparse(index, a, [&](uint32_t element, const uint8_t* value) { out[element] = read(value); });
    return out;
}

std::vector<uint32_t> GltfReader::readIndices(int index, const std::string& user) const
{
    const tinygltf::Accessor& a = indexAccessor(index, user);
    const ElementView view = elements(index, a);
    std::vector<uint32_t> out(view.count, 0);
    if (view.data)
        for (size_t i = 0; i < view.count; ++i)
            out[i] = readIndex(view.data + i * view.stride, a.componentType);
    forEachSparse(index, a,
                  [&](uint32_t element, const uint8_t* value) { out[element] = readIndex(value, a.componentType); });
    return out;
}

Mat4 GltfReader::localMatrix(int nodeIndex) const
{
    const tinygltf::Node& node = mModel.nodes[size_t(nodeIndex)];
    const std::string name = "node " + std::to_string(nodeIndex);
    auto requireSize = [&](const std::vector<double>& values, size_t expected, const char* property)
    {
        if (!values.empty() && values.size() != expected)
            fail(name + ": " + property + " has " + std::to_string(values.size()) + " numbers, not " +
                 std::to_string(expected));
    };
    requireSize(node.matrix, 16, "matrix");
    if (!node.matrix.empty())
    {
        Mat4 m;
        std::copy(node.matrix.begin(), node.matrix.end(), m.begin());
        return m;
    }
    requireSize(node.translation, 3, "translation");
    requireSize(node.rotation, 4, "rotation");
    requireSize(node.scale, 3, "scale");
    const std::vector<double> t = node.translation.empty() ? std::vector<double>{0, 0, 0} : node.translation;
    const std::vector<double> s = node.scale.empty() ? std::vector<double>{1, 1, 1} : node.scale;
    double x = 0, y = 0, z = 0, w = 1;
    if (!node.rotation.empty())
    {
        // Exporters round unit quaternions; normalizing keeps the rotation a rotation.
        const double length = std::sqrt(node.rotation[0] * node.rotation[0] + node.rotation[1] * node.rotation[1] +
                                        node.rotation[2] * node.rotation[2] + node.rotation[3] * node.rotation[3]);
        if (length == 0.0)
            fail(name + ": rotation is the zero quaternion");
        x = node.rotation[0] / length;
        y = node.rotation[1] / length;
        z = node.rotation[2] / length;
        w = node.rotation[3] / length;
    }
    const double r[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)},
                            {2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)},
                            {2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)}};
    // M = T * R * S (glTF 2.0 spec, "Transformations").
    Mat4 m = kIdentity;
    for (int col = 0; col < 3; ++col)
        for (int row = 0; row < 3; ++row)
            m[col * 4 + row] = r[row][col] * s[size_t(col)];
    m[12] = t[0];
    m[13] = t[1];
    m[14] = t[2];
    return m;
}

bool GltfReader::readPositions(const tinygltf::Primitive& primitive, const std::string& name,
                               const std::vector<double>& weights, int positionAccessor,
                               std::vector<Vec3d>& local) const
{
    // Morph targets displace POSITION by the default weights (the node's, else the mesh's); a voxelizer takes the
    // static pose, which is what a viewer shows before any animation.
    std::vector<std::pair<size_t, int>> morphs; // (target, displacement accessor)
    for (size_t t = 0; t < primitive.targets.size() && t < weights.size(); ++t)
    {
        const auto displacement = primitive.targets[t].find("POSITION");
        if (weights[t] != 0.0 && displacement != primitive.targets[t].end())
            morphs.push_back({t, displacement->second});
    }
    // An accessor without a bufferView or sparse values is all zeros (valid glTF, and free in the file): every
    // vertex at the origin, every triangle degenerate. Skipped without allocating its vertices.
    const tinygltf::Accessor& positions = accessor(positionAccessor, name + "'s POSITION");
    if (positions.bufferView < 0 && !positions.sparse.isSparse && morphs.empty())
    {
        mWarnings.add(name + "'s POSITION accessor " + std::to_string(positionAccessor) +
                      " has no data (no bufferView, no sparse values): every vertex is at the origin; skipped");
        return false;
    }
    local = readVec3(positionAccessor, name + "'s POSITION");
    for (const auto& [t, displacementAccessor] : morphs)
    {
        const std::string user = name + "'s morph target " + std::to_string(t);
        // Compared before reading, so a mismatched target cannot allocate its own count first.
        const size_t count = accessor(displacementAccessor, user).count;
        if (count != local.size())
            fail(user + " has " + std::to_string(count) + " POSITION displacements for " +
                 std::to_string(local.size()) + " vertices");
        const std::vector<Vec3d> d = readVec3(displacementAccessor, user);
        for (size_t i = 0; i < local.size(); ++i)
            for (int k = 0; k < 3; ++k)
                local[i][size_t(k)] += weights[t] * d[i][size_t(k)];
    }
    return true;
}

void GltfReader::placePrimitive(const tinygltf::Primitive& primitive, const std::string& name,
                                const std::vector<double>& weights, const Mat4& world, Mesh& out)
{
    const int mode = primitive.mode;
    if (mode < TINYGLTF_MODE_POINTS || mode > TINYGLTF_MODE_TRIANGLE_FAN)
        fail(name + " has mode " + std::to_string(mode) + "; glTF defines modes 0 to 6");
    const auto position = primitive.attributes.find("POSITION");

    size_t elementCount = 0; // vertices, or indices when indexed
    if (primitive.indices >= 0)
        elementCount = accessor(primitive.indices, name).count;
    else if (position != primitive.attributes.end())
        elementCount = accessor(position->second, name + "'s POSITION").count;

    if (mode < TINYGLTF_MODE_TRIANGLES)
    {
        const uint64_t n = elementCount;
        if (mode == TINYGLTF_MODE_POINTS)
            mSkippedPoints += n;
        else if (mode == TINYGLTF_MODE_LINE)
            mSkippedSegments += n / 2;
        else if (mode == TINYGLTF_MODE_LINE_LOOP)
            mSkippedSegments += n >= 2 ? n : 0;
        else
            mSkippedSegments += n >= 2 ? n - 1 : 0;
        return;
    }
    if (position == primitive.attributes.end())
    {
        mWarnings.add(name + " has no POSITION attribute; skipped");
        return;
    }

    std::vector<Vec3d> local;
    if (!readPositions(primitive, name, weights, position->second, local))
        return;

    std::vector<uint32_t> indices;
    if (primitive.indices >= 0)
    {
        indices = readIndices(primitive.indices, name);
        for (size_t i = 0; i < indices.size(); ++i)
            if (indices[i] >= local.size())
                fail(name + ": index " + std::to_string(indices[i]) + " (element " + std::to_string(i) +
                     " of accessor " + std::to_string(primitive.indices) + ") is out of range: POSITION has " +
                     std::to_string(local.size()) + " vertices");
    }
    const size_t n = primitive.indices >= 0 ? indices.size() : local.size();
    auto vertex = [&](size_t i) { return primitive.indices >= 0 ? indices[i] : uint32_t(i); };

    if (local.size() > kMaxVertices - out.positions.size())
        fail("more than 4294967295 vertices in all");
    const auto base = uint32_t(out.positions.size());
    const size_t firstTriangle = out.triangles.size();
    // A mirroring transform turns counter-clockwise faces clockwise; the glTF spec ("Meshes") keeps their front side by
    // flipping the winding rule, so flip the triangles to keep world-space winding counter-clockwise.
    const bool mirrored = determinant3(world) < 0;
    auto emit = [&](uint32_t a, uint32_t b, uint32_t c)
    {
        if (mirrored)
            std::swap(b, c);
        out.triangles.push_back({base + a, base + b, base + c});
    };
    // Topology per the glTF spec ("Topology Types"): strips p_i = {v_i, v_(i + 1 + i % 2), v_(i + 2 - i % 2)}, fans
    // p_i = {v_(i + 1), v_(i + 2), v_0}.
    if (mode == TINYGLTF_MODE_TRIANGLES)
    {
        for (size_t i = 0; i + 2 < n; i += 3)
            emit(vertex(i), vertex(i + 1), vertex(i + 2));
        if (n % 3 != 0)
            mWarnings.add(name + " has " + std::to_string(n) + (primitive.indices >= 0 ? " indices" : " vertices") +
                          ", not a multiple of 3; the last " + std::to_string(n % 3) + " are ignored");
    }
    else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP)
    {
        for (size_t i = 0; i + 2 < n; ++i)
            emit(vertex(i), vertex(i + 1 + i % 2), vertex(i + 2 - i % 2));
    }
    else
    {
        for (size_t i = 0; i + 2 < n; ++i)
            emit(vertex(i + 1), vertex(i + 2), vertex(0));
    }

    out.positions.reserve(out.positions.size() + local.size());
    for (const Vec3d& p : local)
    {
        const Mat4& m = world;
        out.positions.push_back({float(m[0] * p[0] + m[4] * p[1] + m[8] * p[2] + m[12]),
                                 float(m[1] * p[0] + m[5] * p[1] + m[9] * p[2] + m[13]),
                                 float(m[2] * p[0] + m[6] * p[1] + m[10] * p[2] + m[14])});
    }
    if (mOptions.attributes)
        addCornerAttributes(primitive, name, base, firstTriangle, local.size(), out);
}

const tinygltf::Mesh& GltfReader::meshOf(int nodeIndex) const
{
    const tinygltf::Node& node = mModel.nodes[size_t(nodeIndex)];
    if (size_t(node.mesh) >= mModel.meshes.size())
        fail("node " + std::to_string(nodeIndex) + " uses mesh " + std::to_string(node.mesh) +
             ", which does not exist (the file has " + std::to_string(mModel.meshes.size()) + ")");
    return mModel.meshes[size_t(node.mesh)];
}

std::string GltfReader::primitiveName(int nodeIndex, size_t primitive) const
{
    return "mesh " + std::to_string(mModel.nodes[size_t(nodeIndex)].mesh) + " primitive " + std::to_string(primitive);
}

void GltfReader::placeMesh(int nodeIndex, const Mat4& world, Mesh& out)
{
    const tinygltf::Node& node = mModel.nodes[size_t(nodeIndex)];
    const tinygltf::Mesh& mesh = meshOf(nodeIndex);
    if (mesh.primitives.empty())
        mWarnings.add("mesh " + std::to_string(node.mesh) + " has no (valid) primitives");
    const std::vector<double>& weights = node.weights.empty() ? mesh.weights : node.weights;
    for (size_t p = 0; p < mesh.primitives.size(); ++p)
        placePrimitive(mesh.primitives[p], primitiveName(nodeIndex, p), weights, world, out);
}

// Without a default scene, everything that is no node's child: a viewer's best guess, and what the issue asks for.
std::vector<int> GltfReader::rootNodes() const
{
    std::vector<bool> isChild(mModel.nodes.size(), false);
    for (size_t n = 0; n < mModel.nodes.size(); ++n)
        for (int child : mModel.nodes[n].children)
        {
            if (child < 0 || size_t(child) >= mModel.nodes.size())
                fail("node " + std::to_string(n) + " has child " + std::to_string(child) +
                     ", which does not exist (the file has " + std::to_string(mModel.nodes.size()) + " nodes)");
            isChild[size_t(child)] = true;
        }
    std::vector<int> roots;
    for (size_t n = 0; n < mModel.nodes.size(); ++n)
        if (!isChild[n])
            roots.push_back(int(n));
    return roots;
}

std::vector<GltfReader::Placement> GltfReader::placements() const
{
    std::vector<int> roots;
    if (mModel.defaultScene >= 0)
    {
        if (size_t(mModel.defaultScene) >= mModel.scenes.size())
            fail("the default scene " + std::to_string(mModel.defaultScene) + " does not exist (the file has " +
                 std::to_string(mModel.scenes.size()) + " scenes)");
        roots = mModel.scenes[size_t(mModel.defaultScene)].nodes;
    }
    else
        roots = rootNodes();

    // Depth-first, without recursion (a deep chain must not exhaust the stack). glTF node graphs are forests: a
    // node reached a second time is either its own ancestor (a cycle, which recursion would never leave) or has two
    // parents; both are refused, which also bounds the work by the number of nodes.
    const size_t nodeCount = mModel.nodes.size();
    std::vector<int> parent(nodeCount, -1);
    std::vector<bool> visited(nodeCount, false);
    std::vector<Mat4> world(nodeCount);
    std::vector<std::pair<int, int>> stack; // (node, parent)
    for (auto it = roots.rbegin(); it != roots.rend(); ++it)
        stack.push_back({*it, -1});
    std::vector<Placement> out;
    while (!stack.empty())
    {
        const auto [node, from] = stack.back();
        stack.pop_back();
        if (node < 0 || size_t(node) >= nodeCount)
            fail((from < 0 ? std::string("the scene") : "node " + std::to_string(from)) + " refers to node " +
                 std::to_string(node) + ", which does not exist (the file has " + std::to_string(nodeCount) +
                 " nodes)");
        if (visited[size_t(node)])
        {
            std::string chain = std::to_string(node);
            bool cycle = false;
            for (int up = from; up >= 0; up = parent[size_t(up)])
            {
                chain = std::to_string(up) + " -> " + chain;
                if (up == node)
                {
                    cycle = true;
                    break;
                }
            }
            if (cycle)
                fail("node hierarchy has a cycle: " + chain);
            fail("node " + std::to_string(node) +
                 " is reached twice (it has two parents, or the scene lists it twice)");
        }
        visited[size_t(node)] = true;
        parent[size_t(node)] = from;
        const Mat4 local = localMatrix(node);
        world[size_t(node)] = from < 0 ? local : multiply(world[size_t(from)], local);
        if (mModel.nodes[size_t(node)].mesh >= 0)
            out.push_back({node, world[size_t(node)]});
        const std::vector<int>& children = mModel.nodes[size_t(node)].children;
        for (auto it = children.rbegin(); it != children.rend(); ++it)
            stack.push_back({*it, node});
    }
    return out;
}

void GltfReader::countDeclared(const tinygltf::Primitive& primitive, const std::string& name, uint64_t& triangles,
                               uint64_t& vertices) const
{
    triangles = vertices = 0;
    const int mode = primitive.mode;
    const auto position = primitive.attributes.find("POSITION");
    // Points, lines and primitives without POSITION are only counted when placed; an invalid mode fails there.
    if (mode < TINYGLTF_MODE_TRIANGLES || mode > TINYGLTF_MODE_TRIANGLE_FAN || position == primitive.attributes.end())
        return;
    // elements() checks each accessor against its bufferView and buffer (no allocation): a count the file's bytes
    // cannot back is malformed input (exit 3), not a budget matter.
    vertices = elements(position->second, vec3Accessor(position->second, name + "'s POSITION")).count;
    const uint64_t n = primitive.indices >= 0
                           ? uint64_t(elements(primitive.indices, indexAccessor(primitive.indices, name)).count)
                           : vertices;
    triangles = mode == TINYGLTF_MODE_TRIANGLES ? n / 3 : (n >= 3 ? n - 2 : 0);
}

// ---- surface attributes (LoadOptions::attributes) ----

Wrap wrapMode(int mode, bool& known)
{
    known = true;
    switch (mode)
    {
    case TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE:
        return Wrap::ClampToEdge;
    case TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT:
        return Wrap::MirroredRepeat;
    case TINYGLTF_TEXTURE_WRAP_REPEAT:
        return Wrap::Repeat;
    default:
        known = false;
        return Wrap::Repeat;
    }
}

// Image formats that only an extension allows, named by the texture extension that points at them.
constexpr std::pair<std::string_view, std::string_view> kImageExtensions[] = {
    {"KHR_texture_basisu", "KTX2 (Basis Universal)"},
    {"EXT_texture_webp", "WebP"},
    {"EXT_texture_avif", "AVIF"},
    {"MSFT_texture_dds", "DDS"},
};

// KHR_texture_transform as one affine map. The extension's GLSL is matrix = T * R * S applied to (u, v, 1), so scale
// first, then rotate, then offset. Its rotation matrix is written row by row, u' = cos(r) u + sin(r) v,
// v' = -sin(r) u + cos(r) v: with v pointing down the image, that turns the UVs counter-clockwise on screen (the image
// clockwise). The spec's own example agrees (offset (0, 1), rotation pi/2, scale 0.5 samples the lower-left quadrant),
// as do the glTF Sample Viewer and CesiumGltf. So u' = sx cos u + sy sin v + ox, v' = -sx sin u + sy cos v + oy.
std::array<float, 6> GltfReader::textureTransform(const tinygltf::Value& extension, const std::string& user,
                                                  int& texCoord) const
{
    const std::string what = user + "'s KHR_texture_transform";
    if (!extension.IsObject())
        fail(what + " is not a JSON object");
    double offset[2] = {0, 0};
    double scale[2] = {1, 1};
    double rotation = 0;
    auto number = [&](const tinygltf::Value& v, const std::string& key)
    {
        if (!v.IsNumber() || !std::isfinite(v.GetNumberAsDouble()))
            fail(what + " " + key + " is not a finite number");
        return v.GetNumberAsDouble();
    };
    auto pair = [&](const char* key, double(&out)[2])
    {
        if (!extension.Has(key))
            return;
        const tinygltf::Value& v = extension.Get(key);
        if (!v.IsArray() || v.ArrayLen() != 2)
            fail(what + " " + key + " is not an array of 2 numbers");
        out[0] = number(v.Get(0), key);
        out[1] = number(v.Get(1), key);
    };
    pair("offset", offset);
    pair("scale", scale);
    if (extension.Has("rotation"))
        rotation = number(extension.Get("rotation"), "rotation");
    if (extension.Has("texCoord"))
    {
        const double set = number(extension.Get("texCoord"), "texCoord");
        if (set < 0 || set > 1e6 || set != std::floor(set))
            fail(what + " texCoord is not a set number (a non-negative integer)");
        texCoord = int(set);
    }
    const double c = std::cos(rotation);
    const double s = std::sin(rotation);
    return {float(c * scale[0]),  float(s * scale[1]), float(offset[0]),
            float(-s * scale[0]), float(c * scale[1]), float(offset[1])};
}

TextureRef GltfReader::textureReference(const tinygltf::TextureInfo& info, const std::string& user,
                                        MaterialSource& source) const
{
    TextureRef ref;
    if (info.index < 0)
        return ref;
    if (size_t(info.index) >= mModel.textures.size())
        fail(user + " uses texture " + std::to_string(info.index) + ", which does not exist (the file has " +
             std::to_string(mModel.textures.size()) + ")");
    if (info.texCoord < 0)
        fail(user + " has texCoord " + std::to_string(info.texCoord));
    source.texCoord = info.texCoord;
    const tinygltf::Texture& texture = mModel.textures[size_t(info.index)];
    const std::string textureName = "texture " + std::to_string(info.index);
    if (texture.sampler >= 0)
    {
        if (size_t(texture.sampler) >= mModel.samplers.size())
            fail(textureName + " uses sampler " + std::to_string(texture.sampler) +
                 ", which does not exist (the file has " + std::to_string(mModel.samplers.size()) + ")");
        const tinygltf::Sampler& sampler = mModel.samplers[size_t(texture.sampler)];
        bool knownS = true, knownT = true;
        ref.wrapS = wrapMode(sampler.wrapS, knownS);
        ref.wrapT = wrapMode(sampler.wrapT, knownT);
        if (!knownS || !knownT)
            fail("sampler " + std::to_string(texture.sampler) + " has wrap mode " +
                 std::to_string(knownS ? sampler.wrapT : sampler.wrapS) +
                 "; glTF defines 33071 (CLAMP_TO_EDGE), 33648 (MIRRORED_REPEAT) and 10497 (REPEAT)");
    }
    if (const auto it = info.extensions.find("KHR_texture_transform"); it != info.extensions.end())
        ref.transform = textureTransform(it->second, user, source.texCoord);
    if (texture.source >= 0)
    {
        if (size_t(texture.source) >= mModel.images.size())
            fail(textureName + " uses image " + std::to_string(texture.source) +
                 ", which does not exist (the file has " + std::to_string(mModel.images.size()) + ")");
        source.image = texture.source; // the PNG/JPEG fallback, when an extension also names another format
        return ref;
    }
    source.unusable = textureName + " has no image source";
    for (const auto& [extension, format] : kImageExtensions)
        if (texture.extensions.count(std::string(extension)))
        {
            source.unusable = textureName + " has only a " + std::string(format) + " image (" + std::string(extension) +
                              ") and no PNG or JPEG fallback";
            break;
        }
    return ref;
}

void GltfReader::readMaterials(Mesh& out)
{
    mSources.assign(mModel.materials.size(), MaterialSource{});
    mImageTextures.assign(mModel.images.size(), kNotDecoded);
    out.materials.reserve(mModel.materials.size());
    for (size_t i = 0; i < mModel.materials.size(); ++i)
    {
        const tinygltf::Material& m = mModel.materials[i];
        const std::string name = "material " + std::to_string(i);
        Material material;
        material.name = m.name;
        const std::vector<double>& factor = m.pbrMetallicRoughness.baseColorFactor;
        if (factor.size() != 4)
            fail(name + ": baseColorFactor has " + std::to_string(factor.size()) + " numbers, not 4");
        for (size_t c = 0; c < 4; ++c)
        {
            if (!std::isfinite(factor[c]))
                fail(name + ": baseColorFactor is not finite");
            material.baseColor[c] = float(factor[c]);
        }
        material.baseColorTexture =
            textureReference(m.pbrMetallicRoughness.baseColorTexture, name + "'s baseColorTexture", mSources[i]);
        out.materials.push_back(std::move(material));
    }
}

std::vector<std::array<float, 4>> GltfReader::readVertexAttribute(int index, const std::string& user,
                                                                  size_t vertexCount, bool color) const
{
    const tinygltf::Accessor& a = accessor(index, user);
    const int type = a.componentType;
    const bool normalizedUnsigned = a.normalized && (type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
                                                     type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
    // glTF 2.0 "Meshes": FLOAT or normalized unsigned; KHR_mesh_quantization adds the other 8- and 16-bit types for
    // texture coordinates (isPositionComponent: the same list).
    const bool typeOk =
        color ? (a.type == TINYGLTF_TYPE_VEC3 || a.type == TINYGLTF_TYPE_VEC4) : a.type == TINYGLTF_TYPE_VEC2;
    const bool componentOk =
        type == TINYGLTF_COMPONENT_TYPE_FLOAT || normalizedUnsigned || (!color && isPositionComponent(type));
    if (!typeOk || !componentOk)
        fail(user + " uses accessor " + std::to_string(index) + " of " + typeName(a.type) + " " +
             (a.normalized ? "normalized " : "") + componentName(type) +
             (color ? "; it must be VEC3 or VEC4 of FLOAT, or of normalized UNSIGNED_BYTE or UNSIGNED_SHORT"
                    : "; it must be VEC2 of FLOAT, or of normalized UNSIGNED_BYTE or UNSIGNED_SHORT (or, with "
                      "KHR_mesh_quantization, of BYTE, UNSIGNED_BYTE, SHORT or UNSIGNED_SHORT)"));
    if (a.count != vertexCount)
        fail(user + " (accessor " + std::to_string(index) + ") has " + std::to_string(a.count) + " elements for " +
             std::to_string(vertexCount) + " vertices");
    const ElementView view = elements(index, a);
    const int components = componentCount(a.type);
    const size_t size = size_t(componentSize(type));
    auto read = [&](const uint8_t* p)
    {
        std::array<float, 4> v{0, 0, 0, 1};
        for (int c = 0; c < components; ++c)
            v[size_t(c)] = float(readComponent(p + size_t(c) * size, type, a.normalized));
        return v;
    };
    // Without a bufferView the values start as zeros, alpha included when there is one.
    std::vector<std::array<float, 4>> out(view.count, std::array<float, 4>{0, 0, 0, components == 4 ? 0.0f : 1.0f});
    if (view.data)
        for (size_t i = 0; i < view.count; ++i)
            out[i] = read(view.data + i * view.stride);
    forEachSparse(index, a, [&](uint32_t element, const uint8_t* value) { out[element] = read(value); });
    return out;
}

// Appends the corners of out.triangles [first, end) to `corners`, from per-vertex `values` (vertex v of the
// primitive at values[v - base]), or `fill` where the primitive has none. Earlier triangles, placed while no
// primitive had these values, get `fill` first: the vector is empty or has three entries per triangle.
template <size_t N>
void appendCorners(std::vector<std::array<float, N>>& corners, const std::vector<std::array<float, 4>>& values,
                   const Mesh& out, size_t first, uint32_t base, const std::array<float, N>& fill)
{
    if (values.empty() && corners.empty())
        return;
    corners.resize(3 * first, fill);
    corners.reserve(3 * out.triangles.size());
    for (size_t t = first; t < out.triangles.size(); ++t)
        for (const uint32_t v : out.triangles[t])
        {
            if (values.empty())
            {
                corners.push_back(fill);
                continue;
            }
            std::array<float, N> corner;
            std::copy_n(values[v - base].begin(), N, corner.begin());
            corners.push_back(corner);
        }
}

void GltfReader::addCornerAttributes(const tinygltf::Primitive& primitive, const std::string& name, uint32_t base,
                                     size_t first, size_t vertexCount, Mesh& out)
{
    if (out.triangles.size() == first)
        return;
    const int material = primitive.material;
    if (material < -1 || material >= int(mModel.materials.size()))
        fail(name + " uses material " + std::to_string(material) + ", which does not exist (the file has " +
             std::to_string(mModel.materials.size()) + ")");
    if (!out.materials.empty())
        out.triangleMaterial.insert(out.triangleMaterial.end(), out.triangles.size() - first, int32_t(material));

    std::vector<std::array<float, 4>> uvs;
    if (material >= 0 && mSources[size_t(material)].image >= 0)
    {
        const std::string set = "TEXCOORD_" + std::to_string(mSources[size_t(material)].texCoord);
        const auto it = primitive.attributes.find(set);
        if (it == primitive.attributes.end())
            mWarnings.add(name + " has no " + set + ", which the baseColorTexture of its material " +
                          std::to_string(material) + " reads; its corners get (0, 0)");
        else
            uvs = readVertexAttribute(it->second, name + "'s " + set, vertexCount, false);
    }
    if (material >= 0)
        mSources[size_t(material)].used = true;
    appendCorners<2>(out.cornerUv, uvs, out, first, base, {0, 0});

    std::vector<std::array<float, 4>> colors;
    if (const auto it = primitive.attributes.find("COLOR_0"); it != primitive.attributes.end())
        colors = readVertexAttribute(it->second, name + "'s COLOR_0", vertexCount, true);
    appendCorners<4>(out.cornerColor, colors, out, first, base, {1, 1, 1, 1});
}

int32_t GltfReader::decodeImage(int index, Mesh& out)
{
    int32_t& cached = mImageTextures[size_t(index)];
    if (cached != kNotDecoded)
        return cached;
    const tinygltf::Image& image = mModel.images[size_t(index)];
    const std::string imageName = "image " + std::to_string(index);
    std::string source = std::filesystem::path(mPath).filename().string() + " " + imageName;
    const unsigned char* bytes = nullptr;
    size_t size = 0;
    std::vector<unsigned char> file;
    std::string problem;
    if (image.bufferView >= 0)
    {
        if (size_t(image.bufferView) >= mModel.bufferViews.size())
            fail(imageName + " uses bufferView " + std::to_string(image.bufferView) +
                 ", which does not exist (the file has " + std::to_string(mModel.bufferViews.size()) + ")");
        size = mModel.bufferViews[size_t(image.bufferView)].byteLength;
        bytes = viewBytes(image.bufferView, 0, size, imageName);
    }
    else if (image.as_is)
    {
        bytes = image.image.data();
        size = image.image.size();
        source += " (data URI)";
    }
    else if (!image.uri.empty())
    {
        source = percentDecoded(image.uri);
        const LoadContext::Read read = mContext.readReference(mPath, source, file, problem);
        const std::string what = imageName + " file '" + source + "'";
        if (read == LoadContext::Read::OverBudget)
            throw UnsupportedError(printable(mPath) + ": " + printable(what + " is refused: " + problem));
        if (read != LoadContext::Read::Ok)
            fail(what + " cannot be read: " + problem);
        bytes = file.data();
        size = file.size();
    }
    Texture texture;
    if (bytes && decodeTexture(mPath, source, bytes, size, mContext, texture, problem))
    {
        cached = int32_t(out.textures.size());
        out.textures.push_back(std::move(texture));
        return cached;
    }
    badTexture(mPath, source, bytes ? problem : std::string("it has no data"), mOptions, mWarnings);
    cached = -1;
    return cached;
}

void GltfReader::resolveTextures(Mesh& out)
{
    for (size_t i = 0; i < mSources.size(); ++i)
    {
        const MaterialSource& source = mSources[i];
        if (!source.used)
            continue;
        if (source.image >= 0)
            out.materials[i].baseColorTexture.texture = decodeImage(source.image, out);
        else if (!source.unusable.empty())
            badTexture(mPath, "material " + std::to_string(i) + "'s baseColorTexture", source.unusable, mOptions,
                       mWarnings);
    }
}

Mesh GltfReader::run()
{
    const std::vector<Placement> placed = placements();
    // What the file declares, counting a mesh again for every node that places it (8 nodes sharing one accessor of
    // 2^26 zero-filled vertices, 231 bytes of JSON, asked for 5.5 GB), checked before anything is read or allocated.
    uint64_t triangles = 0;
    uint64_t vertices = 0;
    auto add = [](uint64_t& total, uint64_t n) { total = n > UINT64_MAX - total ? UINT64_MAX : total + n; };
    for (const Placement& p : placed)
    {
        const tinygltf::Mesh& mesh = meshOf(p.node);
        for (size_t i = 0; i < mesh.primitives.size(); ++i)
        {
            uint64_t t = 0, v = 0;
            countDeclared(mesh.primitives[i], primitiveName(p.node, i), t, v);
            add(triangles, t);
            add(vertices, v);
        }
    }
    checkDeclaredSize(mPath, mOptions, triangles, vertices, " (a mesh counts once for every node that places it)");

    Mesh out;
    out.triangles.reserve(size_t(triangles));
    out.positions.reserve(size_t(vertices));
    if (mOptions.attributes)
        readMaterials(out);
    for (const Placement& p : placed)
        placeMesh(p.node, p.world, out);
    // Images last: every geometry error is found before any image is read or decoded.
    if (mOptions.attributes)
        resolveTextures(out);
    noteSkipped(out, mWarnings, mSkippedPoints, mSkippedSegments);
    return out;
}

void checkExtensions(const std::string& path, const tinygltf::Model& model, Warnings& warnings)
{
    auto listed = [](auto& list, const std::string& name)
    { return std::find(std::begin(list), std::end(list), name) != std::end(list); };
    for (const std::string& name : model.extensionsRequired)
        if (!listed(kDecodedExtensions, name) && !listed(kGeometryNeutralExtensions, name))
            throwInput(path, "requires the glTF extension " + printable(name, 200) +
                                 ", which voxelize cannot decode; re-export the file without it");
    if (listed(model.extensionsUsed, "EXT_mesh_gpu_instancing"))
        warnings.add("uses EXT_mesh_gpu_instancing, which is not decoded: each instanced mesh is placed once, at its "
                     "node");
}

// Refuses JSON nested deeper than kMaxJsonDepth before tinygltf sees it: a linear scan that counts '[' and '{' outside
// strings. Malformed JSON passes through for tinygltf to report.
void checkJsonDepth(const std::string& path, std::string_view json)
{
    size_t depth = 0;
    bool inString = false;
    for (size_t i = 0; i < json.size(); ++i)
    {
        const char c = json[i];
        if (inString)
        {
            if (c == '\\')
                ++i; // the escaped character, whatever it is, cannot end the string
            else if (c == '"')
                inString = false;
        }
        else if (c == '"')
            inString = true;
        else if (c == '[' || c == '{')
        {
            if (++depth > kMaxJsonDepth)
                throwInput(path, "the JSON nests more than " + std::to_string(kMaxJsonDepth) +
                                     " levels deep (at byte " + std::to_string(i) +
                                     "); glTF needs about 10, and deeper documents are refused "
                                     "to keep the parser's stack bounded");
        }
        else if ((c == ']' || c == '}') && depth > 0)
            --depth;
    }
}

// tinygltf checks the GLB header but lets the BIN chunk end up to 8 bytes past the file; check it all here.
// Returns the length to parse (the header's, when the file has trailing bytes).
size_t checkGlbHeader(const std::string& path, const std::string& data, Warnings& warnings)
{
    auto u32 = [&](size_t at)
    {
        uint32_t v;
        std::memcpy(&v, data.data() + at, 4);
        return v;
    };
    if (data.size() < 12)
        throwInput(path, "truncated binary glTF: " + bytes(data.size()) + ", the header alone takes 12");
    if (u32(4) != 2)
        throwInput(path, "binary glTF version " + std::to_string(u32(4)) + " is not supported (only version 2)");
    const size_t length = u32(8);
    if (length > data.size())
        throwInput(path, "truncated binary glTF: the header says " + bytes(length) + ", the file has " +
                             std::to_string(data.size()));
    if (length < data.size())
        warnings.add("ignored " + bytes(data.size() - length) + " after the end of the binary glTF");
    if (length < 20)
        throwInput(path, "truncated binary glTF: no room for the JSON chunk header");
    const size_t jsonLength = u32(12);
    if (u32(16) != kChunkJson)
        throwInput(path, "binary glTF: the first chunk is not JSON");
    if (!fits(20, jsonLength, length))
        throwInput(path, "truncated binary glTF: the JSON chunk (" + bytes(jsonLength) + ") runs past the end");
    const size_t binAt = 20 + jsonLength;
    if (binAt < length)
    {
        if (!fits(binAt, 8, length))
            throwInput(path, "truncated binary glTF: no room for the BIN chunk header");
        if (!fits(binAt + 8, u32(binAt), length))
            throwInput(path, "truncated binary glTF: the BIN chunk (" + bytes(u32(binAt)) + ") runs past the end");
    }
    return length;
}

} // namespace

Mesh loadGltf(const std::string& path, const std::string& data, LoadContext& context)
{
    Warnings warnings(path);
    if (data.size() > std::numeric_limits<uint32_t>::max())
        throwInput(path, "larger than 4 GiB, which tinygltf cannot read");
    const bool binary = data.compare(0, 4, "glTF") == 0;
    const size_t length = binary ? checkGlbHeader(path, data, warnings) : data.size();
    if (binary)
    {
        uint32_t jsonLength;
        std::memcpy(&jsonLength, data.data() + 12, 4); // checkGlbHeader made sure it lies in the file
        checkJsonDepth(path, std::string_view(data).substr(20, jsonLength));
    }
    else
        checkJsonDepth(path, data);

    // Draco and meshopt files need a patched JSON before tinygltf accepts them (io/gltf_compression.h).
    CompressionPatch patch;
    std::string patched;
    const bool isPatched = patchCompressedJson(data, binary, length, patched, patch);
    const std::string& document = isPatched ? patched : data;
    const size_t documentLength = isPatched ? patched.size() : length;

    std::string folder = std::filesystem::path(path).parent_path().string();
    if (folder.empty())
        folder = ".";
    BufferFiles files{path, folder.back() == '/' ? folder : folder + "/", context, nullptr};

    tinygltf::TinyGLTF loader;
    bool keepEmbeddedImages = context.options.attributes;
    loader.SetImageLoader(&keepImageBytes, &keepEmbeddedImages);
    loader.SetFsCallbacks({&bufferFileExists, &tinygltf::ExpandFilePath, &readBufferFile, &noWrite, &files});
    tinygltf::Model model;
    std::string err;
    std::string warn;
    bool ok = false;
    try
    {
        if (binary)
            ok = loader.LoadBinaryFromMemory(&model, &err, &warn,
                                             reinterpret_cast<const unsigned char*>(document.data()),
                                             unsigned(documentLength), folder);
        else
            ok = loader.LoadASCIIFromString(&model, &err, &warn, document.data(), unsigned(documentLength), folder);
    }
    catch (const std::bad_alloc&)
    {
        throw;
    }
    catch (const std::exception& e)
    {
        // tinygltf catches the JSON parser's exceptions itself; this is for anything else it lets through.
        throwInput(path, std::string("tinygltf: ") + e.what());
    }
    // A refused buffer file is the reason tinygltf failed ("File not found" or "File read error" otherwise).
    if (files.error)
        std::rethrow_exception(files.error);
    warnings.addLines(warn);
    // tinygltf fills extensionsRequired before it loads buffers or meshes, so even when it failed (a Draco
    // file's accessors have no bufferView, which it rejects) the real reason can be named.
    checkExtensions(path, model, warnings);
    if (!ok)
        throwInput(path, err.empty() ? std::string("tinygltf failed without a message") : err);
    warnings.addLines(err); // problems tinygltf noted without failing

    if (model.asset.version.empty() || model.asset.version[0] != '2' ||
        (model.asset.version.size() > 1 && model.asset.version[1] != '.'))
        throwInput(path, "glTF version " + printable(model.asset.version, 100) + " is not supported (only 2.x)");

    decodeCompressed(path, model, patch, context, warnings);
    return GltfReader(path, model, context, warnings).run();
}

} // namespace vox::io::detail
