// glTF compressed geometry: KHR_draco_mesh_compression (Debian's libdraco) and EXT_meshopt_compression /
// KHR_meshopt_compression (Debian's libmeshoptimizer). What is decoded when, and why the JSON is patched first:
// io/gltf_compression.h.
#include "io/gltf_compression.h"

#include "core/error.h"
#include "core/printable.h"

// The same configuration as io/extern.cpp (see io/gltf_loader.cpp).
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>

#include <draco/compression/decode.h>
#include <meshoptimizer.h>
#include <nlohmann/json.hpp>

#include <cstring>
#include <limits>

namespace vox::io::detail
{

namespace
{

using Json = nlohmann::json;

constexpr const char* kMeshoptNames[] = {"EXT_meshopt_compression", "KHR_meshopt_compression"};
constexpr const char* kDraco = "KHR_draco_mesh_compression";
// The most a meshopt stream expands: the vertex codec spends at least 4 header bytes a byte of the vertex for every
// 256 vertices (64:1) plus a tail, the index codecs at least a byte a triangle or index. A count beyond 256x the
// compressed bytes cannot be real, and is refused before its output is allocated.
constexpr uint64_t kMaxMeshoptExpansion = 256;
// What tinygltf is given for a fallback buffer without data: one zero byte (it refuses an empty data URI).
constexpr const char* kStubUri = "data:application/octet-stream;base64,AA==";

const Json* meshoptExtension(const Json& object)
{
    if (!object.is_object())
        return nullptr;
    const auto extensions = object.find("extensions");
    if (extensions == object.end() || !extensions->is_object())
        return nullptr;
    for (const char* name : kMeshoptNames)
        if (const auto it = extensions->find(name); it != extensions->end() && it->is_object())
            return &*it;
    return nullptr;
}

// Meshopt fallback buffers without a uri get a stub one (see the header).
bool stubFallbackBuffers(Json& root, bool binary, CompressionPatch& patch)
{
    const auto buffers = root.find("buffers");
    if (buffers == root.end() || !buffers->is_array())
        return false;
    bool changed = false;
    for (size_t i = 0; i < buffers->size(); ++i)
    {
        Json& buffer = (*buffers)[i];
        const Json* extension = meshoptExtension(buffer);
        if (extension == nullptr || buffer.contains("uri") || (binary && i == 0)) // a GLB's buffer 0 is its BIN chunk
            continue;
        const auto fallback = extension->find("fallback");
        if (fallback == extension->end() || !fallback->is_boolean() || !fallback->get<bool>())
            continue;
        buffer["uri"] = kStubUri;
        buffer["byteLength"] = 1;
        patch.stubBuffers.insert(int(i));
        changed = true;
    }
    return changed;
}

// A Draco primitive's index accessor without a bufferView gets the Draco bufferView (see the header).
bool pointDracoIndices(Json& root, CompressionPatch& patch)
{
    const auto meshes = root.find("meshes");
    auto accessors = root.find("accessors");
    if (meshes == root.end() || !meshes->is_array() || accessors == root.end() || !accessors->is_array())
        return false;
    bool changed = false;
    for (const Json& mesh : *meshes)
    {
        const auto primitives = mesh.is_object() ? mesh.find("primitives") : mesh.end();
        if (!mesh.is_object() || primitives == mesh.end() || !primitives->is_array())
            continue;
        for (const Json& primitive : *primitives)
        {
            if (!primitive.is_object() || !primitive.contains("extensions") || !primitive["extensions"].is_object())
                continue;
            const Json& extensions = primitive["extensions"];
            const auto draco = extensions.find(kDraco);
            const auto indices = primitive.find("indices");
            if (draco == extensions.end() || !draco->is_object() || !draco->contains("bufferView") ||
                !(*draco)["bufferView"].is_number_unsigned() || indices == primitive.end() ||
                !indices->is_number_unsigned() || indices->get<uint64_t>() >= accessors->size())
                continue;
            Json& accessor = (*accessors)[indices->get<size_t>()];
            if (!accessor.is_object() || accessor.contains("bufferView"))
                continue;
            accessor["bufferView"] = (*draco)["bufferView"];
            patch.dracoAccessors.insert(indices->get<int>());
            changed = true;
        }
    }
    return changed;
}

void appendU32(std::string& out, uint32_t v)
{
    for (int i = 0; i < 4; ++i)
        out += char(uint8_t(v >> (8 * i)));
}

} // namespace

bool patchCompressedJson(const std::string& document, bool binary, size_t length, std::string& out,
                         CompressionPatch& patch)
{
    size_t jsonAt = 0;
    size_t jsonLength = length;
    if (binary)
    {
        uint32_t n;
        std::memcpy(&n, document.data() + 12, 4); // checkGlbHeader made sure it lies in the file
        jsonAt = 20;
        jsonLength = n;
    }
    const std::string_view text = std::string_view(document).substr(jsonAt, jsonLength);
    if (text.find("_meshopt_compression") == std::string_view::npos && text.find(kDraco) == std::string_view::npos)
        return false;
    Json root = Json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
    if (root.is_discarded() || !root.is_object())
        return false;
    const bool stubbed = stubFallbackBuffers(root, binary, patch);
    const bool pointed = pointDracoIndices(root, patch);
    if (!stubbed && !pointed)
        return false;
    // Invalid UTF-8 in a string is replaced rather than thrown on: tinygltf then sees U+FFFD in a name.
    std::string json = root.dump(-1, ' ', false, Json::error_handler_t::replace);
    if (!binary)
    {
        out = std::move(json);
        return true;
    }
    while (json.size() % 4 != 0)
        json += ' ';
    const std::string_view rest = std::string_view(document).substr(jsonAt + jsonLength, length - jsonAt - jsonLength);
    out = document.substr(0, 8);
    appendU32(out, uint32_t(20 + json.size() + rest.size()));
    appendU32(out, uint32_t(json.size()));
    out += document.substr(16, 4); // "JSON"
    out += json;
    out += rest;
    return true;
}

int componentSize(int componentType)
{
    switch (componentType)
    {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
        return 2;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
        return 4;
    default:
        return 0; // INT and DOUBLE exist in tinygltf but not in glTF 2.0
    }
}

namespace
{

bool fitsIn(uint64_t first, uint64_t length, uint64_t limit)
{
    return first <= limit && length <= limit - first;
}

// One decodeCompressed() call.
class Decompressor
{
public:
    Decompressor(const std::string& path, tinygltf::Model& model, const CompressionPatch& patch, LoadContext& context)
        : mPath(path), mModel(model), mPatch(patch), mContext(context)
    {
    }

