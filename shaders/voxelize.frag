#version 450
#extension GL_GOOGLE_include_directive : require
#include "voxelize_common.glsl"

// Writes bit-packed occupancy for one pixel of a triangle's dominant projection: the voxels of the pixel's
// depth column that the mode selects. edge/hw: every voxel of the column the plane can cross (at most four
// with the slack) passes the exact Schwarz-Seidel test, evaluated exactly as vox::overlaps() on the CPU.
layout(location = 0) flat in uint iTri;

layout(constant_id = 1) const int kSamples = 1;

// Vulkan standard sample locations (spec table "Standard sample locations"), pixel-relative.
const vec2 kLoc2[2] = vec2[](vec2(0.75, 0.75), vec2(0.25, 0.25));
const vec2 kLoc4[4] = vec2[](vec2(0.375, 0.125), vec2(0.875, 0.375), vec2(0.125, 0.625), vec2(0.625, 0.875));
const vec2 kLoc8[8] = vec2[](vec2(0.5625, 0.3125), vec2(0.4375, 0.6875), vec2(0.8125, 0.5625), vec2(0.3125, 0.1875),
                             vec2(0.1875, 0.8125), vec2(0.0625, 0.4375), vec2(0.6875, 0.9375), vec2(0.9375, 0.0625));
const vec2 kLoc16[16] = vec2[](vec2(0.5625, 0.5625), vec2(0.4375, 0.3125), vec2(0.3125, 0.625), vec2(0.75, 0.4375),
                               vec2(0.1875, 0.375), vec2(0.625, 0.8125), vec2(0.8125, 0.6875), vec2(0.6875, 0.1875),
                               vec2(0.375, 0.875), vec2(0.5, 0.0625), vec2(0.25, 0.125), vec2(0.125, 0.75),
                               vec2(0.0, 0.5), vec2(0.9375, 0.25), vec2(0.875, 0.9375), vec2(0.0625, 0.0));

// Depth-column slack in voxels, far above the float error of the depth estimate; extra candidates are
// rejected by the exact test.
const float kSlack = 1.0 / 16.0;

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

// The exact test of vox::overlaps() (core/triangle_setup.h), split in two: the edge test of the dominant
// projection depends on the pixel alone and runs once per fragment (it also culls the dilation's extra
// pixels); the rest runs per depth candidate. Each float expression is the CPU's, in the CPU's order.
bool edgesPass(uint t, int pr, float a, float b)
{
    for (int i = 0; i < 3; ++i)
    {
        const vec4 e = tris[t].edge[pr * 3 + i];
        precise float f = e.x * a + e.y * b + e.z;
        if (f < 0.0)
            return false;
    }
    return true;
}

bool overlapsInColumn(uint t, ivec3 p, int w, vec3 q)
{
    const ivec4 lo = tris[t].lo;
    if (p[w] < lo[w] || p[w] > tris[t].hi[w])
        return false;
    const vec4 n = tris[t].normal;
    precise float np = n.x * q.x + n.y * q.y + n.z * q.z;
    precise float a = np + n.w;
    precise float b = np + tris[t].plane.x;
    if (!((a <= 0.0 && b >= 0.0) || (a >= 0.0 && b <= 0.0)))
        return false;
    // Projections (xy, yz, zx) = 0, 1, 2; the dominant one, along w, is (w + 1) % 3 and already passed.
    const float qa[3] = float[](q.x, q.y, q.z);
    const float qb[3] = float[](q.y, q.z, q.x);
    for (int pr = 0; pr < 3; ++pr)
        if (pr != (w + 1) % 3 && !edgesPass(t, pr, qa[pr], qb[pr]))
            return false;
    return true;
}

void main()
{
    const uint t = iTri;
    const ivec4 lo = tris[t].lo;
    const ivec4 hi = tris[t].hi;
    const int w = lo.w;
    const int au = (w + 1) % 3;
    const int av = (w + 2) % 3;
    const ivec2 pix = ivec2(gl_FragCoord.xy);
    const int u = pc.tileOrigin[au] + pix.x;
    const int v = pc.tileOrigin[av] + pix.y;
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

    if (kMode == MODE_NONE || kMode == MODE_MSAA)
    {
        const int count = kMode == MODE_NONE ? 1 : kSamples;
        for (int s = 0; s < count; ++s)
        {
            if (kMode == MODE_MSAA && (gl_SampleMaskIn[0] & (1 << s)) == 0)
                continue;
            const vec2 loc = kMode == MODE_NONE ? vec2(0.5) : sampleLocation(s);
            const float depth = d0 + loc.x * du + loc.y * dv;
            p[w] = clamp(lo[w] + int(floor(depth)), lo[w], hi[w]);
            setVoxel(p);
        }
        return;
    }

    // Dominant projection (u, v) = axes (w+1, w+2) is projection number (w+1) % 3 with (a, b) = (u, v).
    if (!edgesPass(t, (w + 1) % 3, pu, pv))
        return;
    const float dLo = d0 + min(0.0, du) + min(0.0, dv) - kSlack;
    const float dHi = d0 + max(0.0, du) + max(0.0, dv) + kSlack;
    const int k0 = max(lo[w], lo[w] + int(floor(max(dLo, -1.0))));
    const int k1 = min(hi[w], lo[w] + int(floor(min(dHi, float(hi[w] - lo[w] + 1)))));
    for (int k = k0; k <= k1; ++k)
    {
        p[w] = k;
        if (overlapsInColumn(t, p, w, vec3(p - lo.xyz)))
            setVoxel(p);
    }
}
