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

// Materials and textures a mesh carries (core/attributes.h has the colour rules).

// glTF sampler wrap modes (OBJ map_Kd: Repeat).
enum class Wrap : uint8_t
{
    Repeat,
    ClampToEdge,
    MirroredRepeat,
};

// A decoded image. Rows top to bottom as stored in the file; texels sRGB-encoded 8-bit RGBA (a grey or RGB
// image is expanded, alpha 255).
struct Texture
{
    std::string source; // for messages: "duck.png", "model.glb image 0"
    uint32_t width = 0, height = 0;
    std::vector<uint8_t> rgba; // width * height * 4 bytes
};

// How a material reads a texture. Texture coordinates follow glTF: (0, 0) is the top-left corner of the image,
// u to the right, v down (OBJ's vt, whose v goes up, is flipped by the loader: v' = 1 - v).
struct TextureRef
{
    int32_t texture = -1; // index into Mesh::textures; -1: none
    Wrap wrapS = Wrap::Repeat, wrapT = Wrap::Repeat;
    // KHR_texture_transform (offset, rotation, scale) as one affine map applied before sampling:
    // u' = m[0] u + m[1] v + m[2], v' = m[3] u + m[4] v + m[5].
    std::array<float, 6> transform{1, 0, 0, 0, 1, 0};
};

struct Material
{
    std::string name;
    std::array<float, 4> baseColor{1, 1, 1, 1}; // linear RGBA: glTF baseColorFactor; OBJ Kd and d (alpha)
    TextureRef baseColorTexture;                 // glTF baseColorTexture; OBJ map_Kd
};

struct Mesh
{
    std::vector<Vec3f> positions;              // world space
    std::vector<std::array<uint32_t, 3>> triangles; // indices into positions, each < positions.size()
    uint64_t skippedPrimitives = 0;            // points/lines a loader skipped (already warned about)

    // Surface attributes (core/attributes.h), filled only when a loader is asked for them
    // (io::LoadOptions::attributes); otherwise all empty. Each per-triangle vector is empty or has one entry per
    // triangle (corner vectors: three, corner i of triangle t at 3 t + i), kept in step by append() and sanitize().
    std::vector<Material> materials;
    std::vector<Texture> textures;
    std::vector<int32_t> triangleMaterial;        // index into materials; -1: no material (white)
    std::vector<std::array<float, 2>> cornerUv;    // glTF convention (core/attributes.h); the set the material reads
    std::vector<std::array<float, 4>> cornerColor; // linear RGBA (glTF COLOR_0, OBJ "v x y z r g b")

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
