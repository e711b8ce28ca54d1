#pragma once
// Internal to io/: the per-format mesh loaders behind loadMesh() and the little they share.
// Not installed and not included outside io/ (and io_loader_test.cpp, which tests the helpers).
#include "core/mesh.h"
#include "io/mesh_loader.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <exception>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

namespace vox::io::detail
{

// One loadMesh() call: its options and the bytes read so far for this input (the mesh file, then the files it names).
struct LoadContext
{
    const LoadOptions& options;
    uint64_t bytesRead = 0;

    enum class Read
    {
        Ok,
        Refused,    // missing, outside the allowed folders, or not a regular file
        OverBudget, // would take this input over options.maxInputBytes
    };
    // Reads the file that the mesh `referrer` names as `name`, checked by resolveReference (io/input_file.h) and,
    // by its size before any byte is read, against options.maxInputBytes. Unless Ok, `problem` says why, as a
    // phrase for a message. Throws IoError when an accepted file cannot be read.
    Read readReference(const std::string& referrer, const std::string& name, std::vector<unsigned char>& bytes,
                       std::string& problem);
};

// Throws UnsupportedError("<path>: <what>, over the limit of <limit>; raise it with <option>").
[[noreturn]] void throwOverLimit(const std::string& path, const std::string& what, uint64_t limit,
                                 const std::string& option);

// Checks what a file declares, before the loader allocates for it, against options.maxTriangles (and 3x that for
// vertices); throws UnsupportedError naming the figure and --max-triangles. `how` says how they were counted.
void checkDeclaredSize(const std::string& path, const LoadOptions& options, uint64_t triangles, uint64_t vertices,
                       const std::string& how);

// Throws InputError("<path>: <message>"), the message flattened to one line and passed through vox::printable()
// (escaped and cut), as is the path: messages carry names, URIs and parser echoes from the file.
[[noreturn]] void throwInput(const std::string& path, std::string_view message);

// Joins the lines of a library's multi-line message with "; " and trims it, so that every error stays one line.
std::string oneLine(std::string_view text);

// A loader's warnings, logged with spdlog::warn as "<path>: <message>" when flushed or destroyed (also when the
// load fails: they may explain the error). Identical messages are logged once with a repeat count, in the order
// first seen, so 10000 faces that use a missing material give one line rather than 10000. Messages are escaped and
// cut (vox::printable) as they are added, and at most kMaxDistinct different ones are kept: a file that names
// 100000 different missing materials gives 64 lines and a count of the rest, in linear time.
class Warnings
{
public:
    explicit Warnings(std::string path) : mPath(std::move(path)) {}
    Warnings(const Warnings&) = delete;
    Warnings& operator=(const Warnings&) = delete;
    // Warnings of a file that then fails to load are dropped: the error is the one line that matters, and
    // warnings such as "indices out of bounds" only repeat it.
    ~Warnings()
    {
        if (std::uncaught_exceptions() == mUncaught)
            flush();
    }

    static constexpr size_t kMaxDistinct = 64;

