#include "core/attributes.h"

#include "core/cancel.h"
#include "core/reference.h"
#include "core/tiling.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <climits>
#include <cmath>

namespace vox
{

namespace
{
// Fixed-point quanta of the sums: a part's area in units of 2^-24 voxel^2 (a part is at most sqrt(2) voxel^2
// inside a unit cube), colour channels in 1/65535, normal components in 1/32767. int64 sums of products stay
// exact for millions of parts per voxel, so a sum does not depend on the order parts arrive in.
constexpr double kAreaQuantum = 16777216.0;
constexpr double kColorQuantum = 65535.0;
constexpr double kNormalQuantum = 32767.0;

// Round half away from zero (std::llround's rule) without its library call; |x| stays far below 2^52 here.
int64_t roundToInt(double x)
{
    return x >= 0 ? int64_t(x + 0.5) : -int64_t(-x + 0.5);
}

const std::array<float, 256>& srgbTable()
{
    static const std::array<float, 256> table = [] {
        std::array<float, 256> t{};
        for (int i = 0; i < 256; ++i)
            t[i] = srgbToLinear(float(i) / 255.0f);
        return t;
    }();
    return table;
}

int64_t wrapIndex(int64_t i, int64_t n, Wrap wrap)
{
    if (i >= 0 && i < n) // every mode's identity there; spares the common case two 64-bit divisions
        return i;
    switch (wrap)
    {
    case Wrap::ClampToEdge:
        return std::clamp<int64_t>(i, 0, n - 1);
    case Wrap::MirroredRepeat:
    {
        int64_t m = i % (2 * n);
        if (m < 0)
            m += 2 * n;
        return m < n ? m : 2 * n - 1 - m;
    }
    case Wrap::Repeat:
        break;
    }
    int64_t m = i % n;
    return m < 0 ? m + n : m;
}

// Texture coordinate -> texel space, kept within a range where int64 index math cannot overflow (wrapping makes
// any coordinate beyond it equivalent to one inside, up to float resolution, which is long gone there).
double texelCoordinate(double t, uint32_t size)
{
    if (!std::isfinite(t))
        t = 0;
    return std::clamp(t, -1e9, 1e9) * size - 0.5;
}

struct P3
{
    double v[3];
};
P3 sub(const P3& a, const P3& b) { return {{a.v[0] - b.v[0], a.v[1] - b.v[1], a.v[2] - b.v[2]}}; }
P3 cross(const P3& a, const P3& b)
{
    return {{a.v[1] * b.v[2] - a.v[2] * b.v[1], a.v[2] * b.v[0] - a.v[0] * b.v[2], a.v[0] * b.v[1] - a.v[1] * b.v[0]}};
}
double dot(const P3& a, const P3& b) { return a.v[0] * b.v[0] + a.v[1] * b.v[1] + a.v[2] * b.v[2]; }

// Clips a convex polygon to one side of the plane x[axis] = bound (keepAbove: keep x >= bound) into `out`. Returns
// the vertices written, or -1 when every vertex is already on the kept side (nothing written: `in` stands).
int clipPolygon(const P3* in, int n, P3* out, int axis, double bound, bool keepAbove)
{
    double d[12];
    bool allIn = true;
    for (int i = 0; i < n; ++i)
    {
        d[i] = keepAbove ? in[i].v[axis] - bound : bound - in[i].v[axis];
        allIn = allIn && d[i] >= 0;
    }
    if (allIn)
        return -1;
    int m = 0;
    for (int i = 0, j = n - 1; i < n; j = i++) // edge from vertex j to vertex i
    {
        if ((d[j] >= 0) != (d[i] >= 0))
        {
            const double t = d[j] / (d[j] - d[i]);
            P3 p;
            for (int k = 0; k < 3; ++k)
                p.v[k] = in[j].v[k] + t * (in[i].v[k] - in[j].v[k]);
            p.v[axis] = bound;
            out[m++] = p;
        }
        if (d[i] >= 0)
            out[m++] = in[i];
    }
    return m;
}

// Closest point of triangle r to point p (Ericson, "Real-Time Collision Detection", 5.1.5).
P3 closestPoint(const P3 r[3], const P3& p)
{
    const P3 ab = sub(r[1], r[0]), ac = sub(r[2], r[0]), ap = sub(p, r[0]);
    const auto along = [](const P3& o, const P3& d, double t) {
        return P3{{o.v[0] + t * d.v[0], o.v[1] + t * d.v[1], o.v[2] + t * d.v[2]}};
    };
    const double d1 = dot(ab, ap), d2 = dot(ac, ap);
    if (d1 <= 0 && d2 <= 0)
        return r[0];
    const P3 bp = sub(p, r[1]);
    const double d3 = dot(ab, bp), d4 = dot(ac, bp);
    if (d3 >= 0 && d4 <= d3)
        return r[1];
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0)
        return along(r[0], ab, d1 / (d1 - d3));
    const P3 cp = sub(p, r[2]);
    const double d5 = dot(ab, cp), d6 = dot(ac, cp);
    if (d6 >= 0 && d5 <= d6)
        return r[2];
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0)
        return along(r[0], ac, d2 / (d2 - d6));
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
        return along(r[1], sub(r[2], r[1]), (d4 - d3) / ((d4 - d3) + (d5 - d6)));
    const double denom = 1.0 / (va + vb + vc);
    const double v = vb * denom, w = vc * denom;
    return {{r[0].v[0] + ab.v[0] * v + ac.v[0] * w, r[0].v[1] + ab.v[1] * v + ac.v[1] * w,
             r[0].v[2] + ab.v[2] * v + ac.v[2] * w}};
}

