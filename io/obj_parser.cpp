// The one-pass OBJ parser (io/obj_parser.h). Each rule below names the tinyobjloader 2.0rc10 function (or the
// io/obj_loader.cpp rewrite) whose reading it repeats; tests/io_obj_parser_test.cpp holds them to it.
#include "io/obj_parser.h"

#include "io/input_file.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <limits>

namespace vox::io::detail
{

namespace
{

bool isDigit(char c)
{
    return static_cast<unsigned char>(c - '0') < 10;
}

bool isBlank(char c)
{
    return c == ' ' || c == '\t';
}

const char* skipBlanks(const char* p, const char* end)
{
    while (p < end && isBlank(*p))
        ++p;
    return p;
}

const char* tokenEnd(const char* p, const char* end)
{
    while (p < end && !isBlank(*p))
        ++p;
    return p;
}

// atoi as glibc has it, (int)strtol(s, 0, 10), over [p, end): optional sign, decimal digits, saturated to long and
// then cut to int (so "4294967297" is 1, and 20 nines are -1). Leading white space other than the line's blanks
// is left to the caller.
int atoiLike(const char* p, const char* end)
{
    bool negative = false;
    if (p < end && (*p == '+' || *p == '-'))
        negative = *p++ == '-';
    uint64_t value = 0;
    const char* const fast = p + std::min<std::ptrdiff_t>(end - p, 18); // 18 digits cannot overflow
    for (; p < fast && isDigit(*p); ++p)
        value = value * 10 + uint64_t(*p - '0');
    constexpr uint64_t kLongMax = uint64_t(std::numeric_limits<int64_t>::max());
    const uint64_t limit = negative ? kLongMax + 1 : kLongMax;
    for (; p < end && isDigit(*p); ++p)
        value = value > (limit - uint64_t(*p - '0')) / 10 ? limit : value * 10 + uint64_t(*p - '0');
    const uint64_t bits = negative ? uint64_t(0) - value : value;
    return int(int32_t(uint32_t(bits)));
}

// tinyobjloader's fixIndex: 1-based, negative counts back from the `count` elements above; zero is refused.
bool fixIndex(int index, uint64_t count, int32_t& out)
{
    if (index > 0)
        out = index - 1;
    else if (index < 0)
        out = int32_t(int(count) + index);
    return index != 0;
}

class Parser
{
public:
    Parser(std::string_view text, bool texcoords, uint64_t maxTriangles, uint64_t maxVertices, ObjData& out)
        : mTexcoords(texcoords), mMaxTriangles(maxTriangles), mMaxVertices(maxVertices), mOut(out),
          mBegin(text.data()), mLine(text.data()), mSize(text.size())
    {
    }

    void line(const char* p, const char* end, uint64_t number);
    void setLine(const char* begin) { mLine = begin; }

private:
    void vertex(const char* p, const char* end, uint64_t number);
    void texcoord(const char* p, const char* end);
    void element(char keyword, const char* p, const char* end, uint64_t number);
    void face(uint64_t number, bool zero);
    void zeroIndex(char keyword, uint64_t number);
    void checkLimits();
    template <typename V> void ensure(V& v, size_t extra, size_t& first);

