// The one definition of every layout and constant the host and the shaders share (niagara's config.h
// pattern): included by the GLSL stages (GL_GOOGLE_include_directive) and by C++ (core/triangle_setup.h,
// gpu/). Written in the subset both languages read: #defines, and structs of 32-bit scalars and 4-vectors in
// std430 layout. The C++ side checks every size and offset with static_asserts below, so a field added on
// one side only cannot compile.
#ifndef VOX_SHADER_INTERFACE_H
#define VOX_SHADER_INTERFACE_H

// Voxelization modes: values of the VOX_SPEC_MODE specialization constant (vox::gpu::shaderMode maps vox::Mode).
#define VOX_MODE_NONE 0
#define VOX_MODE_MSAA 1
#define VOX_MODE_EDGE 2
#define VOX_MODE_HW 3

// Specialization-constant IDs.
#define VOX_SPEC_MODE 0    // int: VOX_MODE_*
#define VOX_SPEC_SAMPLES 1 // int: MSAA sample count (1 outside msaa)
#define VOX_SPEC_ATTR_GROUP 2 // uint: invocations per workgroup of the attribute pass (attributes.comp)

// Descriptor bindings of set 0 for the voxelization stages (rasterizer and small-triangle compute pass).
#define VOX_BINDING_TRIANGLES 0 // TriSetup records of one batch (dynamic offset)
#define VOX_BINDING_TILE_LIST 1 // triangle indices of each draw or dispatch
#define VOX_BINDING_BITS 2      // the tile's occupancy bits
// ... and for brick compaction (compact.comp).
#define VOX_BINDING_COMPACT_BITS 0
#define VOX_BINDING_COMPACT_OUT 1
// ... and of set 1 for the attribute pass (attributes.comp; set 0 is the voxelization stages').
#define VOX_BINDING_ATTR_SLOTS 0     // per brick of the tile: its first voxel's slot, or VOX_NO_SLOT
#define VOX_BINDING_ATTR_TRIS 1      // AttrTri of every record
#define VOX_BINDING_ATTR_MATERIALS 2 // AttrMaterial of every mesh material
#define VOX_BINDING_ATTR_LUT 3       // 256 floats: sRGB byte -> linear (vox::srgbToLinear)
#define VOX_BINDING_ATTR_TEXELS 4    // every texture's RGBA8 texels, one uint each (R in the low byte)
#define VOX_BINDING_ATTR_UV 5        // per mesh triangle: 3 corners x (u, v) floats
#define VOX_BINDING_ATTR_COLORS 6    // per mesh triangle: 3 corners x linear RGBA floats
#define VOX_BINDING_ATTR_ACCUM 7     // AttrAccum of the pass's slot window
#define VOX_BINDING_ATTR_FINISHED 8  // AttrFinished of the window's slots (attributes_finish.comp)
#define VOX_BINDING_ATTR_GROUPS 9    // the tile's workgroups: (tile list index, first pixel) each (attributeGroups)
#define VOX_ATTR_BINDINGS 10
#define VOX_NO_SLOT 0xffffffffu
// AttrAccum::flags: the voxel had more materials than AttrAccum holds; the host recomputes it.
#define VOX_ATTR_MATERIAL_OVERFLOW 1u
#define VOX_ATTR_MATERIAL_SLOTS 4
// AttrFinished::material of a voxel the host recomputes (only touched, or AttrAccum::flags set).
#define VOX_ATTR_FLAGGED (-2)

// ... and of set 0 for the distance pass (distance.comp; core/distance.h BandDeviceInput).
#define VOX_BINDING_SDF_TRIS 0    // kBandTriDoubles doubles a triangle
#define VOX_BINDING_SDF_PAIRS 1   // (triangle, tile) a pair
#define VOX_BINDING_SDF_TILES 2   // ivec4 a tile: origin, its first touched brick
#define VOX_BINDING_SDF_TOUCHED 3 // a tile's touched bricks, two 32-bit words (low first)
#define VOX_BINDING_SDF_D2 4      // the window's squared distances: kBrickVoxels doubles (as bits) a touched brick
#define VOX_SDF_BINDINGS 5
// ... and of its packing step (distance_pack.comp).
#define VOX_BINDING_PACK_D2 0      // the window's squared distances (as above)
#define VOX_BINDING_PACK_MASKS 1   // a touched brick's band voxels: 16 words in brickBit order
#define VOX_BINDING_PACK_OFFSETS 2 // a touched brick's first value in the packed values
#define VOX_BINDING_PACK_VALUES 3  // the band voxels' squared distances (as bits), brick by brick
#define VOX_BINDING_PACK_COUNT 4   // values packed so far (one word)
#define VOX_PACK_BINDINGS 5
// Must equal core/distance.h's kBandTriDoubles and its field offsets, and kBandTile (static_asserts there).
#define VOX_SDF_TRI_DOUBLES 44
#define VOX_SDF_TRI_P 0
#define VOX_SDF_TRI_A 9
#define VOX_SDF_TRI_AXIS 12
#define VOX_SDF_TRI_PLANAR 21
#define VOX_SDF_TRI_LO 36
#define VOX_SDF_TRI_HI 39
#define VOX_SDF_TRI_FLAT 42
#define VOX_SDF_TILE 32