    void meshoptView(size_t viewIndex, const std::string& extensionName, const tinygltf::Value& extension);
    void dracoPrimitive(size_t meshIndex, size_t primitiveIndex, const tinygltf::Value& extension);

    bool required(const std::string& name) const
    {
        const auto& list = mModel.extensionsRequired;
        return std::find(list.begin(), list.end(), name) != list.end();
    }

private:
    [[noreturn]] void fail(const std::string& message) const { throwInput(mPath, message); }

    // An unsigned integer member of an extension object; `fallback` when absent and not required.
    uint64_t member(const tinygltf::Value& object, const std::string& key, const std::string& what, bool needed,
                    uint64_t fallback = 0) const
    {
        if (!object.Has(key))
        {
            if (needed)
                fail(what + " has no '" + key + "'");
            return fallback;
        }
        const tinygltf::Value& v = object.Get(key);
        const double d = v.IsNumber() ? v.GetNumberAsDouble() : -1;
        if (!(d >= 0 && d <= 4294967295.0 && d == double(uint64_t(d))))
            fail(what + ": '" + key + "' is not an unsigned 32-bit integer");
        return uint64_t(d);
    }

    std::string stringMember(const tinygltf::Value& object, const std::string& key, const std::string& what,
                             const std::string& fallback) const
    {
        if (!object.Has(key))
            return fallback;
        const tinygltf::Value& v = object.Get(key);
        if (!v.IsString())
            fail(what + ": '" + key + "' is not a string");
        return v.Get<std::string>();
    }

