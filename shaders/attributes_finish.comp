#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#define VOX_ATTRIBUTES 1
#include "interface.h"

// The attribute pass's last step: each voxel's sums (AttrAccum, 128 bytes) into its finished values (AttrFinished,
// 32 bytes), so the host reads back a quarter of the bytes and does no per-voxel arithmetic. The expressions are
// vox::finishColor's and vox::finishNormal's (core/attributes.cpp) in double precision in the same order ("precise":
// no fused multiply-adds the CPU does not make), and the material is vox::computeAttributes' rule over the voxel's
// (material, weight) pairs: the largest summed weight, ties to the lowest index. Voxels the pass flagged (no part of
// area, or more materials than AttrAccum holds) are marked VOX_ATTR_FLAGGED for the host's CPU rule.
// A 2-D grid of workgroups: a window's slots can outnumber 65535 workgroups of one dimension.
layout(local_size_x = VOX_WORKGROUP_SIZE) in;

layout(std430, set = 1, binding = VOX_BINDING_ATTR_ACCUM) readonly buffer Accum { AttrAccum accum[]; };
layout(std430, set = 1, binding = VOX_BINDING_ATTR_FINISHED) writeonly buffer Finished { AttrFinished finished[]; };
layout(push_constant) uniform Params { TilePushConstants pc; AttrPushConstants apc; };

const double kColorQuantum = 65535.0;

int pickMaterial(const AttrAccum a)
{
    int best = -1;
    uint64_t bestWeight = 0;
    bool found = false;
    for (int j = 0; j < VOX_ATTR_MATERIAL_SLOTS; ++j)
    {
        if (a.matKey[j] == 0u)
            continue;
        const int m = int(a.matKey[j]) - 2;
        const uint64_t w = a.matWeight[j];
        if (!found || w > bestWeight || (w == bestWeight && m < best))
        {
            best = m;
            bestWeight = w;
            found = true;
        }
    }
    return best;
}

void main()
{
    const uint s = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
    if (s >= apc.slotCount)
        return;
    const AttrAccum a = accum[s];
    AttrFinished f;
    f.color = vec4(1.0);
    f.normalX = 0.0;
    f.normalY = 0.0;
    f.normalZ = 0.0;
    if (a.weight == 0ul || (a.flags & VOX_ATTR_MATERIAL_OVERFLOW) != 0u)
    {
        f.material = VOX_ATTR_FLAGGED;
        finished[s] = f;
        return;
    }
    const double weight = double(int64_t(a.weight));
    precise const double scale = 1.0lf / (weight * kColorQuantum);
    for (int k = 0; k < 4; ++k)
    {
        precise const double c = double(int64_t(a.color[k])) * scale;
        f.color[k] = float(c);
    }
    const double n0 = double(a.normal[0]), n1 = double(a.normal[1]), n2 = double(a.normal[2]);
    precise const double len2 = n0 * n0 + n1 * n1 + n2 * n2;
    const double len = sqrt(len2);
    if (len > 0.0lf)
    {
        precise const double scale = 1.0lf / len;
        precise const double x = n0 * scale, y = n1 * scale, z = n2 * scale;
        f.normalX = float(x);
        f.normalY = float(y);
        f.normalZ = float(z);
    }
    f.material = pickMaterial(a);
    finished[s] = f;
}
