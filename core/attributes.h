#pragma once
// Surface attributes (issue 9): what a mesh carries (materials, textures, per-corner texture coordinates and
// colours) and what an occupied voxel gets from it (colour, normal, material), with the rule that turns one into
// the other. README "Attributes" states the rule; the CPU reference here defines it and the GPU follows it.
//
// Colour spaces: every colour in memory is linear RGBA in [0, 1] (glTF's convention: baseColorFactor and COLOR_0
// are linear, baseColorTexture texels are sRGB-encoded and decoded to linear when sampled). Only 8-bit outputs
// store sRGB (linearToSrgb8).
#include "core/grid.h"
#include "core/mesh.h"
#include "core/triangle_setup.h"
#include "core/voxel_set.h"

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace vox
{

// Settings::attributes bits (--attributes color,normal,material).
enum AttributeBits : uint32_t
{
    kAttrColor = 1,
    kAttrNormal = 2,
    kAttrMaterial = 4,
};

// Attributes of the occupied voxels of a VoxelSet, one entry per voxel in the set's canonical order
// (VoxelSet::forEach: bricks in order, then brickBit order inside a brick), so they are as sparse as the bricks.
// A vector is empty when its bit is not in `mask`.
struct VoxelAttributes
{
    uint32_t mask = 0;                       // AttributeBits present
    std::vector<std::array<float, 4>> color; // linear RGBA
    std::vector<std::array<float, 3>> normal; // unit length (or zero where the triangle parts' normals cancel)
    std::vector<int32_t> material;            // index into Mesh::materials, -1: triangles without a material
    bool empty() const { return mask == 0; }
};

// The attributes' names (the --attributes spelling), in output order.
inline constexpr std::pair<uint32_t, const char*> kAttributeNames[3] = {
    {kAttrColor, "color"}, {kAttrNormal, "normal"}, {kAttrMaterial, "material"}};

// The names of the bits of `mask`, in kAttributeNames order, joined by `separator` ("color,normal"); "none" for 0.
std::string attributeList(uint32_t mask, char separator = ',');

// sRGB transfer functions (IEC 61966-2-1). linearToSrgb8 clamps to [0, 1] and rounds to nearest.
float srgbToLinear(float encoded);
uint8_t linearToSrgb8(float linear);

// The texture's colour at `uv` (before ref.transform is applied): bilinear between the four nearest texel centres
// (texel (i, j) has its centre at ((i + 0.5) / width, (j + 0.5) / height)), wrapped per axis, each texel decoded
// to linear before the blend. Linear RGBA.
std::array<float, 4> sampleTexture(const Texture& texture, const TextureRef& ref, std::array<float, 2> uv);

// The unit geometric normal of record `t` (its float vertices, in double) and that normal in the rule's fixed point
// (1/32767): the weights every path gives a triangle's normal. The GPU pass uploads these.
struct TriangleNormal
{
    std::array<double, 3> unit{};
    std::array<int64_t, 3> fixed{};
};
TriangleNormal triangleNormal(const TriSetup& t);

// A voxel's final colour and normal from its fixed-point sums (summed weight x colour in 1/65535, summed weight x
// normal in 1/32767, `weight` the summed part areas), as computeAttributes finishes every voxel. The GPU pass's
// shaders/attributes_finish.comp computes the same expressions on the same integers.
std::array<float, 4> finishColor(const int64_t color[4], int64_t weight);
std::array<float, 3> finishNormal(const int64_t normal[3]);

// The reference attribute rule. For every voxel of `set` and every triangle whose record overlaps it
// (overlaps() in triangle_setup.h, so exactly the triangles that made the voxel), the triangle is clipped to the
// voxel's closed box; the part's area is its weight and the part's centroid its sample point. Then
//   colour   = sum(weight * colour at the centroid) / sum(weight), the colour being material baseColor x
//              baseColorTexture(uv) x corner colour, uv and the corner colour interpolated barycentrically,
//   normal   = normalize(sum(weight * unit geometric normal)),
//   material = the material with the largest summed weight, ties to the lowest index (-1 lowest).
// Triangles that only touch the voxel (a part of zero area) count only when no part has area: then each has
// weight 1 and is sampled at its point nearest the voxel's centre. Sums are in fixed point (integers), so the
// result does not depend on the order triangles are visited in; the GPU accumulates the same way.
// `records[i]` is the setup record of mesh triangle `source[i]` (source empty: the identity). Throws
// CancelledError when a cancellation is requested, polled between tiles.
VoxelAttributes computeAttributes(const Mesh& mesh, const std::vector<TriSetup>& records,
                                  const std::vector<uint32_t>& source, const GridSpec& grid, const VoxelSet& set,
                                  uint32_t mask);

} // namespace vox
