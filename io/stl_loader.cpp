// STL, binary and ASCII (the 3D Systems StereoLithography Interface Specification, 1988; Fabbers' "STL Format").
//
// Binary: an 80-byte header, a little-endian uint32 triangle count, then 50 bytes a triangle (normal, three vertices,
// 12 float32 in all, and a uint16 "attribute byte count"). ASCII: "solid NAME", then per triangle "facet normal N N N",
// "outer loop", three "vertex X Y Z", "endloop", "endfacet", and "endsolid [NAME]"; several solids may follow one
// another (assimp's triangle_with_two_solids.stl), and each becomes part of the one mesh.
//
// Which is which: many binary writers (SolidWorks, some 3ds Max exporters) start the header with "solid" too, so a
// file whose size is exactly 84 + 50 x its count is binary whatever its header says; otherwise a file that starts
// with "solid" and holds no NUL byte is ASCII (float data in a binary body almost always has one), and anything else
// is binary, where a size short of its count is an error.
// The stored normals are not read: voxels need the positions, and the winding decides the face normal
// (--attributes normal) as for every other format. Each triangle gets three vertices of its own (STL shares none).
// STL has no standard colour: the 16-bit attribute's colour conventions (VisCAM/SolidView and Materialise disagree
// on its bits) are not read, so there are no surface attributes beyond the face normal.
#include "core/error.h"
#include "io/loaders_internal.h"

#include <cstring>
#include <limits>

namespace vox::io::detail
{

namespace
{

constexpr size_t kHeaderBytes = 84;
constexpr size_t kTriangleBytes = 50;

float littleFloat(const char* p)
{
    uint32_t bits = uint32_t(uint8_t(p[0])) | uint32_t(uint8_t(p[1])) << 8 | uint32_t(uint8_t(p[2])) << 16 |
                    uint32_t(uint8_t(p[3])) << 24;
    float value;
    std::memcpy(&value, &bits, 4);
    return value;
}

uint32_t declaredCount(const std::string& bytes)
{
    return uint32_t(uint8_t(bytes[80])) | uint32_t(uint8_t(bytes[81])) << 8 | uint32_t(uint8_t(bytes[82])) << 16 |
           uint32_t(uint8_t(bytes[83])) << 24;
}

bool startsWithSolid(const std::string& bytes)
{
    size_t i = bytes.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;
    while (i < bytes.size() && (bytes[i] == ' ' || bytes[i] == '\t' || bytes[i] == '\r' || bytes[i] == '\n'))
        ++i;
    const auto lower = [&](size_t k) { return k < bytes.size() ? char(bytes[k] | 0x20) : '\0'; };
    return lower(i) == 's' && lower(i + 1) == 'o' && lower(i + 2) == 'l' && lower(i + 3) == 'i' &&
           lower(i + 4) == 'd' &&
           (i + 5 == bytes.size() || bytes[i + 5] == ' ' || bytes[i + 5] == '\t' || bytes[i + 5] == '\r' ||
            bytes[i + 5] == '\n');
}

Mesh loadBinary(const std::string& path, const std::string& bytes, LoadContext& context, Warnings& warnings)
{
    if (bytes.size() < kHeaderBytes)
        throwInput(path, "truncated: a binary STL starts with an 84-byte header, and the file has " +
                             std::to_string(bytes.size()) + " bytes (an ASCII STL starts with 'solid')");
    const uint64_t count = declaredCount(bytes);
    checkDeclaredSize(path, context.options, count, 3 * count, " (binary STL header)");
    const uint64_t needed = kHeaderBytes + kTriangleBytes * count;
    if (bytes.size() < needed)
        throwInput(path, "truncated: the binary STL header declares " + std::to_string(count) + " triangles, " +
                             std::to_string(needed) + " bytes, and the file has " + std::to_string(bytes.size()));
    if (bytes.size() > needed)
        warnings.add(std::to_string(bytes.size() - needed) + " bytes after the last of the " + std::to_string(count) +
                     " triangles the header declares are ignored");
    Mesh mesh;
    mesh.positions.resize(3 * size_t(count));
    mesh.triangles.resize(size_t(count));
    for (size_t t = 0; t < count; ++t)
    {
        const char* p = bytes.data() + kHeaderBytes + kTriangleBytes * t + 12; // past the normal
        for (size_t v = 0; v < 3; ++v)
            for (size_t c = 0; c < 3; ++c)
                mesh.positions[3 * t + v][c] = littleFloat(p + 12 * v + 4 * c);
        mesh.triangles[t] = {uint32_t(3 * t), uint32_t(3 * t + 1), uint32_t(3 * t + 2)};
    }
    return mesh;
}

// The ASCII grammar, token by token. Keywords are matched without regard to case, as most readers do (some CAD
// exporters write "SOLID", "FACET NORMAL").
class AsciiStl
{
public:
    AsciiStl(const std::string& path, std::string_view text, LoadContext& context)
        : mPath(path), mCursor(text), mContext(context)
    {
    }
    Mesh read();

private:
    [[noreturn]] void fail(const std::string& expected, std::string_view found) const
    {
        throwInput(mPath, "line " + std::to_string(mCursor.lineNumber()) + ": expected " + expected + ", found " +
                              quoteToken(found));
    }
    void expect(std::string_view keyword)
    {
        const std::string_view t = mCursor.token();
        if (!equalsIgnoringCase(t, keyword))
        {
            // Appended, not "'" + std::string(keyword) + "'", which GCC 12 warns about wrongly (-Wrestrict).
            std::string quoted(1, '\'');
            quoted.append(keyword).push_back('\'');
            fail(quoted, t);
        }
    }
    static bool equalsIgnoringCase(std::string_view a, std::string_view b)
    {
        if (a.size() != b.size())
            return false;
        for (size_t i = 0; i < a.size(); ++i)
            if (char(a[i] | 0x20) != b[i])
                return false;
        return true;
    }
    float number(const char* what)
    {
        const std::string_view t = mCursor.token();
        double value;
        if (!parseNumber(t, value))
            fail(std::string("a number (") + what + ")", t);
        return float(value);
    }
    void facet(Mesh& mesh);