// Invocations per workgroup of both compute passes (one per small triangle, one per brick).
#define VOX_WORKGROUP_SIZE 64

// Occupancy bits: 8^3 bricks (= OpenVDB leaves, core/voxel_set.h kBrickLog2), 16 32-bit words each, in
// OpenVDB's leaf bit order.
#define VOX_BRICK_LOG2 3
#define VOX_BRICK_WORDS 16
// A compacted brick in compact.comp's output: its index within the tile, then its VOX_BRICK_WORDS words; the
// buffer starts with one word counting the bricks found.
#define VOX_COMPACT_SLOT_WORDS 17

#ifdef __cplusplus
#include <cstddef>
#include <cstdint>

namespace vox::shader
{
using uint = uint32_t;
// std430 4-vectors: 16-byte aligned, indexable like GLSL's.
template <class T> struct alignas(16) Vec4
{
    T v[4];
    constexpr T& operator[](int i) { return v[i]; }
    constexpr const T& operator[](int i) const { return v[i]; }
    constexpr T* begin() { return v; }
    constexpr T* end() { return v + 4; }
    constexpr const T* begin() const { return v; }
    constexpr const T* end() const { return v + 4; }
};
using ivec4 = Vec4<int32_t>;
using vec4 = Vec4<float>;
#endif

// Per-triangle setup of the exact overlap test, built once on the CPU (core/triangle_setup.cpp): everything in
// voxel units relative to the triangle's base voxel `lo`. 16 vec4 = 256 bytes.
struct TriSetup
{
    ivec4 lo;     // xyz: first voxel of the bounding box (clamped to the grid); w: dominant axis 0/1/2
    ivec4 hi;     // xyz: last voxel (inclusive, clamped); w: unused
    vec4 normal;  // xyz: plane normal, largest component +-1; w: d1
    vec4 plane;   // x: d2; y: n . r0 (plane offset for depth); zw: unused
    vec4 vert[3]; // vertices relative to lo, voxel units (xyz)
    vec4 edge[9]; // per projection (xy, yz, zx) and edge i: (ne.a, ne.b, de, 0); test ne.a*qa + ne.b*qb + de >= 0
};

// Push constants of the voxelization stages, one set per draw or dispatch.
struct TilePushConstants
{
    ivec4 tileOrigin; // xyz: first voxel of the tile
    ivec4 tileDims;   // xyz: voxels (multiples of 8); w: viewport size in pixels
    uint listBase;    // first entry of this draw in the tile list (the attribute pass: its first workgroup's)
    uint triBase;     // index of the bound batch's first record in the whole mesh
    uint listCount;   // entries of this dispatch (compute pass; the attribute pass: workgroups)
    uint groupPixels; // the attribute pass: pixels of an entry's box one workgroup takes at most; 0 elsewhere
};

// The attribute pass's per-record data, built on the host (gpu/attribute_pass.cpp) with the CPU reference's
// arithmetic so both sides use identical values.
struct AttrTri
{
    ivec4 normalQ;    // xyz: unit geometric normal in 1/32767 (fixed point); w: material index (-1: none)
    ivec4 normalBits; // the unit normal's x and y as doubles (low word, high word each)
    ivec4 extra;      // xy: the unit normal's z as a double; z: mesh triangle index; w: unused
};

// A material as the attribute pass samples it.
struct AttrMaterial
{
    vec4 baseColor;  // linear RGBA
    ivec4 texture;   // x: first texel in the texel buffer (-1: untextured); y: width; z: height; w: wrapS | wrapT << 8
    vec4 transform0; // KHR_texture_transform u' = x u + y v + z
    vec4 transform1; // v' = x u + y v + z
};

// Push constants the attribute pass adds after TilePushConstants.
struct AttrPushConstants
{
    uint slotBegin; // the pass accumulates slots [slotBegin, slotBegin + slotCount)
    uint slotCount;
    uint mask;      // vox::AttributeBits
    uint flags;     // bit 0: the mesh has texture coordinates; bit 1: corner colours
};

// Push constants of brick compaction.
struct CompactPushConstants
{
    uint brickCount; // bricks in the tile
    uint capacity;   // slots that fit in the output buffer
};

// Push constants of the distance pass: one window of pairs and touched bricks.
struct SdfPushConstants
{
    uint pairCount; // the window's pairs (uploaded from its first)
    uint brickBase; // the window's first touched brick (slot 0 of the d2 binding)
    uint groupsX;   // workgroups along x of the dispatch (pair = y * groupsX + x)
    uint hwLo;      // the half width (voxels) as a double's bits
    uint hwHi;
};

// Push constants of the packing step: one window's touched bricks.
struct SdfPackPushConstants
{
    uint brickCount;
    uint groupsX; // workgroups along x of the dispatch (brick = y * groupsX + x)
    uint hw2Lo;   // halfWidth^2 as a double's bits
    uint hw2Hi;
};

#ifdef __cplusplus
static_assert(sizeof(SdfPushConstants) == 20);
static_assert(sizeof(SdfPackPushConstants) == 16);
static_assert(sizeof(TriSetup) == 256);
static_assert(offsetof(TriSetup, hi) == 16);
static_assert(offsetof(TriSetup, normal) == 32);
static_assert(offsetof(TriSetup, plane) == 48);
static_assert(offsetof(TriSetup, vert) == 64);
static_assert(offsetof(TriSetup, edge) == 112);
static_assert(sizeof(TilePushConstants) == 48);
static_assert(offsetof(TilePushConstants, tileDims) == 16);
static_assert(offsetof(TilePushConstants, listBase) == 32);
static_assert(offsetof(TilePushConstants, triBase) == 36);
static_assert(offsetof(TilePushConstants, listCount) == 40);
static_assert(sizeof(CompactPushConstants) == 8);
static_assert(sizeof(AttrTri) == 48);
static_assert(sizeof(AttrMaterial) == 64);
static_assert(sizeof(AttrPushConstants) == 16);
static_assert(offsetof(CompactPushConstants, capacity) == 4);
static_assert(VOX_COMPACT_SLOT_WORDS == 1 + VOX_BRICK_WORDS);
static_assert(VOX_BRICK_WORDS * 32 == 1 << (3 * VOX_BRICK_LOG2));
} // namespace vox::shader
#endif

