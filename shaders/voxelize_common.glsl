// Shared by the voxelization stages. C++ twin: vox::TriSetup in core/triangle_setup.h (static_asserts there).

// Modes (specialization constant kMode); the values match vox::gpu::ShaderMode.
#define MODE_NONE 0
#define MODE_MSAA 1
#define MODE_EDGE 2
#define MODE_HW 3

struct TriSetup
{
    ivec4 lo;      // xyz: first voxel of the bounding box (clamped to the grid); w: dominant axis
    ivec4 hi;      // xyz: last voxel, inclusive
    vec4 normal;   // xyz: plane normal (largest component +-1); w: d1
    vec4 plane;    // x: d2; y: n . r0
    vec4 vert[3];  // vertices relative to lo, voxel units
    vec4 edge[9];  // projections xy, yz, zx; edge i: (ne.a, ne.b, de, 0)
};

layout(std430, set = 0, binding = 0) readonly buffer Triangles { TriSetup tris[]; };
layout(std430, set = 0, binding = 1) readonly buffer TileList { uint tileList[]; };
layout(std430, set = 0, binding = 2) buffer Bits { uint bits[]; };

layout(push_constant) uniform Params
{
    ivec4 tileOrigin; // xyz: first voxel of the tile
    ivec4 tileDims;   // xyz: voxels (multiples of 8); w: viewport size in pixels
    uint listBase;    // first entry of this draw in tileList
    uint triBase;     // index of tris[0] in the whole mesh (batches of large meshes)
    uint listCount;   // entries of this dispatch (compute pass only)
} pc;

layout(constant_id = 0) const int kMode = MODE_EDGE;

// Sets voxel p (grid coordinates) in the tile's bits: 8^3 bricks, 16 words each, in OpenVDB leaf bit order.
void setVoxel(ivec3 p)
{
    const ivec3 l = p - pc.tileOrigin.xyz;
    if (any(lessThan(l, ivec3(0))) || any(greaterThanEqual(l, pc.tileDims.xyz)))
        return;
    const ivec3 bd = pc.tileDims.xyz >> 3;
    const uint brick = uint(((l.x >> 3) * bd.y + (l.y >> 3)) * bd.z + (l.z >> 3));
    const uint bit = uint(((l.x & 7) << 6) | ((l.y & 7) << 3) | (l.z & 7));
    atomicOr(bits[brick * 16u + (bit >> 5)], 1u << (bit & 31u));
}