    void add(std::string_view message);
    // Adds each non-empty line of a library's warning text as its own warning.
    void addLines(std::string_view text);
    // What flush() logs, one "<path>: <message>" string per line.
    std::vector<std::string> lines() const;
    void flush();

private:
    struct Entry
    {
        std::string message;
        uint64_t count = 0;
    };
    std::string mPath;
    std::vector<Entry> mEntries;
    std::unordered_map<std::string, size_t> mIndex; // message -> entry
    uint64_t mOthers = 0;                           // distinct messages past kMaxDistinct, counted only
    int mUncaught = std::uncaught_exceptions();
};

// Points and line segments are not voxelized: one warning for the file, and the count goes to
// Mesh::skippedPrimitives. A "primitive" here is one point or one line segment (a polyline of n vertices is n - 1
// segments, a glTF LINE_LOOP of n vertices is n), the same unit for OBJ and glTF.
void noteSkipped(Mesh& mesh, Warnings& warnings, uint64_t points, uint64_t segments);

enum class Triangulation
{
    Simple,     // ear clipping succeeded
    Tangled,    // self-intersecting or folded: no ear was left, and the rest was fanned (every corner kept, but the
                // triangles may overlap)
    TooComplex, // the work limit was reached (only for polygons built to defeat the algorithm); nothing appended
};

// The work (corner visits, grid cells scanned, corner tests) triangulatePolygon may spend: this much per corner, on
// top of a fixed allowance. Convex, concave and finely sampled outlines take 10-30 a corner; a spiral strip or a star
// of long spikes with tens of thousands of corners needs far more and stops at the limit, well under a second even at
// 262,144 corners.
constexpr uint64_t kTriangulationWorkPerCorner = 256;
constexpr uint64_t kTriangulationWorkBase = uint64_t(1) << 24;

// Triangulates one planar-ish polygon given by `count` 3D points (ear clipping in the plane of its Newell normal,
// so concave faces come out right and convex ones as the fan (0, i, i + 1)). Appends triangles of local corner
// numbers 0..count-1 to `out`, wound like the polygon; straight corners (collinear with their neighbours, repeated
// points) bound no area and get no triangle. Near-linear in `count` for convex and ordinary concave polygons
// (io/triangulate.cpp). It spends from `*workLeft` when given (a loader shares one allowance among all the faces of
// a file, so that many small pathological faces cannot add up either), else from its own allowance of
// kTriangulationWorkBase + kTriangulationWorkPerCorner * count.
Triangulation triangulatePolygon(const Vec3f* points, uint32_t count, std::vector<std::array<uint32_t, 3>>& out,
                                 uint64_t* workLeft = nullptr);

// The most texels a texture may have along a side: 16384 x 16384 RGBA is 1 GiB decoded, and more than GPUs sample.
constexpr uint32_t kMaxTextureSide = 16384;

// Decodes a PNG or JPEG image (told by its signature, whatever its name or mime type says) into 8-bit RGBA texels,
// sRGB-encoded as stored, rows top to bottom: `out` gets `source` (its name for messages), the size and the texels.
// False, with `problem` set to a phrase for a message, when the bytes are not PNG or JPEG (WebP, KTX2 and other
// formats are named), are corrupt, or the image is over kMaxTextureSide on a side. The decoded texels count against
// the input's byte budget (context.bytesRead): an image whose texels would take it over options.maxInputBytes throws
// UnsupportedError naming `path`, `source` and --max-input-bytes, before anything is decoded.
bool decodeTexture(const std::string& path, const std::string& source, const unsigned char* bytes, size_t size,
                   LoadContext& context, Texture& out, std::string& problem);

// A texture decodeTexture refused (or one only an extension's image format holds): throws UnsupportedError
// ("<path>: texture '<source>' cannot be used: <problem>. ... --ignore-bad-textures ..."), or, with
// options.ignoreBadTextures, adds a warning and returns; the caller then leaves the material without a texture.
void badTexture(const std::string& path, const std::string& source, const std::string& problem,
                const LoadOptions& options, Warnings& warnings);

// What a face-list format gives (PLY, OFF): faces as lists of 0-based vertex indices, kept until the whole file is read
// (a PLY may put its faces before its vertices), then checked and triangulated into a mesh by appendTo().
class FaceList
{
public:
    // One face of `count` corners; each index has been checked to fit uint32 by the caller.
    void add(const uint32_t* indices, uint32_t count);
    uint64_t faces() const { return mSizes.size(); }
    // What the faces split into: corners - 2 each for faces of three or more corners.
    uint64_t triangles() const { return mTriangles; }
    // Appends the faces to `mesh` (its positions already read): throws UnsupportedError when the triangles are over
    // options.maxTriangles, InputError for an index past the positions ("face F refers to vertex V, but the file
    // defines only N vertices") or a polygon too convoluted to triangulate. Polygons are ear-clipped with one work
    // allowance for the file, as OBJ's are; faces of one or two corners are skipped points and segments
    // (noteSkipped). With `vertexColors` non-empty (one linear RGBA a position), cornerColor gets each corner's.
    void appendTo(const std::string& path, const LoadOptions& options,
                  const std::vector<std::array<float, 4>>& vertexColors, Warnings& warnings, Mesh& mesh) const;

private:
    std::vector<uint32_t> mIndices;
    std::vector<uint32_t> mSizes;
    uint64_t mTriangles = 0;
};

// Warnings and errors of polygon triangulation, worded alike for every format: `tangled` polygons were fanned
// (triangulatePolygon's Tangled), and a face (`where`: "line 12", "face 7") of `corners` was TooComplex.
void noteTangled(Warnings& warnings, uint64_t tangled);
[[noreturn]] void throwTooComplex(const std::string& path, const std::string& where, uint32_t corners);

// The text readers' tokens (STL, PLY and OFF; OBJ's are tinyobjloader's). Numbers are read as std::from_chars reads
// them, whatever the locale, with an optional leading '+' as strtod allows; "nan" and "inf" (any case, signed) are
// numbers, which core::sanitize later skips with the triangles that use them. False unless the whole token is one.
bool parseNumber(std::string_view token, double& out);
// A decimal unsigned integer (optional '+'), no more than `max`.
bool parseCount(std::string_view token, uint64_t max, uint64_t& out);

// A cursor over text, whitespace-separated token by token, that counts lines for messages. A line ends at "\n",
// "\r\n" or a lone "\r".
class TextCursor
{
public:
    explicit TextCursor(std::string_view text, size_t offset = 0, uint64_t line = 1)
        : mText(text), mPos(offset), mLine(line)
    {
    }
    // The next token, skipping spaces, tabs and line breaks; empty at the end of the text.
    std::string_view token();
    // The rest of the current line (from the cursor, after leading blanks, without its line break), then moves to
    // the start of the next line. Empty, with atEnd(), at the end of the text.
    std::string_view line();
    bool atEnd() const { return mPos >= mText.size(); }
    // The line the cursor is on (1-based).
    uint64_t lineNumber() const { return mLine; }
    size_t offset() const { return mPos; }
    size_t bytesLeft() const { return mText.size() - std::min(mPos, mText.size()); }

private:
    void skipBlanks(bool lineBreaks);
    std::string_view mText;
    size_t mPos;
    uint64_t mLine;
};

// A token quoted for a message: 'abc', cut after 32 bytes ("'abc...'"), or "the end of the file" when empty.
std::string quoteToken(std::string_view token);

// Per-vertex display colours (OBJ "v x y z r g b", PLY red/green/blue, COFF) as the linear RGBA the attribute rule
// averages: MeshLab, Blender and CloudCompare write them sRGB-encoded, so RGB is decoded with the sRGB transfer
// function (IEC 61966-2-1); alpha is linear. `scale` maps a stored value to [0, 1] (1/255 for 8-bit values); the
// result is clamped to [0, 1]. `rgba` holds 4 values a vertex.
std::vector<std::array<float, 4>> displayColors(const std::vector<float>& rgba, double scale);

// Binary STL, ASCII STL (told apart by size and content; io/stl_loader.cpp), PLY meshes (io/ply_loader.cpp) and OFF
// (io/off_loader.cpp). `bytes` is the whole file.
Mesh loadStl(const std::string& path, const std::string& bytes, LoadContext& context);
Mesh loadPly(const std::string& path, const std::string& bytes, LoadContext& context);
Mesh loadOff(const std::string& path, const std::string& bytes, LoadContext& context);

// `text` is the whole file (may be modified: UTF-16 is converted to UTF-8). Material libraries are read through
// `context`; one that is missing or refused is ignored with a warning.
Mesh loadObj(const std::string& path, std::string text, LoadContext& context);

// `bytes` is the whole file: binary glTF when it starts with the "glTF" magic, else JSON. External buffers are
// read through `context`, relative to the file's folder.
Mesh loadGltf(const std::string& path, const std::string& bytes, LoadContext& context);

} // namespace vox::io::detail
