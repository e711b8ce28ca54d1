#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_EXT_shader_atomic_int64 : require
#include "interface.h"
// The distance pass (--sdf on a GPU): one workgroup per (tile, triangle) pair of core/distance.cpp's band; its
// invocations stride over the voxels of the triangle's band box within the tile, take the squared distance from
// each centre to the triangle and keep the least with a 64-bit atomicMin on its bits (squared distances are >= 0,
// whose bits order as their values). Every expression is the CPU's (core/distance.cpp: the triangle's frame for a
// flat one, Ericson's closest point for a sliver), in the CPU's order and in double precision, "precise" (no fused
// multiply-adds), so the squared distances are the CPU's bit for bit where the device's double arithmetic is IEEE.
// A flat triangle's voxels are also those the CPU visits: the depths its column's bound lets through (columnReach),
// since a centre the bound drops may lie within rounding of the band's edge and still compute below hw^2.
layout(local_size_x = VOX_WORKGROUP_SIZE) in;

layout(std430, set = 0, binding = VOX_BINDING_SDF_TRIS) readonly buffer Tris { double tri[]; };
layout(std430, set = 0, binding = VOX_BINDING_SDF_PAIRS) readonly buffer Pairs { uint pairs[]; };
layout(std430, set = 0, binding = VOX_BINDING_SDF_TILES) readonly buffer Tiles { ivec4 tiles[]; };
layout(std430, set = 0, binding = VOX_BINDING_SDF_TOUCHED) readonly buffer Touched { uvec2 touched[]; };
layout(std430, set = 0, binding = VOX_BINDING_SDF_D2) buffer D2 { uint64_t d2[]; };

layout(push_constant) uniform Params { SdfPushConstants pc; };

double at(uint base, int i) { return tri[base + uint(i)]; }
dvec3 at3(uint base, int i) { return dvec3(tri[base + uint(i)], tri[base + uint(i) + 1u], tri[base + uint(i) + 2u]); }

// core/distance.cpp planarDistance2.
double planarDistance2(uint base, double s, double t)
{
    precise double nearest = uint64BitsToDouble(0x7ff0000000000000ul), outside = -nearest;
    for (int i = 0; i < 3; ++i)
    {
        const double su = at(base, VOX_SDF_TRI_PLANAR + i), sv = at(base, VOX_SDF_TRI_PLANAR + 3 + i);
        const double du = at(base, VOX_SDF_TRI_PLANAR + 6 + i), dv = at(base, VOX_SDF_TRI_PLANAR + 9 + i);
        const double len = at(base, VOX_SDF_TRI_PLANAR + 12 + i);
        precise double ps = s - su, pt = t - sv;
        precise double across = ps * dv - pt * du;
        precise double along = ps * du + pt * dv;
        precise double beyond = max(max(0.0lf, -along), along - len);
        outside = max(outside, across);
        nearest = min(nearest, across * across + beyond * beyond);
    }
    return outside <= 0.0lf ? 0.0lf : nearest;
}

double dot3(dvec3 x, dvec3 y)
{
    precise double r = x.x * y.x + x.y * y.y + x.z * y.z;
    return r;
}
double dist2(dvec3 p, dvec3 q)
{
    precise dvec3 d = dvec3(p.x - q.x, p.y - q.y, p.z - q.z);
    return dot3(d, d);
}
dvec3 along3(dvec3 o, dvec3 d, double t)
{
    precise dvec3 r = dvec3(o.x + t * d.x, o.y + t * d.y, o.z + t * d.z);
    return r;
}
dvec3 sub3(dvec3 x, dvec3 y)
{
    precise dvec3 r = dvec3(x.x - y.x, x.y - y.y, x.z - y.z);
    return r;
}

