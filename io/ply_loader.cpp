// PLY meshes (Greg Turk's "The PLY Polygon File Format", 1994; Paul Bourke's description): ASCII, binary little-endian
// and binary big-endian, read by a small parser of our own (Debian packages no C/C++ PLY library; assimp's reader is
// a whole scene importer, and not fuzz-hard). io/ply_io.cpp reads voxelize's own .ply point clouds for `info` and
// `compare`; this file reads any PLY as a mesh input.
//
// The header declares elements, each a count and a list of properties of 8 scalar types (char/int8, uchar/uint8,
// short/int16, ushort/uint16, int/int32, uint/uint32, float/float32, double/float64) or lists of them. What is read:
// - "vertex": x, y, z (any scalar type); with LoadOptions::attributes, red, green, blue and alpha (or diffuse_red,
//   ...) become cornerColor when present: 8-bit values over 255, 16-bit over 65535, floats as they are; display
//   colours as MeshLab, Blender and CloudCompare write them, so sRGB-decoded like OBJ's (core/attributes.h).
// - "face": its vertex_indices (or vertex_index) list of 0-based indices; polygons are ear-clipped as OBJ's are,
//   faces of one or two corners skipped and counted like points and lines. A file with vertices and no face element
//   is a point cloud: every vertex is a skipped point.
// - anything else (edges, materials, normals, texture coordinates, other properties) is read past and dropped; a
//   "tristrips" element, which holds geometry this reader does not assemble, is dropped with a warning.
// Every count is checked against the bytes left before anything is allocated for it, so a header cannot ask for more
// memory than its file could fill. Unknown header lines (Blender 2.47 wrote its "Created by" line without "comment")
// are ignored with a warning.
#include "core/error.h"
#include "io/loaders_internal.h"

#include <cmath>
#include <cstring>
#include <limits>

