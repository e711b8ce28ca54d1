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
layout(std430, set = 1, binding = VOX_BINDING_ATTR_GROUPS) readonly buffer Groups { uvec2 attrGroups[]; };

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
// area, its partCentre's projection coordinates (a = dominant + 1, b = dominant + 2; all that the colour reads).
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
    // The projection along the dominant axis: its area over |unitNormal[dominant]| is the part's.
    const int u = (dominant + 1) % 3, v = (dominant + 2) % 3;
    const double nw = abs(unitNormal[dominant]);
    precise double areaScale = nw > 0.0lf ? 0.5lf * kAreaQuantum / nw : 0.0lf;
    precise double area2 = 0.0lf;
    precise double weightedU = 0.0lf;
    precise double weightedV = 0.0lf;
    const double u0 = poly[inBase][u], v0 = poly[inBase][v];
    for (int i = 1; i + 1 < n; ++i)
    {
        const dvec3 p1 = poly[inBase + i], p2 = poly[inBase + i + 1];
        precise double a = (p1[u] - u0) * (p2[v] - v0) - (p2[u] - u0) * (p1[v] - v0);
        area2 += a;
        weightedU += a * (u0 + p1[u] + p2[u]);
        weightedV += a * (v0 + p1[v] + p2[v]);
    }
    precise double scaled = abs(area2) * areaScale;
    const int64_t weight = roundToInt(scaled);
    if (weight <= 0 || area2 == 0.0lf)
        return 0;
    precise double scale = 1.0lf / (3.0lf * area2);
    precise double cu = weightedU * scale;
    precise double cv = weightedV * scale;
    partCentre[u] = cu;
    partCentre[v] = cv;
    return weight;
}

// TriangleColor::prepare of core/attributes.cpp: barycentric coordinates as affine functions of a point's projection
// coordinates relative to r[2] (q = p - r[2], a = dominant + 1, b = dominant + 2), as (slope a, slope b, constant).
struct Affine
{
    double origin[2];
    dvec3 b0, b1;
};

Affine prepareAffine(dvec3 r[3], int dominant)
{
    const int a = (dominant + 1) % 3, b = (dominant + 2) % 3;
    Affine f;
    f.origin[0] = r[2][a];
    f.origin[1] = r[2][b];
    precise double e0a = r[0][a] - f.origin[0];
    precise double e0b = r[0][b] - f.origin[1];
    precise double e1a = r[1][a] - f.origin[0];
    precise double e1b = r[1][b] - f.origin[1];
    precise double total = e0a * e1b - e1a * e0b;
    f.b0 = dvec3(0.0lf, 0.0lf, 1.0lf / 3.0lf);
    f.b1 = dvec3(0.0lf, 0.0lf, 1.0lf / 3.0lf);
    if (abs(total) > 0.0lf)
    {
        precise double inverse = 1.0lf / total;
        precise double s0a = e1b * inverse;
        precise double s0b = -e1a * inverse;
        precise double s1a = -e0b * inverse;
        precise double s1b = e0a * inverse;
        f.b0 = dvec3(s0a, s0b, 0.0lf);
        f.b1 = dvec3(s1a, s1b, 0.0lf);
    }
    return f;
}

// The affine form (slope a, slope b, constant) of corner values c0, c1, c2.
dvec3 affineOf(in Affine f, double c0, double c1, double c2)
{
    precise double d0 = c0 - c2;
    precise double d1 = c1 - c2;
    precise double ka = f.b0.x * d0 + f.b1.x * d1;
    precise double kb = f.b0.y * d0 + f.b1.y * d1;
    precise double k = c2 + f.b0.z * d0 + f.b1.z * d1;
    return dvec3(ka, kb, k);
}

double affineAt(dvec3 form, double qa, double qb)
{
    precise double r = form.z + form.x * qa + form.y * qb;
    return r;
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

// sampleTransformed() of core/attributes.cpp: the bilinear sample at (u, v), after the texture transform.
vec4 sampleTransformed(in AttrMaterial m, double u, double v)
{
    const uint width = uint(m.texture.y), height = uint(m.texture.z);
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

// TriangleColor::prepare's texture coordinate and colour forms (from the barycentric forms `f`) and
// TriangleColor::at of core/attributes.cpp, for mesh triangle `tri` at the point whose projection coordinates
// relative to r[2] are (qa, qb). The pass builds them for each part rather than once a triangle.
vec4 surfaceColor(uint tri, int material, in Affine f, double qa, double qb)
{
    precise vec4 color = vec4(1.0);
    if (material >= 0 && uint(material) < materials.length())
    {
        const AttrMaterial m = materials[material];
        color = m.baseColor;
        if (m.texture.x >= 0)
        {
            // st as affine forms (a textured material without texture coordinates reads the texture at texture
            // coordinate (0, 0)), then through the texture transform.
            dvec3 st[2] = dvec3[](dvec3(0.0lf), dvec3(0.0lf));
            if ((apc.flags & 1u) != 0u)
                for (int k = 0; k < 2; ++k)
                    st[k] = affineOf(f, double(cornerUv[tri * 6u + uint(k)]), double(cornerUv[tri * 6u + uint(2 + k)]),
                                     double(cornerUv[tri * 6u + uint(4 + k)]));
            const dvec3 rows[2] = dvec3[](dvec3(m.transform0.xyz), dvec3(m.transform1.xyz));
            double at[2];
            for (int row = 0; row < 2; ++row)
            {
                precise double ka = rows[row].x * st[0].x + rows[row].y * st[1].x;
                precise double kb = rows[row].x * st[0].y + rows[row].y * st[1].y;
                precise double k = rows[row].x * st[0].z + rows[row].y * st[1].z + rows[row].z;
                at[row] = affineAt(dvec3(ka, kb, k), qa, qb);
            }
            const vec4 texel = sampleTransformed(m, at[0], at[1]);
            for (int c = 0; c < 4; ++c)
                color[c] *= texel[c];
        }
    }
    if ((apc.flags & 2u) != 0u)
        for (int c = 0; c < 4; ++c)
        {
            const dvec3 form = affineOf(f, double(cornerColor[tri * 12u + uint(c)]),
                                        double(cornerColor[tri * 12u + uint(4 + c)]),
                                        double(cornerColor[tri * 12u + uint(8 + c)]));
            color[c] *= float(affineAt(form, qa, qb));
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
        const Affine f = prepareAffine(r, T.lo.w);
        precise double qa = partCentre[(T.lo.w + 1) % 3] - f.origin[0];
        precise double qb = partCentre[(T.lo.w + 2) % 3] - f.origin[1];
        const vec4 color = surfaceColor(uint(A.extra.z), A.normalQ.w, f, qa, qb);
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
