#include "core/distance.h"

#include "core/cancel.h"
#include "core/solid.h"
#include "core/triangle_setup.h"
#include "shaders/interface.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>

namespace vox
{

double pointTriangleDistance2(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c)
{
    const auto sub = [](const Vec3d& x, const Vec3d& y) { return Vec3d{x[0] - y[0], x[1] - y[1], x[2] - y[2]}; };
    const auto dot = [](const Vec3d& x, const Vec3d& y) { return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]; };
    const auto dist2 = [&](const Vec3d& q)
    {
        const Vec3d d = sub(p, q);
        return dot(d, d);
    };
    const auto along = [](const Vec3d& o, const Vec3d& d, double t) {
        return Vec3d{o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]};
    };
    const Vec3d ab = sub(b, a), ac = sub(c, a), ap = sub(p, a);
    const double d1 = dot(ab, ap), d2 = dot(ac, ap);
    if (d1 <= 0 && d2 <= 0)
        return dist2(a);
    const Vec3d bp = sub(p, b);
    const double d3 = dot(ab, bp), d4 = dot(ac, bp);
    if (d3 >= 0 && d4 <= d3)
        return dist2(b);
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0)
        return dist2(along(a, ab, d1 / (d1 - d3)));
    const Vec3d cp = sub(p, c);
    const double d5 = dot(ab, cp), d6 = dot(ac, cp);
    if (d6 >= 0 && d5 <= d6)
        return dist2(c);
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0)
        return dist2(along(a, ac, d2 / (d2 - d6)));
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
        return dist2(along(b, sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6))));
    const double denom = 1.0 / (va + vb + vc);
    const double v = vb * denom, w = vc * denom;
    return dist2(Vec3d{a[0] + ab[0] * v + ac[0] * w, a[1] + ab[1] * v + ac[1] * w, a[2] + ab[2] * v + ac[2] * w});
}

namespace
{
constexpr int kSdfTile = kBandTile;
// Cores from which signedDistance runs the inside rule beside the band rather than before it.
constexpr int kBesideCores = 8;
static_assert(kBandTriDoubles == VOX_SDF_TRI_DOUBLES && kBandTriP == VOX_SDF_TRI_P && kBandTriA == VOX_SDF_TRI_A &&
                  kBandTriAxis == VOX_SDF_TRI_AXIS && kBandTriPlanar == VOX_SDF_TRI_PLANAR &&
                  kBandTriLo == VOX_SDF_TRI_LO && kBandTriHi == VOX_SDF_TRI_HI && kBandTriFlat == VOX_SDF_TRI_FLAT &&
                  kBandTile == VOX_SDF_TILE,
              "shaders/interface.h mirrors the device layout of the band");
static_assert(kBrickDim == 8, "DistanceBrick is an 8^3 OpenVDB leaf");

// A triangle for the distance pass, in voxel units. Its distance is taken in an orthonormal frame of its own (Jones
// 1995, "3D distance from a point to a triangle"; Eberly, "Distance between point and triangle in 3D"): origin
// vertex a of the longest edge ab, axes e0 along ab, e1 in the plane towards c, n the unit normal. A point's frame
// coordinates (s, t, h) are linear in its position, so along a column they are one multiply-add each; the squared
// distance is h^2 plus the squared 2-D distance of (s, t) to the triangle (0, 0), (len, 0), (cx, cy), cy > 0, whose
// three edges are counter-clockwise. A triangle too thin for a stable frame (twice its area below 1e-6 of the
// squared longest edge: a sliver, a segment or a point) takes Ericson's closest point (pointTriangleDistance2) at
// each candidate instead.
// The triangle in its frame's plane: edge i starts at (su, sv), has unit direction (du, dv) and length len; its
// outward normal is (dv, -du) (counter-clockwise).
struct PlanarTri
{
    double su[3], sv[3], du[3], dv[3], len[3];
};

struct BandTri
{
    Vec3d p[3];
    Vec3i lo, hi;      // voxels whose centre lies within the half width of the bounding box, clamped to the grid
    bool flat = false; // the frame is used
    Vec3d a;           // frame origin
    double axis[3][3]; // e0, e1, n
    PlanarTri planar;
};

void setFrame(BandTri& b)
{
    const auto sub = [](const Vec3d& x, const Vec3d& y) { return Vec3d{x[0] - y[0], x[1] - y[1], x[2] - y[2]}; };
    const auto dot = [](const Vec3d& x, const Vec3d& y) { return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]; };
    const auto cross = [](const Vec3d& x, const Vec3d& y)
    { return Vec3d{x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]}; };
    int first = 0; // the longest edge (first, first + 1)
    double longest = -1;
    for (int i = 0; i < 3; ++i)
    {
        const Vec3d e = sub(b.p[(i + 1) % 3], b.p[i]);
        if (dot(e, e) > longest)
        {
            longest = dot(e, e);
            first = i;
        }
    }
    const Vec3d& a = b.p[first];
    const Vec3d ab = sub(b.p[(first + 1) % 3], a), ac = sub(b.p[(first + 2) % 3], a);
    const Vec3d nr = cross(ab, ac);
    const double l = std::sqrt(longest), area2 = std::sqrt(dot(nr, nr));
    if (!(area2 > 1e-6 * longest))
        return;
    b.flat = true;
    b.a = a;
    for (int c = 0; c < 3; ++c)
    {
        b.axis[0][c] = ab[c] / l;
        b.axis[2][c] = nr[c] / area2;
    }
    const Vec3d e0{b.axis[0][0], b.axis[0][1], b.axis[0][2]}, n{b.axis[2][0], b.axis[2][1], b.axis[2][2]};
    const Vec3d e1 = cross(n, e0);
    for (int c = 0; c < 3; ++c)
        b.axis[1][c] = e1[c];
    const double qu[3] = {0, l, dot(ac, e0)}, qv[3] = {0, 0, dot(ac, e1)};
    for (int i = 0; i < 3; ++i)
    {
        const int j = (i + 1) % 3;
        PlanarTri& p = b.planar;
        p.su[i] = qu[i];
        p.sv[i] = qv[i];
        p.len[i] = std::hypot(qu[j] - qu[i], qv[j] - qv[i]);
        p.du[i] = (qu[j] - qu[i]) / p.len[i];
        p.dv[i] = (qv[j] - qv[i]) / p.len[i];
    }
}

