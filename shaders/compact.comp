#version 450
#extension GL_GOOGLE_include_directive : require
#include "interface.h"
// Brick compaction after a tile's draws: lists the non-empty 8^3 bricks of the tile's bit buffer, so only
// those cross to the host (the readback then follows the surface, not the tile's volume). Slots are taken
// with an atomic counter, so the order varies from run to run; the host sorts bricks afterwards.
layout(local_size_x = VOX_WORKGROUP_SIZE) in;

layout(std430, set = 0, binding = VOX_BINDING_COMPACT_BITS) readonly buffer Bits { uint bits[]; };
// compact[0]: bricks found (may exceed the capacity: the host then reads the whole tile instead);
// then VOX_COMPACT_SLOT_WORDS words a slot: brick index within the tile, its VOX_BRICK_WORDS words.
layout(std430, set = 0, binding = VOX_BINDING_COMPACT_OUT) buffer Compact { uint compact[]; };

layout(push_constant) uniform Params { CompactPushConstants pc; };

void main()
{
    const uint b = gl_GlobalInvocationID.x;
    if (b >= pc.brickCount)
        return;
    uint words[VOX_BRICK_WORDS];
    uint any = 0u;
    for (int i = 0; i < VOX_BRICK_WORDS; ++i)
    {
        words[i] = bits[b * uint(VOX_BRICK_WORDS) + uint(i)];
        any |= words[i];
    }
    if (any == 0u)
        return;
    const uint slot = atomicAdd(compact[0], 1u);
    if (slot >= pc.capacity)
        return;
    const uint base = 1u + slot * uint(VOX_COMPACT_SLOT_WORDS);
    compact[base] = b;
    for (int i = 0; i < VOX_BRICK_WORDS; ++i)
        compact[base + 1u + uint(i)] = words[i];
}