    const std::string& mPath;
    TextCursor mCursor;
    LoadContext& mContext;
};

void AsciiStl::facet(Mesh& mesh)
{
    expect("normal");
    for (int c = 0; c < 3; ++c)
        number("a normal coordinate");
    expect("outer");
    expect("loop");
    if (mesh.triangles.size() >= mContext.options.maxTriangles)
        throwOverLimit(mPath, "has more than " + std::to_string(mContext.options.maxTriangles) + " facets",
                       mContext.options.maxTriangles, "--max-triangles");
    const auto first = uint32_t(mesh.positions.size());
    for (int v = 0; v < 3; ++v)
    {
        const std::string_view t = mCursor.token();
        if (!equalsIgnoringCase(t, "vertex"))
            fail(v == 0 ? "'vertex'" : "'vertex' (a facet has three)", t);
        Vec3f p;
        for (float& c : p)
            c = number("a vertex coordinate");
        mesh.positions.push_back(p);
    }
    const std::string_view t = mCursor.token();
    if (!equalsIgnoringCase(t, "endloop"))
        fail(equalsIgnoringCase(t, "vertex") ? "'endloop' (a facet has three vertices, this one more)" : "'endloop'",
             t);
    expect("endfacet");
    mesh.triangles.push_back({first, first + 1, first + 2});
}

Mesh AsciiStl::read()
{
    Mesh mesh;
    std::string_view t = mCursor.token();
    if (t.compare(0, 3, "\xEF\xBB\xBF") == 0)
        t.remove_prefix(3);
    if (!equalsIgnoringCase(t, "solid"))
        fail("'solid'", t);
    mCursor.line(); // the solid's name
    while (true)
    {
        t = mCursor.token();
        if (equalsIgnoringCase(t, "facet"))
            facet(mesh);
        else if (equalsIgnoringCase(t, "endsolid"))
        {
            mCursor.line(); // the name again, if any
            t = mCursor.token();
            if (t.empty())
                return mesh;
            if (!equalsIgnoringCase(t, "solid"))
                fail("'solid' or the end of the file after 'endsolid'", t);
            mCursor.line();
        }
        else
            fail(t.empty() ? "'facet' or 'endsolid' (the file ends inside a solid)" : "'facet' or 'endsolid'", t);
    }
}

} // namespace

Mesh loadStl(const std::string& path, const std::string& bytes, LoadContext& context)
{
    Warnings warnings(path);
    const bool exactBinarySize =
        bytes.size() >= kHeaderBytes && bytes.size() == kHeaderBytes + kTriangleBytes * uint64_t(declaredCount(bytes));
    if (!exactBinarySize && startsWithSolid(bytes) && bytes.find('\0') == std::string::npos)
        return AsciiStl(path, bytes, context).read();
    return loadBinary(path, bytes, context, warnings);
}

} // namespace vox::io::detail