    // A new buffer of `size` bytes for decoded data, charged to the input's byte budget.
    int newBuffer(uint64_t size, const std::string& what)
    {
        const uint64_t limit = mContext.options.maxInputBytes;
        if (size > limit - std::min(limit, mContext.bytesRead))
            throwOverLimit(mPath,
                           what + " decodes to " + std::to_string(size) + " bytes, which would take the input to " +
                               std::to_string(mContext.bytesRead + size) + " bytes",
                           limit, "--max-input-bytes");
        mContext.bytesRead += size;
        mModel.buffers.emplace_back();
        mModel.buffers.back().data.resize(size_t(size));
        return int(mModel.buffers.size() - 1);
    }

    int newView(int buffer)
    {
        tinygltf::BufferView view;
        view.buffer = buffer;
        view.byteLength = mModel.buffers[size_t(buffer)].data.size();
        mModel.bufferViews.push_back(view);
        return int(mModel.bufferViews.size() - 1);
    }

    void decodeMeshopt(const std::string& what, const std::string& mode, const std::string& filter,
                       const unsigned char* source, size_t sourceSize, uint64_t count, uint64_t stride,
                       unsigned char* out);

    const tinygltf::Accessor& accessorAt(int index, const std::string& what) const
    {
        if (index < 0 || size_t(index) >= mModel.accessors.size())
            fail(what + " uses accessor " + std::to_string(index) + ", which does not exist (the file has " +
                 std::to_string(mModel.accessors.size()) + ")");
        return mModel.accessors[size_t(index)];
    }
    void decodeDracoIndices(const draco::Mesh& mesh, int accessorIndex, const std::string& what);
    void decodeDracoAttribute(const draco::Mesh& mesh, int accessorIndex, uint32_t uniqueId, const std::string& what);

