// Wavefront OBJ. io/obj_parser.cpp parses (one pass over the bytes, issue 12); this file validates every index,
// triangulates and reads the materials. tinyobjloader (Debian's 2.0rc10) defined what the parser reads: its path, the
// rewrites below and then tinyobjloader's LoadObj, stays as LoadOptions::tinyobjloader, the tests' oracle, and takes
// the rare text the parser leaves to it (NUL bytes, see loadObj). tinyobjloader's LoadMtl still reads the materials.
//
// tinyobjloader's own triangulation is not used: in rc10 it drops quads with a bad index (only a warning says so),
// passes bad triangle indices through unchecked, and its ear clipping for 5+ corners tests convexity against the
// origin rather than the polygon, so concave faces can come out wrong. With triangulate=false every face arrives
// with its raw indices, which are checked here, and polygons are ear-clipped below.
//
// Surface attributes (LoadOptions::attributes, issue 9; core/attributes.h has the colour rules):
// - Materials are those of the "mtllib" libraries, numbered in the order tinyobjloader reads them: the order of their
//   "newmtl" lines, library after library. That is what "material index" means for OBJ (the "usemtl order"):
//   a face's material is the index of the material its "usemtl" names; faces before any "usemtl", or naming a
//   material no library defines, get -1.
// - baseColor: Kd (linear, as Blender's and three.js's importers read it) and d as alpha (or 1 - Tr; d wins). A
//   material without a Kd line is white, not tinyobjloader's black (or 0.6 grey with a map_Kd): the MTL format has no
//   default, and white keeps a map_Kd texture as it is.
// - map_Kd: the texture, relative to the folder of the library that names it ('\' read as '/'), read through the same
//   confinement and byte budget as the library; wrap Repeat, or ClampToEdge with "-clamp on"; its "-o" and "-s" (u, v)
//   become TextureRef::transform. A texture that is missing or refused is an InputError; one that cannot be decoded
//   an UnsupportedError, or a warning with LoadOptions::ignoreBadTextures.
// - "vt" becomes cornerUv with v flipped to glTF's convention (v' = 1 - v); a corner without one, or with an invalid
//   reference, gets (0, 0) (one warning counts them). No "vt" in the file, or no material with a map_Kd: cornerUv
//   stays empty.
// - The "v x y z r g b" extension becomes cornerColor when every vertex has a colour (tinyobjloader keeps them only
//   then). MeshLab, Blender and CloudCompare write these as display colours in [0, 1], that is sRGB-encoded, so they
//   are decoded with the sRGB transfer function (IEC 61966-2-1) to the linear values the averaging needs; alpha 1.
//   Files whose colours go past 1 (some tools write 0..255) are read as 0..255, with a warning.
#include "core/attributes.h"
#include "core/error.h"
#include "core/printable.h"
#include "io/input_file.h"
#include "io/loaders_internal.h"
#include "io/obj_parser.h"

#include <tiny_obj_loader.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <istream>
#include <limits>
#include <map>
#include <set>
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

// Whether each material of an MTL text has its own Kd line, in the order tinyobjloader's LoadMtl adds them (a
// material when a "newmtl" follows a named one, and the last one at the end). tinyobjloader 2.0rc10 cannot tell:
// its "has_kd" flag is never reset between materials, so a map_Kd material after one with a Kd line keeps its Kd of
// 0 (black), and one before gets 0.6 grey.
std::vector<bool> materialsWithKd(std::string_view text)
{
    std::vector<bool> out;
    bool named = false;
    bool hasKd = false;
    size_t pos = 0;
    while (pos < text.size())
    {
        size_t end = text.find_first_of("\r\n", pos);
        if (end == std::string_view::npos)
            end = text.size();
        std::string_view line = text.substr(pos, end - pos);
        pos = end + (text.compare(end, 2, "\r\n") == 0 ? 2 : 1);
        line = line.substr(0, line.find('\0'));
        while (!line.empty() && (line.back() == ' ' || line.back() == '\t'))
            line.remove_suffix(1);
        const size_t first = line.find_first_not_of(" \t");
        if (first == std::string_view::npos)
            continue;
        line.remove_prefix(first);
        const auto keyword = [&](std::string_view word)
        {
            return line.size() > word.size() && line.substr(0, word.size()) == word &&
                   (line[word.size()] == ' ' || line[word.size()] == '\t');
        };
        if (keyword("newmtl"))
        {
            if (named)
                out.push_back(hasKd);
            named = true; // the name is the rest of the line, never empty after the trim above
            hasKd = false;
        }
        else if (keyword("Kd"))
            hasKd = true;
    }
    out.push_back(hasKd);
    return out;
}

