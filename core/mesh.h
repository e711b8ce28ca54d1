#pragma once
// A triangle mesh in world space, the union of every input file.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace vox
{

using Vec3f = std::array<float, 3>;
using Vec3d = std::array<double, 3>;
using Vec3i = std::array<int32_t, 3>;

struct Mesh
{
    std::vector<Vec3f> positions;              // world space
    std::vector<std::array<uint32_t, 3>> triangles; // indices into positions, each < positions.size()
    uint64_t skippedPrimitives = 0;            // points/lines a loader skipped (already warned about)

    size_t triangleCount() const { return triangles.size(); }
    // Appends `other` (indices rebased).
    void append(const Mesh& other);
};

struct Aabb
{
    Vec3d min{0, 0, 0};
    Vec3d max{0, 0, 0};
    bool valid() const { return min[0] <= max[0] && min[1] <= max[1] && min[2] <= max[2]; }
};

// What removing unusable triangles found; see sanitize().
struct SanitizeStats
{
    uint64_t trianglesRead = 0;
    uint64_t degenerate = 0; // zero area (repeated or collinear vertices, in double precision)
    uint64_t nonFinite = 0;  // a vertex with a NaN or infinite coordinate
    uint64_t kept() const { return trianglesRead - degenerate - nonFinite; }
};

// Drops triangles with a non-finite vertex or zero area, in place, and returns the counts.
// Never throws; the caller decides whether an empty result is an error.
SanitizeStats sanitize(Mesh& mesh);

// World-space bounds of the vertices the triangles use. Invalid (min > max) for an empty mesh.
Aabb bounds(const Mesh& mesh);

} // namespace vox
