#version 450
#extension GL_GOOGLE_include_directive : require
#define VOX_ATTRIBUTES 1
#include "voxelize_common.glsl"
#include "voxelize_exact.glsl"
#include "attributes.glsl"

// The attribute pass: one workgroup per (tile, triangle) entry of the tile's lists, whichever path (rasterizer or
// compute pass) drew the triangle's voxels; its invocations stride over the pixels of the triangle's
// dominant-projection bounding box within the tile and run the exact per-pixel work (voxelize_exact.glsl), whose
// emitVoxel here adds the triangle's part to each voxel's sums (attributes.glsl). A compute pass rather than a
// fragment-stage variant: the per-voxel clipping in double precision ran ~70x slower as a fragment shader on
// lavapipe, and a workgroup per triangle spreads large triangles over many invocations on a GPU.
layout(local_size_x_id = VOX_SPEC_ATTR_GROUP) in;

void main()
{
    const uint entry = gl_WorkGroupID.x;
    if (entry >= pc.listCount)
        return;
    const uint t = tileList[pc.listBase + entry] - pc.triBase;
    const ExactTri T = loadExactTri(t);
    const int au = (T.lo.w + 1) % 3;
    const int av = (T.lo.w + 2) % 3;
    const int u0 = max(T.lo[au], pc.tileOrigin[au]);
    const int u1 = min(T.hi[au], pc.tileOrigin[au] + pc.tileDims[au] - 1);
    const int v0 = max(T.lo[av], pc.tileOrigin[av]);
    const int v1 = min(T.hi[av], pc.tileOrigin[av] + pc.tileDims[av] - 1);
    if (u1 < u0 || v1 < v0)
        return;
    const uint height = uint(v1 - v0 + 1);
    const uint area = uint(u1 - u0 + 1) * height;
    for (uint i = gl_LocalInvocationID.x; i < area; i += gl_WorkGroupSize.x)
        voxelizeExactPixel(T, u0 + int(i / height), v0 + int(i % height));
}