// core/distance.cpp pointTriangleDistance2 (Ericson 5.1.5).
double pointTriangleDistance2(dvec3 p, dvec3 a, dvec3 b, dvec3 c)
{
    const dvec3 ab = sub3(b, a), ac = sub3(c, a), ap = sub3(p, a);
    precise double d1 = dot3(ab, ap), d2 = dot3(ac, ap);
    if (d1 <= 0.0lf && d2 <= 0.0lf)
        return dist2(p, a);
    const dvec3 bp = sub3(p, b);
    precise double d3 = dot3(ab, bp), d4 = dot3(ac, bp);
    if (d3 >= 0.0lf && d4 <= d3)
        return dist2(p, b);
    precise double vc = d1 * d4 - d3 * d2;
    if (vc <= 0.0lf && d1 >= 0.0lf && d3 <= 0.0lf)
        return dist2(p, along3(a, ab, d1 / (d1 - d3)));
    const dvec3 cp = sub3(p, c);
    precise double d5 = dot3(ab, cp), d6 = dot3(ac, cp);
    if (d6 >= 0.0lf && d5 <= d6)
        return dist2(p, c);
    precise double vb = d5 * d2 - d1 * d6;
    if (vb <= 0.0lf && d2 >= 0.0lf && d6 <= 0.0lf)
        return dist2(p, along3(a, ac, d2 / (d2 - d6)));
    precise double va = d3 * d6 - d5 * d4;
    if (va <= 0.0lf && (d4 - d3) >= 0.0lf && (d5 - d6) >= 0.0lf)
        return dist2(p, along3(b, sub3(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6))));
    precise double denom = 1.0lf / (va + vb + vc);
    precise double v = vb * denom, w = vc * denom;
    precise dvec3 q = dvec3(a.x + ab.x * v + ac.x * w, a.y + ab.y * v + ac.y * w, a.z + ab.z * v + ac.z * w);
    return dist2(p, q);
}

// A flat triangle's frame, its dominant axis w (u, v the others) and the constants of its column bound, as
// distanceTileTriangle takes them.
struct Frame
{
    dvec3 a, e0, e1, n;
    int w, u, v;
    double nw, m, toPlane; // |n_w|, how fast a column moves along the plane, -1 / n_w
};

Frame loadFrame(uint base)
{
    Frame f;
    f.a = at3(base, VOX_SDF_TRI_A);
    f.e0 = at3(base, VOX_SDF_TRI_AXIS);
    f.e1 = at3(base, VOX_SDF_TRI_AXIS + 3);
    f.n = at3(base, VOX_SDF_TRI_AXIS + 6);
    const dvec3 n = f.n;
    f.w = abs(n[0]) >= abs(n[1]) && abs(n[0]) >= abs(n[2]) ? 0 : (abs(n[1]) >= abs(n[2]) ? 1 : 2);
    f.u = (f.w + 1) % 3;
    f.v = (f.w + 2) % 3;
    precise double nw = abs(n[f.w]);
    precise double m = sqrt(max(0.0lf, 1.0lf - nw * nw));
    precise double toPlane = -1.0lf / n[f.w];
    f.nw = nw;
    f.m = m;
    f.toPlane = toPlane;
    return f;
}

// Column i's (its u, v) frame coordinates at depth coordinate 0.
struct Column
{
    double bs, bt, bh;
};

Column columnAt(Frame f, ivec3 i)
{
    const int w = f.w, u = f.u, v = f.v;
    precise double ru = double(i[u]) + 0.5lf - f.a[u];
    precise double rv = double(i[v]) + 0.5lf - f.a[v];
    precise double bs = f.e0[u] * ru + f.e0[v] * rv - f.e0[w] * f.a[w];
    precise double bt = f.e1[u] * ru + f.e1[v] * rv - f.e1[w] * f.a[w];
    precise double bh = f.n[u] * ru + f.n[v] * rv - f.n[w] * f.a[w];
    return Column(bs, bt, bh);
}

