#version 450
// Brick compaction after a tile's draws: lists the non-empty 8^3 bricks of the tile's bit buffer, so only
// those cross to the host (the readback then follows the surface, not the tile's volume). Slots are taken
// with an atomic counter, so the order varies from run to run; the host sorts bricks afterwards.
layout(local_size_x = 64) in;

layout(std430, set = 0, binding = 0) readonly buffer Bits { uint bits[]; };
// out[0]: bricks found (may exceed the capacity: the host then reads the whole tile instead);
// then per slot: brick index within the tile, its 16 words.
layout(std430, set = 0, binding = 1) buffer Compact { uint compact[]; };

layout(push_constant) uniform Params
{
    uint brickCount;
    uint capacity; // slots that fit in Compact
} pc;

void main()
{
    const uint b = gl_GlobalInvocationID.x;
    if (b >= pc.brickCount)
        return;
    uint words[16];
    uint any = 0u;
    for (int i = 0; i < 16; ++i)
    {
        words[i] = bits[b * 16u + uint(i)];
        any |= words[i];
    }
    if (any == 0u)
        return;
    const uint slot = atomicAdd(compact[0], 1u);
    if (slot >= pc.capacity)
        return;
    const uint base = 1u + slot * 17u;
    compact[base] = b;
    for (int i = 0; i < 16; ++i)
        compact[base + 1u + uint(i)] = words[i];
}
