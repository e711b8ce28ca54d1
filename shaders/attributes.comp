#version 450
#extension GL_GOOGLE_include_directive : require
#define VOX_ATTRIBUTES 1
#include "voxelize_common.glsl"
#include "voxelize_exact.glsl"
#include "attributes.glsl"

// The attribute pass over every (tile, triangle) entry of the tile's lists, whichever path (rasterizer or compute
// pass) drew the triangle's voxels: the entry's pixels of its dominant-projection bounding box within the tile, in
// pieces of at most pc.groupPixels, one workgroup a piece (the host's table, gpu/attribute_pass.cpp
// attributeGroups), its invocations striding over the piece and running the exact per-pixel work
// (voxelize_exact.glsl), whose emitVoxel here adds the triangle's part to each voxel's sums (attributes.glsl). Pieces
// spread a large triangle over many workgroups, and bound each invocation's pixels (a CPU driver ends an
// invocation's loop after 65535 iterations). A compute pass rather than a fragment-stage variant: the per-voxel
// clipping in double precision ran ~70x slower as a fragment shader on lavapipe.
layout(local_size_x_id = VOX_SPEC_ATTR_GROUP) in;

void main()
{
    if (gl_WorkGroupID.x >= pc.listCount)
        return;
    const uvec2 group = attrGroups[pc.listBase + gl_WorkGroupID.x];
    const uint t = tileList[group.x] - pc.triBase;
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
    const uint end = min(area, group.y + pc.groupPixels);
    for (uint i = group.y + gl_LocalInvocationID.x; i < end; i += gl_WorkGroupSize.x)
        voxelizeExactPixel(T, u0 + int(i / height), v0 + int(i % height));
}