    bool mTexcoords;
    uint64_t mMaxTriangles;
    uint64_t mMaxVertices;
    ObjData& mOut;
    uint64_t mTexcoordCount = 0;
    bool mAllColors = true;
    std::vector<int32_t> mRefVertex; // the references of the element being read
    std::vector<int32_t> mRefTexcoord;
    const char* mBegin = nullptr;
    const char* mLine = nullptr; // the line being read
    size_t mSize = 0;
    size_t mVertexStart = SIZE_MAX; // offsets of the first line of each kind, for ensure()
    size_t mTexcoordStart = SIZE_MAX;
    size_t mFaceStart = SIZE_MAX;
};

// Before `extra` more elements go into `v`: when it is full, room for what the rest of the text will hold at the rate
// seen since this kind's first line (`first`), so that the arrays are not copied again and again as they grow
// (doubling cost a third of the parse time of a 1M-triangle sphere, whose faces all follow its vertices).
template <typename V> void Parser::ensure(V& v, size_t extra, size_t& first)
{
    if (v.size() + extra <= v.capacity())
        return;
    const size_t here = size_t(mLine - mBegin);
    if (first == SIZE_MAX)
        first = here;
    const double rate = double(v.size()) / double(here - first + 1);
    const size_t estimate = size_t(rate * double(mSize - first) * 1.05);
    v.reserve(std::max({estimate, 2 * v.size(), v.size() + extra}) + 1024);
    adviseHugePages(v.data(), v.capacity() * sizeof(v[0]));
}

void Parser::checkLimits()
{
    if (mOut.triangles > mMaxTriangles || mOut.vertexCount > mMaxVertices)
        mOut.overLimit = true;
}

// tinyobjloader's parseVertexWithColor, with the loader's scan for short lines and nan/inf spellings.
void Parser::vertex(const char* p, const char* end, uint64_t number)
{
    ++mOut.vertexCount;
    float xyz[3] = {0, 0, 0};
    for (float& c : xyz)
    {
        p = skipBlanks(p, end);
        const char* e = tokenEnd(p, end);
        if (p == e && !mOut.shortVertexLine)
            mOut.shortVertexLine = number;
        if (objNonFiniteToken(p, e))
            c = std::numeric_limits<float>::quiet_NaN();
        else
            parseObjReal(p, e, c);
        p = e;
    }
    float rgb[3];
    bool found = mAllColors;
    for (int k = 0; k < 3 && found; ++k)
    {
        p = skipBlanks(p, end);
        const char* e = tokenEnd(p, end);
        found = parseObjReal(p, e, rgb[k]);
        p = e;
    }
    checkLimits();
    if (mOut.overLimit)
        return;
    ensure(mOut.vertices, 1, mVertexStart);
    mOut.vertices.push_back({xyz[0], xyz[1], xyz[2]});
    if (found)
    {
        ensure(mOut.colors, 3, mVertexStart);
        mOut.colors.insert(mOut.colors.end(), rgb, rgb + 3);
    }
    else if (mAllColors)
    {
        mAllColors = false;
        mOut.colors = {};
    }
}

// tinyobjloader's parseReal2 (defaults 0).
void Parser::texcoord(const char* p, const char* end)
{
    ++mTexcoordCount;
    if (!mTexcoords || mOut.overLimit)
        return;
    float uv[2] = {0, 0};
    for (float& c : uv)
    {
        p = skipBlanks(p, end);
        const char* e = tokenEnd(p, end);
        parseObjReal(p, e, c);
        p = e;
    }
    ensure(mOut.texcoords, 2, mTexcoordStart);
    mOut.texcoords.insert(mOut.texcoords.end(), uv, uv + 2);
}

void Parser::zeroIndex(char keyword, uint64_t number)
{
    if (!mOut.zeroIndexLine)
    {
        mOut.zeroIndexLine = number;
        mOut.zeroIndexKeyword = keyword;
    }
}

// f, l and p lines, in one pass: tinyobjloader's parseTriple over the loader's rewrite, which keeps the vertex index
// and (with texcoords, in f lines) a usable texture-coordinate index of each reference, and makes a face of two
// corners a line and one of one corner a point, so that their bad indices get tinyobjloader's "l" and "p" messages.
void Parser::element(char keyword, const char* p, const char* end, uint64_t number)
{
    mRefVertex.clear();
    mRefTexcoord.clear();
    bool zero = false;
    const bool texcoords = mTexcoords && keyword == 'f';
    for (const char* q = skipBlanks(p, end); q < end; q = skipBlanks(q, end))
    {
        // atoi skips white space, and so would cross into the next reference: left to tinyobjloader.
        mOut.unusual |= *q == '\v' || *q == '\f';
        const char* e = q;
        while (e < end && !isBlank(*e) && *e != '/')
            ++e;
        int32_t v = -1;
        zero |= !fixIndex(atoiLike(q, e), mOut.vertexCount, v);
        int32_t t = -1;
        if (e < end && *e == '/')
        {
            const char* first = ++e;
            while (e < end && !isBlank(*e) && *e != '/')
                ++e;
            if (texcoords && objUsableIndex(first, e))
                fixIndex(atoiLike(first, e), mTexcoordCount, t);
            e = tokenEnd(e, end); // the normal index, dropped by the rewrite
        }
        mRefVertex.push_back(v);
        mRefTexcoord.push_back(t);
        q = e;
    }
    const size_t references = mRefVertex.size();
    if (keyword == 'f' && references >= 3)
        return face(number, zero);
    if (keyword == 'f')
        keyword = references == 2 ? 'l' : 'p';
    if (zero)
        zeroIndex(keyword, number);
    if (keyword == 'p')
        mOut.points += references;
    else if (references >= 2)
        mOut.segments += references - 1;
}

// A face of the references element() read.
void Parser::face(uint64_t number, bool zero)
{
    const size_t corners = mRefVertex.size();
    if (zero)
        zeroIndex('f', number);
    mOut.triangles += corners - 2;
    if (mTexcoords)
        for (const int32_t t : mRefTexcoord)
            mOut.greatestTexcoord = std::max<int64_t>(mOut.greatestTexcoord, t);
    checkLimits();
    if (mOut.overLimit)
        return;
    ensure(mOut.faceSizes, 1, mFaceStart);
    ensure(mOut.faceLines, 1, mFaceStart);
    ensure(mOut.cornerVertex, corners, mFaceStart);
    mOut.faceSizes.push_back(uint32_t(std::min<size_t>(corners, std::numeric_limits<uint32_t>::max())));
    mOut.faceLines.push_back(number);
    for (const int32_t v : mRefVertex)
        mOut.cornerVertex.push_back(v);
    if (mTexcoords)
    {
        ensure(mOut.cornerTexcoord, corners, mFaceStart);
        for (const int32_t t : mRefTexcoord)
            mOut.cornerTexcoord.push_back(t);
    }
}

// The dispatch of tinyobjloader's LoadObj, in its order.
void Parser::line(const char* p, const char* end, uint64_t number)
{
    p = skipBlanks(p, end);
    if (p == end || *p == '#')
        return;
    const size_t size = size_t(end - p);
    const bool blank1 = size > 1 && isBlank(p[1]);
    const bool blank2 = size > 2 && isBlank(p[2]);
    switch (*p)
    {
    case 'v':
        if (blank1)
            return vertex(p + 2, end, number);
        if (blank2 && p[1] == 't')
            return texcoord(p + 3, end);
        return; // vn (normals are not used), vw (the loader drops skin weights), vp
    case 'f':
    case 'l':
    case 'p':
        if (blank1)
            element(*p, p + 2, end, number);
        return;
    case 'g':
        if (blank1 && skipBlanks(p + 2, end) == end)
            mOut.events.push_back({ObjEvent::Kind::EmptyGroup, {}, number, mOut.faceSizes.size()});
        return;
    default:
        break;
    }
    if (size >= 6 && std::memcmp(p, "usemtl", 6) == 0)
    {
        const char* name = skipBlanks(p + 6, end);
        mOut.events.push_back({ObjEvent::Kind::Usemtl, std::string(name, tokenEnd(name, end)), number,
                               mOut.faceSizes.size()});
    }
    else if (size > 6 && std::memcmp(p, "mtllib", 6) == 0 && isBlank(p[6]))
        mOut.events.push_back({ObjEvent::Kind::Mtllib, std::string(p + 7, end), number, mOut.faceSizes.size()});
    // o, s, t and unknown keywords change nothing the loader reads.
}

} // namespace

bool objUsableIndex(const char* p, const char* end)
{
    if (p < end && (*p == '-' || *p == '+'))
        ++p;
    while (p < end && *p == '0')
        ++p;
    if (p == end || end - p > 9)
        return false;
    for (; p < end; ++p)
        if (!isDigit(*p))
            return false;
    return true;
}

bool objNonFiniteToken(const char* p, const char* end)
{
    if (p < end && (*p == '+' || *p == '-'))
        ++p;
    if (end - p < 3)
        return false;
    const char a = char(p[0] | 0x20);
    const char b = char(p[1] | 0x20);
    const char c = char(p[2] | 0x20);
    return (a == 'n' && b == 'a' && c == 'n') || (a == 'i' && b == 'n' && c == 'f');
}

bool tinyobjReal(const char* s, const char* end, float& out)
{
    // A line-for-line port of tryParseDouble (tiny_obj_loader.h, 2.0rc10), reading nothing at or past `end`.
    if (s >= end)
        return false;
    double mantissa = 0.0;
    int exponent = 0;
    char sign = '+';
    char expSign = '+';
    const char* curr = s;
    int read = 0;
    bool leadingDot = false;
    if (*curr == '+' || *curr == '-')
    {
        sign = *curr++;
        leadingDot = curr != end && *curr == '.';
    }
    else if (*curr == '.')
        leadingDot = true;
    else if (!isDigit(*curr))
        return false;
    if (!leadingDot)
    {
        for (; curr != end && isDigit(*curr); ++curr, ++read)
            mantissa = mantissa * 10 + (*curr - '0');
        if (read == 0)
            return false;
    }
    if (curr != end && *curr == '.')
    {
        static const double kPow[] = {1.0, 0.1, 0.01, 0.001, 0.0001, 0.00001, 0.000001, 0.0000001};
        read = 1;
        for (++curr; curr != end && isDigit(*curr); ++curr, ++read)
            mantissa += (*curr - '0') * (read < 8 ? kPow[read] : std::pow(10.0, -read));
    }
    if (curr != end && (*curr == 'e' || *curr == 'E'))
    {
        ++curr;
        if (curr != end && (*curr == '+' || *curr == '-'))
            expSign = *curr++;
        else if (curr == end || !isDigit(*curr))
            return false;
        read = 0;
        for (; curr != end && isDigit(*curr); ++curr, ++read)
        {
            if (exponent > 2147483647 / 10)
                return false;
            exponent = exponent * 10 + (*curr - '0');
        }
        exponent *= expSign == '+' ? 1 : -1;
        if (read == 0)
            return false;
    }
    const double value = (sign == '+' ? 1 : -1) *
                         (exponent ? std::ldexp(mantissa * std::pow(5.0, exponent), exponent) : mantissa);
    out = static_cast<float>(value);
    return true;
}

bool parseObjReal(const char* s, const char* end, float& out)
{
    if (s >= end)
        return false;
    const char* p = s + (*s == '+' || *s == '-');
    const char* q = p;
    while (q < end && isDigit(*q))
        ++q;
    std::ptrdiff_t digits = q - p;
    if (digits == 0 && (q == end || *q != '.'))
        return false; // tryParseDouble wants a digit or a '.' after the sign
    if (q < end && *q == '.')
    {
        const char* fraction = ++q;
        while (q < end && isDigit(*q))
            ++q;
        digits += q - fraction;
    }
    if (q < end && (*q == 'e' || *q == 'E'))
    {
        const char* x = q + 1;
        x += x < end && (*x == '+' || *x == '-');
        const char* first = x;
        int exponent = 0;
        for (; x < end && isDigit(*x) && x - first < 4; ++x)
            exponent = exponent * 10 + (*x - '0');
        if (x == first)
            return false; // an empty exponent fails tryParseDouble
        if ((x < end && isDigit(*x)) || exponent > 300)
            return tinyobjReal(s, end, out);
        q = x;
    }
    if (digits == 0)
        return tinyobjReal(s, end, out); // "." or "-.e5": no digit, tryParseDouble's own zero (or NaN)
    float value;
    const std::from_chars_result r = std::from_chars(p, q, value);
    if (r.ec != std::errc() || r.ptr != q)
        return tinyobjReal(s, end, out); // outside float's range: tryParseDouble's double, cast
    out = *s == '-' ? -value : value;
    return true;
}

ObjData parseObj(std::string_view text, bool texcoords, uint64_t maxTriangles, uint64_t maxVertices)
{
    ObjData out;
    Parser parser(text, texcoords, maxTriangles, maxVertices, out);
    const char* p = text.data();
    const char* const end = p + text.size();
    uint64_t number = 0;
    // Lines end as tinyobjloader's safeGetline ends them: "\n", "\r\n" or a lone "\r" (looked for in each line only
    // when the text has one).
    const bool returns = std::memchr(p, '\r', text.size()) != nullptr;
    while (p < end)
    {
        const char* nl = static_cast<const char*>(std::memchr(p, '\n', size_t(end - p)));
        const char* lineEnd = nl ? nl : end;
        const char* next = nl ? nl + 1 : end;
        if (const char* cr = returns ? static_cast<const char*>(std::memchr(p, '\r', size_t(lineEnd - p))) : nullptr)
        {
            lineEnd = cr;
            next = cr + 1 + (cr + 1 < end && cr[1] == '\n');
        }
        parser.setLine(p);
        parser.line(p, lineEnd, ++number);
        p = next;
    }
    out.lines = number;
    return out;
}

} // namespace vox::io::detail
