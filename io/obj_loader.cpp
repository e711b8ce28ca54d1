// Wavefront OBJ. tinyobjloader (Debian's 2.0rc10) parses; this file validates every index and triangulates.
//
// tinyobjloader's own triangulation is not used: in rc10 it drops quads with a bad index (only a warning says so),
// passes bad triangle indices through unchecked, and its ear clipping for 5+ corners tests convexity against the
// origin rather than the polygon, so concave faces can come out wrong. With triangulate=false every face arrives
// with its raw indices, which are checked here, and polygons are ear-clipped below.
#include "core/error.h"
#include "io/loaders_internal.h"

#include <tiny_obj_loader.h>

#include <algorithm>
#include <cmath>
#include <istream>
#include <limits>
#include <map>
#include <streambuf>

namespace vox::io::detail
{

namespace
{

// An istream over bytes already in memory, so the text is not copied again.
class MemoryStreamBuf : public std::streambuf
{
public:
    MemoryStreamBuf(char* begin, size_t size) { setg(begin, begin, begin + size); }
};

// Reads "mtllib" files through LoadContext::readReference: only inside the OBJ's folder (or an allowed one), only
// regular files, within the input's byte budget. tinyobjloader's MaterialFileReader would open any path the file
// names ("/etc/hostname", "../secret.mtl", "/dev/zero" until 2 GB, a FIFO forever), splits its search path at ':'
// and falls back to the working directory. Materials do not matter for voxelization; they are read only so that
// "usemtl" lines do not each warn about an unknown material, so a library that may not be read is ignored with a
// warning rather than failing the load.
class FolderMaterialReader : public tinyobj::MaterialReader
{
public:
    FolderMaterialReader(const std::string& path, LoadContext& context) : mPath(path), mContext(context) {}