std::vector<BandTri> bandTriangles(const Mesh& mesh, const GridSpec& grid, double hw)
{
    std::vector<BandTri> out(mesh.triangles.size());
    tbb::parallel_for(size_t(0), out.size(),
                      [&](size_t t)
                      {
                          BandTri& b = out[t];
                          for (int i = 0; i < 3; ++i)
                              for (int a = 0; a < 3; ++a)
                                  b.p[i][a] = grid.toVoxel(double(mesh.positions[mesh.triangles[t][i]][a]), a);
                          for (int a = 0; a < 3; ++a)
                          {
                              const double mn = std::min({b.p[0][a], b.p[1][a], b.p[2][a]});
                              const double mx = std::max({b.p[0][a], b.p[1][a], b.p[2][a]});
                              b.lo[a] = int(std::clamp(std::ceil(mn - hw - 0.5), 0.0, double(grid.dims[a])));
                              b.hi[a] = int(std::clamp(std::floor(mx + hw - 0.5), -1.0, double(grid.dims[a] - 1)));
                          }
                          setFrame(b);
                      });
    return out;
}

// (tile, triangle) pairs, sorted: the tiles of kSdfTile voxels each triangle's band box meets.
std::vector<uint64_t> binBand(const std::vector<BandTri>& tris, const Vec3i& tiles)
{
    tbb::enumerable_thread_specific<std::vector<uint64_t>> local;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, tris.size(), 256),
                      [&](const tbb::blocked_range<size_t>& r)
                      {
                          auto& mine = local.local();
                          for (size_t t = r.begin(); t < r.end(); ++t)
                          {
                              const BandTri& b = tris[t];
                              if (b.lo[0] > b.hi[0] || b.lo[1] > b.hi[1] || b.lo[2] > b.hi[2])
                                  continue;
                              for (int i = b.lo[0] / kSdfTile; i <= b.hi[0] / kSdfTile; ++i)
                                  for (int j = b.lo[1] / kSdfTile; j <= b.hi[1] / kSdfTile; ++j)
                                      for (int k = b.lo[2] / kSdfTile; k <= b.hi[2] / kSdfTile; ++k)
                                          mine.push_back((uint64_t((uint64_t(i) * tiles[1] + j) * tiles[2] + k) << 32) |
                                                         t);
                          }
                      });
    std::vector<uint64_t> pairs;
    for (auto& part : local)
        pairs.insert(pairs.end(), part.begin(), part.end());
    tbb::parallel_sort(pairs.begin(), pairs.end());
    return pairs;
}

// The box [lo, hi] of voxel indices clipped to the tile; false if empty.
bool clipToTile(const Vec3i& lo, const Vec3i& hi, const Vec3i& origin, int (&l)[3], int (&h)[3])
{
    for (int a = 0; a < 3; ++a)
    {
        l[a] = std::max(lo[a], origin[a]);
        h[a] = std::min(hi[a], origin[a] + kSdfTile - 1);
        if (l[a] > h[a])
            return false;
    }
    return true;
}

size_t tileIndex(const Vec3i& origin, int x, int y, int z)
{
    return (size_t(x - origin[0]) * kSdfTile + size_t(y - origin[1])) * kSdfTile + size_t(z - origin[2]);
}

// Squared distance from (s, t) in the triangle's plane to the triangle: 0 inside (every edge function <= 0), else
// the nearest of the three edge segments (perpendicular part squared plus the part beyond the segment's ends).
// Branch-free, so that the column loop vectorizes.
inline double planarDistance2(const PlanarTri& b, double s, double t)
{
    double nearest = HUGE_VAL, outside = -HUGE_VAL;
    for (int i = 0; i < 3; ++i)
    {
        const double ps = s - b.su[i], pt = t - b.sv[i];
        const double across = ps * b.dv[i] - pt * b.du[i];
        const double along = ps * b.du[i] + pt * b.dv[i];
        const double beyond = std::max(std::max(0.0, -along), along - b.len[i]);
        outside = std::max(outside, across);
        nearest = std::min(nearest, across * across + beyond * beyond);
    }
    return outside <= 0 ? 0.0 : nearest;
}

