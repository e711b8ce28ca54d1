// The exact modes' per-pixel work, shared by the fragment stage (rasterized triangles) and the compute pass
// (small triangles, voxelize_small.comp): for pixel (u, v) of triangle t's dominant projection, in grid
// voxels, every voxel of the pixel's depth column that the plane can cross (at most four with the slack)
// passes the exact Schwarz-Seidel test, evaluated exactly as vox::overlaps() on the CPU. Both callers give
// the same voxels for a pixel, so a triangle's voxels do not depend on which path ran it.
// Needs voxelize_common.glsl. The includer defines emitVoxel: the occupancy stages set the voxel's bit, the
// attribute pass (attributes.comp, attributes.glsl) adds the triangle's part in the voxel to its sums, so both
// visit exactly the same (triangle, voxel) pairs.

// Depth-column slack in voxels, far above the float error of the depth estimate; extra candidates are
// rejected by the exact test.
const float kSlack = 1.0 / 16.0;

// The fields of a record the exact test reads, held in registers for one triangle (compute) or fragment:
// the shader could not keep them across the atomic writes otherwise, since the buffers may alias.
struct ExactTri
{
    ivec4 lo;
    ivec4 hi;
    vec4 normal;
    vec4 plane;
    vec4 edge[9];
    uint index; // the record within the bound batch
};

void emitVoxel(in ExactTri T, ivec3 p);

ExactTri loadExactTri(uint t)
{
    ExactTri T;
    T.lo = tris[t].lo;
    T.hi = tris[t].hi;
    T.normal = tris[t].normal;
    T.plane = tris[t].plane;
    for (int i = 0; i < 9; ++i)
        T.edge[i] = tris[t].edge[i];
    T.index = t;
    return T;
}

// The exact test of vox::overlaps() (core/triangle_setup.h), split in two: the edge test of the dominant
// projection depends on the pixel alone and runs once per pixel (it also culls the dilation's extra
// pixels); the rest runs per depth candidate. Each float expression is the CPU's, in the CPU's order.
// The dominant axis w reaches these as a constant (voxelizeExactPixel branches on it), so every index
// below folds to a constant and the record stays in registers.
bool edgesPass(in ExactTri T, const int pr, float a, float b)
{
    for (int i = 0; i < 3; ++i)
    {
        const vec4 e = T.edge[pr * 3 + i];
        precise float f = e.x * a + e.y * b + e.z;
        if (f < 0.0)
            return false;
    }
    return true;
}

bool overlapsInColumn(in ExactTri T, ivec3 p, const int w, vec3 q)
{
    if (p[w] < T.lo[w] || p[w] > T.hi[w])
        return false;
    const vec4 n = T.normal;
    precise float np = n.x * q.x + n.y * q.y + n.z * q.z;
    precise float a = np + n.w;
    precise float b = np + T.plane.x;
    if (!((a <= 0.0 && b >= 0.0) || (a >= 0.0 && b <= 0.0)))
        return false;
    // Projections (xy, yz, zx) = 0, 1, 2; the dominant one, along w, is (w + 1) % 3 and already passed.
    return (w == 2 || edgesPass(T, 0, q.x, q.y)) && (w == 0 || edgesPass(T, 1, q.y, q.z)) &&
           (w == 1 || edgesPass(T, 2, q.z, q.x));
}

void voxelizeExactPixelAxis(in ExactTri T, const int w, int u, int v)
{
    const int au = (w + 1) % 3;
    const int av = (w + 2) % 3;
    const ivec4 lo = T.lo;
    const ivec4 hi = T.hi;
    if (u < lo[au] || u > hi[au] || v < lo[av] || v > hi[av])
        return;
    const float pu = float(u - lo[au]);
    const float pv = float(v - lo[av]);
    // Dominant projection (u, v) = axes (w+1, w+2) is projection number (w+1) % 3 with (a, b) = (u, v).
    if (!edgesPass(T, (w + 1) % 3, pu, pv))
        return;
    const vec4 n = T.normal;
    const float nu = n[au];
    const float nv = n[av];
    const float nw = n[w];
    // Plane depth (relative to lo[w]) at the pixel's corner (pu, pv) and its slopes.
    const float d0 = (T.plane.y - nu * pu - nv * pv) / nw;
    const float du = -nu / nw;
    const float dv = -nv / nw;
    const float dLo = d0 + min(0.0, du) + min(0.0, dv) - kSlack;
    const float dHi = d0 + max(0.0, du) + max(0.0, dv) + kSlack;
    const int k0 = max(lo[w], lo[w] + int(floor(max(dLo, -1.0))));
    const int k1 = min(hi[w], lo[w] + int(floor(min(dHi, float(hi[w] - lo[w] + 1)))));
    ivec3 p;
    p[au] = u;
    p[av] = v;
    for (int k = k0; k <= k1; ++k)
    {
        p[w] = k;
        if (overlapsInColumn(T, p, w, vec3(p - lo.xyz)))
            emitVoxel(T, p);
    }
}

// Pixel (u, v) of the triangle's dominant projection, in grid voxels; pixels outside the triangle's
// bounding box write nothing.
void voxelizeExactPixel(in ExactTri T, int u, int v)
{
    if (T.lo.w == 0)
        voxelizeExactPixelAxis(T, 0, u, v);
    else if (T.lo.w == 1)
        voxelizeExactPixelAxis(T, 1, u, v);
    else
        voxelizeExactPixelAxis(T, 2, u, v);
}
