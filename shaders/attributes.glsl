// The attribute pass's emitVoxel (attributes.comp): for each (triangle, voxel) pair the exact test passes, the
// triangle's part in the voxel is weighed and sampled by the reference rule (core/attributes.cpp) and added to the
// voxel's fixed-point sums with 64-bit integer atomics, so the sums do not depend on the order pairs arrive in.
// Every expression below is the CPU's, in the CPU's order and in double precision ("precise": no contraction into
// fused multiply-adds the CPU does not make), so both sides weigh and sample alike. Voxels only touched (no part of
// area) and voxels with more materials than AttrAccum holds are counted and flagged; the host recomputes those
// by the CPU rule.
// Needs voxelize_common.glsl and voxelize_exact.glsl.

layout(std430, set = 1, binding = VOX_BINDING_ATTR_SLOTS) readonly buffer SlotStarts { uint slotStart[]; };
layout(std430, set = 1, binding = VOX_BINDING_ATTR_TRIS) readonly buffer AttrTris { AttrTri attrTris[]; };
layout(std430, set = 1, binding = VOX_BINDING_ATTR_MATERIALS) readonly buffer Materials { AttrMaterial materials[]; };
layout(std430, set = 1, binding = VOX_BINDING_ATTR_LUT) readonly buffer SrgbLut { float srgbLut[256]; };
layout(std430, set = 1, binding = VOX_BINDING_ATTR_TEXELS) readonly buffer Texels { uint texels[]; };
layout(std430, set = 1, binding = VOX_BINDING_ATTR_UV) readonly buffer CornerUv { float cornerUv[]; };
layout(std430, set = 1, binding = VOX_BINDING_ATTR_COLORS) readonly buffer CornerColor { float cornerColor[]; };
layout(std430, set = 1, binding = VOX_BINDING_ATTR_ACCUM) buffer Accum { AttrAccum accum[]; };

const double kAreaQuantum = 16777216.0;
const double kColorQuantum = 65535.0;

int64_t roundToInt(double x)
{
    return x >= 0.0lf ? int64_t(x + 0.5lf) : -int64_t(-x + 0.5lf);
}

// The slot window index of voxel p, if the tile holds it and it lies in this pass's window.
bool attrSlot(ivec3 p, out uint local)
{
    const ivec3 l = p - pc.tileOrigin.xyz;
    if (any(lessThan(l, ivec3(0))) || any(greaterThanEqual(l, pc.tileDims.xyz)))
        return false;
    const int kLog2 = VOX_BRICK_LOG2;
    const int kMask = (1 << kLog2) - 1;
    const ivec3 bd = pc.tileDims.xyz >> kLog2;
    const uint brick = uint(((l.x >> kLog2) * bd.y + (l.y >> kLog2)) * bd.z + (l.z >> kLog2));
    const uint first = slotStart[brick];
    if (first == VOX_NO_SLOT)
        return false;
    const uint bit = uint(((l.x & kMask) << (2 * kLog2)) | ((l.y & kMask) << kLog2) | (l.z & kMask));
    const uint base = brick * uint(VOX_BRICK_WORDS);
    const uint word = bits[base + (bit >> 5)];
    if (((word >> (bit & 31u)) & 1u) == 0u)
        return false;
    uint rank = uint(bitCount(word & ((1u << (bit & 31u)) - 1u)));
    for (uint w = 0u; w < (bit >> 5); ++w)
        rank += uint(bitCount(bits[base + w]));
    const uint slot = first + rank;
    if (slot < apc.slotBegin || slot - apc.slotBegin >= apc.slotCount)
        return false;
    local = slot - apc.slotBegin;
    return true;
}

dvec3 sub3(dvec3 a, dvec3 b)
{
    precise dvec3 r = dvec3(a.x - b.x, a.y - b.y, a.z - b.z);
    return r;
}

dvec3 cross3(dvec3 a, dvec3 b)
{
    precise dvec3 r = dvec3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
    return r;
}

double dot3(dvec3 a, dvec3 b)
{
    precise double r = a.x * b.x + a.y * b.y + a.z * b.z;
    return r;
}

// clipPolygon of core/attributes.cpp on poly[inBase, inBase + n) into poly[outBase, ...).
int clipPolygon(inout dvec3 poly[24], int inBase, int n, int outBase, int axis, double bound, bool keepAbove)
{
    double d[12];
    bool allIn = true;
    for (int i = 0; i < n; ++i)
    {
        precise double di = keepAbove ? poly[inBase + i][axis] - bound : bound - poly[inBase + i][axis];
        d[i] = di;
        allIn = allIn && di >= 0.0lf;
    }
    if (allIn)
        return -1;
    int m = 0;
    for (int i = 0, j = n - 1; i < n; j = i++)
    {
        if ((d[j] >= 0.0lf) != (d[i] >= 0.0lf))
        {
            precise double t = d[j] / (d[j] - d[i]);
            precise dvec3 q;
            for (int k = 0; k < 3; ++k)
                q[k] = poly[inBase + j][k] + t * (poly[inBase + i][k] - poly[inBase + j][k]);
            q[axis] = bound;
            poly[outBase + m++] = q;
        }
        if (d[i] >= 0.0lf)
            poly[outBase + m++] = poly[inBase + i];
    }
    return m;
}

