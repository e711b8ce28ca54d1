#version 450
#extension GL_GOOGLE_include_directive : require
#include "voxelize_common.glsl"

// One input point per triangle (vertex pulling from the record buffer). Emits the triangle projected along
// its dominant axis onto the tile's face, in pixels = voxels. For the edge mode the emitted polygon is the
// Minkowski sum of the triangle and a pixel-sized square (GPU Gems 2, ch. 42, without the acute-angle
// spikes of plain edge offsetting): every pixel whose square the triangle touches has its centre inside.
layout(points) in;
layout(triangle_strip, max_vertices = 7) out;
layout(location = 0) flat out uint oTri;

// Half a pixel, plus margin for the rasterizer's vertex snapping (8 sub-pixel bits on lavapipe and NVIDIA):
// extra pixels cost a few culled fragments, missing ones would cost voxels.
const float kHalf = 0.5 + 1.0 / 64.0;
const float kSpike = 3.0;

vec2 toClip(vec2 p)
{
    return p * (2.0 / float(pc.tileDims.w)) - 1.0;
}

int quadrant(vec2 n)
{
    return n.x >= 0.0 ? (n.y >= 0.0 ? 0 : 3) : (n.y >= 0.0 ? 1 : 2);
}

vec2 corner(int q)
{
    return vec2((q == 0 || q == 3) ? kHalf : -kHalf, q < 2 ? kHalf : -kHalf);
}

void emitPolygon(vec2 poly[7], int count, uint tri)
{
    // Convex polygon -> strip: 0, 1, n-1, 2, n-2, ...
    for (int k = 0; k < count; ++k)
    {
        const int idx = (k & 1) == 1 ? (k + 1) / 2 : (count - k / 2) % count;
        gl_Position = vec4(toClip(poly[idx]), 0.5, 1.0);
        oTri = tri;
        EmitVertex();
    }
    EndPrimitive();
}

void main()
{
    const uint tri = tileList[pc.listBase + uint(gl_PrimitiveIDIn)] - pc.triBase;
    const ivec4 lo = tris[tri].lo;
    const int w = lo.w;
    const int au = (w + 1) % 3;
    const int av = (w + 2) % 3;
    vec2 p[3];
    for (int i = 0; i < 3; ++i)
    {
        const vec4 r = tris[tri].vert[i];
        p[i] = vec2(float(lo[au] - pc.tileOrigin[au]) + r[au], float(lo[av] - pc.tileOrigin[av]) + r[av]);
    }
    vec2 poly[7];
    if (kMode != VOX_MODE_EDGE)
    {
        poly[0] = p[0];
        poly[1] = p[1];
        poly[2] = p[2];
        emitPolygon(poly, 3, tri);
        return;
    }
    const float cr = (p[1].x - p[0].x) * (p[2].y - p[0].y) - (p[1].y - p[0].y) * (p[2].x - p[0].x);
    if (cr < 0.0)
    {
        const vec2 t = p[1];
        p[1] = p[2];
        p[2] = t;
    }
    vec2 nrm[3];
    for (int i = 0; i < 3; ++i)
    {
        const vec2 d = p[(i + 1) % 3] - p[i];
        nrm[i] = vec2(d.y, -d.x); // outward for a counter-clockwise triangle
    }
    // Fat triangles: GPU Gems 2's dilation, three vertices where the offset edges meet (each edge moved out by
    // the square's support h(|n.x| + |n.y|)); it contains the Minkowski sum. Where a sharp corner would
    // throw a long spike (more than kSpike pixels), emit the exact Minkowski polygon instead (up to 7
    // vertices): more geometry, far fewer wasted fragments.
    bool fat = cr != 0.0;
    for (int i = 0; i < 3 && fat; ++i)
    {
        const vec2 n1 = nrm[(i + 2) % 3];
        const vec2 n2 = nrm[i];
        const float s1 = kHalf * (abs(n1.x) + abs(n1.y));
        const float s2 = kHalf * (abs(n2.x) + abs(n2.y));
        const float det = n1.x * n2.y - n2.x * n1.y;
        const vec2 delta = vec2(s1 * n2.y - s2 * n1.y, n1.x * s2 - n2.x * s1) / det;
        poly[i] = p[i] + delta;
        fat = det > 0.0 && dot(delta, delta) <= kSpike * kSpike;
    }
    if (fat)
    {
        emitPolygon(poly, 3, tri);
        return;
    }
    int count = 0;
    bool ok = cr != 0.0;
    for (int i = 0; i < 3 && ok; ++i)
    {
        int q = quadrant(nrm[(i + 2) % 3]);
        const int qEnd = quadrant(nrm[i]);
        for (int step = 0; step < 4; ++step)
        {
            if (count == 7)
            {
                ok = false;
                break;
            }
            poly[count++] = p[i] + corner(q);
            if (q == qEnd)
                break;
            q = (q + 1) & 3;
        }
    }
    if (!ok || count < 3)
    {
        // Rounding made the orientation unreliable (a needle): its expanded bounding box is a safe superset.
        const vec2 mn = min(min(p[0], p[1]), p[2]) - vec2(kHalf);
        const vec2 mx = max(max(p[0], p[1]), p[2]) + vec2(kHalf);
        poly[0] = mn;
        poly[1] = vec2(mx.x, mn.y);
        poly[2] = mx;
        poly[3] = vec2(mn.x, mx.y);
        count = 4;
    }
    emitPolygon(poly, count, tri);
}