// A sliver's candidates: Ericson's closest point at every centre of its box in the tile.
void distanceTileSliver(const BandTri& b, const int (&lo)[3], const int (&hi)[3], const Vec3i& origin, double* best)
{
    for (int x = lo[0]; x <= hi[0]; ++x)
        for (int y = lo[1]; y <= hi[1]; ++y)
            for (int z = lo[2]; z <= hi[2]; ++z)
            {
                double& d = best[tileIndex(origin, x, y, z)];
                d = std::min(d, pointTriangleDistance2({x + 0.5, y + 0.5, z + 0.5}, b.p[0], b.p[1], b.p[2]));
            }
}

// Lanes of the widest vector a clone of distanceTileTriangle uses (AVX-512: 8 doubles). Its vectorized loops run
// over whole multiples of it, so that no clone has a scalar remainder (which had been a sixth of the function's time
// on rows of 8 columns and 30 candidates); the lanes past the end compute values nobody reads.
constexpr int kLanes = 8;
static_assert(kSdfTile % kLanes == 0, "a row's columns, padded, fit the tile's");

// One row's candidates (at most a tile's columns times its depths), as structure of arrays for the vectorized loop,
// with room for the lanes past the last candidate (zeros at first, then earlier rows' values: nothing reads them).
struct RowCandidates
{
    static constexpr int kSize = kSdfTile * kSdfTile + kLanes - 1;
    double s[kSize]{}, t[kSize]{}, h2[kSize]{}, d2[kSize]{};
    uint32_t index[kSize]{};
};

// One triangle's candidates in one tile, into the running minimum `best` (squared voxels, starting at hw^2, so that
// only the band is ever written). Columns run along the normal's dominant axis w (|n_w| >= 1/sqrt(3)). At offset
// L from the column's point on the plane (h = 0, planar distance g), h = n_w L exactly and the planar distance is
// at least g - m |L| (m = sqrt(1 - n_w^2), how fast the column moves along the plane), so the squared distance is at
// least n_w^2 L^2 + (g - m |L|)^2 while m |L| < g: never below (g n_w)^2, so a column with g n_w >= hw is skipped,
// and below hw^2 only for |L| < g m + sqrt(hw^2 - g^2 n_w^2) (when g >= m hw / n_w; else |L| < hw / n_w, where
// |h| < hw). A row of columns at a time: their g (vectorized), then the depths in each reach listed (kLanes at a
// time, each column's written over the previous one's extra lanes), their distances (vectorized), the minimum. The
// loops have no branches, so GCC vectorizes them; the AVX-512 and AVX2 clones, where the CPU has them, run the same
// arithmetic (-ffp-contract=off keeps it free of fused multiply-adds): the same bytes.
__attribute__((target_clones("arch=x86-64-v4", "avx2", "default"))) void distanceTileTriangle(const BandTri& b,
                                                                                              const Vec3i& origin,
                                                                                              double hw,
                                                                                              double* best,
                                                                                              RowCandidates& row)
{
    int lo[3], hi[3];
    if (!clipToTile(b.lo, b.hi, origin, lo, hi))
        return;
    if (!b.flat)
        return distanceTileSliver(b, lo, hi, origin, best);
    // Local copies: the compiler keeps them in registers, as they cannot alias the rows being written.
    const PlanarTri planar = b.planar;
    const Vec3d a = b.a;
    double e0[3], e1[3], n[3];
    for (int c = 0; c < 3; ++c)
    {
        e0[c] = b.axis[0][c];
        e1[c] = b.axis[1][c];
        n[c] = b.axis[2][c];
    }
    const int w = std::abs(n[0]) >= std::abs(n[1]) && std::abs(n[0]) >= std::abs(n[2])
                      ? 0
                      : (std::abs(n[1]) >= std::abs(n[2]) ? 1 : 2);
    int u, v;
    projectionAxes(w, u, v);
    const double nw = std::abs(n[w]), m = std::sqrt(std::max(0.0, 1 - nw * nw)), toPlane = -1 / n[w];
    const int stride[3] = {kSdfTile * kSdfTile, kSdfTile, 1};
    const int columns = hi[v] - lo[v] + 1, lanes = (columns + kLanes - 1) / kLanes * kLanes;
    double bs[kSdfTile], bt[kSdfTile], bh[kSdfTile], first[kSdfTile], last[kSdfTile];
    for (int i = lo[u]; i <= hi[u]; ++i)
    {
        const double ru = i + 0.5 - a[u];
        // Frame coordinates at depth coordinate c_w = 0 (then c = base + axis[w] c_w), the on-plane distance and the
        // depths within the reach (vectorized; a skipped column gets first > last).
        if (lanes % kLanes != 0)
            __builtin_unreachable(); // tells GCC: no remainder loop
        for (int j = 0; j < lanes; ++j)
        {
            const double rv = lo[v] + j + 0.5 - a[v];
            bs[j] = e0[u] * ru + e0[v] * rv - e0[w] * a[w];
            bt[j] = e1[u] * ru + e1[v] * rv - e1[w] * a[w];
            bh[j] = n[u] * ru + n[v] * rv - n[w] * a[w];
            const double onPlane = bh[j] * toPlane;
            const double g2 = planarDistance2(planar, bs[j] + e0[w] * onPlane, bt[j] + e1[w] * onPlane);
            const double g = std::sqrt(g2), slanted = g * m + std::sqrt(std::max(0.0, hw * hw - g2 * nw * nw));
            const double reach = g >= m * hw / nw ? slanted : hw / nw;
            // Centres k + 1/2 within the reach (one rounding from the bound: a centre it drops lies within 1e-12
            // voxel of the band's edge, where either side is right). min(max()) is std::clamp without branches.
            const double k0 = std::min(std::max(std::ceil(onPlane - reach - 0.5), double(lo[w])), double(hi[w]) + 1);
            const double k1 = std::min(std::max(std::floor(onPlane + reach - 0.5), double(lo[w]) - 1), double(hi[w]));
            first[j] = k0;
            last[j] = g2 * nw * nw >= hw * hw ? k0 - 1 : k1;
        }
        int count = 0;
        for (int j = 0; j < columns; ++j)
        {
            const int k0 = int(first[j]), depths = int(last[j]) - k0 + 1;
            const int base = (i - origin[u]) * stride[u] + (lo[v] + j - origin[v]) * stride[v] +
                             (k0 - origin[w]) * stride[w];
            for (int q0 = 0; q0 < depths; q0 += kLanes)
                for (int q = q0; q < q0 + kLanes; ++q)
                {
                    const double c = (k0 + q) + 0.5, h = bh[j] + n[w] * c;
                    row.s[count + q] = bs[j] + e0[w] * c;
                    row.t[count + q] = bt[j] + e1[w] * c;
                    row.h2[count + q] = h * h;
                    row.index[count + q] = uint32_t(base + q * stride[w]);
                }
            count += std::max(depths, 0);
        }
        const int padded = (count + kLanes - 1) / kLanes * kLanes;
        if (padded % kLanes != 0)
            __builtin_unreachable();
        for (int q = 0; q < padded; ++q)
            row.d2[q] = row.h2[q] + planarDistance2(planar, row.s[q], row.t[q]);
        // An unconditional store of the minimum: a store only where it is smaller was a branch mispredicted about
        // every other candidate (a fifth of this function at 512^3).
        for (int q = 0; q < count; ++q)
        {
            double* at = best + row.index[q];
            const double d = row.d2[q], was = *at;
            *at = d < was ? d : was;
        }
    }
}

