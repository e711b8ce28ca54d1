#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#include "interface.h"
// The distance pass's second step: one workgroup per touched brick of the window packs its band voxels (squared
// distance below hw^2) so that only they cross to the host: the brick's 512-bit band mask, its first value's index
// in `packed` (taken with an atomic counter: bricks land in any order, the host reads each at its own offset) and
// the values in brickBit order. Invocation t holds the brick's voxels 8t..8t+7 (one z row), byte t of the mask.
layout(local_size_x = 64) in;

layout(std430, set = 0, binding = VOX_BINDING_PACK_D2) readonly buffer D2 { uint64_t d2[]; };
layout(std430, set = 0, binding = VOX_BINDING_PACK_MASKS) writeonly buffer Masks { uint masks[]; };
layout(std430, set = 0, binding = VOX_BINDING_PACK_OFFSETS) writeonly buffer Offsets { uint offsets[]; };
layout(std430, set = 0, binding = VOX_BINDING_PACK_VALUES) writeonly buffer Packed { uint64_t packed[]; };
layout(std430, set = 0, binding = VOX_BINDING_PACK_COUNT) buffer Count { uint count[]; };

layout(push_constant) uniform Params { SdfPackPushConstants pc; };

shared uint rowCount[64];
shared uint words[16];
shared uint base;

void main()
{
    const uint brick = gl_WorkGroupID.y * pc.groupsX + gl_WorkGroupID.x;
    if (brick >= pc.brickCount)
        return;
    const uint t = gl_LocalInvocationID.x;
    const double hw2 = packDouble2x32(uvec2(pc.hw2Lo, pc.hw2Hi));
    uint flags = 0u;
    uint64_t v[8];
    for (uint k = 0u; k < 8u; ++k)
    {
        v[k] = d2[brick * 512u + t * 8u + k];
        // All-ones bits (never written: no triangle came below hw^2) are a NaN and fail the test.
        if (uint64BitsToDouble(v[k]) < hw2)
            flags |= 1u << k;
    }
    rowCount[t] = bitCount(flags);
    if (t < 16u)
        words[t] = 0u;
    barrier();
    atomicOr(words[t >> 2], flags << ((t & 3u) * 8u));
    if (t == 0u)
    {
        uint total = 0u;
        for (uint i = 0u; i < 64u; ++i)
        {
            const uint c = rowCount[i];
            rowCount[i] = total;
            total += c;
        }
        base = total > 0u ? atomicAdd(count[0], total) : 0u;
    }
    barrier();
    if (t < 16u)
        masks[brick * 16u + t] = words[t];
    if (t == 0u)
        offsets[brick] = base;
    uint at = base + rowCount[t];
    for (uint k = 0u; k < 8u; ++k)
        if ((flags & (1u << k)) != 0u)
            packed[at++] = v[k];
}