// VoxelClipper::part of core/attributes.cpp: the part's fixed-point area (0: it only touches the box) and, when it has
// area, its partCentre.
int64_t clipPart(dvec3 r[3], dvec3 unitNormal, ivec3 b, int dominant, out dvec3 partCentre)
{
    dvec3 poly[24];
    poly[0] = r[0];
    poly[1] = r[1];
    poly[2] = r[2];
    int inBase = 0, outBase = 12, n = 3;
    partCentre = dvec3(0.0lf);
    // The six planes in the CPU's order (u low, u high, v low, ..., w the dominant axis), only those the triangle
    // crosses, through one call site: the shader compiler inlines every call, and six copies of the clip cost a CPU
    // driver seconds of JIT.
    for (int plane = 0; plane < 6 && n > 0; ++plane)
    {
        const int axis = (dominant + 1 + (plane >> 1)) % 3;
        const bool upper = (plane & 1) != 0;
        const double bound = double(b[axis] + (upper ? 1 : 0));
        const bool crosses = upper ? max(max(r[0][axis], r[1][axis]), r[2][axis]) > bound
                                   : min(min(r[0][axis], r[1][axis]), r[2][axis]) < bound;
        if (!crosses)
            continue;
        const int m = clipPolygon(poly, inBase, n, outBase, axis, bound, !upper);
        if (m >= 0)
        {
            n = m;
            const int swapped = inBase;
            inBase = outBase;
            outBase = swapped;
        }
    }
    if (n == 0)
        return 0;
    precise double area2 = 0.0lf;
    precise dvec3 weighted = dvec3(0.0lf);
    for (int i = 1; i + 1 < n; ++i)
    {
        const dvec3 p0 = poly[inBase], p1 = poly[inBase + i], p2 = poly[inBase + i + 1];
        precise double a = dot3(cross3(sub3(p1, p0), sub3(p2, p0)), unitNormal);
        area2 += a;
        for (int k = 0; k < 3; ++k)
            weighted[k] += a * (p0[k] + p1[k] + p2[k]);
    }
    precise double scaled = abs(area2) * 0.5lf * kAreaQuantum;
    const int64_t weight = roundToInt(scaled);
    if (weight <= 0 || area2 == 0.0lf)
        return 0;
    precise double scale = 1.0lf / (3.0lf * area2);
    for (int k = 0; k < 3; ++k)
    {
        precise double c = weighted[k] * scale;
        partCentre[k] = c;
    }
    return weight;
}

// barycentric() of core/attributes.cpp, in the projection that drops `dominant`.
double projectedArea(dvec3 p0, dvec3 p1, dvec3 p2, int a, int b)
{
    precise double r = (p1[a] - p0[a]) * (p2[b] - p0[b]) - (p2[a] - p0[a]) * (p1[b] - p0[b]);
    return r;
}

dvec3 barycentric(dvec3 r[3], dvec3 p, int dominant)
{
    const int a = (dominant + 1) % 3, b = (dominant + 2) % 3;
    const double total = projectedArea(r[0], r[1], r[2], a, b);
    if (!(abs(total) > 0.0lf))
        return dvec3(1.0lf / 3.0lf);
    precise double inverse = 1.0lf / total;
    precise double w0 = projectedArea(p, r[1], r[2], a, b) * inverse;
    precise double w1 = projectedArea(r[0], p, r[2], a, b) * inverse;
    precise double w2 = 1.0lf - w0 - w1;
    return dvec3(w0, w1, w2);
}

// i mod n in [0, n) for any sign of i (GLSL leaves % of negative operands undefined).
int64_t positiveMod(int64_t i, int64_t n)
{
    return i >= 0 ? i % n : n - 1 - ((-i - 1) % n);
}

int64_t wrapIndex(int64_t i, int64_t n, int wrap)
{
    if (wrap == 1) // ClampToEdge
        return clamp(i, int64_t(0), n - 1);
    if (wrap == 2) // MirroredRepeat
    {
        const int64_t m = positiveMod(i, 2 * n);
        return m < n ? m : 2 * n - 1 - m;
    }
    return positiveMod(i, n);
}

double texelCoordinate(double t, uint size)
{
    if (isnan(t) || isinf(t))
        t = 0.0lf;
    precise double r = clamp(t, -1e9lf, 1e9lf) * double(size) - 0.5lf;
    return r;
}