// A tile's 4^3 bricks as the bits of one word: bit (bx * 4 + by) * 4 + bz, brick (bx, by, bz) of the tile.
constexpr int kTileBricks = kSdfTile / kBrickDim;
static_assert(kTileBricks * kTileBricks * kTileBricks == 64, "a tile's bricks are the bits of one word");

// The bricks of the tile that the voxel box [lo, hi] (inside the tile) meets.
uint64_t brickMask(const int (&lo)[3], const int (&hi)[3], const Vec3i& origin)
{
    int l[3], h[3];
    for (int a = 0; a < 3; ++a)
    {
        l[a] = (lo[a] - origin[a]) >> kBrickLog2;
        h[a] = (hi[a] - origin[a]) >> kBrickLog2;
    }
    const uint64_t zRun = ((uint64_t(1) << (h[2] - l[2] + 1)) - 1) << l[2];
    uint64_t mask = 0;
    for (int bx = l[0]; bx <= h[0]; ++bx)
        for (int by = l[1]; by <= h[1]; ++by)
            mask |= zRun << ((bx * kTileBricks + by) * kTileBricks);
    return mask;
}

// A brick's band: where d2 < hw2 the voxel is active, its value the distance in world units, negative where `inside`
// says inside except a distance of zero (+0 on the surface); out gets the active and inside masks, `packed` the
// active voxels' values in brickBit order. Returns the number of active voxels. `d2` holds the brick's squared
// distances in brickBit order (anything not below hw2, NaN included, is outside the band), `inside` the inside set's
// 8 words of the brick (or zeros: unsigned values, for applySigns). Flat loops over the brick's 512 voxels in brickBit
// order, without branches, so that they vectorize (sqrt needs -fno-math-errno for that: core/CMakeLists.txt); every
// clone gives the same bytes (sqrt, the multiply and the conversion are exact IEEE operations, the sign a bit flip).
__attribute__((target_clones("arch=x86-64-v4", "avx2", "default"))) uint32_t brickValues(const double* d2,
                                                                                         const uint64_t* inside,
                                                                                         double hw2,
                                                                                         double voxelSize,
                                                                                         DistanceBrick& out,
                                                                                         float* packed)
{
    constexpr int kVoxels = kBrickVoxels;
    alignas(64) uint32_t negative[kVoxels]; // the float sign bit where inside
    alignas(64) uint8_t band[kVoxels];
    alignas(64) float value[kVoxels];
    for (int i = 0; i < kVoxels; ++i)
        negative[i] = uint32_t((inside[i >> 6] >> (i & 63)) & 1u) << 31;
    for (int i = 0; i < kVoxels; ++i)
    {
        // Non-short-circuit | and a select: no control flow in the loop.
        band[i] = d2[i] < hw2;
        const float d = float(std::sqrt(d2[i]) * voxelSize);
        value[i] = std::bit_cast<float>(std::bit_cast<uint32_t>(d) ^ (negative[i] & (d > 0 ? ~0u : 0u)));
    }
    // The band's values packed: a store at every voxel, the cursor moved past the active ones (no branch).
    uint32_t count = 0;
    for (int i = 0; i < kVoxels; ++i)
    {
        packed[count] = value[i];
        count += band[i];
    }
    // Eight flags (bytes 0 or 1) to eight bits: the multiply adds each byte's bit into the top byte.
    for (int x = 0; x < kBrickDim; ++x)
    {
        uint64_t active = 0;
        for (int y = 0; y < kBrickDim; ++y)
        {
            uint64_t flags;
            std::memcpy(&flags, band + (x * kBrickDim + y) * kBrickDim, sizeof(flags));
            active |= ((flags * 0x0102040810204080ull) >> 56) << (y * kBrickDim);
        }
        out.active[x] = active;
        out.inside[x] = inside[x];
    }
    return count;
}

