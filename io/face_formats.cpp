// What the STL, PLY and OFF readers share: number and token parsing, the face list that becomes triangles, display
// colours. Kept apart from loader_common.cpp, which OBJ and glTF share too, so that file stays about messages.
#include "core/attributes.h"
#include "io/loaders_internal.h"

#include <charconv>
#include <cmath>
#include <limits>

namespace vox::io::detail
{

bool parseNumber(std::string_view token, double& out)
{
    // strtod takes a leading '+'; from_chars does not ("+1.5" is valid in every text format here).
    if (token.size() > 1 && token[0] == '+' && token[1] != '-' && token[1] != '+')
        token.remove_prefix(1);
    if (token.empty())
        return false;
    const auto [end, error] = std::from_chars(token.data(), token.data() + token.size(), out);
    if (error == std::errc::result_out_of_range && end == token.data() + token.size())
    {
        // Past double's range: strtod gives infinity ("1e999") or zero ("1e-999") with the sign, and so does this
        // (sanitize then skips an infinite vertex). A negative exponent is the underflow.
        const size_t exponent = token.find_first_of("eE");
        const bool underflow =
            exponent != std::string_view::npos && exponent + 1 < token.size() && token[exponent + 1] == '-';
        const double magnitude = underflow ? 0.0 : std::numeric_limits<double>::infinity();
        out = token[0] == '-' ? -magnitude : magnitude;
        return true;
    }
    return error == std::errc() && end == token.data() + token.size();
}

bool parseCount(std::string_view token, uint64_t max, uint64_t& out)
{
    if (token.size() > 1 && token[0] == '+')
        token.remove_prefix(1);
    const auto [end, error] = std::from_chars(token.data(), token.data() + token.size(), out);
    return !token.empty() && error == std::errc() && end == token.data() + token.size() && out <= max;
}

void TextCursor::skipBlanks(bool lineBreaks)
{
    while (mPos < mText.size())
    {
        const char c = mText[mPos];
        if (c == ' ' || c == '\t' || c == '\v' || c == '\f')
            ++mPos;
        else if (lineBreaks && (c == '\n' || c == '\r'))
        {
            ++mLine;
            mPos += (c == '\r' && mPos + 1 < mText.size() && mText[mPos + 1] == '\n') ? 2 : 1;
        }
        else
            break;
    }
}

std::string_view TextCursor::token()
{
    skipBlanks(true);
    const size_t begin = mPos;
    while (mPos < mText.size())
    {
        const char c = mText[mPos];
        if (c == ' ' || c == '\t' || c == '\v' || c == '\f' || c == '\n' || c == '\r')
            break;
        ++mPos;
    }
    return mText.substr(begin, mPos - begin);
}

std::string_view TextCursor::line()
{
    skipBlanks(false);
    const size_t begin = std::min(mPos, mText.size());
    size_t end = mText.find_first_of("\r\n", begin);
    if (end == std::string_view::npos)
        end = mText.size();
    mPos = end;
    if (mPos < mText.size())
    {
        ++mLine;
        mPos += (mText[mPos] == '\r' && mPos + 1 < mText.size() && mText[mPos + 1] == '\n') ? 2 : 1;
    }
    std::string_view out = mText.substr(begin, end - begin);
    while (!out.empty() && (out.back() == ' ' || out.back() == '\t'))
        out.remove_suffix(1);
    return out;
}

std::string quoteToken(std::string_view token)
{
    if (token.empty())
        return "the end of the file";
    constexpr size_t kShown = 32;
    // Appended rather than "'" + ...: GCC 12 warns wrongly about that (-Wrestrict).
    std::string out(1, '\'');
    out.append(token.substr(0, kShown)).append(token.size() > kShown ? "...'" : "'");
    return out;
}

std::vector<std::array<float, 4>> displayColors(const std::vector<float>& rgba, double scale)
{
    std::vector<std::array<float, 4>> out(rgba.size() / 4);
    for (size_t i = 0; i < out.size(); ++i)
    {
        for (size_t c = 0; c < 4; ++c)
        {
            const double value = double(rgba[4 * i + c]) * scale;
            // NaN becomes 0: a colour is never what makes a voxel, and the rule needs finite values.
            out[i][c] = float(std::isnan(value) ? 0.0 : std::clamp(value, 0.0, 1.0));
        }
        for (size_t c = 0; c < 3; ++c)
            out[i][c] = srgbToLinear(out[i][c]);
    }
    return out;
}

void FaceList::add(const uint32_t* indices, uint32_t count)
{
    mIndices.insert(mIndices.end(), indices, indices + count);
    mSizes.push_back(count);
    mTriangles += count >= 3 ? count - 2 : 0;
}

void noteTangled(Warnings& warnings, uint64_t tangled)
{
    if (tangled != 0)
        warnings.add(std::to_string(tangled) + (tangled == 1 ? " polygon is" : " polygons are") +
                     " self-intersecting or folded; fanned, so the triangles may overlap");
}

void throwTooComplex(const std::string& path, const std::string& where, uint32_t corners)
{
    throwInput(path, where + ": a face of " + std::to_string(corners) +
                         " corners is too convoluted to triangulate within the work limit (" +
                         std::to_string(kTriangulationWorkPerCorner) +
                         " steps a corner of the file's polygons); split it into simpler faces");
}

void FaceList::appendTo(const std::string& path, const LoadOptions& options,
                        const std::vector<std::array<float, 4>>& vertexColors, Warnings& warnings, Mesh& mesh) const
{
    checkDeclaredSize(path, options, mTriangles, mesh.positions.size(), " (its faces split into triangles)");
    const size_t vertexCount = mesh.positions.size();
    mesh.triangles.reserve(mesh.triangles.size() + size_t(mTriangles));
    if (!vertexColors.empty())
        mesh.cornerColor.reserve(mesh.cornerColor.size() + 3 * size_t(mTriangles));
    uint64_t work = kTriangulationWorkBase;
    for (const uint32_t size : mSizes)
        work += size > 3 ? kTriangulationWorkPerCorner * size : 0;
    uint64_t points = 0;
    uint64_t segments = 0;
    uint64_t tangled = 0;
    std::vector<Vec3f> corners;
    std::vector<std::array<uint32_t, 3>> local;
    const auto emit = [&](const uint32_t* face, const std::array<uint32_t, 3>& k)
    {
        mesh.triangles.push_back({face[k[0]], face[k[1]], face[k[2]]});
        if (!vertexColors.empty())
            for (const uint32_t j : k)
                mesh.cornerColor.push_back(vertexColors[face[j]]);
    };
    size_t offset = 0;
    for (size_t f = 0; f < mSizes.size(); ++f)
    {
        const uint32_t size = mSizes[f];
        const uint32_t* face = mIndices.data() + offset;
        offset += size;
        for (uint32_t k = 0; k < size; ++k)
            if (face[k] >= vertexCount)
                throwInput(path, "face " + std::to_string(f) + " refers to vertex " + std::to_string(face[k]) +
                                     ", but the file defines only " + std::to_string(vertexCount) + " vertices");
        if (size < 3)
        {
            points += size == 1;
            segments += size == 2;
            continue;
        }
        if (size == 3)
        {
            emit(face, {0, 1, 2});
            continue;
        }
        corners.resize(size);
        for (uint32_t k = 0; k < size; ++k)
            corners[k] = mesh.positions[face[k]];
        local.clear();
        const Triangulation result = triangulatePolygon(corners.data(), size, local, &work);
        if (result == Triangulation::TooComplex)
            throwTooComplex(path, "face " + std::to_string(f), size);
        tangled += result == Triangulation::Tangled;
        for (const auto& t : local)
            emit(face, t);
    }
    noteTangled(warnings, tangled);
    noteSkipped(mesh, warnings, points, segments);
}

} // namespace vox::io::detail