// Reads "mtllib" files through LoadContext::readReference: only inside the OBJ's folder (or an allowed one), only
// regular files, within the input's byte budget. tinyobjloader's MaterialFileReader would open any path the file
// names ("/etc/hostname", "../secret.mtl", "/dev/zero" until 2 GB, a FIFO forever), splits its search path at ':'
// and falls back to the working directory. Materials do not matter for voxelization; without attributes they are
// read only so that "usemtl" lines do not each warn about an unknown material. Either way a library that may not be
// read is ignored with a warning rather than failing the load (its faces get no material).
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
                         (mContext.options.attributes ? " (its materials are missing: their faces get none)\n"
                                                      : " (materials are not needed for voxelization)\n");
            return false;
        }
        MemoryStreamBuf buffer(reinterpret_cast<char*>(bytes.data()), bytes.size());
        std::istream in(&buffer);
        const size_t before = materials->size();
        tinyobj::LoadMtl(materialMap, materials, &in, warn, err);
        if (mContext.options.attributes)
        {
            std::vector<bool> kd =
                materialsWithKd(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
            // Should the scan ever disagree with tinyobjloader, its Kd values are kept as they are.
            if (kd.size() != materials->size() - before)
                kd.assign(materials->size() - before, true);
            mHasKd.insert(mHasKd.end(), kd.begin(), kd.end());
            mLibrary.resize(materials->size(), name);
        }
        return true;
    }

    // With attributes, for each material tinyobjloader read: the library that defines it, as the OBJ names it.
    const std::vector<std::string>& libraries() const { return mLibrary; }
    // With attributes, for each material: whether it has a Kd line of its own.
    const std::vector<bool>& hasKd() const { return mHasKd; }

private:
    const std::string& mPath;
    LoadContext& mContext;
    std::vector<std::string> mLibrary;
    std::vector<bool> mHasKd;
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

// io/obj_parser.h's objUsableIndex.
bool usableIndex(std::string_view token)
{
    return objUsableIndex(token.data(), token.data() + token.size());
}

// In an f, l or p line (the element text from `begin` to `end`), keeps only the vertex index of each reference (with
// `keepTexcoords`, in f lines, also a usable texture-coordinate index: "3/4/5" becomes "3/4"; an unusable one, such
// as "3/0/5" or "3/x", is dropped) and makes a face of two corners a line and one
// of one corner a point; a vw line becomes a comment. Returns the new end; the text only shrinks.
size_t normalizeElement(std::string& text, size_t begin, size_t end, bool keepTexcoords)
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
        else if (keepTexcoords && text[keyword] == 'f' && pos < end && text[pos] == '/')
        {
            size_t last = pos + 1;
            while (last < end && !separator(last) && text[last] != '/')
                ++last;
            const std::string_view token(text.data() + pos + 1, last - pos - 1);
            if (usableIndex(token))
                for (size_t k = pos; k < last; ++k) // '/' and the index; out <= pos, so nothing unread is overwritten
                    text[out++] = text[k];
        }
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
// With `keepTexcoords` (attributes), f lines keep their usable texture-coordinate indices. Without `elements` only
// the continuations are joined (what io/obj_parser.cpp needs; it reads the elements as rewritten).
// Lines end as tinyobjloader ends them: "\n", "\r\n" or a lone "\r".
void normalizeObjText(std::string& text, bool keepTexcoords, bool elements)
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
            if (elements)
                w = normalizeElement(text, lineStart, w, keepTexcoords);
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