// A thread's band bricks of one slab, unsorted; each brick's offset is into `values`.
// A brick of a slab and the part holding its values.
struct SlabBrick
{
    const DistanceBrick* brick;
    const float* values;
};

struct BandPart
{
    std::vector<DistanceBrick> bricks;
    std::vector<float> values;

    // Its bricks, for appendSlab.
    void listInto(std::vector<SlabBrick>& order) const
    {
        for (const DistanceBrick& b : bricks)
            order.push_back({&b, values.data() + b.offset});
    }
    void clear()
    {
        bricks.clear();
        values.clear();
    }
};

// Per thread: the running minimum of a tile (hw^2 between tiles: only touched bricks are reset), the row scratch
// and the thread's bricks of two slabs of tiles, one being computed while the other is appended (reused from slab
// to slab: fresh pages cost more than the copy on the machines this runs on).
struct TileScratch
{
    std::vector<double> best;
    RowCandidates row;
    BandPart parts[2];
};

// The tile's band bricks (brickValues), appended to `out`: brickD2(bit, scratch) gives the squared distances of
// touched brick `bit` (bit (bx * 4 + by) * 4 + bz of the tile) in brickBit order, in `scratch` or elsewhere. Signed by
// `inside` when given (the touched bits run in canonical order, so it is searched from the last brick found on), else
// unsigned (applySigns).
template <typename BrickD2>
void bandBricks(const DistanceField& f, const VoxelSet* inside, const Vec3i& origin, uint64_t touched,
                BrickD2&& brickD2, BandPart& out)
{
    const double hw2 = f.halfWidth * f.halfWidth;
    static constexpr uint64_t kOutside[kBrickDim]{};
    static const std::vector<Brick> kNone;
    const std::vector<Brick>& bricks = inside ? inside->bricks() : kNone;
    auto cursor = bricks.begin();
    alignas(64) double scratch[kBrickVoxels];
    for (; touched; touched &= touched - 1)
    {
        const int bit = std::countr_zero(touched);
        DistanceBrick db;
        db.coord = {(origin[0] >> kBrickLog2) + (bit >> 4), (origin[1] >> kBrickLog2) + ((bit >> 2) & 3),
                    (origin[2] >> kBrickLog2) + (bit & 3)};
        db.offset = out.values.size();
        cursor = std::lower_bound(cursor, bricks.end(), db.coord,
                                  [](const Brick& b, const Vec3i& c) { return b.coord < c; });
        const uint64_t* bits = cursor != bricks.end() && cursor->coord == db.coord ? cursor->bits : kOutside;
        float packed[kBrickVoxels];
        const uint32_t count = brickValues(brickD2(bit, scratch), bits, hw2, f.grid.voxelSize, db, packed);
        if (count > 0)
        {
            out.bricks.push_back(db);
            out.values.insert(out.values.end(), packed, packed + count);
        }
    }
}

// The inside rule's signs on the band made without them: each brick's inside bits, and its active values negated
// where inside except a distance of zero (+0 on the surface). The inside set is searched from the last brick found on
// (both run in canonical order).
void applySigns(DistanceField& f)
{
    const auto& inside = f.inside.bricks();
    const auto byCoord = [](const Brick& b, const Vec3i& c) { return b.coord < c; };
    tbb::parallel_for(tbb::blocked_range<size_t>(0, f.bricks.size(), 512),
                      [&](const tbb::blocked_range<size_t>& r)
                      {
                          auto cursor = inside.begin();
                          for (size_t i = r.begin(); i < r.end(); ++i)
                          {
                              DistanceBrick& b = f.bricks[i];
                              cursor = std::lower_bound(cursor, inside.end(), b.coord, byCoord);
                              if (cursor == inside.end() || cursor->coord != b.coord)
                                  continue;
                              uint32_t* v = reinterpret_cast<uint32_t*>(f.values.data() + b.offset);
                              for (int w = 0; w < kBrickDim; ++w)
                              {
                                  const uint64_t in = cursor->bits[w];
                                  b.inside[w] = in;
                                  for (uint64_t a = b.active[w]; a; a &= a - 1)
                                  {
                                      // The sign bit where inside and the distance is not zero (a positive float's
                                      // bits are nonzero).
                                      const uint32_t flip = uint32_t((in >> std::countr_zero(a)) & 1u) & (*v != 0);
                                      *v++ ^= flip << 31;
                                  }
                              }
                          }
                      });
}