// One triangle's part in one voxel: its area (fixed point; 0 when it only touches the voxel) and where it is sampled
// (for a part with area, only the centroid's projection coordinates u and v are set: all that the colour reads).
struct Part
{
    int64_t weight = 0;
    P3 sample{};
};

// Clips triangle r (voxel units relative to the record's lo) to the closed box [b, b + 1]^3: the slab of the
// record's projection axis u, then of v, then of its dominant axis w (projectionAxes), each plane only where the
// triangle crosses it (most parts of small triangles need no clipping on some axis). The polygon after u depends
// only on b[u] and the one after v only on b[u] and b[v], so voxels visited as forEachOverlap visits them (column
// by column of the projection, along w inside a column) clip each u slab and each (u, v) column once: the same
// operations on the same values as clipping every voxel from the triangle, so the same parts, bit for bit.
class VoxelClipper
{
public:
    // unitNormal: the triangle's (triangleNormal); a part's area is its projected area over |unitNormal[dominant]|.
    VoxelClipper(const P3 r[3], int dominant, const P3& unitNormal)
        : mR(r), mAreaScale(areaScale(std::fabs(unitNormal.v[dominant])))
    {
        projectionAxes(dominant, mAxis[0], mAxis[1]);
        mAxis[2] = dominant;
        for (int a = 0; a < 3; ++a)
        {
            mLo[a] = std::min({r[0].v[a], r[1].v[a], r[2].v[a]});
            mHi[a] = std::max({r[0].v[a], r[1].v[a], r[2].v[a]});
        }
    }