namespace vox::io::detail
{

namespace
{

enum class PlyFormat
{
    Ascii,
    LittleEndian,
    BigEndian,
};

enum class PlyType : uint8_t
{
    Int8,
    Uint8,
    Int16,
    Uint16,
    Int32,
    Uint32,
    Float32,
    Float64,
};

struct PlyProperty
{
    std::string name;
    PlyType type = PlyType::Float32; // of the items, for a list
    bool list = false;
    PlyType countType = PlyType::Uint8;
};

struct PlyElement
{
    std::string name;
    uint64_t count = 0;
    std::vector<PlyProperty> properties;
};

struct PlyHeader
{
    PlyFormat format = PlyFormat::Ascii;
    std::vector<PlyElement> elements;
    size_t bodyOffset = 0;
    uint64_t bodyLine = 1; // the line the body starts on, for ASCII messages
};

bool typeByName(std::string_view name, PlyType& out)
{
    static const std::pair<std::string_view, PlyType> kNames[] = {
        {"char", PlyType::Int8},       {"int8", PlyType::Int8},       {"uchar", PlyType::Uint8},
        {"uint8", PlyType::Uint8},     {"short", PlyType::Int16},     {"int16", PlyType::Int16},
        {"ushort", PlyType::Uint16},   {"uint16", PlyType::Uint16},   {"int", PlyType::Int32},
        {"int32", PlyType::Int32},     {"uint", PlyType::Uint32},     {"uint32", PlyType::Uint32},
        {"float", PlyType::Float32},   {"float32", PlyType::Float32}, {"double", PlyType::Float64},
        {"float64", PlyType::Float64},
    };
    for (const auto& [n, t] : kNames)
        if (n == name)
        {
            out = t;
            return true;
        }
    return false;
}

size_t typeSize(PlyType t)
{
    switch (t)
    {
    case PlyType::Int8:
    case PlyType::Uint8:
        return 1;
    case PlyType::Int16:
    case PlyType::Uint16:
        return 2;
    case PlyType::Int32:
    case PlyType::Uint32:
    case PlyType::Float32:
        return 4;
    case PlyType::Float64:
        return 8;
    }
    return 8;
}

bool isInteger(PlyType t)
{
    return t != PlyType::Float32 && t != PlyType::Float64;
}

// What a colour property's stored value is divided by to give [0, 1].
double colorScale(PlyType t)
{
    switch (t)
    {
    case PlyType::Int8:
    case PlyType::Uint8:
        return 1.0 / 255.0;
    case PlyType::Int16:
    case PlyType::Uint16:
        return 1.0 / 65535.0;
    case PlyType::Int32:
    case PlyType::Uint32:
        return 1.0 / 4294967295.0;
    default:
        return 1.0;
    }
}

std::vector<std::string_view> words(std::string_view line)
{
    std::vector<std::string_view> out;
    TextCursor cursor(line);
    for (std::string_view t = cursor.token(); !t.empty(); t = cursor.token())
        out.push_back(t);
    return out;
}

void parseProperty(const std::string& path, const std::vector<std::string_view>& w, uint64_t line, PlyElement& element)
{
    const std::string where = "line " + std::to_string(line) + ": ";
    PlyProperty property;
    if (w.size() == 5 && w[1] == "list")
    {
        property.list = true;
        if (!typeByName(w[2], property.countType) || !typeByName(w[3], property.type))
            throwInput(path,
                       where + "unknown type in 'property list " + std::string(w[2]) + " " + std::string(w[3]) + "'");
        if (!isInteger(property.countType))
            throwInput(path, where + "a list's count must be of an integer type, not " + std::string(w[2]));
        property.name = w[4];
    }
    else if (w.size() == 3 && w[1] != "list")
    {
        if (!typeByName(w[1], property.type))
            throwInput(path, where + "unknown property type " + quoteToken(w[1]));
        property.name = w[2];
    }
    else
        throwInput(path, where + "expected 'property TYPE NAME' or 'property list COUNT_TYPE ITEM_TYPE NAME'");
    element.properties.push_back(std::move(property));
}

PlyHeader parseHeader(const std::string& path, std::string_view bytes, Warnings& warnings)
{
    TextCursor cursor(bytes);
    if (cursor.line() != "ply")
        throwInput(path, "not a PLY file: the first line is not 'ply'");
    PlyHeader header;
    bool haveFormat = false;
    while (true)
    {
        if (cursor.atEnd())
            throwInput(path, "the header has no 'end_header' line");
        const uint64_t line = cursor.lineNumber();
        const std::vector<std::string_view> w = words(cursor.line());
        const std::string where = "line " + std::to_string(line) + ": ";
        if (w.empty() || w[0] == "comment" || w[0] == "obj_info")
            continue;
        if (w[0] == "end_header")
            break;
        if (w[0] == "format")
        {
            if (w.size() != 3 || w[2] != "1.0")
                throwInput(path, where + "expected 'format ascii|binary_little_endian|binary_big_endian 1.0'");
            if (w[1] == "ascii")
                header.format = PlyFormat::Ascii;
            else if (w[1] == "binary_little_endian")
                header.format = PlyFormat::LittleEndian;
            else if (w[1] == "binary_big_endian")
                header.format = PlyFormat::BigEndian;
            else
                throwInput(path, where + "unknown format " + quoteToken(w[1]));
            haveFormat = true;
        }
        else if (w[0] == "element")
        {
            PlyElement element;
            if (w.size() != 3 || !parseCount(w[2], std::numeric_limits<uint64_t>::max(), element.count))
                throwInput(path, where + "expected 'element NAME COUNT'");
            element.name = w[1];
            header.elements.push_back(std::move(element));
        }
        else if (w[0] == "property")
        {
            if (header.elements.empty())
                throwInput(path, where + "a property before any element");
            parseProperty(path, w, line, header.elements.back());
        }
        else
            warnings.add("header line " + std::to_string(line) + " ignored: " + quoteToken(w[0]) +
                         " is not a PLY keyword");
    }
    if (!haveFormat)
        throwInput(path, "the header has no 'format' line");
    header.bodyOffset = cursor.offset();
    header.bodyLine = cursor.lineNumber();
    return header;
}

// Which value is being read, for messages: "vertex 3, property 'x'", "face 7, property 'vertex_indices' item 2".
struct Where
{
    const PlyElement* element = nullptr;
    uint64_t item = 0;
    const PlyProperty* property = nullptr;
    int64_t listItem = -1; // -1: the scalar or the list's count

    std::string text() const
    {
        std::string out = element->name + " " + std::to_string(item) + ", property '" + property->name + "'";
        if (property->list)
            out += listItem < 0 ? " (its count)" : " item " + std::to_string(listItem);
        return out;
    }
};

// The body's values one by one, in the file's format; every read is bounds-checked.
class PlyBody
{
public:
    PlyBody(const std::string& path, std::string_view bytes, const PlyHeader& header)
        : mPath(path), mBytes(bytes), mFormat(header.format), mPos(header.bodyOffset),
          mCursor(bytes, header.bodyOffset, header.bodyLine)
    {
    }

    // Refuses an element whose items could not fit in the bytes left (each needs at least one byte a scalar and a
    // list count in binary, two characters a value in ASCII), before anything is allocated for it.
    void checkFits(const PlyElement& element) const
    {
        uint64_t least = 0;
        for (const PlyProperty& p : element.properties)
            least += mFormat == PlyFormat::Ascii ? 2 : typeSize(p.list ? p.countType : p.type);
        const uint64_t left = mFormat == PlyFormat::Ascii ? mCursor.bytesLeft() + 1 : mBytes.size() - mPos;
        if (least != 0 && element.count > left / least)
            throwInput(mPath, "truncated: element '" + element.name + "' declares " + std::to_string(element.count) +
                                  " items, which need at least " + std::to_string(least) + " bytes each, and " +
                                  std::to_string(left) + " bytes are left");
    }

