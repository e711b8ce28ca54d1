// OFF, Geomview's Object File Format (the format of Princeton's ModelNet and of the Princeton Shape Benchmark):
//
//     [ST][C][N]OFF          header keyword (optional); ST: texture coordinates, C: colours, N: normals per vertex
//     NVERTICES NFACES [NEDGES]
//     x y z [nx ny nz] [r g b [a]] [s t]      one line a vertex
//     n i0 i1 ... i(n-1) [colour]              one line a face, 0-based indices
//
// '#' starts a comment to the end of the line; blank lines are skipped. Vertex and face records are read one a line,
// as ModelNet, Geomview and trimesh write them. ModelNet's files often glue the counts to the keyword ("OFF490 518 0"):
// that is read as the keyword and the counts. With LoadOptions::attributes, COFF's vertex colours become cornerColor
// (3 or 4 values; a file whose values go past 1 is read as 0..255, like OBJ's), sRGB-decoded; face colours, normals
// and texture coordinates are dropped. The 4D and n-dimensional variants (4OFF, nOFF) and "OFF BINARY" are refused.
#include "core/error.h"
#include "core/printable.h"
#include "io/loaders_internal.h"

#include <cmath>
#include <limits>

namespace vox::io::detail
{

namespace
{

// The alpha of a vertex whose colour has three values, until the scale is known.
constexpr float kNoAlpha = -1.0f;

struct OffHeader
{
    bool colors = false;
    bool normals = false;
    bool texcoords = false;
};

// A header keyword: [ST][C][N]OFF, perhaps with counts glued on ("OFF490"); `rest` gets what follows "OFF".
bool keyword(std::string_view token, OffHeader& header, std::string_view& rest)
{
    const size_t off = token.find("OFF");
    if (off == std::string_view::npos)
        return false;
    std::string_view prefix = token.substr(0, off);
    if (prefix.compare(0, 2, "ST") == 0)
    {
        header.texcoords = true;
        prefix.remove_prefix(2);
    }
    if (!prefix.empty() && prefix[0] == 'C')
    {
        header.colors = true;
        prefix.remove_prefix(1);
    }
    if (!prefix.empty() && prefix[0] == 'N')
    {
        header.normals = true;
        prefix.remove_prefix(1);
    }
    rest = token.substr(off + 3);
    return prefix.empty() || prefix == "4" || prefix == "n" || prefix == "4n";
}

class OffReader
{
public:
    OffReader(const std::string& path, std::string_view text, LoadContext& context, Warnings& warnings)
        : mPath(path), mCursor(text), mContext(context), mWarnings(warnings)
    {
    }

    Mesh read();

private:
    [[noreturn]] void fail(const std::string& problem) const
    {
        throwInput(mPath, "line " + std::to_string(mLine) + ": " + problem);
    }

    // The next line that holds anything but blanks and a comment, split into words; empty at the end of the file.
    std::vector<std::string_view> record()
    {
        std::vector<std::string_view> out;
        while (!mCursor.atEnd())
        {
            mLine = mCursor.lineNumber();
            std::string_view line = mCursor.line();
            line = line.substr(0, line.find('#'));
            TextCursor words(line);
            for (std::string_view t = words.token(); !t.empty(); t = words.token())
                out.push_back(t);
            if (!out.empty())
                return out;
        }
        mLine = mCursor.lineNumber();
        return out;
    }

    // Reads the keyword line (when there is one) and returns the words of the counts.
    std::vector<std::string_view> header();

    void readVertices(uint64_t count, Mesh& mesh, std::vector<float>& rgba);

    void readFaces(uint64_t count, FaceList& list);

    double number(std::string_view token, const char* what) const
    {
        double v;
        if (!parseNumber(token, v))
            fail(std::string("expected ") + what + ", found " + quoteToken(token));
        return v;
    }

    // COFF values past 1 are 0..255 (the spec says floats in [0, 1]; many writers use integers). A vertex without an
    // alpha value is opaque.
    std::vector<std::array<float, 4>> colors(std::vector<float>& rgba)
    {
        float largest = 0;
        for (const float v : rgba)
            largest = std::max(largest, v);
        for (size_t i = 3; i < rgba.size(); i += 4)
            if (rgba[i] == kNoAlpha)
                rgba[i] = largest > 1 ? 255.0f : 1.0f;
        if (largest > 1)
            mWarnings.add("vertex colours go up to " + std::to_string(largest) +
                          ", past 1: read as 0..255 values rather than 0..1");
        return displayColors(rgba, largest > 1 ? 1.0 / 255.0 : 1.0);
    }