// The CPU pass's brick of a tile's running minimum `best` (x-major, kSdfTile^3) into brickBit order, and that brick
// of `best` reset to hw^2 for the next tile (only touched bricks are ever written).
const double* takeTileBrick(double* best, int bit, double hw2, double* out)
{
    double* at =
        best + tileIndex({0, 0, 0}, (bit >> 4) * kBrickDim, ((bit >> 2) & 3) * kBrickDim, (bit & 3) * kBrickDim);
    for (int row = 0; row < kBrickDim * kBrickDim; ++row) // (x, y): kBrickDim contiguous z each
    {
        double* from = at + ((row >> kBrickLog2) * kSdfTile + (row & 7)) * kSdfTile;
        std::memcpy(out + row * kBrickDim, from, kBrickDim * sizeof(double));
        std::fill_n(from, kBrickDim, hw2);
    }
    return out;
}
} // namespace

uint64_t DistanceField::activeCount() const
{
    return values.size();
}

float DistanceField::value(const DistanceBrick& b, uint32_t bit) const
{
    if ((b.active[bit >> 6] >> (bit & 63)) & 1u)
        return values[b.offset + rankInBrick(b.active, bit)];
    return (b.inside[bit >> 6] >> (bit & 63)) & 1u ? -background : background;
}

namespace
{
// DistanceField::expand: the signed background first (the sign bit flipped where inside: -background exactly), in a
// flat loop without branches that vectorizes, then the active values over it. The writers expand every brick twice
// (leaf encoding, UUID hash): the scalar select this replaced was 5% of a 1024^3 bake's CPU time.
__attribute__((target_clones("arch=x86-64-v4", "avx2", "default"))) void expandBrick(const DistanceBrick& b,
                                                                                     const float* v,
                                                                                     float background, float* out)
{
    const uint32_t magnitude = std::bit_cast<uint32_t>(background);
    for (int h = 0; h < kBrickVoxels / 32; ++h) // 32-bit halves of the mask words: shifts of 32-bit lanes
    {
        const uint32_t half = uint32_t(b.inside[h >> 1] >> ((h & 1) * 32));
        for (uint32_t i = 0; i < 32; ++i)
            out[h * 32 + i] = std::bit_cast<float>(magnitude ^ ((half >> i) << 31));
    }
    for (int w = 0; w < kBrickVoxels / 64; ++w)
        for (uint64_t a = b.active[w]; a; a &= a - 1)
            out[w * 64 + std::countr_zero(a)] = *v++;
}
} // namespace

void DistanceField::expand(const DistanceBrick& b, float* out) const
{
    expandBrick(b, values.data() + b.offset, background, out);
}

float DistanceField::at(int x, int y, int z) const
{
    const Vec3i coord{x >> kBrickLog2, y >> kBrickLog2, z >> kBrickLog2};
    const auto it = std::lower_bound(bricks.begin(), bricks.end(), coord,
                                     [](const DistanceBrick& b, const Vec3i& c) { return b.coord < c; });
    if (it != bricks.end() && it->coord == coord)
        return value(*it, brickBit(x, y, z));
    return inside.contains(x, y, z) ? -background : background;
}