// io/obj_parser.h's objNonFiniteToken.
bool nonFiniteToken(std::string_view t)
{
    return objNonFiniteToken(t.data(), t.data() + t.size());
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

// The linear RGBA colour of every vertex, from the "v x y z r g b" extension (see the file comment); empty when not
// every vertex has one.
std::vector<std::array<float, 4>> vertexColors(const ObjData& data, size_t vertexCount, Warnings& warnings)
{
    std::vector<std::array<float, 4>> out;
    if (data.colors.empty() || data.colors.size() != 3 * vertexCount)
        return out;
    double largest = 0;
    for (const float c : data.colors)
        largest = std::max(largest, double(c));
    const double scale = largest > 1.0 ? 1.0 / 255.0 : 1.0;
    if (largest > 1.0)
        warnings.add("vertex colours go up to " + std::to_string(largest) +
                     ", past 1: read as 0..255 values rather than 0..1");
    out.resize(data.colors.size() / 3);
    for (size_t i = 0; i < out.size(); ++i)
        for (size_t c = 0; c < 3; ++c)
            out[i][c] = srgbToLinear(float(std::clamp(double(data.colors[3 * i + c]) * scale, 0.0, 1.0)));
    for (auto& color : out)
        color[3] = 1;
    return out;
}

// The parsed faces into the mesh: every index checked against the file, polygons triangulated, and with
// attributes each triangle's material and its corners' UVs and colours.
class ObjFaces
{
public:
    ObjFaces(const std::string& path, const ObjData& data, const std::vector<tinyobj::material_t>& materials,
             bool attributes, Warnings& warnings, Mesh& mesh)
        : mPath(path), mData(data), mMaterials(materials), mMesh(mesh)
    {
        mMesh.triangles.reserve(size_t(mData.triangles));
        adviseHugePages(mMesh.triangles.data(), mMesh.triangles.capacity() * sizeof(mMesh.triangles[0]));
        // One triangulation allowance for the whole file, proportional to its polygons' corners.
        for (const uint32_t size : mData.faceSizes)
            mWork += size > 3 ? kTriangulationWorkPerCorner * size : 0;
        if (!attributes)
            return;
        mColors = vertexColors(data, mesh.positions.size(), warnings);
        // UVs only matter to a material with a texture (glTF reads them only for one, too).
        mUvs = !data.texcoords.empty() &&
               std::any_of(materials.begin(), materials.end(),
                           [](const tinyobj::material_t& m) { return !m.diffuse_texname.empty(); });
        mTriangleMaterials = !materials.empty();
        if (mUvs)
            mMesh.cornerUv.reserve(3 * size_t(mData.triangles));
        if (!mColors.empty())
            mMesh.cornerColor.reserve(3 * size_t(mData.triangles));
        if (mTriangleMaterials)
            mMesh.triangleMaterial.reserve(size_t(mData.triangles));
    }

    // Every face, in file order.
    void addFaces();
    // Warns about polygons that were fanned and textured corners without a usable texture coordinate.
    void finish(Warnings& warnings) const;

private:
    void checkCorners(size_t face, const int32_t* vertex, uint32_t size) const;
    // Local corner numbers `k` of the face whose corners start at `first`.
    void addTriangle(size_t first, const std::array<uint32_t, 3>& k, int material);

    const std::string& mPath;
    const ObjData& mData;
    const std::vector<tinyobj::material_t>& mMaterials;
    Mesh& mMesh;
    std::vector<std::array<float, 4>> mColors; // per vertex, linear; empty: no cornerColor
    bool mUvs = false;                         // fill cornerUv
    bool mTriangleMaterials = false;           // fill triangleMaterial
    uint64_t mTangled = 0;
    uint64_t mCornersWithoutUv = 0; // of faces whose material has a map_Kd
    uint64_t mWork = kTriangulationWorkBase;
    std::vector<Vec3f> mCorners;
    std::vector<std::array<uint32_t, 3>> mLocal;
};

void ObjFaces::checkCorners(size_t face, const int32_t* vertex, uint32_t size) const
{
    const size_t vertexCount = mMesh.positions.size();
    for (uint32_t k = 0; k < size; ++k)
    {
        // Relative (negative) references are already resolved against the vertices above the face, so a negative
        // result points before the first vertex and one past the end can only come from a positive reference.
        const int index = vertex[k];
        if (index < 0)
            throwInput(mPath, "line " + std::to_string(mData.faceLines[face]) +
                                  ": a relative vertex reference points before the first vertex");
        if (size_t(index) >= vertexCount)
            throwInput(mPath, "line " + std::to_string(mData.faceLines[face]) + ": face refers to vertex " +
                                  std::to_string(int64_t(index) + 1) + ", but the file defines only " +
                                  std::to_string(vertexCount) + " vertices");
    }
}

void ObjFaces::addTriangle(size_t first, const std::array<uint32_t, 3>& k, int material)
{
    const int32_t* vertex = mData.cornerVertex.data() + first;
    mMesh.triangles.push_back({uint32_t(vertex[k[0]]), uint32_t(vertex[k[1]]), uint32_t(vertex[k[2]])});
    const bool known = material >= 0 && size_t(material) < mMaterials.size();
    if (mTriangleMaterials)
        mMesh.triangleMaterial.push_back(known ? int32_t(material) : -1);
    const bool textured = known && !mMaterials[size_t(material)].diffuse_texname.empty();
    const std::vector<float>& texcoords = mData.texcoords;
    for (const uint32_t j : k)
    {
        if (mUvs)
        {
            const int t = first + j < mData.cornerTexcoord.size() ? mData.cornerTexcoord[first + j] : -1;
            if (t >= 0 && size_t(t) < texcoords.size() / 2)
                mMesh.cornerUv.push_back(
                    {float(texcoords[2 * size_t(t)]), float(1.0 - double(texcoords[2 * size_t(t) + 1]))});
            else
            {
                mMesh.cornerUv.push_back({0, 0});
                mCornersWithoutUv += textured;
            }
        }
        if (!mColors.empty())
            mMesh.cornerColor.push_back(mColors[size_t(vertex[j])]);
    }
}

void ObjFaces::addFaces()
{
    size_t first = 0;
    for (size_t f = 0; f < mData.faceSizes.size(); ++f)
    {
        const uint32_t size = mData.faceSizes[f];
        const int32_t* vertex = mData.cornerVertex.data() + first;
        checkCorners(f, vertex, size);
        const int material = f < mData.faceMaterial.size() ? mData.faceMaterial[f] : -1;
        if (size == 3)
            addTriangle(first, {0, 1, 2}, material);
        else
        {
            mCorners.resize(size);
            for (uint32_t k = 0; k < size; ++k)
                mCorners[k] = mMesh.positions[size_t(vertex[k])];
            mLocal.clear();
            const Triangulation result = triangulatePolygon(mCorners.data(), size, mLocal, &mWork);
            if (result == Triangulation::TooComplex)
                throwTooComplex(mPath, "line " + std::to_string(mData.faceLines[f]), size);
            mTangled += result == Triangulation::Tangled;
            for (const auto& t : mLocal)
                addTriangle(first, t, material);
        }
        first += size;
    }
}

void ObjFaces::finish(Warnings& warnings) const
{
    noteTangled(warnings, mTangled);
    if (mCornersWithoutUv != 0)
        warnings.add(std::to_string(mCornersWithoutUv) +
                     " corners of textured faces have no usable texture coordinate (none given, zero, not a number "
                     "or out of range); they get (0, 0)");
}

// tinyobjloader's shapes, flattened into what the parser gives: their faces must be the file's 'f' lines, in order.
void addTinyobjShape(const std::string& path, const ObjScan& scan, const tinyobj::shape_t& shape, bool texcoords,
                     ObjData& data)
{
    const std::vector<tinyobj::index_t>& indices = shape.mesh.indices;
    size_t offset = 0;
    for (size_t f = 0; f < shape.mesh.num_face_vertices.size(); ++f)
    {
        const size_t face = data.faceSizes.size();
        if (face >= scan.faceSizes.size() || uint8_t(scan.faceSizes[face]) != shape.mesh.num_face_vertices[f])
            throwMismatch(path);
        const uint32_t size = scan.faceSizes[face];
        if (size > indices.size() - offset)
            throwMismatch(path);
        data.faceSizes.push_back(size);
        data.faceLines.push_back(scan.faceLines[face]);
        data.faceMaterial.push_back(f < shape.mesh.material_ids.size() ? shape.mesh.material_ids[f] : -1);
        for (uint32_t k = 0; k < size; ++k)
        {
            data.cornerVertex.push_back(indices[offset + k].vertex_index);
            if (texcoords)
                data.cornerTexcoord.push_back(indices[offset + k].texcoord_index);
        }
        offset += size;
    }
    if (offset != indices.size())
        throwMismatch(path);
}

// The TextureRef of a map_Kd line: "-clamp on" clamps, and "-o" and "-s" (u, v), which offset and scale OBJ's texture
// coordinates (u' = s u + o, as Blender's importer applies them) in a space whose v goes up, become an affine map in
// glTF's (v' = 1 - v): v -> s v + (1 - s - o).
TextureRef mapKdReference(const tinyobj::texture_option_t& option)
{
    TextureRef ref;
    ref.wrapS = ref.wrapT = option.clamp ? Wrap::ClampToEdge : Wrap::Repeat;
    const auto su = float(option.scale[0]);
    const auto sv = float(option.scale[1]);
    ref.transform = {su, 0, float(option.origin_offset[0]), 0, sv, 1 - sv - float(option.origin_offset[1])};
    return ref;
}

// The texture a map_Kd line names, read and decoded once however many materials name it: its index in
// mesh.textures, or -1 when it cannot be decoded and LoadOptions::ignoreBadTextures lets it go.
int32_t mapKdTexture(const std::string& path, const std::string& library, const tinyobj::material_t& material,
                     LoadContext& context, Warnings& warnings, std::map<std::string, int32_t>& loaded, Mesh& mesh)
{
    std::string name = material.diffuse_texname;
    std::replace(name.begin(), name.end(), '\\', '/'); // Windows exporters' paths
    // Relative to the library's folder, which is given relative to the OBJ's: the name readReference resolves.
    name = (std::filesystem::path(library).parent_path() / name).string();
    if (const auto it = loaded.find(name); it != loaded.end())
        return it->second;
    std::vector<unsigned char> bytes;
    std::string problem;
    const LoadContext::Read read = context.readReference(path, name, bytes, problem);
    const std::string what = "texture '" + name + "' (map_Kd of material '" + material.name + "')";
    if (read == LoadContext::Read::OverBudget)
        throw UnsupportedError(printable(path) + ": " + printable(what + " is refused: " + problem));
    if (read != LoadContext::Read::Ok)
        throwInput(path, what + " cannot be read: " + problem);
    Texture texture;
    int32_t index = -1;
    if (decodeTexture(path, name, bytes.data(), bytes.size(), context, texture, problem))
    {
        index = int32_t(mesh.textures.size());
        mesh.textures.push_back(std::move(texture));
    }
    else
        badTexture(path, name, problem, context.options, warnings);
    loaded.emplace(name, index);
    return index;
}

// Mesh::materials and Mesh::textures from tinyobjloader's materials (see the file comment).
void readObjMaterials(const std::string& path, const std::vector<tinyobj::material_t>& materials,
                      const FolderMaterialReader& reader, LoadContext& context, Warnings& warnings, Mesh& mesh)
{
    std::map<std::string, int32_t> loaded;
    mesh.materials.reserve(materials.size());
    for (size_t i = 0; i < materials.size(); ++i)
    {
        const tinyobj::material_t& m = materials[i];
        Material out;
        out.name = m.name;
        if (i >= reader.hasKd().size() || reader.hasKd()[i])
            out.baseColor = {float(m.diffuse[0]), float(m.diffuse[1]), float(m.diffuse[2]), 1};
        out.baseColor[3] = float(m.dissolve);
        if (!m.diffuse_texname.empty())
        {
            out.baseColorTexture = mapKdReference(m.diffuse_texopt);
            const std::string library = i < reader.libraries().size() ? reader.libraries()[i] : std::string();
            out.baseColorTexture.texture = mapKdTexture(path, library, m, context, warnings, loaded, mesh);
        }
        mesh.materials.push_back(std::move(out));
    }
}

// tinyobjloader's SplitString: an "mtllib" line's names, split at ' ' with '\' escaping the next character; the
// last (possibly empty) name is always kept.
std::vector<std::string> splitNames(const std::string& text)
{
    std::vector<std::string> out;
    std::string name;
    bool escaping = false;
    for (const char c : text)
    {
        if (escaping)
            escaping = false;
        else if (c == '\\')
        {
            escaping = true;
            continue;
        }
        else if (c == ' ')
        {
            if (!name.empty())
                out.push_back(name);
            name.clear();
            continue;
        }
        name += c;
    }
    out.push_back(name);
    return out;
}

// What tinyobjloader's LoadObj does with "mtllib", "usemtl" and empty "g" lines, replayed over the parser's events
// in file order: the same libraries read (the first of a line's names that can be), the same material of each
// face, the same warnings in `warn`.
void replayMaterials(ObjData& data, FolderMaterialReader& reader, std::vector<tinyobj::material_t>& materials,
                     std::string& warn)
{
    std::set<std::string> libraries;
    std::map<std::string, int> materialMap;
    int material = -1;
    data.faceMaterial.reserve(data.faceSizes.size());
    for (const ObjEvent& event : data.events)
    {
        if (event.kind == ObjEvent::Kind::EmptyGroup)
            warn += "Empty group name. line: " + std::to_string(event.line) + "\n";
        else if (event.kind == ObjEvent::Kind::Usemtl)
        {
            const auto it = materialMap.find(event.text);
            if (it == materialMap.end())
                warn += "material [ '" + event.text + "' ] not found in .mtl\n";
            data.faceMaterial.resize(event.faces, material);
            material = it == materialMap.end() ? -1 : it->second;
        }
        else
        {
            bool found = false;
            for (const std::string& name : splitNames(event.text))
            {
                if (libraries.count(name) > 0)
                {
                    found = true;
                    continue;
                }
                std::string warnMtl;
                std::string errMtl; // LoadMtl writes none
                if (reader(name, &materials, &materialMap, &warnMtl, &errMtl))
                {
                    warn += warnMtl;
                    found = true;
                    libraries.insert(name);
                    break;
                }
                warn += warnMtl;
            }
            if (!found)
                warn += "Failed to load material file(s). Use default material.\n";
        }
    }
    data.faceMaterial.resize(data.faceSizes.size(), material);
    // tinyobjloader also warns about vertex (and normal) indices out of bounds, but such a face is an error below
    // and the rewrite leaves no normal index.
    if (data.greatestTexcoord >= 0 && uint64_t(data.greatestTexcoord) >= data.texcoords.size() / 2)
        warn += "Vertex texcoord indices out of bounds (line " + std::to_string(data.lines) + ".)\n\n";
}

// The mesh from the parsed elements and materials: indices checked, polygons triangulated, attributes filled.
Mesh buildObjMesh(const std::string& path, ObjData& data, const std::vector<tinyobj::material_t>& materials,
                  const FolderMaterialReader& reader, LoadContext& context, Warnings& warnings,
                  uint64_t points, uint64_t segments)
{
    if (data.vertices.size() > std::numeric_limits<uint32_t>::max())
        throwInput(path, "more than 4294967295 vertices");
    Mesh mesh;
    mesh.positions = std::move(data.vertices);
    ObjFaces faces(path, data, materials, context.options.attributes, warnings, mesh);
    faces.addFaces();
    faces.finish(warnings);
    // Textures last: every geometry error is found before any image is read.
    if (context.options.attributes)
        readObjMaterials(path, materials, reader, context, warnings, mesh);
    noteSkipped(mesh, warnings, points, segments);
    return mesh;
}

// The tinyobjloader path (LoadOptions::tinyobjloader, and text the parser leaves to it): the rewrites above, the
// scan, then tinyobjloader's LoadObj.
Mesh loadThroughTinyobj(const std::string& path, std::string& text, LoadContext& context, Warnings& warnings)
{
    const bool attributes = context.options.attributes;
    normalizeObjText(text, attributes, /*elements=*/true);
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

    ObjData data;
    data.vertices.resize(attrib.vertices.size() / 3);
    for (size_t i = 0; i < data.vertices.size(); ++i)
        data.vertices[i] = {attrib.vertices[3 * i], attrib.vertices[3 * i + 1], attrib.vertices[3 * i + 2]};
    data.colors = std::move(attrib.colors);
    data.texcoords = std::move(attrib.texcoords);
    for (const auto& [index, mask] : scan.nonFinite)
        for (size_t c = 0; c < 3; ++c)
            if ((mask & (1u << c)) && index < data.vertices.size())
                data.vertices[index][c] = std::numeric_limits<float>::quiet_NaN();
    data.triangles = scan.triangles;
    for (const tinyobj::shape_t& shape : shapes)
        addTinyobjShape(path, scan, shape, attributes, data);
    if (data.faceSizes.size() != scan.faceSizes.size())
        throwMismatch(path);
    return buildObjMesh(path, data, materials, materialReader, context, warnings, scan.points, scan.segments);
}

} // namespace