    Part part(const int b[3])
    {
        const int u = mAxis[0], v = mAxis[1], w = mAxis[2];
        if (b[u] != mB[0])
        {
            mPoly[0] = clipSlab(mR, 3, mBuf[0], u, b[u], mN[0]);
            mB[0] = b[u];
            mB[1] = kNone;
        }
        if (b[v] != mB[1])
        {
            mN[1] = 0;
            if (mN[0] > 0)
                mPoly[1] = clipSlab(mPoly[0], mN[0], mBuf[1], v, b[v], mN[1]);
            mB[1] = b[v];
        }
        P3 buf[2][12];
        int n = 0;
        const P3* poly = mN[1] > 0 ? clipSlab(mPoly[1], mN[1], buf, w, b[w], n) : nullptr;
        return finish(poly, n, b);
    }

private:
    // in (n vertices) clipped to b <= x[axis] <= b + 1, into one of `buf`: returns where the result is (`in` itself
    // when neither plane cuts it, so that nothing is copied) and its vertex count in `outN`.
    const P3* clipSlab(const P3* in, int n, P3 (*buf)[12], int axis, int b, int& outN) const
    {
        const P3* from = in; // read in place; each clip that cuts writes the next buffer
        int next = 0;
        const auto clip = [&](double bound, bool keepAbove) {
            const int m = clipPolygon(from, n, buf[next], axis, bound, keepAbove);
            if (m >= 0)
            {
                n = m;
                from = buf[next];
                next ^= 1;
            }
        };
        if (mLo[axis] < b)
            clip(double(b), true);
        if (n > 0 && mHi[axis] > b + 1)
            clip(double(b + 1), false);
        outN = n;
        return from;
    }

    // The part from the clipped polygon (n vertices; 0: the triangle only touches the box). Its area and centroid are
    // those of its projection along the dominant axis (the projection preserves centroids and scales areas by
    // |unitNormal[dominant]|): only the sample's u and v are set, all that the colour reads.
    Part finish(const P3* in, int n, const int b[3]) const
    {
        Part part;
        if (n == 0)
        {
            // overlaps() counts touching within float error; clipping in double may lose such a contact.
            const P3 centre{{b[0] + 0.5, b[1] + 0.5, b[2] + 0.5}};
            part.sample = closestPoint(mR, centre);
            return part;
        }
        const int u = mAxis[0], v = mAxis[1];
        double area2 = 0, weightedU = 0, weightedV = 0; // twice the projected area; 3 x the fan's weighted centroids
        const double u0 = in[0].v[u], v0 = in[0].v[v];
        for (int i = 1; i + 1 < n; ++i)
        {
            const double a = (in[i].v[u] - u0) * (in[i + 1].v[v] - v0) - (in[i + 1].v[u] - u0) * (in[i].v[v] - v0);
            area2 += a;
            weightedU += a * (u0 + in[i].v[u] + in[i + 1].v[u]);
            weightedV += a * (v0 + in[i].v[v] + in[i + 1].v[v]);
        }
        part.weight = roundToInt(std::fabs(area2) * mAreaScale);
        if (part.weight > 0 && area2 != 0)
        {
            // One division a part, not one a fan triangle and coordinate: divisions had bounded the rule's speed.
            const double scale = 1.0 / (3.0 * area2);
            part.sample.v[u] = weightedU * scale;
            part.sample.v[v] = weightedV * scale;
            return part;
        }
        part.weight = 0;
        P3 mean{{0, 0, 0}};
        for (int i = 0; i < n; ++i)
            for (int k = 0; k < 3; ++k)
                mean.v[k] += in[i].v[k] / n;
        part.sample = mean;
        return part;
    }

    // 0.5 * kAreaQuantum / |n_w|, so that |twice the projected area| * it is the part's area in fixed point. 0 where
    // the unit normal of the record's float vertices has no w component: a triangle collapsed in float voxel units,
    // or a sliver whose float normal lost w (the dominant axis is chosen in double); its projection has no area
    // either, and its parts count as touches.
    static double areaScale(double nw) { return nw > 0 ? 0.5 * kAreaQuantum / nw : 0.0; }

    static constexpr int kNone = INT_MIN; // no slab clipped yet (b is a voxel offset from the record's lo)
    const P3* mR;
    int mAxis[3]; // u, v, w (projectionAxes, then the dominant axis): the clipping order
    double mAreaScale; // 0.5 * kAreaQuantum / |unitNormal[w]|: fixed-point area from twice the projected area
    double mLo[3], mHi[3];
    P3 mBuf[2][2][12];                 // the u slab's and the (u, v) column's clips
    const P3* mPoly[2] = {mR, mR};     // the polygons after them (in mBuf, or mR where no plane cut)
    int mN[2] = {0, 0}, mB[2] = {kNone, kNone};
};