namespace
{
// The tiles of a band, in key order (x-major): where each tile's pairs begin, its origin and the bricks its
// triangles' boxes meet.
struct BandTiles
{
    std::vector<size_t> starts; // tile g's pairs are [starts[g], starts[g + 1])
    std::vector<Vec3i> origin;
    std::vector<uint64_t> touched;
};

BandTiles bandTiles(const std::vector<BandTri>& tris, const std::vector<uint64_t>& pairs, const Vec3i& tiles)
{
    BandTiles t;
    for (size_t i = 0; i < pairs.size(); ++i)
        if (i == 0 || (pairs[i] >> 32) != (pairs[i - 1] >> 32))
        {
            const uint64_t key = pairs[i] >> 32;
            t.starts.push_back(i);
            t.origin.push_back({int(key / (uint64_t(tiles[1]) * tiles[2])) * kSdfTile,
                                int(key / tiles[2] % tiles[1]) * kSdfTile, int(key % tiles[2]) * kSdfTile});
        }
    t.starts.push_back(pairs.size());
    t.touched.resize(t.origin.size());
    tbb::parallel_for(size_t(0), t.origin.size(),
                      [&](size_t g)
                      {
                          uint64_t mask = 0;
                          int lo[3], hi[3];
                          for (size_t i = t.starts[g]; i < t.starts[g + 1]; ++i)
                          {
                              const BandTri& b = tris[uint32_t(pairs[i])];
                              if (clipToTile(b.lo, b.hi, t.origin[g], lo, hi))
                                  mask |= brickMask(lo, hi, t.origin[g]);
                          }
                          t.touched[g] = mask;
                      });
    return t;
}

// The next pair's triangle record on its way to the cache while this pair's distances are taken (a record is five
// cache lines, read from anywhere in the triangles' array).
void prefetchRecord(const BandTri& b)
{
    const char* at = reinterpret_cast<const char*>(&b);
    for (size_t o = 0; o < sizeof(BandTri); o += 64)
        __builtin_prefetch(at + o);
}

// Appends a slab's bricks (in any order) to f.bricks in canonical order, their values to f.values.
void appendSlab(DistanceField& f, std::vector<SlabBrick>& order)
{
    std::sort(order.begin(), order.end(),
              [](const SlabBrick& a, const SlabBrick& b) { return a.brick->coord < b.brick->coord; });
    for (const SlabBrick& b : order)
    {
        DistanceBrick& out = f.bricks.emplace_back(*b.brick);
        out.offset = f.values.size();
        uint32_t count = 0;
        for (uint64_t w : out.active)
            count += uint32_t(std::popcount(w));
        f.values.insert(f.values.end(), b.values, b.values + count);
    }
}
// The band's work in the device's layout (BandDeviceInput).
BandDeviceInput deviceInput(const std::vector<BandTri>& tris, const std::vector<uint64_t>& pairs, const BandTiles& t,
                            double halfWidth)
{
    BandDeviceInput in;
    in.halfWidth = halfWidth;
    in.tris.resize(tris.size() * kBandTriDoubles);
    tbb::parallel_for(size_t(0), tris.size(),
                      [&](size_t i)
                      {
                          const BandTri& b = tris[i];
                          double* o = in.tris.data() + i * kBandTriDoubles;
                          for (int k = 0; k < 3; ++k)
                          {
                              for (int c = 0; c < 3; ++c)
                              {
                                  o[kBandTriP + k * 3 + c] = b.p[k][c];
                                  o[kBandTriAxis + k * 3 + c] = b.flat ? b.axis[k][c] : 0.0;
                              }
                              o[kBandTriA + k] = b.flat ? b.a[k] : 0.0;
                              o[kBandTriLo + k] = b.lo[k];
                              o[kBandTriHi + k] = b.hi[k];
                          }
                          const PlanarTri& q = b.planar;
                          const double* fields[5] = {q.su, q.sv, q.du, q.dv, q.len};
                          for (int f = 0; f < 5; ++f)
                              for (int k = 0; k < 3; ++k)
                                  o[kBandTriPlanar + f * 3 + k] = b.flat ? fields[f][k] : 0.0;
                          o[kBandTriFlat] = b.flat ? 1.0 : 0.0;
                          o[kBandTriFlat + 1] = 0.0;
                      });
    in.pairs.resize(pairs.size() * 2);
    for (size_t g = 0; g + 1 < t.starts.size(); ++g)
        for (size_t p = t.starts[g]; p < t.starts[g + 1]; ++p)
        {
            in.pairs[p * 2] = uint32_t(pairs[p]);
            in.pairs[p * 2 + 1] = uint32_t(g);
        }
    in.tilePairs = t.starts;
    in.touched = t.touched;
    in.tiles.resize(t.origin.size() * 4);
    for (size_t g = 0; g < t.origin.size(); ++g)
    {
        for (int a = 0; a < 3; ++a)
            in.tiles[g * 4 + a] = t.origin[g][a];
        in.tiles[g * 4 + 3] = int32_t(in.bricks);
        in.bricks += size_t(std::popcount(t.touched[g]));
    }
    return in;
}

// A device's packed brick (its band mask and band values) as kBrickVoxels squared distances in brickBit order, NaN
// outside the band (brickValues' input).
const double* expandPacked(const uint32_t* mask, const double* values, double* out)
{
    std::fill_n(out, kBrickVoxels, std::numeric_limits<double>::quiet_NaN());
    for (int w = 0; w < kBrickVoxels / 32; ++w)
        for (uint32_t m = mask[w]; m; m &= m - 1)
            out[w * 32 + std::countr_zero(m)] = *values++;
    return out;
}

// The band from a device's squared distances: each range of tiles it hands back is turned into bricks slab by slab
// (the tiles in parallel), and a slab is appended once its last tile is in. The bricks are unsigned (applySigns).
void deviceBand(DistanceField& f, const std::vector<BandTri>& tris, const std::vector<uint64_t>& pairs,
                const BandTiles& t, const std::vector<size_t>& slabs, BandDevice& device)
{
    const BandDeviceInput in = deviceInput(tris, pairs, t, f.halfWidth);
    // Slab k's bricks go into parts[k & 1]; a finished slab is appended while the next one's bricks are made (the
    // parts hold copies: a window's data is gone after its call).
    tbb::enumerable_thread_specific<BandPart> parts[2];
    std::vector<SlabBrick> order;
    size_t slab = 0;      // the slab being made: its tiles are [slabs[slab], slabs[slab + 1])
    bool pending = false; // slab - 1 is made and not yet appended
    const auto append = [&](size_t k)
    {
        order.clear();
        for (const BandPart& p : parts[k & 1])
            p.listInto(order);
        appendSlab(f, order);
        for (BandPart& p : parts[k & 1])
            p.clear();
    };
    const auto window = [&](const BandDevice::Window& w)
    {
        throwIfCancelled();
        const size_t first = size_t(in.tiles[w.tileBegin * 4 + 3]);
        while (slab + 1 < slabs.size() && slabs[slab] < w.tileEnd)
        {
            const size_t from = std::max(w.tileBegin, slabs[slab]), to = std::min(w.tileEnd, slabs[slab + 1]);
            auto& into = parts[slab & 1];
            const auto make = [&]
            {
                tbb::parallel_for(from, to,
                                  [&](size_t g)
                                  {
                                      const uint64_t touched = t.touched[g];
                                      const size_t tile = size_t(in.tiles[g * 4 + 3]) - first;
                                      const auto brickD2 = [&](int bit, double* scratch)
                                      {
                                          const uint64_t below = touched & ((uint64_t(1) << bit) - 1);
                                          const size_t b = tile + size_t(std::popcount(below));
                                          return expandPacked(w.masks + b * 16, w.values + w.offsets[b], scratch);
                                      };
                                      bandBricks(f, nullptr, t.origin[g], touched, brickD2, into.local());
                                  });
            };
            if (pending)
                tbb::parallel_invoke(make, [&] { append(slab - 1); });
            else
                make();
            pending = false;
            if (to < slabs[slab + 1])
                break; // the slab goes on in the next window
            pending = true;
            ++slab;
        }
    };
    device.run(in, window);
    if (pending)
        append(slab - 1);
}
} // namespace