    const std::string& mPath;
    TextCursor mCursor;
    LoadContext& mContext;
    Warnings& mWarnings;
    OffHeader mHeader;
    uint64_t mLine = 1;
};

Mesh OffReader::read()
{
    std::vector<std::string_view> counts = header();
    uint64_t vertices = 0;
    uint64_t faces = 0;
    if (counts.size() < 2 || counts.size() > 3 || !parseCount(counts[0], UINT64_MAX, vertices) ||
        !parseCount(counts[1], UINT64_MAX, faces))
        fail("expected the counts 'NVERTICES NFACES [NEDGES]'");
    checkDeclaredSize(mPath, mContext.options, faces, vertices, " (OFF header; a face is at least one triangle)");
    // "0 0 0\n" is the shortest vertex line and "0\n" the shortest face line; the last may lack its line break.
    const uint64_t left = mCursor.bytesLeft() + 1;
    if (vertices > left / 6 || faces > (left - 6 * vertices) / 2)
        throwInput(mPath, "truncated: the header declares " + std::to_string(vertices) + " vertices and " +
                              std::to_string(faces) + " faces, more than the " + std::to_string(mCursor.bytesLeft()) +
                              " bytes after it can hold");
    Mesh mesh;
    std::vector<float> rgba;
    readVertices(vertices, mesh, rgba);
    FaceList list;
    readFaces(faces, list);
    list.appendTo(mPath, mContext.options, rgba.empty() ? std::vector<std::array<float, 4>>() : colors(rgba), mWarnings,
                  mesh);
    return mesh;
}

std::vector<std::string_view> OffReader::header()
{
    std::vector<std::string_view> w = record();
    if (w.empty())
        fail("no OFF header: the file holds only comments and blank lines");
    if (w[0].compare(0, 3, "\xEF\xBB\xBF") == 0)
        w[0].remove_prefix(3);
    std::string_view rest;
    if (!keyword(w[0], mHeader, rest))
    {
        if (std::isalpha(static_cast<unsigned char>(w[0][0])))
            fail("expected the header keyword OFF (or COFF, NOFF, STOFF...), found " + quoteToken(w[0]));
        return w; // no keyword: the counts come first
    }
    if (w[0].find_first_of("4n") < w[0].find("OFF"))
        throw UnsupportedError(printable(mPath) + ": line " + std::to_string(mLine) + ": " + std::string(w[0]) +
                               " (4D or n-dimensional vertices) is not supported: only 3D OFF is");
    if (w.size() > 1 && w[1] == "BINARY")
        throw UnsupportedError(printable(mPath) + ": line " + std::to_string(mLine) +
                               ": binary OFF is not supported: only the text form is");
    w.erase(w.begin());
    if (!rest.empty())
        w.insert(w.begin(), rest); // ModelNet's "OFF490 518 0"
    return w.empty() ? record() : w;
}

void OffReader::readVertices(uint64_t count, Mesh& mesh, std::vector<float>& rgba)
{
    mesh.positions.resize(size_t(count));
    const bool colors = mHeader.colors && mContext.options.attributes;
    if (colors)
        rgba.resize(4 * size_t(count), kNoAlpha);
    const size_t colorAt = mHeader.normals ? 6 : 3;
    for (uint64_t i = 0; i < count; ++i)
    {
        const std::vector<std::string_view> w = record();
        if (w.size() < 3)
            fail(w.empty()
                     ? "the file ends after " + std::to_string(i) + " of its " + std::to_string(count) + " vertices"
                     : "vertex " + std::to_string(i) + " has fewer than 3 coordinates");
        for (int c = 0; c < 3; ++c)
            mesh.positions[i][c] = float(number(w[size_t(c)], "a vertex coordinate"));
        if (!colors)
            continue;
        const size_t values = w.size() - std::min(w.size(), colorAt + (mHeader.texcoords ? 2 : 0));
        if (values < 3)
            fail("vertex " + std::to_string(i) + " of a COFF file has no colour");
        for (size_t c = 0; c < std::min<size_t>(values, 4); ++c)
            rgba[4 * i + c] = float(number(w[colorAt + c], "a colour value"));
    }
}

void OffReader::readFaces(uint64_t count, FaceList& list)
{
    std::vector<uint32_t> indices;
    for (uint64_t f = 0; f < count; ++f)
    {
        const std::vector<std::string_view> w = record();
        uint64_t n = 0;
        if (w.empty())
            fail("the file ends after " + std::to_string(f) + " of its " + std::to_string(count) + " faces");
        if (!parseCount(w[0], std::numeric_limits<uint32_t>::max(), n))
            fail("face " + std::to_string(f) + ": expected its corner count, found " + quoteToken(w[0]));
        if (w.size() - 1 < n)
            fail("face " + std::to_string(f) + " has " + std::to_string(w.size() - 1) + " of its " + std::to_string(n) +
                 " vertex indices");
        indices.resize(size_t(n));
        for (size_t k = 0; k < n; ++k)
        {
            uint64_t index = 0;
            if (!parseCount(w[k + 1], std::numeric_limits<uint32_t>::max(), index))
                fail("face " + std::to_string(f) + ": expected a vertex index, found " + quoteToken(w[k + 1]));
            indices[k] = uint32_t(index);
        }
        list.add(indices.data(), uint32_t(n)); // what follows the indices is the face's colour, not read
    }
}

} // namespace

Mesh loadOff(const std::string& path, const std::string& bytes, LoadContext& context)
{
    Warnings warnings(path);
    return OffReader(path, bytes, context, warnings).read();
}

} // namespace vox::io::detail