// The running sums of one voxel: area-weighted, and (used only when no part has area) touch-weighted.
struct Sums
{
    int64_t weight = 0, touches = 0;
    int64_t color[4]{}, touchColor[4]{};
    int64_t normal[3]{}, touchNormal[3]{};
};

struct MaterialEntry
{
    uint32_t slot;
    int32_t material;
    int64_t weight; // fixed-point area; 0 for a touch
    bool operator<(const MaterialEntry& o) const
    {
        return slot != o.slot ? slot < o.slot : material < o.material;
    }
};

// Where a tile's voxels are: the set's bricks inside the tile (local slot numbering) and their global offsets.
class TileIndex
{
public:
    TileIndex(const VoxelSet& set, const Tile& tile)
        : mDims(tile.brickDims()), mLocal(size_t(tile.brickCount()), -1)
    {
        const auto& bricks = set.bricks();
        const Vec3i b0{tile.origin[0] >> 3, tile.origin[1] >> 3, tile.origin[2] >> 3};
        mOrigin = b0;
        uint32_t slots = 0;
        for (int i = 0; i < mDims[0]; ++i)
            for (int j = 0; j < mDims[1]; ++j)
            {
                const Vec3i first{b0[0] + i, b0[1] + j, b0[2]};
                auto it = std::lower_bound(bricks.begin(), bricks.end(), first,
                                           [](const Brick& br, const Vec3i& c) { return br.coord < c; });
                for (; it != bricks.end() && it->coord[0] == first[0] && it->coord[1] == first[1] &&
                       it->coord[2] < b0[2] + mDims[2];
                     ++it)
                {
                    const size_t local = (size_t(i) * mDims[1] + j) * mDims[2] + (it->coord[2] - b0[2]);
                    mLocal[local] = int32_t(mBricks.size());
                    mBricks.push_back({size_t(it - bricks.begin()), slots});
                    slots += it->count();
                }
            }
        mSlots = slots;
    }
    uint32_t slots() const { return mSlots; }
    // Local slot of voxel (x, y, z) of the set, or -1 when the set does not hold it.
    int64_t slot(const VoxelSet& set, int x, int y, int z) const
    {
        const int i = (x >> 3) - mOrigin[0], j = (y >> 3) - mOrigin[1], k = (z >> 3) - mOrigin[2];
        const int32_t local = mLocal[(size_t(i) * mDims[1] + j) * mDims[2] + k];
        if (local < 0)
            return -1;
        const Brick& brick = set.bricks()[mBricks[local].global];
        const uint32_t bit = brickBit(x, y, z);
        if (!((brick.bits[bit >> 6] >> (bit & 63)) & 1u))
            return -1;
        return int64_t(mBricks[local].firstSlot) + rankInBrick(brick.bits, bit);
    }
    struct Entry
    {
        size_t global;      // index into set.bricks()
        uint32_t firstSlot; // local slot of its first voxel
    };
    const std::vector<Entry>& bricks() const { return mBricks; }

private:
    Vec3i mDims, mOrigin{};
    std::vector<int32_t> mLocal;
    std::vector<Entry> mBricks;
    uint32_t mSlots = 0;
};

struct TileWork
{
    std::vector<Sums> sums;
    std::vector<MaterialEntry> materials;
    std::vector<std::pair<uint32_t, Part>> parts; // one triangle's in the tile, by local slot
};