    double value(PlyType type, const Where& where);

    // A list's count or index: an integer in [0, max].
    uint64_t integer(PlyType type, uint64_t max, const Where& where)
    {
        const double v = value(type, where);
        if (!(v >= 0 && v <= double(max) && v == std::floor(v)))
            throwInput(mPath, where.text() + " is " +
                                  (v == std::floor(v) && std::fabs(v) < 1e18 ? std::to_string(int64_t(v))
                                                                             : std::to_string(v)) +
                                  (v < 0                ? ", negative"
                                   : v == std::floor(v) ? ", too large"
                                                        : ", not an integer"));
        return uint64_t(v);
    }

private:
    static double decode(PlyType type, const uint8_t* b)
    {
        switch (type)
        {
        case PlyType::Int8:
            return double(int8_t(b[0]));
        case PlyType::Uint8:
            return double(b[0]);
        case PlyType::Int16:
            return double(int16_t(uint16_t(b[0] | b[1] << 8)));
        case PlyType::Uint16:
            return double(uint16_t(b[0] | b[1] << 8));
        case PlyType::Int32:
            return double(int32_t(load32(b)));
        case PlyType::Uint32:
            return double(load32(b));
        case PlyType::Float32:
        {
            const uint32_t bits = load32(b);
            float f;
            std::memcpy(&f, &bits, 4);
            return double(f);
        }
        case PlyType::Float64:
        {
            const uint64_t bits = uint64_t(load32(b)) | uint64_t(load32(b + 4)) << 32;
            double d;
            std::memcpy(&d, &bits, 8);
            return d;
        }
        }
        return 0;
    }
    static uint32_t load32(const uint8_t* b)
    {
        return uint32_t(b[0]) | uint32_t(b[1]) << 8 | uint32_t(b[2]) << 16 | uint32_t(b[3]) << 24;
    }

    const std::string& mPath;
    std::string_view mBytes;
    PlyFormat mFormat;
    size_t mPos;        // binary
    TextCursor mCursor; // ASCII
};

double PlyBody::value(PlyType type, const Where& where)
{
    if (mFormat == PlyFormat::Ascii)
    {
        const std::string_view t = mCursor.token();
        double v;
        if (!parseNumber(t, v))
            throwInput(mPath, "line " + std::to_string(mCursor.lineNumber()) + ": " + where.text() +
                                  ": expected a number, found " + quoteToken(t));
        return v;
    }
    const size_t size = typeSize(type);
    if (mBytes.size() - mPos < size)
        throwInput(mPath, "truncated: the file ends in " + where.text());
    uint8_t b[8];
    std::memcpy(b, mBytes.data() + mPos, size);
    mPos += size;
    if (mFormat == PlyFormat::BigEndian)
        std::reverse(b, b + size);
    return decode(type, b);
}

// What the vertex element's properties are for.
struct VertexRoles
{
    int position[3] = {-1, -1, -1};
    int color[4] = {-1, -1, -1, -1}; // red, green, blue, alpha

    VertexRoles(const std::string& path, const PlyElement& element, bool attributes)
    {
        static const char* const kPosition[] = {"x", "y", "z"};
        static const char* const kColor[] = {"red", "green", "blue", "alpha"};
        for (size_t i = 0; i < element.properties.size(); ++i)
        {
            const PlyProperty& p = element.properties[i];
            for (int c = 0; c < 3; ++c)
                if (p.name == kPosition[c])
                {
                    if (p.list)
                        throwInput(path, "vertex property '" + p.name + "' is a list, not a number");
                    position[c] = int(i);
                }
            for (int c = 0; c < 4 && attributes; ++c)
                if (!p.list && (p.name == kColor[c] || p.name == std::string("diffuse_") + kColor[c]))
                    color[c] = int(i);
        }
        for (int c = 0; c < 3; ++c)
            if (position[c] < 0)
                throwInput(path, std::string("the vertex element has no property '") + kPosition[c] + "'");
    }
    bool hasColor() const { return color[0] >= 0 && color[1] >= 0 && color[2] >= 0; }
};

class PlyReader
{
public:
    PlyReader(const std::string& path, std::string_view bytes, const PlyHeader& header, LoadContext& context,
              Warnings& warnings)
        : mPath(path), mHeader(header), mBody(path, bytes, header), mContext(context), mWarnings(warnings)
    {
    }

    Mesh read();

private:
    static int indexProperty(const PlyElement& element)
    {
        for (size_t i = 0; i < element.properties.size(); ++i)
        {
            const PlyProperty& p = element.properties[i];
            if (p.list && (p.name == "vertex_indices" || p.name == "vertex_index"))
                return int(i);
        }
        return -1;
    }

