// The little the mesh loaders share: one-line errors, deduplicated warnings, the skipped-primitive count. Kept out of
// mesh_loader.cpp (which dispatches to the loaders) so that no io file both calls a loader and serves it.
#include "core/error.h"
#include "core/printable.h"
#include "io/input_file.h"
#include "io/loaders_internal.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>

namespace vox::io
{

namespace detail
{

void throwOverLimit(const std::string& path, const std::string& what, uint64_t limit, const std::string& option)
{
    throw UnsupportedError(printable(path) + ": " + what + ", over the limit of " + std::to_string(limit) +
                           "; raise it with " + option);
}

void checkDeclaredSize(const std::string& path, const LoadOptions& options, uint64_t triangles, uint64_t vertices,
                       const std::string& how)
{
    if (triangles > options.maxTriangles)
        throwOverLimit(path, "declares " + std::to_string(triangles) + " triangles" + how, options.maxTriangles,
                       "--max-triangles");
    const uint64_t maxVertices = options.maxTriangles > UINT64_MAX / 3 ? UINT64_MAX : options.maxTriangles * 3;
    if (vertices > maxVertices)
        throwOverLimit(path, "declares " + std::to_string(vertices) + " vertices" + how, maxVertices,
                       "--max-triangles (3 vertices are allowed per triangle)");
}

LoadContext::Read LoadContext::readReference(const std::string& referrer, const std::string& name,
                                             std::vector<unsigned char>& bytes, std::string& problem)
{
    const Reference ref =
        resolveReference(std::filesystem::path(referrer).parent_path().string(), name, options.allowedDirs);
    if (!ref.problem.empty())
    {
        problem = ref.problem;
        return Read::Refused;
    }
    const uint64_t left = options.maxInputBytes - std::min(bytesRead, options.maxInputBytes);
    if (ref.size > left)
    {
        problem = "its " + std::to_string(ref.size) + " bytes would take the input to " +
                  std::to_string(bytesRead + ref.size) + " bytes, over the limit of " +
                  std::to_string(options.maxInputBytes) + " (raise it with --max-input-bytes)";
        return Read::OverBudget;
    }
    InFile in(ref.resolved);
    // At most the size checked above, should the file have grown since.
    bytes.resize(size_t(std::min(in.size(), ref.size)));
    bytes.resize(in.readSome(bytes.data(), bytes.size()));
    bytesRead += bytes.size();
    return Read::Ok;
}

void throwInput(const std::string& path, std::string_view message)
{
    throw InputError(printable(path) + ": " + printable(oneLine(message)));
}

std::string oneLine(std::string_view text)
{
    std::string out;
    size_t begin = 0;
    while (begin <= text.size())
    {
        size_t end = text.find_first_of("\r\n", begin);
        if (end == std::string_view::npos)
            end = text.size();
        std::string_view line = text.substr(begin, end - begin);
        const size_t first = line.find_first_not_of(" \t");
        if (first != std::string_view::npos)
        {
            line = line.substr(first, line.find_last_not_of(" \t") - first + 1);
            if (!out.empty())
                out += "; ";
            out += line;
        }
        begin = end + 1;
    }
    return out;
}

void Warnings::add(std::string_view message)
{
    // Escaped and cut when added, so a file cannot make the list hold megabytes either.
    std::string text = printable(message);
    if (const auto it = mIndex.find(text); it != mIndex.end())
    {
        ++mEntries[it->second].count;
        return;
    }
    if (mEntries.size() >= kMaxDistinct)
    {
        ++mOthers;
        return;
    }
    mIndex.emplace(text, mEntries.size());
    mEntries.push_back({std::move(text), 1});
}

void Warnings::addLines(std::string_view text)
{
    size_t begin = 0;
    while (begin < text.size())
    {
        size_t end = text.find_first_of("\r\n", begin);
        if (end == std::string_view::npos)
            end = text.size();
        std::string_view line = text.substr(begin, end - begin);
        // tinyobjloader 2.0rc10 ends one warning with "\n." ("Degenerated face found\n."), which would glue a stray
        // '.' to the start of the next line.
        const size_t first = line.find_first_not_of(" \t.");
        if (first != std::string_view::npos)
            add(line.substr(first, line.find_last_not_of(" \t") - first + 1));
        begin = end + 1;
    }
}

std::vector<std::string> Warnings::lines() const
{
    const std::string path = printable(mPath);
    std::vector<std::string> out;
    for (const Entry& entry : mEntries)
        out.push_back(path + ": " + entry.message +
                      (entry.count == 1 ? std::string() : " (" + std::to_string(entry.count) + " times)"));
    if (mOthers != 0)
        out.push_back(path + ": " + std::to_string(mOthers) + " more warning(s) of other kinds not shown");
    return out;
}

void Warnings::flush()
{
    for (const std::string& line : lines())
        spdlog::warn("{}", line);
    mEntries.clear();
    mIndex.clear();
    mOthers = 0;
}

void noteSkipped(Mesh& mesh, Warnings& warnings, uint64_t points, uint64_t segments)
{
    if (points == 0 && segments == 0)
        return;
    std::string what;
    if (points != 0)
        what = std::to_string(points) + (points == 1 ? " point" : " points");
    if (segments != 0)
        what += (what.empty() ? "" : " and ") + std::to_string(segments) +
                (segments == 1 ? " line segment" : " line segments");
    warnings.add("skipped " + what + ": only triangles are voxelized");
    mesh.skippedPrimitives += points + segments;
}

} // namespace detail

} // namespace vox::io