    const std::string& mPath;
    tinygltf::Model& mModel;
    const CompressionPatch& mPatch;
    LoadContext& mContext;
    std::set<int> mDecodedAccessors;
};

void Decompressor::decodeMeshopt(const std::string& what, const std::string& mode, const std::string& filter,
                                 const unsigned char* source, size_t sourceSize, uint64_t count, uint64_t stride,
                                 unsigned char* out)
{
    // The codecs' first byte is a header: 0xA0 | version (vertices), 0xE0 | version (triangles), 0xD0 | version
    // (index sequences); meshoptimizer 0.18 decodes vertex version 0 and index version 0 and 1.
    const int version = sourceSize > 0 ? source[0] & 0x0F : 0;
    const bool attributes = mode == "ATTRIBUTES";
    int result = -2;
    if (attributes)
        result = meshopt_decodeVertexBuffer(out, size_t(count), size_t(stride), source, sourceSize);
    else if (mode == "TRIANGLES")
        result = meshopt_decodeIndexBuffer(out, size_t(count), size_t(stride), source, sourceSize);
    else
        result = meshopt_decodeIndexSequence(out, size_t(count), size_t(stride), source, sourceSize);
    if (result == -1)
        throw UnsupportedError(printable(mPath) + ": " + what + ": meshopt " + (attributes ? "vertex" : "index") +
                               " codec version " + std::to_string(version) + " is newer than this build's " +
                               "meshoptimizer (" + std::to_string(MESHOPTIMIZER_VERSION / 1000) + "." +
                               std::to_string(MESHOPTIMIZER_VERSION % 1000 / 10) + ") decodes");
    if (result != 0)
        fail(what + ": the meshopt data is malformed (meshoptimizer could not decode it)");
    if (filter == "OCTAHEDRAL")
        meshopt_decodeFilterOct(out, size_t(count), size_t(stride));
    else if (filter == "QUATERNION")
        meshopt_decodeFilterQuat(out, size_t(count), size_t(stride));
    else if (filter == "EXPONENTIAL")
        meshopt_decodeFilterExp(out, size_t(count), size_t(stride));
}

void Decompressor::meshoptView(size_t viewIndex, const std::string& extensionName, const tinygltf::Value& extension)
{
    tinygltf::BufferView& view = mModel.bufferViews[viewIndex];
    const std::string what = "bufferView " + std::to_string(viewIndex) + " (" + extensionName + ")";
    const bool stub = mPatch.stubBuffers.count(view.buffer) != 0;
    if (!required(extensionName) && !stub)
        return; // the uncompressed fallback is there: used as it is
    if (!extension.IsObject())
        fail(what + ": the extension is not an object");
    const uint64_t buffer = member(extension, "buffer", what, true);
    const uint64_t offset = member(extension, "byteOffset", what, false);
    const uint64_t length = member(extension, "byteLength", what, true);
    const uint64_t stride = member(extension, "byteStride", what, true);
    const uint64_t count = member(extension, "count", what, true);
    const std::string mode = stringMember(extension, "mode", what, "");
    const std::string filter = stringMember(extension, "filter", what, "NONE");
    if (buffer >= mModel.buffers.size() || mPatch.stubBuffers.count(int(buffer)) != 0)
        fail(what + ": its compressed data is in buffer " + std::to_string(buffer) + ", which " +
             (buffer >= mModel.buffers.size() ? "does not exist" : "is a fallback buffer without data"));
    const std::vector<unsigned char>& source = mModel.buffers[size_t(buffer)].data;
    if (!fitsIn(offset, length, source.size()))
        fail(what + ": its " + std::to_string(length) + " compressed bytes at offset " + std::to_string(offset) +
             " run past the end of buffer " + std::to_string(buffer) + " (" + std::to_string(source.size()) +
             " bytes)");
    if (mode != "ATTRIBUTES" && mode != "TRIANGLES" && mode != "INDICES")
        fail(what + ": unknown mode " + printable(mode, 64) + " (ATTRIBUTES, TRIANGLES or INDICES)");
    if (mode == "ATTRIBUTES" ? (stride % 4 != 0 || stride < 4 || stride > 256) : (stride != 2 && stride != 4))
        fail(what + ": byteStride " + std::to_string(stride) + " is not allowed in mode " + mode +
             (mode == "ATTRIBUTES" ? " (a multiple of 4, at most 256)" : " (2 or 4)"));
    if (mode == "TRIANGLES" && count % 3 != 0)
        fail(what + ": count " + std::to_string(count) + " is not a multiple of 3 in mode TRIANGLES");
    const bool filterFits = filter == "NONE" || (mode == "ATTRIBUTES" &&
                                                 ((filter == "OCTAHEDRAL" && stride <= 8) ||
                                                  (filter == "QUATERNION" && stride == 8) || filter == "EXPONENTIAL"));
    if (filter != "NONE" && filter != "OCTAHEDRAL" && filter != "QUATERNION" && filter != "EXPONENTIAL")
        throw UnsupportedError(printable(mPath) + ": " + what + ": meshopt filter " + printable(filter, 64) +
                               " is not decoded (NONE, OCTAHEDRAL, QUATERNION and EXPONENTIAL are)");
    if (!filterFits)
        fail(what + ": filter " + filter + " does not fit mode " + mode + " with byteStride " + std::to_string(stride));
    const uint64_t size = count * stride;
    if (size > kMaxMeshoptExpansion * length + 4096)
        fail(what + ": " + std::to_string(count) + " elements of " + std::to_string(stride) +
             " bytes are more than its " + std::to_string(length) + " compressed bytes can hold");
    const int out = newBuffer(size, what);
    // newBuffer may have moved the buffers: take the source again.
    const unsigned char* data = mModel.buffers[size_t(buffer)].data.data() + offset;
    decodeMeshopt(what, mode, filter, data, size_t(length), count, stride, mModel.buffers[size_t(out)].data.data());
    tinygltf::BufferView& decoded = mModel.bufferViews[viewIndex];
    decoded.buffer = out;
    decoded.byteOffset = 0;
    decoded.byteLength = size_t(size);
}

template <typename T>
void writeValues(const draco::PointAttribute& attribute, uint32_t points, int components, unsigned char* out)
{
    T values[16] = {};
    for (uint32_t i = 0; i < points; ++i)
    {
        attribute.ConvertValue<T>(attribute.mapped_index(draco::PointIndex(i)), int8_t(components), values);
        std::memcpy(out + size_t(i) * sizeof(T) * size_t(components), values, sizeof(T) * size_t(components));
    }
}

void Decompressor::decodeDracoIndices(const draco::Mesh& mesh, int accessorIndex, const std::string& what)
{
    const tinygltf::Accessor& accessor = accessorAt(accessorIndex, what);
    const uint64_t corners = uint64_t(mesh.num_faces()) * 3;
    if (accessor.count != corners)
        fail(what + ": the Draco data has " + std::to_string(mesh.num_faces()) + " triangles, " +
             std::to_string(corners) + " indices, and its index accessor " + std::to_string(accessorIndex) +
             " declares " + std::to_string(accessor.count));
    const size_t size = size_t(componentSize(accessor.componentType));
    if (size == 0 || accessor.componentType == TINYGLTF_COMPONENT_TYPE_BYTE ||
        accessor.componentType == TINYGLTF_COMPONENT_TYPE_SHORT ||
        accessor.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT)
        fail(what + ": index accessor " + std::to_string(accessorIndex) + " has a component type indices cannot have");
    const uint64_t largest = size == 4 ? 0xFFFFFFFFu : (uint64_t(1) << (8 * size)) - 1;
    const int buffer = newBuffer(corners * size, what + " indices");
    unsigned char* out = mModel.buffers[size_t(buffer)].data.data();
    for (draco::FaceIndex f(0); f < mesh.num_faces(); ++f)
        for (int k = 0; k < 3; ++k)
        {
            const uint32_t index = mesh.face(f)[k].value();
            if (index >= mesh.num_points() || index > largest)
                fail(what + ": a decoded index, " + std::to_string(index) + ", is past the " +
                     std::to_string(mesh.num_points()) + " decoded points or its accessor's type");
            const uint32_t v = index;
            std::memcpy(out + (size_t(f.value()) * 3 + size_t(k)) * size, &v, size); // little-endian
        }
    tinygltf::Accessor& target = mModel.accessors[size_t(accessorIndex)];
    target.bufferView = newView(buffer);
    target.byteOffset = 0;
    mDecodedAccessors.insert(accessorIndex);
}

void Decompressor::decodeDracoAttribute(const draco::Mesh& mesh, int accessorIndex, uint32_t uniqueId,
                                        const std::string& what)
{
    const tinygltf::Accessor& accessor = accessorAt(accessorIndex, what);
    const draco::PointAttribute* attribute = mesh.GetAttributeByUniqueId(uniqueId);
    if (attribute == nullptr)
        fail(what + ": the Draco data has no attribute with id " + std::to_string(uniqueId));
    if (accessor.count != mesh.num_points())
        fail(what + ": the Draco data has " + std::to_string(mesh.num_points()) + " points, and accessor " +
             std::to_string(accessorIndex) + " declares " + std::to_string(accessor.count));
    const int components = tinygltf::GetNumComponentsInType(uint32_t(accessor.type));
    const size_t size = size_t(componentSize(accessor.componentType));
    if (components < 1 || components > 16 || size == 0)
        fail(what + ": accessor " + std::to_string(accessorIndex) +
             " has a type or component type Draco data cannot "
             "fill");
    const int buffer = newBuffer(uint64_t(mesh.num_points()) * size * uint64_t(components), what);
    unsigned char* out = mModel.buffers[size_t(buffer)].data.data();
    switch (accessor.componentType)
    {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
        writeValues<int8_t>(*attribute, mesh.num_points(), components, out);
        break;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        writeValues<uint8_t>(*attribute, mesh.num_points(), components, out);
        break;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
        writeValues<int16_t>(*attribute, mesh.num_points(), components, out);
        break;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
        writeValues<uint16_t>(*attribute, mesh.num_points(), components, out);
        break;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
        writeValues<uint32_t>(*attribute, mesh.num_points(), components, out);
        break;
    default:
        writeValues<float>(*attribute, mesh.num_points(), components, out);
        break;
    }
    tinygltf::Accessor& target = mModel.accessors[size_t(accessorIndex)];
    target.bufferView = newView(buffer);
    target.byteOffset = 0;
    target.sparse.isSparse = false;
    mDecodedAccessors.insert(accessorIndex);
}

void Decompressor::dracoPrimitive(size_t meshIndex, size_t primitiveIndex, const tinygltf::Value& extension)
{
    const tinygltf::Primitive& primitive = mModel.meshes[meshIndex].primitives[primitiveIndex];
    const std::string what =
        "mesh " + std::to_string(meshIndex) + " primitive " + std::to_string(primitiveIndex) + " (" + kDraco + ")";
    if (!extension.IsObject() || !extension.Has("attributes") || !extension.Get("attributes").IsObject())
        fail(what + ": the extension needs a bufferView and an attributes object");
    const tinygltf::Value& attributes = extension.Get("attributes");
    // Fallback: every accessor the compressed data would fill has data of its own.
    bool needed = required(kDraco) || mPatch.dracoAccessors.count(primitive.indices) != 0;
    for (const std::string& name : attributes.Keys())
    {
        const auto it = primitive.attributes.find(name);
        if (it != primitive.attributes.end() && it->second >= 0 && size_t(it->second) < mModel.accessors.size() &&
            mModel.accessors[size_t(it->second)].bufferView < 0)
            needed = true;
    }
    if (!needed)
        return;
    if (primitive.indices < 0)
        fail(what + ": a Draco primitive needs an index accessor");
    const uint64_t viewIndex = member(extension, "bufferView", what, true);
    if (viewIndex >= mModel.bufferViews.size())
        fail(what + " uses bufferView " + std::to_string(viewIndex) + ", which does not exist");
    const tinygltf::BufferView& view = mModel.bufferViews[size_t(viewIndex)];
    if (view.buffer < 0 || size_t(view.buffer) >= mModel.buffers.size() || mPatch.stubBuffers.count(view.buffer) ||
        !fitsIn(view.byteOffset, view.byteLength, mModel.buffers[size_t(view.buffer)].data.size()))
        fail(what + ": bufferView " + std::to_string(viewIndex) + " is not inside a buffer with data");
    // The accessors' counts are what the rest of the load checks against --max-triangles; the decoded data must
    // match them, so check them first.
    const tinygltf::Accessor& indices = accessorAt(primitive.indices, what);
    checkDeclaredSize(mPath, mContext.options, indices.count / 3, 0, " (a Draco primitive's index accessor)");
    draco::DecoderBuffer source;
    source.Init(reinterpret_cast<const char*>(mModel.buffers[size_t(view.buffer)].data.data() + view.byteOffset),
                view.byteLength);
    draco::Decoder decoder;
    auto decoded = decoder.DecodeMeshFromBuffer(&source);
    if (!decoded.ok() || decoded.value() == nullptr)
        fail(what + ": the Draco data cannot be decoded" +
             (decoded.ok() ? std::string() : ": " + decoded.status().error_msg_string()));
    const draco::Mesh& mesh = *decoded.value();
    if (mDecodedAccessors.count(primitive.indices) == 0)
        decodeDracoIndices(mesh, primitive.indices, what);
    for (const std::string& name : attributes.Keys())
    {
        const auto it = primitive.attributes.find(name);
        if (it == primitive.attributes.end() || mDecodedAccessors.count(it->second) != 0)
            continue; // compressed data no accessor reads
        const uint64_t id = member(attributes, name, what + " attribute " + printable(name, 64), true);
        decodeDracoAttribute(mesh, it->second, uint32_t(id), what + " " + printable(name, 64));
    }
}

} // namespace

void decodeCompressed(const std::string& path, tinygltf::Model& model, const CompressionPatch& patch,
                      LoadContext& context, Warnings& warnings)
{
    (void)warnings;
    Decompressor decompressor(path, model, patch, context);
    // Views first: a Draco bufferView may itself be meshopt-compressed (gltfpack does not, but nothing forbids it).
    for (size_t v = 0; v < model.bufferViews.size(); ++v)
        for (const char* name : kMeshoptNames)
            if (const auto it = model.bufferViews[v].extensions.find(name); it != model.bufferViews[v].extensions.end())
            {
                decompressor.meshoptView(v, name, it->second);
                break;
            }
    for (size_t m = 0; m < model.meshes.size(); ++m)
        for (size_t p = 0; p < model.meshes[m].primitives.size(); ++p)
        {
            const auto& extensions = model.meshes[m].primitives[p].extensions;
            if (const auto it = extensions.find(kDraco); it != extensions.end())
                decompressor.dracoPrimitive(m, p, it->second);
        }
    // A stub left in use (a bufferView on a fallback buffer that no extension decoded) reads as out of range later.
}

} // namespace vox::io::detail