    bool operator()(const std::string& name, std::vector<tinyobj::material_t>* materials,
                    std::map<std::string, int>* materialMap, std::string* warn, std::string* err) override
    {
        std::vector<unsigned char> bytes;
        std::string problem;
        bool ok = false;
        try
        {
            ok = mContext.readReference(mPath, name, bytes, problem) == LoadContext::Read::Ok;
        }
        catch (const IoError& e)
        {
            problem = e.what(); // unreadable: still only a material library
        }
        if (!ok)
        {
            if (warn)
                *warn += "material library '" + name + "' ignored: " + problem +
                         " (materials are not needed for voxelization)\n";
            return false;
        }
        MemoryStreamBuf buffer(reinterpret_cast<char*>(bytes.data()), bytes.size());
        std::istream in(&buffer);
        tinyobj::LoadMtl(materialMap, materials, &in, warn, err);
        return true;
    }

private:
    const std::string& mPath;
    LoadContext& mContext;
};

void appendUtf8(std::string& out, uint32_t c)
{
    if (c < 0x80)
        out += char(c);
    else if (c < 0x800)
    {
        out += char(0xC0 | (c >> 6));
        out += char(0x80 | (c & 0x3F));
    }
    else if (c < 0x10000)
    {
        out += char(0xE0 | (c >> 12));
        out += char(0x80 | ((c >> 6) & 0x3F));
        out += char(0x80 | (c & 0x3F));
    }
    else
    {
        out += char(0xF0 | (c >> 18));
        out += char(0x80 | ((c >> 12) & 0x3F));
        out += char(0x80 | ((c >> 6) & 0x3F));
        out += char(0x80 | (c & 0x3F));
    }
}

// tinyobjloader reads bytes. Windows tools also write OBJ as UTF-16 with a byte order mark (assimp keeps such a file,
// box_UTF16BE.obj) or as UTF-8 with one, which would hide the first line's keyword: convert to plain UTF-8.
void normalizeEncoding(std::string& text)
{
    if (text.compare(0, 3, "\xEF\xBB\xBF") == 0)
    {
        text.erase(0, 3);
        return;
    }
    const bool bigEndian = text.compare(0, 2, "\xFE\xFF") == 0;
    if (!bigEndian && text.compare(0, 2, "\xFF\xFE") != 0)
        return;
    auto unit = [&](size_t i)
    {
        const uint32_t a = uint8_t(text[i]);
        const uint32_t b = uint8_t(text[i + 1]);
        return bigEndian ? (a << 8 | b) : (b << 8 | a);
    };
    std::string out;
    out.reserve(text.size() / 2);
    for (size_t i = 2; i + 1 < text.size(); i += 2)
    {
        uint32_t c = unit(i);
        if (c >= 0xD800 && c < 0xDC00 && i + 3 < text.size() && unit(i + 2) >= 0xDC00 && unit(i + 2) < 0xE000)
        {
            c = 0x10000 + ((c - 0xD800) << 10) + (unit(i + 2) - 0xDC00);
            i += 2;
        }
        else if (c >= 0xD800 && c < 0xE000)
            c = 0xFFFD; // unpaired surrogate
        appendUtf8(out, c);
    }
    text.swap(out);
}

// In an f, l or p line (the element text from `begin` to `end`), keeps only the vertex index of each reference and
// makes a face of two corners a line and one of one corner a point; a vw line becomes a comment. Returns the new
// end; the text only shrinks.
size_t normalizeElement(std::string& text, size_t begin, size_t end)
{
    size_t i = begin;
    while (i < end && (text[i] == ' ' || text[i] == '\t'))
        ++i;
    // Skin weights ("vw VERTEX JOINT WEIGHT..."): tinyobjloader 2.0rc10 converts the joint id with int(float), which
    // is undefined behaviour past int's range (found by fuzz_obj, "vw 1 1e38 1"); voxels need no weights, so the
    // line becomes a comment.
    if (i + 2 < end && text[i] == 'v' && text[i + 1] == 'w' && (text[i + 2] == ' ' || text[i + 2] == '\t'))
    {
        text[i] = '#';
        return end;
    }
    if (i + 1 >= end || (text[i] != 'f' && text[i] != 'l' && text[i] != 'p') ||
        (text[i + 1] != ' ' && text[i + 1] != '\t'))
        return end;
    const size_t keyword = i;
    size_t out = i + 1;
    size_t pos = i + 1;
    uint64_t references = 0;
    auto separator = [&](size_t k) { return text[k] == ' ' || text[k] == '\t' || text[k] == '\r'; };
    while (true)
    {
        while (pos < end && separator(pos))
            ++pos;
        if (pos >= end)
            break;
        text[out++] = ' ';
        const size_t first = out;
        while (pos < end && !separator(pos) && text[pos] != '/')
            text[out++] = text[pos++];
        if (out == first)
            text[out++] = '0'; // "/2": no vertex index, which tinyobjloader rightly calls a zero index
        while (pos < end && !separator(pos))
            ++pos; // the texture and normal indices, possibly empty ("1//", "2/2/")
        ++references;
    }
    if (text[keyword] == 'f' && references == 2)
        text[keyword] = 'l';
    else if (text[keyword] == 'f' && references == 1)
        text[keyword] = 'p';
    return out;
}

// Rewrites the text in place so that tinyobjloader reads what Blender, assimp and trimesh read. tinyobjloader 2.0rc10
// reads an empty texture or normal index ("1//", "2/2/", both in trimesh's test models) as 0 and fails the file with
// "zero value for face index", and knows no line continuation; voxelization needs only vertex indices. So:
// - a line ending in '\' (the OBJ spec's continuation) is joined with the next; the joined line is followed by as
//   many line breaks as it consumed, so every line keeps its number in messages. Comment lines do not continue
//   (a Windows path in a comment may end in '\');
// - in f, l and p lines only the vertex index of each reference is kept ("3/4/5" becomes "3");
// - a face of two corners becomes a line and one of one corner a point, skipped and counted like other lines and
//   points (tinyobjloader dropped them with a warning).
// Lines end as tinyobjloader ends them: "\n", "\r\n" or a lone "\r".
void normalizeObjText(std::string& text)
{
    const size_t n = text.size();
    size_t r = 0; // read cursor
    size_t w = 0; // write cursor, never past r: every rewrite shrinks or keeps the text
    auto copy = [&](size_t from, size_t to)
    {
        if (w == from) // nothing removed yet: the common case, no bytes move
        {
            w = to;
            return;
        }
        for (size_t k = from; k < to; ++k)
            text[w++] = text[k];
    };
    while (r < n)
    {
        const size_t lineStart = w;
        const size_t first = text.find_first_not_of(" \t", r);
        const bool comment = first != std::string::npos && text[first] == '#';
        size_t breaks = 0; // line breaks this logical line consumed
        while (true)
        {
            size_t end = text.find_first_of("\r\n", r);
            if (end == std::string::npos)
                end = n;
            const size_t breakBytes = end == n ? 0 : (text.compare(end, 2, "\r\n") == 0 ? 2 : 1);
            size_t last = end;
            while (last > r && (text[last - 1] == ' ' || text[last - 1] == '\t'))
                --last;
            const bool continues = !comment && last > r && text[last - 1] == '\\';
            if (continues)
            {
                copy(r, last - 1);
                text[w++] = ' ';
            }
            else
                copy(r, end);
            breaks += breakBytes != 0;
            r = end + breakBytes;
            if (continues && r < n)
                continue;
            w = normalizeElement(text, lineStart, w);
            if (breaks == 1 && !continues)
                copy(end, end + breakBytes); // a plain line keeps its own line ending (still unread at `end`)
            else
                for (size_t k = 0; k < breaks; ++k)
                    text[w++] = '\n';
            break;
        }
    }
    text.resize(w);
}

// What a plain pass over the text finds, following tinyobjloader's line rules ("\n", "\r\n" or a lone "\r" ends a
// line; a NUL ends its content; vertex references are separated by spaces, tabs or "\r").
struct ObjScan
{
    // Corner counts of the faces with three or more corners, in file order (tinyobjloader drops the others with a
    // warning), and their line numbers. tinyobjloader stores the count in an unsigned char, so a face with more
    // than 255 corners would misalign all its indices; the exact count is taken from here instead.
    std::vector<uint32_t> faceSizes;
    std::vector<uint64_t> faceLines;
    // Counted here because rc10 exports the point and line groups again at every material change, duplicating them.
    uint64_t points = 0;
    uint64_t segments = 0;
    // Vertices with a coordinate spelled nan or inf (any case, optional sign): tinyobjloader reads those as 0,
    // which would silently move the vertex; they become NaN/inf here so core::sanitize skips and counts
    // their triangles. (vertex index, coordinate mask)
    std::vector<std::pair<uint64_t, uint32_t>> nonFinite;
    // First 'v' line with fewer than three coordinates (tinyobjloader would fill the rest with 0), or 0.
    uint64_t shortVertexLine = 0;
    uint64_t vertices = 0;
    uint64_t triangles = 0; // what the faces split into, corners - 2 each
};

// A coordinate token that strtod would read as NaN or infinity.
bool nonFiniteToken(std::string_view t)
{
    if (!t.empty() && (t[0] == '+' || t[0] == '-'))
        t.remove_prefix(1);
    if (t.size() < 3)
        return false;
    const auto lower = [](char c) { return char(c | 0x20); };
    const std::string head{lower(t[0]), lower(t[1]), lower(t[2])};
    return head == "nan" || head == "inf";
}

ObjScan scanElements(const std::string& text)
{
    ObjScan scan;
    uint64_t lineNumber = 0;
    uint64_t vertices = 0;
    size_t pos = 0;
    while (pos < text.size())
    {
        size_t end = text.find_first_of("\r\n", pos);
        if (end == std::string::npos)
            end = text.size();
        ++lineNumber;
        std::string_view line(text.data() + pos, end - pos);
        line = line.substr(0, line.find('\0'));
        pos = end + (text.compare(end, 2, "\r\n") == 0 ? 2 : 1);

        const size_t first = line.find_first_not_of(" \t");
        if (first == std::string_view::npos || first + 1 >= line.size())
            continue;
        const char keyword = line[first];
        if (keyword == 'v' && (line[first + 1] == ' ' || line[first + 1] == '\t'))
        {
            uint32_t mask = 0;
            size_t i = first + 2;
            for (int c = 0; c < 3; ++c)
            {
                i = line.find_first_not_of(" \t\r", i);
                if (i == std::string_view::npos)
                {
                    if (!scan.shortVertexLine)
                        scan.shortVertexLine = lineNumber;
                    break;
                }
                const size_t e = std::min(line.find_first_of(" \t\r", i), line.size());
                if (nonFiniteToken(line.substr(i, e - i)))
                    mask |= 1u << c;
                i = e;
            }
            if (mask)
                scan.nonFinite.emplace_back(vertices, mask);
            ++vertices;
            continue;
        }
        if ((keyword != 'f' && keyword != 'p' && keyword != 'l') || (line[first + 1] != ' ' && line[first + 1] != '\t'))
            continue;
        uint64_t tokens = 0;
        size_t i = first + 2;
        while (true)
        {
            i = line.find_first_not_of(" \t\r", i);
            if (i == std::string_view::npos)
                break;
            ++tokens;
            i = line.find_first_of(" \t\r", i);
        }
        if (keyword == 'f' && tokens >= 3)
        {
            scan.faceSizes.push_back(uint32_t(std::min<uint64_t>(tokens, std::numeric_limits<uint32_t>::max())));
            scan.triangles += tokens - 2;
            scan.faceLines.push_back(lineNumber);
        }
        else if (keyword == 'p')
            scan.points += tokens;
        else if (keyword == 'l' && tokens >= 2)
            scan.segments += tokens - 1;
    }
    scan.vertices = vertices;
    return scan;
}

[[noreturn]] void throwMismatch(const std::string& path)
{
    throwInput(path, "tinyobjloader's faces do not match the file's 'f' lines (a loader bug; please report it)");
}

} // namespace

Mesh loadObj(const std::string& path, std::string text, LoadContext& context)
{
    Warnings warnings(path);
    normalizeEncoding(text);
    normalizeObjText(text);
    const ObjScan scan = scanElements(text);
    // Before tinyobjloader allocates ~100 bytes per face: text of ~8 bytes a triangle could otherwise ask for
    // gigabytes.
    checkDeclaredSize(path, context.options, scan.triangles, scan.vertices, "");
    if (scan.shortVertexLine)
        throwInput(path, "line " + std::to_string(scan.shortVertexLine) + ": vertex has fewer than 3 coordinates");

    tinyobj::attrib_t attrib;
    std::vector<tinyobj::shape_t> shapes;
    std::vector<tinyobj::material_t> materials;
    std::string warn;
    std::string err;
    MemoryStreamBuf buffer(text.data(), text.size());
    std::istream in(&buffer);
    FolderMaterialReader materialReader(path, context);
    const bool ok = tinyobj::LoadObj(&attrib, &shapes, &materials, &warn, &err, &in, &materialReader,
                                     /*triangulate=*/false, /*default_vcols_fallback=*/false);
    warnings.addLines(warn);
    if (!ok)
        throwInput(path, err.empty() ? std::string("tinyobjloader failed without a message") : err);
    warnings.addLines(err); // material library errors, with the geometry loaded

    const size_t vertexCount = attrib.vertices.size() / 3;
    if (vertexCount > std::numeric_limits<uint32_t>::max())
        throwInput(path, "more than 4294967295 vertices");
    Mesh mesh;
    mesh.positions.resize(vertexCount);
    mesh.triangles.reserve(size_t(scan.triangles));
    for (size_t i = 0; i < vertexCount; ++i)
        mesh.positions[i] = {float(attrib.vertices[3 * i]), float(attrib.vertices[3 * i + 1]),
                             float(attrib.vertices[3 * i + 2])};
    for (const auto& [index, mask] : scan.nonFinite)
        if (index < vertexCount)
            for (int c = 0; c < 3; ++c)
                if (mask & (1u << c))
                    mesh.positions[index][c] = std::numeric_limits<float>::quiet_NaN();

    size_t face = 0;
    uint64_t tangled = 0;
    // One triangulation allowance for the whole file, proportional to its polygons' corners.
    uint64_t work = kTriangulationWorkBase;
    for (const uint32_t size : scan.faceSizes)
        work += size > 3 ? kTriangulationWorkPerCorner * size : 0;
    std::vector<Vec3f> corners;
    std::vector<std::array<uint32_t, 3>> local;
    for (const tinyobj::shape_t& shape : shapes)
    {
        const std::vector<tinyobj::index_t>& indices = shape.mesh.indices;
        size_t offset = 0;
        for (const unsigned char storedSize : shape.mesh.num_face_vertices)
        {
            if (face >= scan.faceSizes.size() || uint8_t(scan.faceSizes[face]) != storedSize)
                throwMismatch(path);
            const uint32_t size = scan.faceSizes[face];
            if (size > indices.size() - offset)
                throwMismatch(path);
            const tinyobj::index_t* corner = indices.data() + offset;
            for (uint32_t k = 0; k < size; ++k)
            {
                // tinyobjloader has already resolved relative (negative) references against the vertices above the
                // face, so a negative result points before the first vertex and one past the end can only come
                // from a positive reference.
                const int index = corner[k].vertex_index;
                if (index < 0)
                    throwInput(path, "line " + std::to_string(scan.faceLines[face]) +
                                         ": a relative vertex reference points before the first vertex");
                if (size_t(index) >= vertexCount)
                    throwInput(path, "line " + std::to_string(scan.faceLines[face]) + ": face refers to vertex " +
                                         std::to_string(int64_t(index) + 1) + ", but the file defines only " +
                                         std::to_string(vertexCount) + " vertices");
            }
            if (size == 3)
                mesh.triangles.push_back({uint32_t(corner[0].vertex_index), uint32_t(corner[1].vertex_index),
                                          uint32_t(corner[2].vertex_index)});
            else
            {
                corners.resize(size);
                for (uint32_t k = 0; k < size; ++k)
                    corners[k] = mesh.positions[size_t(corner[k].vertex_index)];
                local.clear();
                const Triangulation result = triangulatePolygon(corners.data(), size, local, &work);
                if (result == Triangulation::TooComplex)
                    throwInput(path, "line " + std::to_string(scan.faceLines[face]) + ": a face of " +
                                         std::to_string(size) + " corners is too convoluted to triangulate within " +
                                         "the work limit (" + std::to_string(kTriangulationWorkPerCorner) +
                                         " steps a corner of the file's polygons); split it into simpler faces");
                tangled += result == Triangulation::Tangled;
                for (const auto& t : local)
                    mesh.triangles.push_back({uint32_t(corner[t[0]].vertex_index), uint32_t(corner[t[1]].vertex_index),
                                              uint32_t(corner[t[2]].vertex_index)});
            }
            offset += size;
            ++face;
        }
        if (offset != indices.size())
            throwMismatch(path);
    }
    if (face != scan.faceSizes.size())
        throwMismatch(path);

    if (tangled != 0)
        warnings.add(std::to_string(tangled) + (tangled == 1 ? " polygon is" : " polygons are") +
                     " self-intersecting or folded; fanned, so the triangles may overlap");
    noteSkipped(mesh, warnings, scan.points, scan.segments);
    return mesh;
}

} // namespace vox::io::detail