// normal: the triangle's unit normal in fixed point (kNormalQuantum).
void accumulate(Sums& s, const Part& part, const std::array<float, 4>& color, const int64_t normal[3], uint32_t mask)
{
    const bool touch = part.weight == 0;
    const int64_t w = touch ? 1 : part.weight;
    (touch ? s.touches : s.weight) += w;
    if (mask & kAttrColor)
        for (int c = 0; c < 4; ++c)
            (touch ? s.touchColor : s.color)[c] +=
                w * roundToInt(std::clamp(double(color[c]), 0.0, 1.0) * kColorQuantum);
    if (mask & kAttrNormal)
        for (int c = 0; c < 3; ++c)
            (touch ? s.touchNormal : s.normal)[c] += w * normal[c];
}

int32_t pickMaterial(const MaterialEntry* begin, const MaterialEntry* end)
{
    bool anyArea = false;
    for (auto* e = begin; e != end; ++e)
        anyArea = anyArea || e->weight > 0;
    int32_t best = -1;
    int64_t bestSum = -1;
    for (auto* e = begin; e != end;)
    {
        int64_t sum = 0;
        const int32_t m = e->material;
        for (; e != end && e->material == m; ++e)
            sum += anyArea ? e->weight : 1;
        if (sum > bestSum) // entries ascend by material: ties keep the lower index
        {
            best = m;
            bestSum = sum;
        }
    }
    return best;
}

void finishVoxel(const Sums& s, uint32_t mask, VoxelAttributes& out, uint64_t index)
{
    const bool area = s.weight > 0;
    if (mask & kAttrColor)
        out.color[index] = finishColor(area ? s.color : s.touchColor, area ? s.weight : s.touches);
    if (mask & kAttrNormal)
        out.normal[index] = finishNormal(area ? s.normal : s.touchNormal);
}

} // namespace

std::array<float, 4> finishColor(const int64_t color[4], int64_t weight)
{
    // One division a voxel: sum * (1 / (weight * quantum)) is within 2 ulps of the exact quotient, and a quotient
    // q / 65535 (one colour) lies 2^-41 or more from any float's rounding boundary, so it rounds to what it did.
    std::array<float, 4> out{};
    const double scale = weight > 0 ? 1.0 / (double(weight) * kColorQuantum) : 0.0;
    for (int k = 0; k < 4; ++k)
        out[k] = weight > 0 ? float(double(color[k]) * scale) : 1.0f;
    return out;
}

std::array<float, 3> finishNormal(const int64_t n[3])
{
    const double len = std::sqrt(double(n[0]) * n[0] + double(n[1]) * n[1] + double(n[2]) * n[2]);
    std::array<float, 3> out{};
    const double scale = len > 0 ? 1.0 / len : 0.0;
    for (int k = 0; k < 3; ++k)
        out[k] = len > 0 ? float(double(n[k]) * scale) : 0.0f;
    return out;
}

TriangleNormal triangleNormal(const TriSetup& t)
{
    const P3 v[3] = {{{t.vert[0][0], t.vert[0][1], t.vert[0][2]}},
                     {{t.vert[1][0], t.vert[1][1], t.vert[1][2]}},
                     {{t.vert[2][0], t.vert[2][1], t.vert[2][2]}}};
    const P3 n = cross(sub(v[1], v[0]), sub(v[2], v[0]));
    const double len = std::sqrt(dot(n, n));
    TriangleNormal out;
    for (int k = 0; k < 3; ++k)
    {
        out.unit[k] = len > 0 ? n.v[k] / len : 0.0;
        out.fixed[k] = roundToInt(out.unit[k] * kNormalQuantum);
    }
    return out;
}

