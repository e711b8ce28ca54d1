#include "core/solid.h"

#include "core/cancel.h"
#include "core/tiling.h"
#include "core/triangle_setup.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <numeric>

namespace vox
{

namespace
{
// Fixed point of the 2-D inside test: 2^-20 voxel. Coordinates are clamped to 2^41 voxels (beyond the grid's own
// limit of 2^40 from the world origin), so they fit 62 bits and edge functions fit an __int128.
constexpr int kFixedBits = 20;
constexpr double kFixedScale = double(int64_t(1) << kFixedBits);
constexpr double kFixedLimit = 2199023255552.0; // 2^41 voxels
using Wide = __int128;

// A column crossing, packed for sorting: column key (u * dims[v] + v, < 2^40), then depth voxel (< 2^21), then the
// facing bit. Sorted, each column's crossings are contiguous and in depth order.
constexpr int kDepthBits = 21;
inline uint64_t packCrossing(uint64_t column, int depth, int sign)
{
    return column << (kDepthBits + 1) | uint64_t(depth) << 1 | uint64_t(sign > 0);
}
inline uint64_t crossingColumn(uint64_t c)
{
    return c >> (kDepthBits + 1);
}
inline int crossingDepth(uint64_t c)
{
    return int((c >> 1) & ((uint64_t(1) << kDepthBits) - 1));
}
inline int crossingSign(uint64_t c)
{
    return (c & 1) ? 1 : -1;
}

// A triangle in grid-local voxel units (double) and snapped fixed point.
struct SolidTri
{
    Vec3d p[3];
    int64_t q[3][3];
};

int64_t toFixed(double voxel)
{
    return int64_t(std::llround(std::clamp(voxel, -kFixedLimit, kFixedLimit) * kFixedScale));
}

std::vector<SolidTri> solidTriangles(const Mesh& mesh, const GridSpec& grid)
{
    std::vector<SolidTri> tris(mesh.triangles.size());
    tbb::parallel_for(size_t(0), tris.size(),
                      [&](size_t t)
                      {
                          for (int i = 0; i < 3; ++i)
                              for (int a = 0; a < 3; ++a)
                              {
                                  tris[t].p[i][a] = grid.toVoxel(double(mesh.positions[mesh.triangles[t][i]][a]), a);
                                  tris[t].q[i][a] = toFixed(tris[t].p[i][a]);
                              }
                      });
    return tris;
}

// The triangle projected along axis `a` onto (u, v) = (a+1, a+2 mod 3), counter-clockwise, with its facing
// along +a (the sign of the normal's a component: +1 when a ray along +a leaves through it).
struct Projected
{
    int64_t u[3], v[3];
    int sign = 0; // 0: edge-on, no column crosses it
    // Plane depth along a at a point (u, v): d = (k0 - nu u - nv v) / na, in double from the unsnapped vertices.
    double nu = 0, nv = 0, na = 0, k0 = 0;
};

Projected project(const SolidTri& t, int a)
{
    const int ua = (a + 1) % 3, va = (a + 2) % 3;
    Projected p;
    for (int i = 0; i < 3; ++i)
    {
        p.u[i] = t.q[i][ua];
        p.v[i] = t.q[i][va];
    }
    const Wide area = Wide(p.u[1] - p.u[0]) * (p.v[2] - p.v[0]) - Wide(p.v[1] - p.v[0]) * (p.u[2] - p.u[0]);
    if (area == 0)
        return p;
    p.sign = area > 0 ? 1 : -1;
    if (area < 0)
    {
        std::swap(p.u[1], p.u[2]);
        std::swap(p.v[1], p.v[2]);
    }
    const Vec3d& A = t.p[0];
    const double e1[3] = {t.p[1][0] - A[0], t.p[1][1] - A[1], t.p[1][2] - A[2]};
    const double e2[3] = {t.p[2][0] - A[0], t.p[2][1] - A[1], t.p[2][2] - A[2]};
    const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    p.nu = n[ua];
    p.nv = n[va];
    p.na = n[a];
    p.k0 = n[0] * A[0] + n[1] * A[1] + n[2] * A[2];
    if (p.na == 0) // the snapped projection has area, the double plane not: a sliver; take it as edge-on too
        p.sign = 0;
    return p;
}

// Whether the centre of column (i, j) lies in the projection, exactly, with the top-left rule for ties: a centre
// on an edge counts for the triangle whose interior lies on the edge's +u side, or +v side for an edge along u.
bool covers(const Projected& p, int64_t i, int64_t j)
{
    const int64_t cu = (i << kFixedBits) + (int64_t(1) << (kFixedBits - 1));
    const int64_t cv = (j << kFixedBits) + (int64_t(1) << (kFixedBits - 1));
    for (int e = 0; e < 3; ++e)
    {
        const int f = (e + 1) % 3;
        const int64_t eu = p.u[f] - p.u[e], ev = p.v[f] - p.v[e];
        const Wide side = Wide(eu) * (cv - p.v[e]) - Wide(ev) * (cu - p.u[e]);
        if (side < 0)
            return false;
        if (side == 0 && !(ev < 0 || (ev == 0 && eu > 0)))
            return false;
    }
    return true;
}

// The first voxel along the column whose centre is at or beyond depth d (k + 1/2 >= d), clamped to [0, dim]; dim
// means past the grid (the crossing only counts in the column's total).
int firstVoxelAtOrBeyond(double d, int dim)
{
    const double k = std::ceil(d - 0.5);
    if (!(k > 0)) // also NaN, which a finite mesh does not make
        return 0;
    return k >= double(dim) ? dim : int(k);
}

double planeDepth(const Projected& p, int64_t i, int64_t j)
{
    return (p.k0 - p.nu * (double(i) + 0.5) - p.nv * (double(j) + 0.5)) / p.na;
}

// Calls visit(i, j, depthVoxel) for every column of the grid the projection covers.
template <typename Visit> void forEachCrossing(const Projected& p, const Vec3i& dims, int a, Visit&& visit)
{
    const int ua = (a + 1) % 3, va = (a + 2) % 3;
    const auto range = [](const int64_t(&c)[3], int dim, int64_t& lo, int64_t& hi)
    {
        const int64_t mn = std::min({c[0], c[1], c[2]}), mx = std::max({c[0], c[1], c[2]});
        // Centres (i + 1/2) in [mn, mx]: i in [ceil(mn - 1/2), floor(mx - 1/2)], in fixed point.
        const int64_t half = int64_t(1) << (kFixedBits - 1);
        lo = std::max<int64_t>(0, -((-(mn - half)) >> kFixedBits));
        hi = std::min<int64_t>(dim - 1, (mx - half) >> kFixedBits);
    };
    int64_t i0, i1, j0, j1;
    range(p.u, dims[ua], i0, i1);
    range(p.v, dims[va], j0, j1);
    for (int64_t i = i0; i <= i1; ++i)
        for (int64_t j = j0; j <= j1; ++j)
            if (covers(p, i, j))
                visit(i, j, firstVoxelAtOrBeyond(planeDepth(p, i, j), dims[a]));
}

inline int clampVote(int c)
{
    return c > 0 ? 1 : (c < 0 ? -1 : 0);
}

// Every column crossing along each axis, sorted (packCrossing).
struct Crossings
{
    std::vector<uint64_t> axis[3];
    // Where each row of columns (one u index) begins in axis[a]: dims[u] + 1 entries, so that a tile finds its rows
    // without searching the whole array (which missed the cache at every step).
    std::vector<size_t> rowStart[3];
};

Crossings findCrossings(const std::vector<SolidTri>& tris, const GridSpec& grid)
{
    Crossings out;
    for (int a = 0; a < 3; ++a)
    {
        const int va = (a + 2) % 3;
        tbb::enumerable_thread_specific<std::vector<uint64_t>> local;
        tbb::parallel_for(
            tbb::blocked_range<size_t>(0, tris.size(), 256),
            [&](const tbb::blocked_range<size_t>& r)
            {
                auto& mine = local.local();
                for (size_t t = r.begin(); t < r.end(); ++t)
                {
                    const Projected p = project(tris[t], a);
                    if (p.sign == 0)
                        continue;
                    forEachCrossing(p, grid.dims, a,
                                    [&](int64_t i, int64_t j, int k) {
                                        mine.push_back(packCrossing(uint64_t(i) * uint64_t(grid.dims[va]) + uint64_t(j),
                                                                    k, p.sign));
                                    });
                }
            });
        size_t total = 0;
        for (const auto& part : local)
            total += part.size();
        out.axis[a].reserve(total);
        for (auto& part : local)
            out.axis[a].insert(out.axis[a].end(), part.begin(), part.end());
        tbb::parallel_sort(out.axis[a].begin(), out.axis[a].end());
        const int ua = (a + 1) % 3;
        auto& rows = out.rowStart[a];
        rows.assign(size_t(grid.dims[ua]) + 1, out.axis[a].size());
        for (size_t i = out.axis[a].size(); i-- > 0;)
            rows[crossingColumn(out.axis[a][i]) / uint64_t(grid.dims[va])] = i;
        for (size_t r = rows.size() - 1; r-- > 0;) // empty rows start where the next begins
            rows[r] = std::min(rows[r], rows[r + 1]);
        throwIfCancelled();
    }
    return out;
}

// Voxel-index box [lo, hi] of the voxel centres inside the triangles' bounding box, clamped to the grid; outside it
// at most one of a centre's six rays can meet the mesh, so |v| <= 1: outside.
bool meshVoxelBox(const std::vector<SolidTri>& tris, const GridSpec& grid, double margin, Vec3i& lo, Vec3i& hi)
{
    Vec3d mn{HUGE_VAL, HUGE_VAL, HUGE_VAL}, mx{-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
    for (const SolidTri& t : tris)
        for (const Vec3d& p : t.p)
            for (int a = 0; a < 3; ++a)
            {
                mn[a] = std::min(mn[a], p[a]);
                mx[a] = std::max(mx[a], p[a]);
            }
    for (int a = 0; a < 3; ++a)
    {
        const double l = std::ceil(mn[a] - margin - 0.5), h = std::floor(mx[a] + margin - 0.5);
        lo[a] = int(std::clamp(l, 0.0, double(grid.dims[a])));
        hi[a] = int(std::clamp(h, -1.0, double(grid.dims[a] - 1)));
        if (lo[a] > hi[a])
            return false;
    }
    return true;
}

// Tiles of `side` voxels (a multiple of 8) covering the box [lo, hi], in x-major order.
std::vector<Tile> boxTiles(const Vec3i& lo, const Vec3i& hi, int side)
{
    Vec3i first, count;
    for (int a = 0; a < 3; ++a)
    {
        first[a] = lo[a] / side * side;
        count[a] = (hi[a] - first[a]) / side + 1;
    }
    std::vector<Tile> tiles;
    tiles.reserve(size_t(count[0]) * count[1] * count[2]);
    for (int i = 0; i < count[0]; ++i)
        for (int j = 0; j < count[1]; ++j)
            for (int k = 0; k < count[2]; ++k)
                tiles.push_back({{first[0] + i * side, first[1] + j * side, first[2] + k * side}, {side, side, side}});
    return tiles;
}

constexpr int kSolidTile = 64;

// Each column's clamped two-ray vote along axis a, as its changes: deltas[k] holds the vote at the tile's first
// voxel and then the change at each crossing's voxel (and back to 0 past the grid), so that a prefix sum along a
// gives the votes (the vote is constant between crossings). Returns whether any vote is non-zero.
bool axisVoteDeltas(const Crossings& cx, const GridSpec& grid, const Tile& tile, int a, int8_t* deltas)
{
    const int ua = (a + 1) % 3, va = (a + 2) % 3;
    const int n = kSolidTile;
    const int stride[3] = {n * n, n, 1};
    const int k0 = tile.origin[a], kEnd = std::min(tile.origin[a] + n, grid.dims[a]);
    const int uEnd = std::min(tile.origin[ua] + n, grid.dims[ua]);
    const int vEnd = std::min(tile.origin[va] + n, grid.dims[va]);
    const std::vector<uint64_t>& all = cx.axis[a];
    const uint64_t* const end = all.data() + all.size();
    bool any = false;
    for (int i = tile.origin[ua]; i < uEnd; ++i)
    {
        // One search a row of columns; the row's columns follow each other in the sorted crossings.
        const uint64_t rowKey = uint64_t(i) * uint64_t(grid.dims[va]);
        const uint64_t* cursor = std::lower_bound(all.data() + cx.rowStart[a][size_t(i)],
                                                  all.data() + cx.rowStart[a][size_t(i) + 1],
                                                  (rowKey + uint64_t(tile.origin[va])) << (kDepthBits + 1));
        for (int j = tile.origin[va]; j < vEnd; ++j)
        {
            const uint64_t key = rowKey + uint64_t(j);
            const uint64_t* b = cursor;
            while (cursor != end && crossingColumn(*cursor) == key)
                ++cursor;
            const uint64_t* e = cursor;
            if (b == e)
                continue;
            int total = 0, below = 0;
            for (const uint64_t* c = b; c != e; ++c)
                total += crossingSign(*c);
            const uint64_t* next = b;
            while (next != e && crossingDepth(*next) <= k0)
                below += crossingSign(*next++);
            int8_t* col = deltas + (i - tile.origin[ua]) * stride[ua] + (j - tile.origin[va]) * stride[va];
            // Down ray: -below (it meets the crossings at or before the centre, reversed); up ray: the rest.
            int vote = clampVote(-below) + clampVote(total - below);
            // Along z (contiguous) the votes themselves, run by run; across, their changes.
            const bool runs = stride[a] == 1;
            int runStart = 0;
            if (!runs)
                col[0] = int8_t(vote);
            any |= vote != 0;
            while (next != e && crossingDepth(*next) < kEnd)
            {
                const int k = crossingDepth(*next);
                while (next != e && crossingDepth(*next) == k)
                    below += crossingSign(*next++);
                const int now = clampVote(-below) + clampVote(total - below);
                if (runs)
                {
                    std::fill(col + runStart, col + (k - k0), int8_t(vote));
                    runStart = k - k0;
                }
                else
                    col[(k - k0) * stride[a]] += int8_t(now - vote);
                any |= now != 0;
                vote = now;
            }
            if (runs)
                std::fill(col + runStart, col + (kEnd - k0), int8_t(vote));
            else if (kEnd - k0 < n)
                col[(kEnd - k0) * stride[a]] += int8_t(-vote);
        }
    }
    return any;
}

// In-place prefix sums of a tile's deltas along x (a = 0) or y (a = 1) (x-major, z fastest): rows of the faster axes
// at once.
void prefixAlong(int a, int8_t* d)
{
    const int n = kSolidTile;
    if (a == 0)
    {
        for (int x = 1; x < n; ++x)
            for (int r = 0; r < n * n; ++r)
                d[x * n * n + r] = int8_t(d[x * n * n + r] + d[(x - 1) * n * n + r]);
    }
    else
    {
        for (int x = 0; x < n; ++x)
            for (int y = 1; y < n; ++y)
                for (int z = 0; z < n; ++z)
                    d[(x * n + y) * n + z] = int8_t(d[(x * n + y) * n + z] + d[(x * n + y - 1) * n + z]);
    }
}

struct SolidScratch
{
    std::vector<int8_t> axis[3];
    std::vector<uint64_t> words;
};

void insideTile(const Crossings& cx, const GridSpec& grid, const Tile& tile, SolidScratch& scratch,
                std::vector<Brick>& out)
{
    const int n = kSolidTile;
    bool any = false;
    for (int a = 0; a < 3; ++a)
    {
        scratch.axis[a].assign(size_t(n) * n * n, 0);
        any |= axisVoteDeltas(cx, grid, tile, a, scratch.axis[a].data());
    }
    if (!any) // every ray of every centre meets no crossing: all outside
        return;
    prefixAlong(0, scratch.axis[0].data()); // z holds the votes already
    prefixAlong(1, scratch.axis[1].data());
    const Vec3i bd = tile.brickDims();
    scratch.words.assign(tile.brickCount() * 8, 0);
    // Inside (0 or 1 a byte) for the whole tile, vectorized; then 8 bytes along z become one byte of a brick word.
    int8_t* vx = scratch.axis[0].data();
    const int8_t *vy = scratch.axis[1].data(), *vz = scratch.axis[2].data();
    for (size_t v = 0; v < size_t(n) * n * n; ++v)
    {
        const int sum = vx[v] + vy[v] + vz[v];
        vx[v] = int8_t(sum >= 3 || sum <= -3);
    }
    for (int x = 0; x < n; ++x)
        for (int y = 0; y < n; ++y)
            for (int bz = 0; bz < n / kBrickDim; ++bz)
            {
                uint64_t flags;
                std::memcpy(&flags, vx + (size_t(x) * n + y) * n + size_t(bz) * kBrickDim, 8);
                static_assert(std::endian::native == std::endian::little, "byte z of the load is byte z in memory");
                // Byte i (0 or 1) to bit i: every product lands on its own bit, so nothing carries into the top byte.
                const uint64_t byte = (flags * 0x0102040810204080ull) >> 56;
                const size_t brick = (size_t(x >> 3) * bd[1] + (y >> 3)) * bd[2] + size_t(bz);
                scratch.words[brick * 8 + size_t(x & 7)] |= byte << ((y & 7) * 8);
            }
    appendBricks(scratch.words.data(), tile, out);
}

// One point's vote by brute force over every triangle (the tests' oracle of the column machinery).
int bruteVote(const std::vector<SolidTri>& tris, const GridSpec& grid, const Vec3i& voxel)
{
    int vote = 0;
    for (int a = 0; a < 3; ++a)
    {
        const int ua = (a + 1) % 3, va = (a + 2) % 3;
        int total = 0, below = 0;
        for (const SolidTri& t : tris)
        {
            const Projected p = project(t, a);
            if (p.sign == 0 || !covers(p, voxel[ua], voxel[va]))
                continue;
            total += p.sign;
            if (firstVoxelAtOrBeyond(planeDepth(p, voxel[ua], voxel[va]), grid.dims[a]) <= voxel[a])
                below += p.sign;
        }
        vote += clampVote(-below) + clampVote(total - below);
    }
    return vote;
}
} // namespace

VoxelSet insideVoxels(const Mesh& mesh, const GridSpec& grid)
{
    VoxelSet set(grid);
    const std::vector<SolidTri> tris = solidTriangles(mesh, grid);
    Vec3i lo, hi;
    if (tris.empty() || !meshVoxelBox(tris, grid, 0.0, lo, hi))
        return set;
    const Crossings cx = findCrossings(tris, grid);
    const std::vector<Tile> tiles = boxTiles(lo, hi, kSolidTile);
    tbb::enumerable_thread_specific<SolidScratch> scratch;
    std::vector<std::vector<Brick>> found(tiles.size());
    tbb::parallel_for(size_t(0), tiles.size(),
                      [&](size_t i)
                      {
                          throwIfCancelled();
                          insideTile(cx, grid, tiles[i], scratch.local(), found[i]);
                      });
    auto& bricks = set.mutableBricks();
    for (auto& part : found)
        bricks.insert(bricks.end(), part.begin(), part.end());
    set.canonicalize();
    return set;
}

VoxelSet fillSolid(const Mesh& mesh, const VoxelSet& surface)
{
    VoxelSet set = insideVoxels(mesh, surface.grid());
    auto& bricks = set.mutableBricks();
    bricks.insert(bricks.end(), surface.bricks().begin(), surface.bricks().end());
    set.canonicalize(); // merges a brick of both by OR
    return set;
}

int insideVote(const Mesh& mesh, const GridSpec& grid, const Vec3i& voxel)
{
    return bruteVote(solidTriangles(mesh, grid), grid, voxel);
}

} // namespace vox
