#version 450
#extension GL_GOOGLE_include_directive : require
#include "voxelize_common.glsl"
#include "voxelize_exact.glsl"

void emitVoxel(in ExactTri T, ivec3 p)
{
    setVoxel(p);
}

// The compute half of the hybrid pipeline (Rauwendaal & Bailey 2013): one invocation per small triangle of a
// tile's list walks the pixels of the triangle's dominant-projection bounding box within the tile and runs
// the fragment stage's exact per-pixel work on each. For triangles a few pixels across this skips the
// rasterizer's per-primitive cost (vertex pulling, geometry stage, setup), which dominates there; large
// triangles stay on the rasterizer. Exact modes only: the voxels are those the fragment stage would write.
layout(local_size_x = VOX_WORKGROUP_SIZE) in;

void main()
{
    const uint entry = gl_GlobalInvocationID.x;
    if (entry >= pc.listCount)
        return;
    const uint t = tileList[pc.listBase + entry] - pc.triBase;
    const ExactTri T = loadExactTri(t);
    const ivec4 lo = T.lo;
    const ivec4 hi = T.hi;
    const int au = (lo.w + 1) % 3;
    const int av = (lo.w + 2) % 3;
    const int u0 = max(lo[au], pc.tileOrigin[au]);
    const int u1 = min(hi[au], pc.tileOrigin[au] + pc.tileDims[au] - 1);
    const int v0 = max(lo[av], pc.tileOrigin[av]);
    const int v1 = min(hi[av], pc.tileOrigin[av] + pc.tileDims[av] - 1);
    // One loop over the box's pixels rather than two nested: neighbouring invocations (similar areas, the
    // host sorts the list by area) then stay in step.
    // (u, v) stepped incrementally: a vector integer division per pixel costs more than the pixel on a CPU device.
    const int area = (u1 - u0 + 1) * (v1 - v0 + 1);
    int u = u0, v = v0;
    for (int i = 0; i < area; ++i)
    {
        voxelizeExactPixel(T, u, v);
        if (++v > v1)
        {
            v = v0;
            ++u;
        }
    }
}