namespace
{
// The bilinear sample at (u, v), texture coordinates after ref.transform.
inline std::array<float, 4> sampleTransformed(const Texture& texture, const TextureRef& ref, double u, double v,
                                              const std::array<float, 256>& lut)
{
    if (texture.width == 0 || texture.height == 0 || texture.rgba.size() < size_t(texture.width) * texture.height * 4)
        return {1, 1, 1, 1};
    const double x = texelCoordinate(u, texture.width), y = texelCoordinate(v, texture.height);
    const double fx = std::floor(x), fy = std::floor(y);
    const double ax = x - fx, ay = y - fy;
    const int64_t x0 = wrapIndex(int64_t(fx), texture.width, ref.wrapS);
    const int64_t x1 = wrapIndex(int64_t(fx) + 1, texture.width, ref.wrapS);
    const int64_t y0 = wrapIndex(int64_t(fy), texture.height, ref.wrapT);
    const int64_t y1 = wrapIndex(int64_t(fy) + 1, texture.height, ref.wrapT);
    // A texel's four channels at once (GCC vector types: the same IEEE operations per lane as one channel at a time,
    // so the same bits for the finite weights and table values this gets): weight * linear colour for RGB, weight *
    // alpha * (1 / 255) for A, rounded to float and added.
    typedef double Double4 __attribute__((vector_size(32)));
    typedef float Float4 __attribute__((vector_size(16)));
    constexpr Double4 kScale{1.0, 1.0, 1.0, 1.0 / 255.0};
    Float4 result{};
    const auto texel = [&](int64_t tx, int64_t ty, double weight) {
        const uint8_t* p = &texture.rgba[(size_t(ty) * texture.width + size_t(tx)) * 4];
        const Double4 channels{lut[p[0]], lut[p[1]], lut[p[2]], double(p[3])};
        result += __builtin_convertvector(weight * channels * kScale, Float4);
    };
    texel(x0, y0, (1 - ax) * (1 - ay));
    texel(x1, y0, ax * (1 - ay));
    texel(x0, y1, (1 - ax) * ay);
    texel(x1, y1, ax * ay);
    return {result[0], result[1], result[2], result[3]};
}

// What the colour reads of one mesh triangle, looked up once for all its parts.
struct TriangleColor
{
    std::array<float, 4> base{1, 1, 1, 1};
    const Texture* texture = nullptr; // with `ref`
    const TextureRef* ref = nullptr;
    const std::array<float, 2>* uv = nullptr;    // its three corners, or none
    const std::array<float, 4>* color = nullptr; // its three corners, or none

    // r: the record's vertices (voxel units, as the clipper reads them), `dominant` its projection's dropped axis.
    TriangleColor(const Mesh& mesh, size_t tri, const P3 r[3], int dominant)
    {
        const int32_t mi = mesh.triangleMaterial.empty() ? -1 : mesh.triangleMaterial[tri];
        if (mi >= 0 && size_t(mi) < mesh.materials.size())
        {
            const Material& material = mesh.materials[size_t(mi)];
            base = material.baseColor;
            const TextureRef& r = material.baseColorTexture;
            if (r.texture >= 0 && size_t(r.texture) < mesh.textures.size())
            {
                texture = &mesh.textures[size_t(r.texture)];
                ref = &r;
                if (!mesh.cornerUv.empty())
                    uv = &mesh.cornerUv[tri * 3];
            }
        }
        if (!mesh.cornerColor.empty())
            color = &mesh.cornerColor[tri * 3];
        prepare(r, dominant);
    }

    // The colour at point p (its projection coordinates).
    std::array<float, 4> at(const P3& p, const std::array<float, 256>& lut) const
    {
        const double qa = p.v[mA] - mOrigin[0], qb = p.v[mB] - mOrigin[1];
        const auto value = [&](const double f[3]) { return f[2] + f[0] * qa + f[1] * qb; };
        std::array<float, 4> c = base;
        if (texture)
        {
            const auto texel = sampleTransformed(*texture, *ref, value(mTex[0]), value(mTex[1]), lut);
            for (int k = 0; k < 4; ++k)
                c[k] *= texel[k];
        }
        if (color)
            for (int k = 0; k < 4; ++k)
                c[k] *= float(value(mColor[k]));
        return c;
    }

private:

    // The surface's colour as an affine function of a point's projection coordinates (the rule samples parts at
    // their centroids): barycentric coordinates, and so the texture coordinate (after the texture transform) and the
    // corner colours they interpolate, are affine in (p_a, p_b), a = (dominant + 1) % 3, b = (dominant + 2) % 3.
    // Set up once a triangle; at() costs a part two multiply-adds a coordinate or channel.
    void prepare(const P3 r[3], int dominant)
    {
        projectionAxes(dominant, mA, mB);
        mOrigin[0] = r[2].v[mA];
        mOrigin[1] = r[2].v[mB];
        const double e0a = r[0].v[mA] - mOrigin[0], e0b = r[0].v[mB] - mOrigin[1];
        const double e1a = r[1].v[mA] - mOrigin[0], e1b = r[1].v[mB] - mOrigin[1];
        const double total = e0a * e1b - e1a * e0b; // twice the projected area
        // Relative to r[2] (q = p - r[2]): b0 = (q_a e1b - q_b e1a) / total, b1 = (e0a q_b - e0b q_a) / total,
        // b2 = 1 - b0 - b1; a triangle collapsed in float voxel units has no preferred corner (1/3 each).
        double b0[3] = {0, 0, 1.0 / 3}, b1[3] = {0, 0, 1.0 / 3}; // d/dq_a, d/dq_b, constant
        if (std::fabs(total) > 0)
        {
            const double inverse = 1.0 / total;
            b0[0] = e1b * inverse;
            b0[1] = -e1a * inverse;
            b1[0] = -e0b * inverse;
            b1[1] = e0a * inverse;
            b1[2] = b0[2] = 0;
        }
        // c2 + b0 (c0 - c2) + b1 (c1 - c2) for corner values c0, c1, c2, as (slope a, slope b, constant).
        const auto affine = [&](double c0, double c1, double c2, double out[3]) {
            const double d0 = c0 - c2, d1 = c1 - c2;
            out[0] = b0[0] * d0 + b1[0] * d1;
            out[1] = b0[1] * d0 + b1[1] * d1;
            out[2] = c2 + b0[2] * d0 + b1[2] * d1;
        };
        if (texture)
        {
            // A textured material without texture coordinates reads the texture at texture coordinate (0, 0), which
            // the transform takes to (m[2], m[5]).
            double st[2][3] = {{0, 0, 0}, {0, 0, 0}};
            if (uv)
                for (int k = 0; k < 2; ++k)
                    affine(uv[0][k], uv[1][k], uv[2][k], st[k]);
            const auto& m = ref->transform;
            for (int row = 0; row < 2; ++row)
            {
                const double m0 = m[size_t(row) * 3], m1 = m[size_t(row) * 3 + 1], m2 = m[size_t(row) * 3 + 2];
                for (int k = 0; k < 2; ++k)
                    mTex[row][k] = m0 * st[0][k] + m1 * st[1][k];
                mTex[row][2] = m0 * st[0][2] + m1 * st[1][2] + m2;
            }
        }
        if (color)
            for (int k = 0; k < 4; ++k)
                affine(color[0][k], color[1][k], color[2][k], mColor[k]);
    }

    int mA = 1, mB = 2;
    double mOrigin[2]{};
    double mTex[2][3]{};   // u', v' (after the texture transform)
    double mColor[4][3]{}; // the corner colours' RGBA
};
} // namespace

std::array<float, 4> sampleTexture(const Texture& texture, const TextureRef& ref, std::array<float, 2> uv)
{
    const auto& m = ref.transform;
    const double u = double(m[0]) * uv[0] + double(m[1]) * uv[1] + m[2];
    const double v = double(m[3]) * uv[0] + double(m[4]) * uv[1] + m[5];
    return sampleTransformed(texture, ref, u, v, srgbTable());
}