// sampleTexture() of core/attributes.cpp.
vec4 sampleTexture(in AttrMaterial m, vec2 uv)
{
    const uint width = uint(m.texture.y), height = uint(m.texture.z);
    precise double u = double(m.transform0.x) * double(uv.x) + double(m.transform0.y) * double(uv.y) +
                       double(m.transform0.z);
    precise double v = double(m.transform1.x) * double(uv.x) + double(m.transform1.y) * double(uv.y) +
                       double(m.transform1.z);
    const double x = texelCoordinate(u, width), y = texelCoordinate(v, height);
    const double fx = floor(x), fy = floor(y);
    precise double ax = x - fx;
    precise double ay = y - fy;
    const int wrapS = m.texture.w & 255, wrapT = m.texture.w >> 8;
    const int64_t ix[2] = int64_t[](wrapIndex(int64_t(fx), width, wrapS), wrapIndex(int64_t(fx) + 1, width, wrapS));
    const int64_t iy[2] = int64_t[](wrapIndex(int64_t(fy), height, wrapT), wrapIndex(int64_t(fy) + 1, height, wrapT));
    precise double wx[2] = double[](1.0lf - ax, ax);
    precise double wy[2] = double[](1.0lf - ay, ay);
    precise vec4 result = vec4(0.0);
    for (int j = 0; j < 2; ++j)
        for (int i = 0; i < 2; ++i)
        {
            precise double weight = wx[i] * wy[j];
            const uint texel = texels[uint(m.texture.x) + uint(iy[j]) * width + uint(ix[i])];
            for (int c = 0; c < 3; ++c)
                result[c] += float(weight * double(srgbLut[(texel >> (8 * c)) & 255u]));
            result[3] += float(weight * double(texel >> 24) * (1.0lf / 255.0lf));
        }
    return result;
}

// surfaceColor() of core/attributes.cpp for mesh triangle `tri`.
vec4 surfaceColor(uint tri, int material, dvec3 bary)
{
    precise vec4 color = vec4(1.0);
    if (material >= 0 && uint(material) < materials.length())
    {
        const AttrMaterial m = materials[material];
        color = m.baseColor;
        if (m.texture.x >= 0)
        {
            precise vec2 uv = vec2(0.0);
            if ((apc.flags & 1u) != 0u)
                for (int i = 0; i < 3; ++i)
                    for (int k = 0; k < 2; ++k)
                        uv[k] += float(bary[i] * double(cornerUv[tri * 6u + uint(i * 2 + k)]));
            const vec4 texel = sampleTexture(m, uv);
            for (int c = 0; c < 4; ++c)
                color[c] *= texel[c];
        }
    }
    if ((apc.flags & 2u) != 0u)
        for (int c = 0; c < 4; ++c)
        {
            precise double v = 0.0lf;
            for (int i = 0; i < 3; ++i)
                v += bary[i] * double(cornerColor[tri * 12u + uint(i * 4 + c)]);
            color[c] *= float(v);
        }
    return color;
}

void addMaterial(uint local, int material, int64_t weight)
{
    const uint key = uint(material + 2);
    for (int j = 0; j < VOX_ATTR_MATERIAL_SLOTS; ++j)
    {
        const uint held = atomicCompSwap(accum[local].matKey[j], 0u, key);
        if (held == 0u || held == key)
        {
            atomicAdd(accum[local].matWeight[j], uint64_t(weight));
            return;
        }
    }
    atomicOr(accum[local].flags, VOX_ATTR_MATERIAL_OVERFLOW);
}

void emitVoxel(in ExactTri T, ivec3 p)
{
    uint local;
    if (!attrSlot(p, local))
        return;
    const dvec3 r[3] = dvec3[](dvec3(tris[T.index].vert[0].xyz), dvec3(tris[T.index].vert[1].xyz),
                               dvec3(tris[T.index].vert[2].xyz));
    const AttrTri A = attrTris[pc.triBase + T.index];
    const dvec3 n = dvec3(packDouble2x32(uvec2(A.normalBits.xy)), packDouble2x32(uvec2(A.normalBits.zw)),
                          packDouble2x32(uvec2(A.extra.xy)));
    dvec3 partCentre;
    const int64_t weight = clipPart(r, n, p - T.lo.xyz, T.lo.w, partCentre);
    if (weight == 0)
    {
        atomicAdd(accum[local].touches, 1u);
        return;
    }
    atomicAdd(accum[local].weight, uint64_t(weight));
    if ((apc.mask & 1u) != 0u)
    {
        const vec4 color = surfaceColor(uint(A.extra.z), A.normalQ.w, barycentric(r, partCentre, T.lo.w));
        for (int c = 0; c < 4; ++c)
        {
            precise double q = clamp(double(color[c]), 0.0lf, 1.0lf) * kColorQuantum;
            atomicAdd(accum[local].color[c], uint64_t(weight * roundToInt(q)));
        }
    }
    if ((apc.mask & 2u) != 0u)
        for (int c = 0; c < 3; ++c)
            atomicAdd(accum[local].normal[c], weight * int64_t(A.normalQ[c]));
    if ((apc.mask & 4u) != 0u)
        addMaterial(local, A.normalQ.w, weight);
}
