#version 450
#extension GL_GOOGLE_include_directive : require
#include "voxelize_common.glsl"
#include "voxelize_exact.glsl"

void emitVoxel(in ExactTri T, ivec3 p)
{
    setVoxel(p);
}

// Writes bit-packed occupancy for one pixel of a triangle's dominant projection: the voxels of the pixel's
// depth column that the mode selects. edge/hw: voxelizeExactPixel (voxelize_exact.glsl); none/msaa: the
// voxel at the plane's depth under the pixel centre or under each covered sample.
layout(location = 0) flat in uint iTri;

layout(constant_id = VOX_SPEC_SAMPLES) const int kSamples = 1;

// Vulkan standard sample locations (spec table "Standard sample locations"), pixel-relative.
const vec2 kLoc2[2] = vec2[](vec2(0.75, 0.75), vec2(0.25, 0.25));
const vec2 kLoc4[4] = vec2[](vec2(0.375, 0.125), vec2(0.875, 0.375), vec2(0.125, 0.625), vec2(0.625, 0.875));
const vec2 kLoc8[8] = vec2[](vec2(0.5625, 0.3125), vec2(0.4375, 0.6875), vec2(0.8125, 0.5625), vec2(0.3125, 0.1875),
                             vec2(0.1875, 0.8125), vec2(0.0625, 0.4375), vec2(0.6875, 0.9375), vec2(0.9375, 0.0625));
const vec2 kLoc16[16] = vec2[](vec2(0.5625, 0.5625), vec2(0.4375, 0.3125), vec2(0.3125, 0.625), vec2(0.75, 0.4375),
                               vec2(0.1875, 0.375), vec2(0.625, 0.8125), vec2(0.8125, 0.6875), vec2(0.6875, 0.1875),
                               vec2(0.375, 0.875), vec2(0.5, 0.0625), vec2(0.25, 0.125), vec2(0.125, 0.75),
                               vec2(0.0, 0.5), vec2(0.9375, 0.25), vec2(0.875, 0.9375), vec2(0.0625, 0.0));

vec2 sampleLocation(int s)
{
    if (kSamples == 2)
        return kLoc2[s];
    if (kSamples == 4)
        return kLoc4[s];
    if (kSamples == 8)
        return kLoc8[s];
    if (kSamples == 16)
        return kLoc16[s];
    return vec2(0.5);
}

void main()
{
    const uint t = iTri;
    const ivec4 lo = tris[t].lo;
    const int w = lo.w;
    const int au = (w + 1) % 3;
    const int av = (w + 2) % 3;
    const ivec2 pix = ivec2(gl_FragCoord.xy);
    const int u = pc.tileOrigin[au] + pix.x;
    const int v = pc.tileOrigin[av] + pix.y;
    if (kMode == VOX_MODE_EDGE || kMode == VOX_MODE_HW)
    {
        voxelizeExactPixel(loadExactTri(t), u, v);
        return;
    }
    const ivec4 hi = tris[t].hi;
    if (u < lo[au] || u > hi[au] || v < lo[av] || v > hi[av])
        return;
    const vec4 n = tris[t].normal;
    const float nu = n[au];
    const float nv = n[av];
    const float nw = n[w];
    const float pu = float(u - lo[au]);
    const float pv = float(v - lo[av]);
    // Plane depth (relative to lo[w]) at the pixel's corner (pu, pv) and its slopes.
    const float d0 = (tris[t].plane.y - nu * pu - nv * pv) / nw;
    const float du = -nu / nw;
    const float dv = -nv / nw;
    ivec3 p;
    p[au] = u;
    p[av] = v;
    const int count = kMode == VOX_MODE_NONE ? 1 : kSamples;
    for (int s = 0; s < count; ++s)
    {
        if (kMode == VOX_MODE_MSAA && (gl_SampleMaskIn[0] & (1 << s)) == 0)
            continue;
        const vec2 loc = kMode == VOX_MODE_NONE ? vec2(0.5) : sampleLocation(s);
        const float depth = d0 + loc.x * du + loc.y * dv;
        p[w] = clamp(lo[w] + int(floor(depth)), lo[w], hi[w]);
        setVoxel(p);
    }
}