DistanceField signedDistance(const Mesh& mesh, const GridSpec& grid, double halfWidth, BandDevice* device)
{
    DistanceField f;
    f.grid = grid;
    f.halfWidth = halfWidth;
    f.background = float(halfWidth * grid.voxelSize);
    // With a device, or on many cores (where the inside rule leaves most of them idle), the inside rule runs beside
    // the band, which is made unsigned; the signs go on once both are done (applySigns). On a few cores both would
    // only take turns: the inside rule first, and the bricks signed as they are made.
    const bool beside = device || tbb::this_task_arena::max_concurrency() >= kBesideCores;
    // A task of the caller's arena (its thread limit holds); a thread blocked in the device's waits leaves it to the
    // arena's workers.
    VoxelSet insideSet;
    tbb::task_group insideTask;
    if (beside)
        insideTask.run([&] { insideSet = insideVoxels(mesh, grid); });
    else
        f.inside = insideVoxels(mesh, grid);
    const auto sign = [&]
    {
        if (!beside)
            return;
        const auto t0 = std::chrono::steady_clock::now();
        insideTask.wait();
        f.inside = std::move(insideSet);
        if (device)
            device->insideWaitMs =
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        applySigns(f);
    };
    const std::vector<BandTri> tris = bandTriangles(mesh, grid, halfWidth);
    const Vec3i tiles{(grid.dims[0] + kSdfTile - 1) / kSdfTile, (grid.dims[1] + kSdfTile - 1) / kSdfTile,
                      (grid.dims[2] + kSdfTile - 1) / kSdfTile};
    const std::vector<uint64_t> pairs = binBand(tris, tiles);
    throwIfCancelled();
    const BandTiles t = bandTiles(tris, pairs, tiles);
    // Every band brick is a touched one: room for them all at once, so that f.bricks and f.values are written once, in
    // place (a reservation touches no page; only the band's values are written).
    size_t bound = 0;
    for (uint64_t m : t.touched)
        bound += size_t(std::popcount(m));
    f.bricks.reserve(bound);
    f.values.reserve(bound * kBrickVoxels);
    // A slab of tiles (whole tile rows in x) holds the bricks of whole brick rows in x, a contiguous part of canonical
    // order: its tiles run in parallel, then its bricks are sorted and appended, while the next slab's tiles run. A
    // slab has enough tiles to keep every thread busy; the output does not depend on where slabs end.
    const size_t minTiles = 16 * size_t(tbb::this_task_arena::max_concurrency());
    std::vector<size_t> slabs{0}; // slab i's tiles are [slabs[i], slabs[i + 1])
    for (size_t g = 1; g <= t.origin.size(); ++g)
        if (g == t.origin.size() || (t.origin[g][0] != t.origin[g - 1][0] && g - slabs.back() >= minTiles))
            slabs.push_back(g);
    if (device)
    {
        deviceBand(f, tris, pairs, t, slabs, *device);
        sign();
        return f;
    }
    tbb::enumerable_thread_specific<TileScratch> scratch;
    const auto computeSlab = [&](size_t i)
    {
        tbb::parallel_for(slabs[i], slabs[i + 1],
                          [&](size_t g)
                          {
                              throwIfCancelled();
                              TileScratch& s = scratch.local();
                              if (s.best.empty())
                                  s.best.assign(size_t(kSdfTile) * kSdfTile * kSdfTile, halfWidth * halfWidth);
                              for (size_t p = t.starts[g]; p < t.starts[g + 1]; ++p)
                              {
                                  if (p + 1 < t.starts[g + 1])
                                      prefetchRecord(tris[uint32_t(pairs[p + 1])]);
                                  distanceTileTriangle(tris[uint32_t(pairs[p])], t.origin[g], halfWidth, s.best.data(),
                                                       s.row);
                              }
                              const double hw2 = halfWidth * halfWidth;
                              bandBricks(
                                  f, beside ? nullptr : &f.inside, t.origin[g], t.touched[g],
                                  [&](int bit, double* out) { return takeTileBrick(s.best.data(), bit, hw2, out); },
                                  s.parts[i & 1]);
                          });
    };
    std::vector<SlabBrick> order;
    for (size_t i = 0; i < slabs.size(); ++i)
    {
        // Slab i - 1 is computed, slab i - 2 appended: gather the one, clear the other.
        order.clear();
        for (TileScratch& s : scratch)
        {
            s.parts[i & 1].clear();
            if (i > 0)
                s.parts[(i - 1) & 1].listInto(order);
        }
        tbb::parallel_invoke(
            [&]
            {
                if (i + 1 < slabs.size())
                    computeSlab(i);
            },
            [&] { appendSlab(f, order); });
    }
    sign();
    return f;
}

} // namespace vox
