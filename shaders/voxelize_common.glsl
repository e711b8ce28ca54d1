// Shared by the voxelization stages. Layouts and constants: interface.h (shared with the C++ side).
#ifdef VOX_ATTRIBUTES
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_EXT_shader_atomic_int64 : require
#endif
#include "interface.h"

layout(std430, set = 0, binding = VOX_BINDING_TRIANGLES) readonly buffer Triangles { TriSetup tris[]; };
layout(std430, set = 0, binding = VOX_BINDING_TILE_LIST) readonly buffer TileList { uint tileList[]; };
layout(std430, set = 0, binding = VOX_BINDING_BITS) buffer Bits { uint bits[]; };

#ifdef VOX_ATTRIBUTES
layout(push_constant) uniform Params { TilePushConstants pc; AttrPushConstants apc; };
#else
layout(push_constant) uniform Params { TilePushConstants pc; };
#endif

layout(constant_id = VOX_SPEC_MODE) const int kMode = VOX_MODE_EDGE;

// Sets voxel p (grid coordinates) in the tile's bits: 8^3 bricks, VOX_BRICK_WORDS words each, in OpenVDB leaf
// bit order (x major, z minor).
void setVoxel(ivec3 p)
{
    const ivec3 l = p - pc.tileOrigin.xyz;
    if (any(lessThan(l, ivec3(0))) || any(greaterThanEqual(l, pc.tileDims.xyz)))
        return;
    const int kLog2 = VOX_BRICK_LOG2;
    const int kMask = (1 << kLog2) - 1;
    const ivec3 bd = pc.tileDims.xyz >> kLog2;
    const uint brick = uint(((l.x >> kLog2) * bd.y + (l.y >> kLog2)) * bd.z + (l.z >> kLog2));
    const uint bit = uint(((l.x & kMask) << (2 * kLog2)) | ((l.y & kMask) << kLog2) | (l.z & kMask));
    atomicOr(bits[brick * uint(VOX_BRICK_WORDS) + (bit >> 5)], 1u << (bit & 31u));
}