Mesh loadObj(const std::string& path, std::string text, LoadContext& context)
{
    Warnings warnings(path);
    const LoadOptions& options = context.options;
    normalizeEncoding(text);
    // A NUL byte ends a line's content for tinyobjloader but not for the rewrite that runs before it, which gives
    // that path errors of its own; the parser leaves such text (never seen outside fuzzing) to it.
    if (options.tinyobjloader || std::memchr(text.data(), '\0', text.size()))
        return loadThroughTinyobj(path, text, context, warnings);
    const std::string original = text.find('\\') == std::string::npos ? std::string() : text;
    if (!original.empty())
        normalizeObjText(text, options.attributes, /*elements=*/false); // line continuations only
    const uint64_t maxVertices = options.maxTriangles > UINT64_MAX / 3 ? UINT64_MAX : options.maxTriangles * 3;
    ObjData data = parseObj(text, options.attributes, options.maxTriangles, maxVertices);
    if (data.unusual)
    {
        if (!original.empty())
            text = original;
        return loadThroughTinyobj(path, text, context, warnings);
    }
    // In tinyobjloader's order: the declared size, short vertices, then its parse error.
    checkDeclaredSize(path, options, data.triangles, data.vertexCount, "");
    if (data.shortVertexLine)
        throwInput(path, "line " + std::to_string(data.shortVertexLine) + ": vertex has fewer than 3 coordinates");
    if (data.zeroIndexLine)
        throwInput(path, std::string("Failed parse `") + data.zeroIndexKeyword + "' line(e.g. zero value for " +
                             (data.zeroIndexKeyword == 'f' ? "face" : "vertex") +
                             " index. line " + std::to_string(data.zeroIndexLine) + ".)\n");

    std::vector<tinyobj::material_t> materials;
    std::string warn;
    FolderMaterialReader materialReader(path, context);
    replayMaterials(data, materialReader, materials, warn);
    warnings.addLines(warn);
    return buildObjMesh(path, data, materials, materialReader, context, warnings, data.points, data.segments);
}

} // namespace vox::io::detail