// The depths [first, last] of a column that distanceTileTriangle visits in the box [lo, hi] (the band box within the
// tile): the centres within the reach of the column's point on the plane, none where the column stays beyond the
// half width. Its expressions in its order.
ivec2 columnReach(uint base, Frame f, Column c, ivec3 lo, ivec3 hi, double hw)
{
    const int w = f.w;
    const double nw = f.nw, m = f.m;
    precise double onPlane = c.bh * f.toPlane;
    precise double g2 = planarDistance2(base, c.bs + f.e0[w] * onPlane, c.bt + f.e1[w] * onPlane);
    precise double g = sqrt(g2);
    precise double slanted = g * m + sqrt(max(0.0lf, hw * hw - g2 * nw * nw));
    precise double reach = g >= m * hw / nw ? slanted : hw / nw;
    const double k0 = min(max(ceil(onPlane - reach - 0.5lf), double(lo[w])), double(hi[w]) + 1.0lf);
    const double k1 = min(max(floor(onPlane + reach - 0.5lf), double(lo[w]) - 1.0lf), double(hi[w]));
    precise double beyond = g2 * nw * nw;
    precise double hw2 = hw * hw;
    return ivec2(int(k0), beyond >= hw2 ? int(k0) - 1 : int(k1));
}

// The squared distance from the centre at depth k of a column to a flat triangle, as the CPU's column loop takes it.
double flatDistance2(uint base, Frame f, Column col, int k)
{
    precise double c = double(k) + 0.5lf;
    precise double h = col.bh + f.n[f.w] * c;
    precise double s = col.bs + f.e0[f.w] * c;
    precise double t = col.bt + f.e1[f.w] * c;
    precise double h2 = h * h;
    precise double d = h2 + planarDistance2(base, s, t);
    return d;
}

void main()
{
    const uint pair = gl_WorkGroupID.y * pc.groupsX + gl_WorkGroupID.x;
    if (pair >= pc.pairCount)
        return;
    const uint base = pairs[pair * 2u] * uint(VOX_SDF_TRI_DOUBLES);
    const uint tile = pairs[pair * 2u + 1u];
    const ivec4 origin = tiles[tile];
    const uvec2 mask = touched[tile];
    ivec3 lo, hi;
    for (int k = 0; k < 3; ++k)
    {
        lo[k] = max(int(at(base, VOX_SDF_TRI_LO + k)), origin[k]);
        hi[k] = min(int(at(base, VOX_SDF_TRI_HI + k)), origin[k] + VOX_SDF_TILE - 1);
    }
    if (any(greaterThan(lo, hi)))
        return;
    const bool planar = at(base, VOX_SDF_TRI_FLAT) != 0.0lf;
    const double hw = packDouble2x32(uvec2(pc.hwLo, pc.hwHi));
    precise double hw2 = hw * hw;
    Frame frame;
    if (planar)
        frame = loadFrame(base);
    const ivec3 ext = hi - lo + 1;
    const uint count = uint(ext.x * ext.y * ext.z);
    for (uint idx = gl_LocalInvocationID.x; idx < count; idx += gl_WorkGroupSize.x)
    {
        const int z = int(idx % uint(ext.z)), y = int(idx / uint(ext.z) % uint(ext.y));
        const int x = int(idx / uint(ext.z * ext.y));
        const ivec3 i = lo + ivec3(x, y, z);
        double d;
        if (planar)
        {
            const Column column = columnAt(frame, i);
            const ivec2 reach = columnReach(base, frame, column, lo, hi, hw);
            if (i[frame.w] < reach.x || i[frame.w] > reach.y)
                continue;
            d = flatDistance2(base, frame, column, i[frame.w]);
        }
        else
            d = pointTriangleDistance2(dvec3(i) + 0.5lf, at3(base, VOX_SDF_TRI_P), at3(base, VOX_SDF_TRI_P + 3),
                                       at3(base, VOX_SDF_TRI_P + 6));
        if (!(d < hw2))
            continue;
        // The voxel's brick among the tile's touched ones (the ranks of the set bits below its own).
        const ivec3 local = i - origin.xyz;
        const int bit = ((local.x >> 3) * 4 + (local.y >> 3)) * 4 + (local.z >> 3);
        const uint below = bit < 32 ? bitCount(mask.x & ((1u << bit) - 1u))
                                    : bitCount(mask.x) + bitCount(mask.y & ((1u << (bit - 32)) - 1u));
        const uint brick = uint(origin.w) + below - pc.brickBase;
        const uint voxel = uint(((local.x & 7) * 8 + (local.y & 7)) * 8 + (local.z & 7));
        atomicMin(d2[brick * 512u + voxel], doubleBitsToUint64(d));
    }
}