    // Reads one item's values; the scalar values land in mScalars (by property), the list `keepList` in mList.
    void skipItem(const PlyElement& element, uint64_t item, int keepList);

    void readVertices(const PlyElement& element, Mesh& mesh, std::vector<float>& rgba)
    {
        const VertexRoles roles(mPath, element, mContext.options.attributes);
        mesh.positions.resize(size_t(element.count));
        if (roles.hasColor())
            rgba.resize(4 * size_t(element.count));
        for (uint64_t i = 0; i < element.count; ++i)
        {
            skipItem(element, i, -1);
            for (int c = 0; c < 3; ++c)
                mesh.positions[i][c] = float(mScalars[size_t(roles.position[c])]);
            if (!roles.hasColor())
                continue;
            for (int c = 0; c < 4; ++c)
            {
                const int p = roles.color[c];
                rgba[4 * i + c] =
                    p < 0 ? 1.0f : float(mScalars[size_t(p)] * colorScale(element.properties[size_t(p)].type));
            }
        }
    }

    void readFaces(const PlyElement& element, FaceList& faces)
    {
        const int list = indexProperty(element);
        for (uint64_t i = 0; i < element.count; ++i)
        {
            skipItem(element, i, list);
            faces.add(mList.data(), uint32_t(mList.size()));
        }
    }

    const std::string& mPath;
    const PlyHeader& mHeader;
    PlyBody mBody;
    LoadContext& mContext;
    Warnings& mWarnings;
    std::vector<double> mScalars;
    std::vector<uint32_t> mList;
};

Mesh PlyReader::read()
{
    Mesh mesh;
    FaceList faces;
    std::vector<float> rgba;
    bool haveVertices = false;
    bool haveFaces = false;
    for (const PlyElement& element : mHeader.elements)
    {
        mBody.checkFits(element);
        if (element.name == "vertex" && !haveVertices)
        {
            readVertices(element, mesh, rgba);
            haveVertices = true;
        }
        else if (element.name == "face" && !haveFaces && indexProperty(element) >= 0)
        {
            readFaces(element, faces);
            haveFaces = true;
        }
        else
        {
            if (element.name == "tristrips" && element.count != 0)
                mWarnings.add("element 'tristrips' is not read: its triangles are missing");
            // An element without properties has nothing to read however many items it declares.
            for (uint64_t i = 0; i < element.count && !element.properties.empty(); ++i)
                skipItem(element, i, -1);
        }
    }
    const std::vector<std::array<float, 4>> colors =
        rgba.empty() ? std::vector<std::array<float, 4>>() : displayColors(rgba, 1.0);
    faces.appendTo(mPath, mContext.options, colors, mWarnings, mesh);
    if (!haveFaces)
        noteSkipped(mesh, mWarnings, mesh.positions.size(), 0);
    return mesh;
}

void PlyReader::skipItem(const PlyElement& element, uint64_t item, int keepList)
{
    Where where{&element, item, nullptr, -1};
    mScalars.resize(element.properties.size());
    for (size_t i = 0; i < element.properties.size(); ++i)
    {
        const PlyProperty& p = element.properties[i];
        where.property = &p;
        where.listItem = -1;
        if (!p.list)
        {
            mScalars[i] = mBody.value(p.type, where);
            continue;
        }
        const uint64_t n = mBody.integer(p.countType, std::numeric_limits<uint32_t>::max(), where);
        if (int(i) == keepList)
            mList.clear();
        for (uint64_t k = 0; k < n; ++k)
        {
            where.listItem = int64_t(k);
            if (int(i) == keepList)
                mList.push_back(uint32_t(mBody.integer(p.type, std::numeric_limits<uint32_t>::max(), where)));
            else
                mBody.value(p.type, where);
        }
    }
}

} // namespace

Mesh loadPly(const std::string& path, const std::string& bytes, LoadContext& context)
{
    Warnings warnings(path);
    const PlyHeader header = parseHeader(path, bytes, warnings);
    uint64_t vertices = 0;
    uint64_t faces = 0;
    for (const PlyElement& element : header.elements)
    {
        // Saturating: two elements of 2^63 items must not wrap to a small figure.
        uint64_t& sum = element.name == "vertex" ? vertices : faces;
        if (element.name == "vertex" || element.name == "face")
            sum = element.count > UINT64_MAX - sum ? UINT64_MAX : sum + element.count;
    }
    // Before anything is allocated: each face is at least one triangle (the real count is checked once read).
    checkDeclaredSize(path, context.options, faces, vertices, " (PLY header; a face is at least one triangle)");
    return PlyReader(path, bytes, header, context, warnings).read();
}

} // namespace vox::io::detail