VoxelAttributes computeAttributes(const Mesh& mesh, const std::vector<TriSetup>& records,
                                  const std::vector<uint32_t>& source, const GridSpec& grid, const VoxelSet& set,
                                  uint32_t mask)
{
    VoxelAttributes out;
    out.mask = mask & (kAttrColor | kAttrNormal | kAttrMaterial);
    const uint64_t count = set.count();
    if (out.mask & kAttrColor)
        out.color.assign(count, {1, 1, 1, 1});
    if (out.mask & kAttrNormal)
        out.normal.assign(count, {0, 0, 0});
    if (out.mask & kAttrMaterial)
        out.material.assign(count, -1);
    if (out.mask == 0 || count == 0)
        return out;

    const std::vector<uint64_t> brickStart = brickStarts(set.bricks());
    const auto bins = binTriangles(records, planTiles(grid, {kReferenceTile, kReferenceTile, kReferenceTile}));
    tbb::enumerable_thread_specific<TileWork> scratch;
    const std::array<float, 256>& lut = srgbTable();
    tbb::parallel_for(size_t(0), bins.size(), [&](size_t i) {
        throwIfCancelled();
        const Tile& tile = bins[i].tile;
        const TileIndex index(set, tile);
        TileWork& work = scratch.local();
        work.sums.assign(index.slots(), Sums{});
        work.materials.clear();
        for (uint32_t r : bins[i].tris)
        {
            const TriSetup& t = records[r];
            const size_t tri = source.empty() ? r : source[r];
            const P3 verts[3] = {{{t.vert[0][0], t.vert[0][1], t.vert[0][2]}},
                                 {{t.vert[1][0], t.vert[1][1], t.vert[1][2]}},
                                 {{t.vert[2][0], t.vert[2][1], t.vert[2][2]}}};
            const TriangleNormal tn = triangleNormal(t);
            const P3 normal{{tn.unit[0], tn.unit[1], tn.unit[2]}};
            const int64_t* normalQ = tn.fixed.data();
            const int32_t material = mesh.triangleMaterial.empty() ? -1 : mesh.triangleMaterial[tri];
            const TriangleColor surface(mesh, tri, verts, t.lo[3]);
            VoxelClipper clipper(verts, t.lo[3], normal);
            // Two passes over the triangle's voxels: the parts (clipping, its branches hard to predict), then their
            // colours and sums (one long chain of dependent arithmetic a part, without such branches, so that the
            // processor overlaps consecutive parts' chains).
            work.parts.clear();
            forEachOverlap(t, tile, grid, [&](int x, int y, int z) {
                const int64_t slot = index.slot(set, x, y, z);
                if (slot < 0)
                    return; // not in the set: the caller gave another triangle set
                const int box[3] = {x - t.lo[0], y - t.lo[1], z - t.lo[2]};
                work.parts.push_back({uint32_t(slot), clipper.part(box)});
            });
            for (const auto& [slot, part] : work.parts)
            {
                std::array<float, 4> color{1, 1, 1, 1};
                if (mask & kAttrColor)
                    color = surface.at(part.sample, lut);
                accumulate(work.sums[slot], part, color, normalQ, mask);
                if (mask & kAttrMaterial)
                    work.materials.push_back({slot, material, part.weight});
            }
        }
        std::sort(work.materials.begin(), work.materials.end());
        const MaterialEntry* m = work.materials.data();
        const MaterialEntry* mEnd = m + work.materials.size();
        for (const auto& entry : index.bricks())
        {
            const uint32_t n = set.bricks()[entry.global].count();
            for (uint32_t k = 0; k < n; ++k)
            {
                const uint32_t slot = entry.firstSlot + k;
                const uint64_t global = brickStart[entry.global] + k;
                finishVoxel(work.sums[slot], mask, out, global);
                if (mask & kAttrMaterial)
                {
                    const MaterialEntry* e = m;
                    while (e != mEnd && e->slot == slot)
                        ++e;
                    if (e != m)
                        out.material[global] = pickMaterial(m, e);
                    m = e;
                }
            }
        }
    });
    return out;
}

} // namespace vox
