#pragma once
// Internal to io/: the one-pass Wavefront OBJ parser behind io/obj_loader.cpp (issue 12: loading must never dominate
// a bake). It reads the text as the loader's tinyobjloader path reads it (tinyobjloader 2.0rc10 after the loader's
// rewrites of f/l/p lines), element for element, float for float, and with the same first error; io/obj_loader.cpp
// says why those rewrites exist, tests/io_obj_parser_test.cpp compares the two on every OBJ at hand.
//
// Numbers: coordinates go through std::from_chars, which rounds exactly to the nearest float (libstdc++ 12 uses
// fast_float). tinyobjloader's tryParseDouble sums digits times powers of ten in double and then casts, which is a
// few double ulps off: where that lands on the other side of a float rounding boundary it gives the neighbouring
// float, and the parser deliberately keeps the exact one. Tokens outside the plain grammar (no digit at all, an
// exponent past +-300, a value outside float's range) are read by a port of tryParseDouble, so that odd spellings
// ("1e", "-.", "0e400", "1e99999999999") give exactly what tinyobjloader gives (0, -0, NaN, 0).
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace vox::io::detail
{

// A line of the file the loader acts on after the parse, in file order: material libraries are read and "usemtl"
// names looked up only then, so that the parser stays a pure function of the text.
struct ObjEvent
{
    enum class Kind
    {
        Mtllib,     // text: the rest of the line after "mtllib" and one blank
        Usemtl,     // text: the material name
        EmptyGroup, // a "g" line without a name (tinyobjloader warns)
    };
    Kind kind;
    std::string text;
    uint64_t line = 0;
    uint64_t faces = 0; // faces before this line
};

// What the parser gives: tinyobjloader's attrib_t and faces, flattened in file order.
struct ObjData
{
    std::vector<std::array<float, 3>> vertices; // per "v" line; a coordinate spelled nan or inf (any case) is NaN
    std::vector<float> colors;    // r, g, b per "v" line when every one has three colours, else empty
    std::vector<float> texcoords; // u, v per "vt" line (only with texcoords)
    // Faces of three or more corners, in file order: corner count, line, corners. Corner indices are zero-based and
    // already resolved as tinyobjloader resolves them (relative ones against the elements above), so they may be
    // negative or past the end: the loader checks them.
    std::vector<uint32_t> faceSizes;
    std::vector<uint64_t> faceLines;
    std::vector<int32_t> cornerVertex;
    std::vector<int32_t> cornerTexcoord; // only with texcoords; -1 where a corner has none (or an unusable one)
    std::vector<int32_t> faceMaterial;   // filled by the loader from the Usemtl events
    std::vector<ObjEvent> events;
    uint64_t vertexCount = 0; // "v" lines
    uint64_t triangles = 0;   // what the faces split into, corners - 2 each
    uint64_t points = 0;      // points of "p" lines and of one-corner faces
    uint64_t segments = 0;    // segments of "l" lines and of two-corner faces
    uint64_t lines = 0;       // lines in the file
    int64_t greatestTexcoord = -1;
    uint64_t shortVertexLine = 0; // first "v" line with fewer than three coordinates, or 0
    uint64_t zeroIndexLine = 0;   // first f, l or p line with a zero (or unreadable) vertex index, or 0
    char zeroIndexKeyword = 0;    // 'f', 'l' or 'p': the element tinyobjloader names in its message
    bool overLimit = false;       // past the limits given: counted on, nothing more stored
    // A reference starting with a vertical tab or form feed, which tinyobjloader's atoi skips into the next
    // reference: the loader leaves such a file to tinyobjloader rather than copy that.
    bool unusual = false;
};

// Parses OBJ text that holds no NUL byte and no line continuation (the loader joins those first). With `texcoords`,
// "vt" values and the faces' texture-coordinate indices are kept. Once more than `maxTriangles` triangles or
// `maxVertices` vertices have been seen, elements are only counted (overLimit). Never throws on bad input: the
// first problems are recorded for the loader to report in tinyobjloader's order.
ObjData parseObj(std::string_view text, bool texcoords, uint64_t maxTriangles, uint64_t maxVertices);

// A texture-coordinate reference tinyobjloader reads as an index: an optional sign and at most 9 digits after
// leading zeros (so that its atoi stays inside int), not zero (which it rejects, failing the whole file). The
// loader's rewrite drops the others.
bool objUsableIndex(const char* begin, const char* end);

// A coordinate token that strtod would read as NaN or infinity ("nan", "-Inf", "INFINITY"...): tinyobjloader reads
// those as 0, the loader as NaN.
bool objNonFiniteToken(const char* begin, const char* end);

// One coordinate token as tinyobjloader's parseReal reads it (see the file comment): false, leaving `out` alone,
// where tryParseDouble fails. Exposed for tests.
bool parseObjReal(const char* begin, const char* end, float& out);

// tinyobjloader 2.0rc10's tryParseDouble, cast to float: the reference parseObjReal falls back to. Exposed for tests.
bool tinyobjReal(const char* begin, const char* end, float& out);

} // namespace vox::io::detail