// One voxel's sums in the attribute pass (fixed point, as vox::computeAttributes). 64-bit integers: only the
// attribute pass (GL_EXT_shader_atomic_int64) and C++ see it.
#if defined(__cplusplus) || defined(VOX_ATTRIBUTES)
#ifdef __cplusplus
namespace vox::shader
{
#endif
struct AttrAccum
{
    uint64_t weight;       // summed part areas (2^-24 voxel^2)
    uint64_t color[4];     // summed weight x colour (1/65535)
    int64_t normal[3];     // summed weight x normal (1/32767)
    uint64_t matWeight[4]; // VOX_ATTR_MATERIAL_SLOTS (material, summed weight) pairs
    uint matKey[4];        // material + 2 (0: free slot)
    uint touches;          // parts of zero area
    uint flags;            // VOX_ATTR_*
    uint pad0;
    uint pad1;
};
// One voxel's finished attributes, as vox::finishColor, vox::finishNormal and the material rule of
// vox::computeAttributes make them from its AttrAccum (attributes_finish.comp): what the host reads back.
struct AttrFinished
{
    vec4 color; // linear RGBA
    float normalX;
    float normalY;
    float normalZ;
    int material; // -1: none; VOX_ATTR_FLAGGED: recomputed by the host
};
#ifdef __cplusplus
static_assert(sizeof(AttrFinished) == 32);
static_assert(offsetof(AttrFinished, material) == 28);
static_assert(sizeof(AttrAccum) == 128);
static_assert(offsetof(AttrAccum, matKey) == 96);
} // namespace vox::shader
#endif
#endif

#endif // VOX_SHADER_INTERFACE_H
