#include "core/distance.h"

#include "core/cancel.h"
#include "core/solid.h"
#include "core/triangle_setup.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <bit>
#include <cmath>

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
constexpr int kSdfTile = 16;

// A triangle for the distance pass: vertices in voxel units, unit normal, and the voxel box of the centres within
// the half width of its bounding box.
struct BandTri
{
    Vec3d p[3];
    double n[3]{0, 0, 0}, offset = 0; // unit normal and n . p[0]
    Vec3d boxLo, boxHi;               // bounding box
    Vec3i lo, hi;                     // voxels whose centre lies within the half width of the box
    Vec3i nearLo, nearHi;             // ... within one voxel (or the half width, if less): the seeds
};

std::vector<BandTri> bandTriangles(const Mesh& mesh, const GridSpec& grid, double hw)
{
    std::vector<BandTri> out(mesh.triangles.size());
    tbb::parallel_for(
        size_t(0), out.size(),
        [&](size_t t)
        {
            BandTri& b = out[t];
            for (int i = 0; i < 3; ++i)
                for (int a = 0; a < 3; ++a)
                    b.p[i][a] = grid.toVoxel(double(mesh.positions[mesh.triangles[t][i]][a]), a);
            const Vec3d& A = b.p[0];
            const double e1[3] = {b.p[1][0] - A[0], b.p[1][1] - A[1], b.p[1][2] - A[2]};
            const double e2[3] = {b.p[2][0] - A[0], b.p[2][1] - A[1], b.p[2][2] - A[2]};
            double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
            const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
            if (len > 0)
                for (int a = 0; a < 3; ++a)
                    b.n[a] = n[a] / len;
            b.offset = b.n[0] * A[0] + b.n[1] * A[1] + b.n[2] * A[2];
            for (int a = 0; a < 3; ++a)
            {
                const double mn = std::min({b.p[0][a], b.p[1][a], b.p[2][a]});
                const double mx = std::max({b.p[0][a], b.p[1][a], b.p[2][a]});
                const double m = std::min(hw, 1.0);
                b.boxLo[a] = mn;
                b.boxHi[a] = mx;
                b.lo[a] = int(std::clamp(std::ceil(mn - hw - 0.5), 0.0, double(grid.dims[a])));
                b.hi[a] = int(std::clamp(std::floor(mx + hw - 0.5), -1.0, double(grid.dims[a] - 1)));
                b.nearLo[a] = int(std::clamp(std::ceil(mn - m - 0.5), 0.0, double(grid.dims[a])));
                b.nearHi[a] = int(std::clamp(std::floor(mx + m - 0.5), -1.0, double(grid.dims[a] - 1)));
            }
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

// A tile's working arrays, x-major, z fastest: the exact squared distance to the nearest triangle tried so far, and
// an upper bound of the distance (voxels) from the seeds, spread by the triangle inequality.
struct BandScratch
{
    std::vector<double> best;
    std::vector<float> bound;
};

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

// Pass 1: exact distances at the centres within one voxel of the triangle's box.
void seedTriangle(const BandTri& b, const Vec3i& origin, BandScratch& s)
{
    int l[3], h[3];
    if (!clipToTile(b.nearLo, b.nearHi, origin, l, h))
        return;
    for (int x = l[0]; x <= h[0]; ++x)
        for (int y = l[1]; y <= h[1]; ++y)
            for (int z = l[2]; z <= h[2]; ++z)
            {
                const size_t i = tileIndex(origin, x, y, z);
                const double d2 = pointTriangleDistance2({x + 0.5, y + 0.5, z + 0.5}, b.p[0], b.p[1], b.p[2]);
                if (d2 < s.best[i])
                {
                    s.best[i] = d2;
                    s.bound[i] = float(std::sqrt(d2));
                }
            }
}

// The seeds' bounds spread to the whole tile: bound(v) <= bound(v -+ e_a) + 1 (a path of unit steps is at least as
// long as the straight line), one sweep each way along each axis.
void spreadBounds(std::vector<float>& bound)
{
    const int n = kSdfTile;
    float* b = bound.data();
    const auto relax = [](float* dst, const float* src, int count)
    {
        for (int i = 0; i < count; ++i) // whole rows or planes at once: vectorized
            dst[i] = std::min(dst[i], src[i] + 1.0f);
    };
    for (int x = 1; x < n; ++x) // along x: planes of n * n
        relax(b + x * n * n, b + (x - 1) * n * n, n * n);
    for (int x = n - 2; x >= 0; --x)
        relax(b + x * n * n, b + (x + 1) * n * n, n * n);
    for (int x = 0; x < n; ++x) // along y: rows of n
    {
        float* plane = b + x * n * n;
        for (int y = 1; y < n; ++y)
            relax(plane + y * n, plane + (y - 1) * n, n);
        for (int y = n - 2; y >= 0; --y)
            relax(plane + y * n, plane + (y + 1) * n, n);
    }
    for (int r = 0; r < n * n; ++r) // along z: each line in turn
    {
        float* line = b + r * n;
        for (int z = 1; z < n; ++z)
            line[z] = std::min(line[z], line[z - 1] + 1.0f);
        for (int z = n - 2; z >= 0; --z)
            line[z] = std::min(line[z], line[z + 1] + 1.0f);
    }
}

// Pass 2: every centre within the half width of the triangle's plane and box, where a lower bound of its distance
// (the plane's, the box's) does not rule it out against the nearest tried so far, the spread bound and the band.
void distanceTileTriangle(const BandTri& b, const Vec3i& origin, double hw, BandScratch& s)
{
    int lo[3], hi[3];
    if (!clipToTile(b.lo, b.hi, origin, lo, hi))
        return;
    const double hw2 = hw * hw;
    // The innermost loop runs along the normal's dominant axis w, over the slab |plane distance| < hw only.
    const double an[3] = {std::abs(b.n[0]), std::abs(b.n[1]), std::abs(b.n[2])};
    const int w = an[0] >= an[1] && an[0] >= an[2] ? 0 : (an[1] >= an[2] ? 1 : 2);
    int u, v;
    projectionAxes(w, u, v);
    const size_t stride[3] = {size_t(kSdfTile) * kSdfTile, size_t(kSdfTile), 1};
    const auto boxGap = [&](int a, double c) { return std::max({0.0, b.boxLo[a] - c, c - b.boxHi[a]}); };
    for (int i = lo[u]; i <= hi[u]; ++i)
        for (int j = lo[v]; j <= hi[v]; ++j)
        {
            const double cu = i + 0.5, cv = j + 0.5;
            const double gu = boxGap(u, cu), gv = boxGap(v, cv);
            const double guv = gu * gu + gv * gv;
            if (guv >= hw2)
                continue;
            const double base = b.n[u] * cu + b.n[v] * cv - b.offset; // plane distance at depth 0
            int k0 = lo[w], k1 = hi[w]; // a zero normal (no plane bound): the box bound only
            if (an[w] > 0)
            {
                // |base + n_w (k + 1/2)| < hw
                double t0 = (-hw - base) / b.n[w] - 0.5, t1 = (hw - base) / b.n[w] - 0.5;
                if (t0 > t1)
                    std::swap(t0, t1);
                k0 = int(std::clamp(std::floor(t0), double(lo[w]), double(hi[w]) + 1));
                k1 = int(std::clamp(std::ceil(t1), double(lo[w]) - 1, double(hi[w])));
            }
            const size_t rowIdx = size_t(i - origin[u]) * stride[u] + size_t(j - origin[v]) * stride[v];
            for (int k = k0; k <= k1; ++k)
            {
                const double ck = k + 0.5;
                const size_t idx = rowIdx + size_t(k - origin[w]) * stride[w];
                const double plane = base + b.n[w] * ck;
                const double gw = boxGap(w, ck);
                const double lb2 = std::max(plane * plane, guv + gw * gw);
                // The bound is a float: widened by far more than its rounding, it still rules out only triangles
                // farther than some tried one.
                const double ub = double(s.bound[idx]) * (1 + 1e-5) + 1e-5;
                if (lb2 >= s.best[idx] || lb2 >= hw2 || lb2 > ub * ub)
                    continue;
                Vec3d c;
                c[u] = cu;
                c[v] = cv;
                c[w] = ck;
                const double d2 = pointTriangleDistance2(c, b.p[0], b.p[1], b.p[2]);
                if (d2 < s.best[idx])
                    s.best[idx] = d2;
            }
        }
}

const Brick* findBrick(const std::vector<Brick>& bricks, const Vec3i& coord)
{
    const auto it = std::lower_bound(bricks.begin(), bricks.end(), coord,
                                     [](const Brick& b, const Vec3i& c) { return b.coord < c; });
    return it != bricks.end() && it->coord == coord ? &*it : nullptr;
}

// The tile's bricks of the band: active where best < hw^2, signed by the inside set.
void bandBricks(const DistanceField& f, const Vec3i& origin, const double* best, std::vector<DistanceBrick>& out)
{
    const int n = kSdfTile, nb = n / kBrickDim;
    const double hw2 = f.halfWidth * f.halfWidth;
    for (int bx = 0; bx < nb; ++bx)
        for (int by = 0; by < nb; ++by)
            for (int bz = 0; bz < nb; ++bz)
            {
                DistanceBrick db;
                db.coord = {(origin[0] >> kBrickLog2) + bx, (origin[1] >> kBrickLog2) + by,
                            (origin[2] >> kBrickLog2) + bz};
                const Brick* in = findBrick(f.inside.bricks(), db.coord);
                bool any = false;
                for (int x = 0; x < kBrickDim; ++x)
                    for (int y = 0; y < kBrickDim; ++y)
                        for (int z = 0; z < kBrickDim; ++z)
                        {
                            const uint32_t bit = brickBit(x, y, z);
                            const bool inside = in && in->test(x, y, z);
                            const double d2 =
                                best[(size_t(bx * 8 + x) * n + size_t(by * 8 + y)) * n + size_t(bz * 8 + z)];
                            if (d2 < hw2)
                            {
                                const float d = float(std::sqrt(d2) * f.grid.voxelSize);
                                db.value[bit] = inside && d > 0 ? -d : d;
                                db.active[bit >> 6] |= uint64_t(1) << (bit & 63);
                                any = true;
                            }
                            else
                                db.value[bit] = inside ? -f.background : f.background;
                        }
                if (any)
                    out.push_back(db);
            }
}
} // namespace

uint64_t DistanceField::activeCount() const
{
    uint64_t n = 0;
    for (const DistanceBrick& b : bricks)
        for (uint64_t w : b.active)
            n += uint64_t(std::popcount(w));
    return n;
}

float DistanceField::at(int x, int y, int z) const
{
    const Vec3i coord{x >> kBrickLog2, y >> kBrickLog2, z >> kBrickLog2};
    const auto it = std::lower_bound(bricks.begin(), bricks.end(), coord,
                                     [](const DistanceBrick& b, const Vec3i& c) { return b.coord < c; });
    if (it != bricks.end() && it->coord == coord)
        return it->value[brickBit(x, y, z)];
    return inside.contains(x, y, z) ? -background : background;
}

DistanceField signedDistance(const Mesh& mesh, const GridSpec& grid, double halfWidth)
{
    DistanceField f;
    f.grid = grid;
    f.halfWidth = halfWidth;
    f.background = float(halfWidth * grid.voxelSize);
    f.inside = insideVoxels(mesh, grid);
    const std::vector<BandTri> tris = bandTriangles(mesh, grid, halfWidth);
    const Vec3i tiles{(grid.dims[0] + kSdfTile - 1) / kSdfTile, (grid.dims[1] + kSdfTile - 1) / kSdfTile,
                      (grid.dims[2] + kSdfTile - 1) / kSdfTile};
    const std::vector<uint64_t> pairs = binBand(tris, tiles);
    throwIfCancelled();
    std::vector<size_t> starts; // where each tile's pairs begin
    for (size_t i = 0; i < pairs.size(); ++i)
        if (i == 0 || (pairs[i] >> 32) != (pairs[i - 1] >> 32))
            starts.push_back(i);
    starts.push_back(pairs.size());
    tbb::enumerable_thread_specific<BandScratch> scratch;
    std::vector<std::vector<DistanceBrick>> found(starts.size() - 1);
    tbb::parallel_for(size_t(0), starts.size() - 1,
                      [&](size_t g)
                      {
                          throwIfCancelled();
                          const uint64_t key = pairs[starts[g]] >> 32;
                          const Vec3i origin{int(key / (uint64_t(tiles[1]) * tiles[2])) * kSdfTile,
                                             int(key / tiles[2] % tiles[1]) * kSdfTile, int(key % tiles[2]) * kSdfTile};
                          BandScratch& s = scratch.local();
                          const size_t voxels = size_t(kSdfTile) * kSdfTile * kSdfTile;
                          s.best.assign(voxels, HUGE_VAL);
                          s.bound.assign(voxels, HUGE_VALF);
                          for (size_t i = starts[g]; i < starts[g + 1]; ++i)
                              seedTriangle(tris[uint32_t(pairs[i])], origin, s);
                          spreadBounds(s.bound);
                          for (size_t i = starts[g]; i < starts[g + 1]; ++i)
                              distanceTileTriangle(tris[uint32_t(pairs[i])], origin, halfWidth, s);
                          bandBricks(f, origin, s.best.data(), found[g]);
                      });
    // Tiles run in x-major order, but a tile's bricks interleave with its neighbours' in canonical order: sort
    // (part, index) pairs by coordinate and copy each brick once.
    std::vector<std::pair<uint32_t, uint32_t>> order;
    for (size_t g = 0; g < found.size(); ++g)
        for (size_t i = 0; i < found[g].size(); ++i)
            order.emplace_back(uint32_t(g), uint32_t(i));
    const auto coordOf = [&](const std::pair<uint32_t, uint32_t>& e) -> const Vec3i&
    { return found[e.first][e.second].coord; };
    tbb::parallel_sort(order.begin(), order.end(),
                       [&](const auto& a, const auto& b) { return coordOf(a) < coordOf(b); });
    std::vector<DistanceBrick> sorted(order.size());
    tbb::parallel_for(size_t(0), order.size(), [&](size_t i) { sorted[i] = found[order[i].first][order[i].second]; });
    f.bricks = std::move(sorted);
    return f;
}

} // namespace vox
