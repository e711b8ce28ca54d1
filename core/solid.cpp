#include "core/solid.h"

#include "core/cancel.h"
#include "core/tiling.h"
#include "core/triangle_setup.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <memory>
#include <numeric>
#include <stdexcept>
#include <tuple>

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

// A column crossing, packed for sorting: column key (u << 20 | v, < 2^40: a row is a shift away, not a division),
// then depth voxel (< 2^21), then the facing bit. Sorted, each column's crossings are contiguous and in depth order.
constexpr int kColumnBits = 20;
static_assert(kMaxGridDim <= 1 << kColumnBits, "a column index fits its field");
constexpr int kDepthBits = 21;
inline uint64_t columnKey(uint64_t u, uint64_t v)
{
    return u << kColumnBits | v;
}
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
    if (i0 > i1 || j0 > j1)
        return;
    // The same edge functions in 64 bits, stepped along a row, where they cannot overflow: the centres tested lie
    // in the projection's bounding box, so with both its sides below 2^31 (2048 voxels) every factor of an edge
    // function, taken from the edge's first vertex, is below 2^31 in magnitude and each product below 2^62. Exact
    // integers either way: the same crossings as covers().
    const int64_t extentU = std::max({p.u[0], p.u[1], p.u[2]}) - std::min({p.u[0], p.u[1], p.u[2]});
    const int64_t extentV = std::max({p.v[0], p.v[1], p.v[2]}) - std::min({p.v[0], p.v[1], p.v[2]});
    if (extentU >= (int64_t(1) << 31) || extentV >= (int64_t(1) << 31))
    {
        for (int64_t i = i0; i <= i1; ++i)
            for (int64_t j = j0; j <= j1; ++j)
                if (covers(p, i, j))
                    visit(i, j, firstVoxelAtOrBeyond(planeDepth(p, i, j), dims[a]));
        return;
    }
    int64_t eu[3], ev[3], bias[3];
    for (int e = 0; e < 3; ++e)
    {
        const int f = (e + 1) % 3;
        eu[e] = p.u[f] - p.u[e];
        ev[e] = p.v[f] - p.v[e];
        bias[e] = (ev[e] < 0 || (ev[e] == 0 && eu[e] > 0)) ? 0 : 1; // the top-left rule: side 0 counts, or needs 1
    }
    const int64_t half = int64_t(1) << (kFixedBits - 1), step = int64_t(1) << kFixedBits;
    for (int64_t i = i0; i <= i1; ++i)
    {
        const int64_t cu = (i << kFixedBits) + half, cv0 = (j0 << kFixedBits) + half;
        int64_t side[3];
        for (int e = 0; e < 3; ++e)
            side[e] = eu[e] * (cv0 - p.v[e]) - ev[e] * (cu - p.u[e]) - bias[e];
        for (int64_t j = j0; j <= j1; ++j)
        {
            if (side[0] >= 0 && side[1] >= 0 && side[2] >= 0)
                visit(i, j, firstVoxelAtOrBeyond(planeDepth(p, i, j), dims[a]));
            for (int e = 0; e < 3; ++e)
                side[e] += eu[e] * step;
        }
    }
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

struct RowSortScratch
{
    std::vector<uint32_t> starts;
    std::vector<uint64_t> sorted;
};

// Sorts one row's crossings [b, e) (columns rowKey + v, v < columns): a counting sort by column, then each column's
// few crossings by depth and facing with an insertion sort. The values alone decide the order: that of std::sort,
// at a fraction of its comparisons (a row holds ~1000 crossings, a column two to four).
void sortRow(uint64_t* b, uint64_t* e, uint64_t rowKey, size_t columns, RowSortScratch& s)
{
    const size_t n = size_t(e - b);
    if (n < 2)
        return;
    s.starts.assign(columns + 1, 0);
    for (const uint64_t* c = b; c != e; ++c)
        ++s.starts[size_t(crossingColumn(*c) - rowKey) + 1];
    for (size_t v = 0; v < columns; ++v)
        s.starts[v + 1] += s.starts[v];
    s.sorted.resize(n);
    for (const uint64_t* c = b; c != e; ++c)
        s.sorted[s.starts[size_t(crossingColumn(*c) - rowKey)]++] = *c;
    // starts[v] is now the end of column v (the start of column v + 1).
    size_t begin = 0;
    for (size_t v = 0; v < columns && begin < n; ++v)
    {
        const size_t end = s.starts[v];
        if (end - begin > 32) // many stacked sheets: no quadratic insertion sort
            std::sort(s.sorted.begin() + std::ptrdiff_t(begin), s.sorted.begin() + std::ptrdiff_t(end));
        else
            for (size_t i = begin + 1; i < end; ++i)
            {
                const uint64_t x = s.sorted[i];
                size_t j = i;
                for (; j > begin && s.sorted[j - 1] > x; --j)
                    s.sorted[j] = s.sorted[j - 1];
                s.sorted[j] = x;
            }
        begin = end;
    }
    std::copy(s.sorted.begin(), s.sorted.end(), b);
}

// One thread's crossings, in fixed chunks: appending never moves what is stored (a vector's doubling copies, and
// touches about twice the memory; on the virtual machines we run on, fresh pages are most of this stage's cost), and
// one axis' chunks serve the next.
class CrossingChunks
{
public:
    void push(uint64_t c)
    {
        if (mFill == kChunk)
            next();
        mChunks[mUsed - 1][mFill++] = c;
    }
    template <typename F> void forEach(F&& f) const
    {
        for (size_t i = 0; i < mUsed; ++i)
        {
            const uint64_t* c = mChunks[i].get();
            for (const uint64_t* e = c + (i + 1 == mUsed ? mFill : kChunk); c != e; ++c)
                f(*c);
        }
    }
    void clear() // keeps the chunks
    {
        mUsed = 0;
        mFill = kChunk;
    }

private:
    void next()
    {
        if (mUsed == mChunks.size())
            mChunks.push_back(std::make_unique_for_overwrite<uint64_t[]>(kChunk));
        ++mUsed;
        mFill = 0;
    }
    static constexpr size_t kChunk = size_t(1) << 16; // 512 KiB
    std::vector<std::unique_ptr<uint64_t[]>> mChunks;
    size_t mUsed = 0, mFill = kChunk;
};

Crossings findCrossings(const std::vector<SolidTri>& tris, const GridSpec& grid)
{
    Crossings out;
    tbb::enumerable_thread_specific<CrossingChunks> local;
    for (int a = 0; a < 3; ++a)
    {
        const int va = (a + 2) % 3;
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
                                        mine.push(packCrossing(columnKey(uint64_t(i), uint64_t(j)),
                                                                    k, p.sign));
                                    });
                }
            });
        // A counting sort by row (u) into place, then each row sorted on its own (a few thousand entries, in
        // cache), instead of one sort of all: the rows' starts are the counts' prefix sums. The values alone decide
        // the order, so which thread found a crossing does not matter.
        const int ua = (a + 1) % 3;
        const auto rowOf = [](uint64_t c) { return size_t(crossingColumn(c) >> kColumnBits); };
        std::vector<CrossingChunks*> parts;
        for (auto& part : local)
            parts.push_back(&part);
        const size_t rowCount = size_t(grid.dims[ua]);
        std::vector<std::vector<size_t>> at(parts.size(), std::vector<size_t>(rowCount + 1, 0));
        tbb::parallel_for(size_t(0), parts.size(), [&](size_t p) {
            parts[p]->forEach([&](uint64_t c) { ++at[p][rowOf(c) + 1]; });
        });
        auto& rows = out.rowStart[a];
        rows.assign(rowCount + 1, 0);
        for (size_t r = 0; r < rowCount; ++r)
        {
            size_t start = rows[r];
            for (auto& counts : at) // each part's first slot in the row
            {
                const size_t n = counts[r + 1];
                counts[r] = start;
                start += n;
            }
            rows[r + 1] = start;
        }
        out.axis[a].resize(rows[rowCount]);
        tbb::parallel_for(size_t(0), parts.size(), [&](size_t p) {
            parts[p]->forEach([&](uint64_t c) { out.axis[a][at[p][rowOf(c)]++] = c; });
            parts[p]->clear();
        });
        tbb::enumerable_thread_specific<RowSortScratch> sortScratch;
        tbb::parallel_for(tbb::blocked_range<size_t>(0, rowCount, 16), [&](const tbb::blocked_range<size_t>& r) {
            RowSortScratch& s = sortScratch.local();
            for (size_t row = r.begin(); row < r.end(); ++row)
                sortRow(out.axis[a].data() + rows[row], out.axis[a].data() + rows[row + 1],
                        columnKey(uint64_t(row), 0), size_t(grid.dims[va]), s);
        });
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

// Tiles of `side` voxels (a multiple of 8) covering the box [lo, hi], in x-major order; `count` tiles per axis.
std::vector<Tile> boxTiles(const Vec3i& lo, const Vec3i& hi, int side, Vec3i& count)
{
    Vec3i first;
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
constexpr int kTileBricks = kSolidTile / kBrickDim;

// A column's two ray votes at voxel k (the down ray meets the crossings at or before the centre, reversed; the up
// ray the rest), from `below`, the signed crossings at or before k, and `total`, all of them.
inline int columnVote(int below, int total)
{
    return clampVote(-below) + clampVote(total - below);
}

// A column's code in a VoteSummary where its vote changes inside the tile (votes are in [-2, 2]). Codes are 4-bit
// two's complement, two a byte.
constexpr int kVoteChanges = -8;

inline uint8_t voteNibble(int code)
{
    return uint8_t(code & 0xf);
}
inline int nibbleVote(uint8_t byte, int half)
{
    return int(int8_t(uint8_t(byte >> (4 * half) << 4)) >> 4);
}

// One column's summary (VoteSummary) over `tiles` tiles of kSolidTile voxels from voxel k0 along an axis of `dim`
// voxels, from its sorted crossings [b, e): tile t's code in nibble `half` of out[t * slab] (zero before).
void summarizeColumn(const uint64_t* b, const uint64_t* e, int k0, int tiles, int dim, uint8_t* out, int half,
                     size_t slab)
{
    int total = 0;
    for (const uint64_t* c = b; c != e; ++c)
        total += crossingSign(*c);
    int below = 0;
    const uint64_t* next = b;
    for (int t = 0; t < tiles; ++t)
    {
        const int first = k0 + t * kSolidTile, end = std::min(first + kSolidTile, dim);
        while (next != e && crossingDepth(*next) <= first)
            below += crossingSign(*next++);
        const int start = columnVote(below, total);
        int inside = below;
        bool changes = false;
        for (const uint64_t* c = next; c != e && crossingDepth(*c) < end && !changes;)
        {
            const int k = crossingDepth(*c);
            while (c != e && crossingDepth(*c) == k)
                inside += crossingSign(*c++);
            changes = columnVote(inside, total) != start;
        }
        // The tiles up to the one holding the next crossing (all of them past the last) keep this tile's vote: with
        // vote 0 (outside a closed mesh) their zeros stand.
        int last = t;
        if (!changes)
            last = std::max(t, next == e ? tiles - 1 : std::min(tiles, (crossingDepth(*next) - k0) / kSolidTile) - 1);
        const uint8_t code = uint8_t(voteNibble(changes ? kVoteChanges : start) << (4 * half));
        if (code != 0)
            for (int u = t; u <= last; ++u)
                out[size_t(u) * slab] |= code;
        t = last;
    }
}

// Per axis, per column of the tiles' box and per tile along the axis: the column's vote at the tile's first voxel,
// or kVoteChanges where it changes inside the tile. One pass over each column's crossings; a tile then learns
// whether an axis adds the same vote to all its voxels from n^2 nibbles instead of its columns' crossings. Stored a
// slab of tiles at a time, (u, v) with v fastest, each row of v padded to whole bytes, so that a tile (whose first v
// lies a multiple of n from the box's) reads its n^2 codes as n runs of n / 2 bytes. Nibbles, not bytes: this is the
// inside rule's largest array (40 MB at 1024^3 as bytes), and on the virtual machines we run on memory touched the
// first time costs more than the arithmetic on it.

struct VoteSummary
{
    Vec3i first;        // the tiles' first voxel
    Vec3i count;        // tiles per axis
    int uEnd[3], vEnd[3]; // the columns: u in [first[ua], uEnd), v in [first[va], vEnd) (clipped to the grid)
    std::vector<uint8_t> code[3]; // [tile along a][u][v / 2], v even in the low nibble
    size_t rowBytes[3];           // bytes a row of v
    size_t slab[3];               // bytes a slab

    // The byte holding the code of column (u, v) along axis a in the tile holding voxel k, v - first[va] even;
    // row u + 1 comes rowBytes[a] bytes on.
    const uint8_t* row(int a, int u, int v, int k) const
    {
        const int ua = (a + 1) % 3, va = (a + 2) % 3;
        return code[a].data() + size_t((k - first[a]) / kSolidTile) * slab[a] + size_t(u - first[ua]) * rowBytes[a] +
               size_t(v - first[va]) / 2;
    }
};

VoteSummary summarizeVotes(const Crossings& cx, const GridSpec& grid, const Vec3i& first, const Vec3i& count)
{
    VoteSummary s;
    s.first = first;
    s.count = count;
    const int n = kSolidTile;
    for (int a = 0; a < 3; ++a)
    {
        const int ua = (a + 1) % 3, va = (a + 2) % 3;
        s.uEnd[a] = std::min(first[ua] + count[ua] * n, grid.dims[ua]);
        s.vEnd[a] = std::min(first[va] + count[va] * n, grid.dims[va]);
        const size_t rowBytes = (size_t(s.vEnd[a] - first[va]) + 1) / 2;
        s.rowBytes[a] = rowBytes;
        s.slab[a] = size_t(s.uEnd[a] - first[ua]) * rowBytes;
        s.code[a].resize(s.slab[a] * size_t(count[a]));
        const std::vector<uint64_t>& all = cx.axis[a];
        tbb::parallel_for(first[ua], s.uEnd[a],
                          [&](int u)
                          {
                              uint8_t* out = s.code[a].data() + size_t(u - first[ua]) * rowBytes;
                              const uint64_t rowKey = columnKey(uint64_t(u), 0);
                              const uint64_t* cursor = std::lower_bound(
                                  all.data() + cx.rowStart[a][size_t(u)], all.data() + cx.rowStart[a][size_t(u) + 1],
                                  (rowKey + uint64_t(first[va])) << (kDepthBits + 1));
                              const uint64_t* const end = all.data() + cx.rowStart[a][size_t(u) + 1];
                              for (int v = first[va]; v < s.vEnd[a]; ++v)
                              {
                                  const uint64_t* b = cursor;
                                  while (cursor != end && crossingColumn(*cursor) == rowKey + uint64_t(v))
                                      ++cursor;
                                  if (b != cursor) // a column without crossings keeps its zeros
                                      summarizeColumn(b, cursor, first[a], count[a], grid.dims[a],
                                                      out + size_t(v - first[va]) / 2, (v - first[va]) & 1, s.slab[a]);
                              }
                          });
        throwIfCancelled();
    }
    return s;
}

// Whether every column of the tile along axis a has one and the same vote at every voxel of the tile inside the
// grid, and that vote: then the axis adds a constant to the whole tile.
bool uniformAxisVote(const VoteSummary& s, const GridSpec& grid, const Tile& tile, int a, int& vote)
{
    const int ua = (a + 1) % 3, va = (a + 2) % 3;
    const int uEnd = std::min(tile.origin[ua] + kSolidTile, grid.dims[ua]);
    const int vEnd = std::min(tile.origin[va] + kSolidTile, grid.dims[va]);
    const int want = nibbleVote(*s.row(a, tile.origin[ua], tile.origin[va], tile.origin[a]), 0);
    if (want == kVoteChanges)
        return false;
    const int vCount = vEnd - tile.origin[va];
    const uint8_t pair = uint8_t(voteNibble(want) * 0x11);
    for (int u = tile.origin[ua]; u < uEnd; ++u)
    {
        const uint8_t* c = s.row(a, u, tile.origin[va], tile.origin[a]);
        bool same = true;
        for (int v = 0; v < vCount / 2; ++v) // no early exit: a loop GCC vectorizes
            same &= c[v] == pair;
        if (vCount & 1) // the last column alone in its byte
            same &= (c[vCount / 2] & 0xf) == (pair & 0xf);
        if (!same)
            return false;
    }
    vote = want;
    return true;
}

static_assert(kSolidTile == 64, "a tile row of codes is one 64-bit word per bit plane");

// A tile row's 64 summary codes along an axis (the tile's columns v), as bit planes: bit j of plane[b] is bit b of
// column j's vote + 2, bit j of `changes` whether column j's vote changes inside the tile (its planes then hold
// nothing useful). Columns past the grid read as vote 0. Word arithmetic on 16 codes at a time instead of a decode,
// a branch and a store per column.
struct RowCodes
{
    uint64_t plane[3];
    uint64_t changes;
};

// Bit 4k of x to bit k, k < 16.
inline uint64_t gatherNibbleBits(uint64_t x)
{
    x &= 0x1111111111111111ull;
    x = (x | (x >> 3)) & 0x0303030303030303ull;
    x = (x | (x >> 6)) & 0x000F000F000F000Full;
    x = (x | (x >> 12)) & 0x000000FF000000FFull;
    return (x | (x >> 24)) & 0xFFFFull;
}

RowCodes rowCodes(const uint8_t* codes, int columns)
{
    uint8_t bytes[kSolidTile / 2] = {};
    std::memcpy(bytes, codes, size_t(columns + 1) / 2);
    RowCodes r{{0, 0, 0}, 0};
    for (int q = 0; q < 4; ++q)
    {
        uint64_t w; // 16 codes, column 16 q + k in nibble k (two's complement in [-2, 2], or kVoteChanges = 0x8)
        std::memcpy(&w, bytes + 8 * q, sizeof(w));
        static_assert(std::endian::native == std::endian::little, "byte i of the load is byte i in memory");
        // Each nibble plus 2 without a carry between nibbles: -2..2 become 0..4.
        const uint64_t u = ((w & 0x7777777777777777ull) + 0x2222222222222222ull) ^ (w & 0x8888888888888888ull);
        const uint64_t changes = (w >> 3) & ~(w | (w >> 1) | (w >> 2)); // nibble 0x8
        for (int b = 0; b < 3; ++b)
            r.plane[b] |= gatherNibbleBits(u >> b) << (16 * q);
        r.changes |= gatherNibbleBits(changes) << (16 * q);
    }
    const uint64_t valid = columns >= kSolidTile ? ~uint64_t(0) : (uint64_t(1) << columns) - 1;
    r.plane[0] &= valid;
    r.plane[1] |= ~valid;
    r.plane[2] &= valid;
    r.changes &= valid;
    return r;
}

// Each row of the tile along axis a (tile-local u index i; rows past the grid are skipped): row(i, codes) with its
// columns' codes (RowCodes), then for each column j whose vote changes inside the tile, start(i, j, vote) with its
// clamped two-ray vote at the tile's first voxel and change(i, j, k, vote) at each tile-local voxel k inside the
// grid, ascending, where the vote changes to `vote` (the vote is constant between crossings). Only those columns
// look at their crossings; the others hold the one vote their code gives.
template <typename Row, typename Start, typename Change>
void tileColumnVotes(const Crossings& cx, const VoteSummary& summary, const GridSpec& grid, const Tile& tile, int a,
                     Row&& row, Start&& start, Change&& change)
{
    const int ua = (a + 1) % 3, va = (a + 2) % 3;
    const int n = kSolidTile;
    const int k0 = tile.origin[a], kEnd = std::min(tile.origin[a] + n, grid.dims[a]);
    const int uEnd = std::min(tile.origin[ua] + n, grid.dims[ua]);
    const int columns = std::min(tile.origin[va] + n, grid.dims[va]) - tile.origin[va];
    const std::vector<uint64_t>& all = cx.axis[a];
    for (int i = tile.origin[ua]; i < uEnd; ++i)
    {
        const RowCodes codes = rowCodes(summary.row(a, i, tile.origin[va], tile.origin[a]), columns);
        const int li = i - tile.origin[ua];
        row(li, codes);
        if (codes.changes == 0)
            continue;
        const uint64_t* const end = all.data() + cx.rowStart[a][size_t(i) + 1];
        const uint64_t rowKey = columnKey(uint64_t(i), 0);
        const uint64_t* cursor = std::lower_bound(
            all.data() + cx.rowStart[a][size_t(i)], end,
            (rowKey + uint64_t(tile.origin[va] + std::countr_zero(codes.changes))) << (kDepthBits + 1));
        for (uint64_t m = codes.changes; m; m &= m - 1)
        {
            const int lj = std::countr_zero(m);
            const uint64_t key = rowKey + uint64_t(tile.origin[va] + lj);
            while (cursor != end && crossingColumn(*cursor) < key)
                ++cursor;
            const uint64_t* b = cursor;
            while (cursor != end && crossingColumn(*cursor) == key)
                ++cursor;
            const uint64_t* e = cursor;
            int total = 0, below = 0;
            for (const uint64_t* c = b; c != e; ++c)
                total += crossingSign(*c);
            const uint64_t* next = b;
            while (next != e && crossingDepth(*next) <= k0)
                below += crossingSign(*next++);
            int vote = columnVote(below, total);
            start(li, lj, vote);
            while (next != e && crossingDepth(*next) < kEnd)
            {
                const int k = crossingDepth(*next);
                while (next != e && crossingDepth(*next) == k)
                    below += crossingSign(*next++);
                const int now = columnVote(below, total);
                if (now != vote)
                    change(li, lj, k - k0, now);
                vote = now;
            }
        }
    }
}

// out[x] bit z = in[z] bit x, in place (64 x 64 bits: halves, then quarters, ... swapped across the diagonal).
void transpose64(uint64_t (&a)[64])
{
    uint64_t m = 0x00000000FFFFFFFFull;
    for (int j = 32; j != 0; j >>= 1, m ^= m << j)
        for (int k = 0; k < 64; k = ((k | j) + 1) & ~j)
        {
            const uint64_t t = ((a[k] >> j) ^ a[k | j]) & m;
            a[k] ^= t << j;
            a[k | j] ^= t;
        }
}


// A vote in [-2, 2] of 64 voxels along z, bit-sliced: vote + 2 in [0, 4], bit b of it in word b.
struct SlicedVotes
{
    uint64_t w[3] = {0, ~uint64_t(0), 0}; // vote 0 everywhere

    void set(int z, int vote) { setRange(uint64_t(1) << z, vote); }
    void setRange(uint64_t bits, int vote)
    {
        const unsigned u = unsigned(vote + 2);
        for (int b = 0; b < 3; ++b)
            w[b] = (w[b] & ~bits) | ((u >> b) & 1 ? bits : 0);
    }
};

// The inside rule |vx + vy + vz| >= 3 on 64 voxels at once: the offset votes' sum s in [0, 12] with bit-sliced full
// adders, then s >= 9 or s <= 3. Integers: the same voxels as summing the votes one by one.
inline uint64_t insideMask(const SlicedVotes& x, const SlicedVotes& y, const SlicedVotes& z)
{
    const auto maj = [](uint64_t p, uint64_t q, uint64_t r) { return (p & q) | (r & (p ^ q)); };
    // t = x + y (4 bits), then s = t + z.
    const uint64_t t0 = x.w[0] ^ y.w[0], c0 = x.w[0] & y.w[0];
    const uint64_t t1 = x.w[1] ^ y.w[1] ^ c0, c1 = maj(x.w[1], y.w[1], c0);
    const uint64_t t2 = x.w[2] ^ y.w[2] ^ c1, t3 = maj(x.w[2], y.w[2], c1);
    const uint64_t s0 = t0 ^ z.w[0], k0 = t0 & z.w[0];
    const uint64_t s1 = t1 ^ z.w[1] ^ k0, k1 = maj(t1, z.w[1], k0);
    const uint64_t s2 = t2 ^ z.w[2] ^ k1, k2 = maj(t2, z.w[2], k1);
    const uint64_t s3 = t3 ^ k2; // no carry out: s <= 12
    return (s3 & (s2 | s1 | s0)) | (~s3 & ~s2);
}

// A vote change inside a tile, bucketed by `key` (x for the x axis' columns, x * 64 + y for the y axis').
struct VoteEvent
{
    uint16_t key;
    uint8_t row; // y (x axis' columns)
    uint8_t z;
    int8_t vote;
};

struct SolidScratch
{
    std::vector<SlicedVotes> zVotes; // row (x, y): the z axis' votes along it
    std::vector<VoteEvent> xEvents, yEvents, sorted;
    std::vector<uint32_t> starts;
    std::vector<VoteEvent> yFirst; // the y axis' changing columns' votes at the tile's first voxel (key x, z)
    std::vector<uint64_t> words;
};

// A counting sort of events by key (< keys).
void bucketByKey(std::vector<VoteEvent>& events, int keys, SolidScratch& s)
{
    s.starts.assign(size_t(keys) + 1, 0);
    for (const VoteEvent& e : events)
        ++s.starts[size_t(e.key) + 1];
    for (int k = 0; k < keys; ++k)
        s.starts[size_t(k) + 1] += s.starts[size_t(k)];
    s.sorted.resize(events.size());
    for (const VoteEvent& e : events)
        s.sorted[s.starts[e.key]++] = e;
    events.swap(s.sorted);
}

// The tile's voxels inside the grid as whole bricks (bits past the grid's end left clear), in appendBricks' order.
void appendWholeTile(const GridSpec& grid, const Tile& tile, std::vector<Brick>& out)
{
    const auto ones = [](int from, int dim) { return std::min(dim - from, kBrickDim); }; // voxels of a brick in grid
    for (int i = 0; i < kTileBricks; ++i)
        for (int j = 0; j < kTileBricks; ++j)
            for (int k = 0; k < kTileBricks; ++k)
            {
                const Vec3i at{tile.origin[0] + i * kBrickDim, tile.origin[1] + j * kBrickDim,
                               tile.origin[2] + k * kBrickDim};
                if (at[0] >= grid.dims[0] || at[1] >= grid.dims[1] || at[2] >= grid.dims[2])
                    continue;
                const int nx = ones(at[0], grid.dims[0]), ny = ones(at[1], grid.dims[1]);
                const uint64_t zBits = 0xffull >> (kBrickDim - ones(at[2], grid.dims[2]));
                uint64_t word = 0;
                for (int y = 0; y < ny; ++y)
                    word |= zBits << (8 * y);
                Brick& b = out.emplace_back();
                b.coord = {at[0] / kBrickDim, at[1] / kBrickDim, at[2] / kBrickDim};
                for (int x = 0; x < nx; ++x)
                    b.bits[x] = word;
            }
}

// Most tiles of the box hold no crossing whose vote changes within them (deep inside, or outside beside the mesh):
// every voxel then has the same three votes, and the tile is whole or empty without a voxel's work.
enum class TileKind : uint8_t
{
    Outside,
    Inside,
    Mixed
};

TileKind classifyTile(const VoteSummary& summary, const GridSpec& grid, const Tile& tile)
{
    int votes[3];
    if (!uniformAxisVote(summary, grid, tile, 0, votes[0]) || !uniformAxisVote(summary, grid, tile, 1, votes[1]) ||
        !uniformAxisVote(summary, grid, tile, 2, votes[2]))
        return TileKind::Mixed;
    const int sum = votes[0] + votes[1] + votes[2];
    return sum >= 3 || sum <= -3 ? TileKind::Inside : TileKind::Outside;
}

// A surface tile's votes at its first x (and, for the y axis, at its first y of each x), the z axis' votes of every
// row, and the x and y axes' vote changes bucketed in the order insideTile visits the rows.
void tileVotes(const Crossings& cx, const VoteSummary& summary, const GridSpec& grid, const Tile& tile,
               SolidScratch& scratch, SlicedVotes (&xState)[kSolidTile], SlicedVotes (&yStart)[kSolidTile])
{
    const int n = kSolidTile;
    // Every row inside the grid is written below (the z axis visits them all); insideTile reads no other.
    std::vector<SlicedVotes>& zVotes = scratch.zVotes;
    zVotes.resize(size_t(n) * n);
    scratch.xEvents.clear();
    scratch.yEvents.clear();
    using Events = std::vector<VoteEvent>;
    const auto push = [](Events& events, int key, int row, int z, int v)
    { events.push_back({uint16_t(key), uint8_t(row), uint8_t(z), int8_t(v)}); };
    // x axis, rows y: a row's codes are its state's planes along z.
    tileColumnVotes(
        cx, summary, grid, tile, 0,
        [&](int y, const RowCodes& c)
        {
            for (int b = 0; b < 3; ++b)
                xState[y].w[b] = c.plane[b];
        },
        [&](int y, int z, int v) { xState[y].set(z, v); },
        [&](int y, int z, int x, int v) { push(scratch.xEvents, x, y, z, v); });
    // y axis, rows z of columns x: the planes transposed give each x its state along z; the changing columns' votes
    // after that.
    uint64_t planes[3][kSolidTile];
    for (int z = 0; z < n; ++z) // rows past the grid: vote 0
    {
        planes[0][z] = 0;
        planes[1][z] = ~uint64_t(0);
        planes[2][z] = 0;
    }
    scratch.yFirst.clear();
    tileColumnVotes(
        cx, summary, grid, tile, 1,
        [&](int z, const RowCodes& c)
        {
            for (int b = 0; b < 3; ++b)
                planes[b][z] = c.plane[b];
        },
        [&](int z, int x, int v) { push(scratch.yFirst, x, 0, z, v); },
        [&](int z, int x, int y, int v) { push(scratch.yEvents, x * n + y, 0, z, v); });
    for (int b = 0; b < 3; ++b)
    {
        transpose64(planes[b]);
        for (int x = 0; x < n; ++x)
            yStart[x].w[b] = planes[b][x];
    }
    for (const VoteEvent& e : scratch.yFirst)
        yStart[e.key].set(e.z, e.vote);
    // z axis, rows x of columns y: each column's plane bits spread over its whole row along z.
    const auto zRow = [&](int x, int y) -> SlicedVotes& { return zVotes[size_t(x) * n + size_t(y)]; };
    tileColumnVotes(
        cx, summary, grid, tile, 2,
        [&](int x, const RowCodes& c)
        {
            for (int y = 0; y < n; ++y)
                for (int b = 0; b < 3; ++b)
                    zRow(x, y).w[b] = uint64_t(0) - ((c.plane[b] >> y) & 1);
        },
        [&](int x, int y, int v) { zRow(x, y).setRange(~uint64_t(0), v); },
        [&](int x, int y, int z, int v) { zRow(x, y).setRange(~uint64_t(0) << z, v); });
    // Events of one key in any order: they change different columns.
    bucketByKey(scratch.xEvents, n, scratch);
    bucketByKey(scratch.yEvents, n * n, scratch);
}

void insideTile(const Crossings& cx, const VoteSummary& summary, const GridSpec& grid, const Tile& tile, TileKind kind,
                SolidScratch& scratch, std::vector<Brick>& out)
{
    if (kind != TileKind::Mixed)
    {
        if (kind == TileKind::Inside)
            appendWholeTile(grid, tile, out);
        return;
    }
    // The three axes' votes of a row (x, y) of 64 voxels, bit-sliced along z: the z axis' from its column directly;
    // the x axis' columns (y, z) as a state per y at the current x, and the y axis' columns (z, x) as one state at the
    // current (x, y), each advanced by its columns' vote changes in the order the rows are visited. The work goes
    // with the columns and their crossings, not with the tile's 64^3 voxels.
    const int n = kSolidTile;
    SlicedVotes xState[kSolidTile], yStart[kSolidTile];
    tileVotes(cx, summary, grid, tile, scratch, xState, yStart);
    const std::vector<SlicedVotes>& zVotes = scratch.zVotes;
    const int xEnd = std::min(n, grid.dims[0] - tile.origin[0]), yEnd = std::min(n, grid.dims[1] - tile.origin[1]);
    const int zCount = std::min(n, grid.dims[2] - tile.origin[2]);
    const uint64_t inGrid = zCount >= n ? ~uint64_t(0) : (uint64_t(1) << zCount) - 1;
    const Vec3i bd = tile.brickDims();
    scratch.words.assign(tile.brickCount() * 8, 0);
    const VoteEvent* xe = scratch.xEvents.data();
    const VoteEvent* const xeEnd = xe + scratch.xEvents.size();
    const VoteEvent* ye = scratch.yEvents.data();
    const VoteEvent* const yeEnd = ye + scratch.yEvents.size();
    for (int x = 0; x < xEnd; ++x)
    {
        for (; xe != xeEnd && xe->key == x; ++xe)
            xState[xe->row].set(xe->z, xe->vote);
        SlicedVotes yState = yStart[x]; // no event lies past the grid: changes are at voxels inside it
        for (int y = 0; y < yEnd; ++y)
        {
            for (; ye != yeEnd && ye->key == x * n + y; ++ye)
                yState.set(ye->z, ye->vote);
            const uint64_t m = insideMask(xState[y], yState, zVotes[size_t(x) * n + size_t(y)]) & inGrid;
            if (m == 0)
                continue;
            for (int bz = 0; bz < n / kBrickDim; ++bz)
            {
                const size_t brick = (size_t(x >> 3) * bd[1] + (y >> 3)) * bd[2] + size_t(bz);
                scratch.words[brick * 8 + size_t(x & 7)] |= ((m >> (bz * kBrickDim)) & 0xff) << ((y & 7) * 8);
            }
        }
    }
    appendBricks(scratch.words.data(), tile, out);
}

// One x slab of tiles' bricks (each tile's in appendBricks' x-major order) appended to `out` in canonical order
// without a sort, then freed: the slab's tiles are boxTiles' (y, z) lattice of count[1] x count[2] tiles, so brick
// (x, y, z) comes from tile row (x, y) of tile (y / 8, z / 8), and the rows follow each other x, then y, then tile z.
void appendSlabCanonical(const Vec3i& count, std::vector<Brick>* found, std::vector<Brick>& out)
{
    constexpr int kRows = kTileBricks * kTileBricks;
    const size_t tiles = size_t(count[1]) * size_t(count[2]);
    std::vector<std::array<size_t, kRows + 1>> rows(tiles); // each tile's row starts in its bricks
    tbb::parallel_for(size_t(0), tiles,
                      [&](size_t t)
                      {
                          std::array<size_t, kRows + 1>& r = rows[t];
                          r.fill(0);
                          for (const Brick& b : found[t])
                              ++r[size_t((b.coord[0] % kTileBricks) * kTileBricks + b.coord[1] % kTileBricks) + 1];
                          for (int i = 0; i < kRows; ++i)
                              r[size_t(i) + 1] += r[size_t(i)];
                      });
    std::vector<std::array<size_t, kRows>> dest(tiles); // where each tile's rows go
    size_t at = out.size();
    for (int bx = 0; bx < kTileBricks; ++bx)
        for (int j = 0; j < count[1]; ++j)
            for (int by = 0; by < kTileBricks; ++by)
                for (int k = 0; k < count[2]; ++k)
                {
                    const size_t t = size_t(j) * size_t(count[2]) + size_t(k), r = size_t(bx * kTileBricks + by);
                    dest[t][r] = at;
                    at += rows[t][r + 1] - rows[t][r];
                }
    out.resize(at); // within the reservation: no reallocation, no copy of the slabs before
    tbb::parallel_for(size_t(0), tiles,
                      [&](size_t t)
                      {
                          for (int r = 0; r < kRows; ++r)
                              std::copy(found[t].begin() + std::ptrdiff_t(rows[t][size_t(r)]),
                                        found[t].begin() + std::ptrdiff_t(rows[t][size_t(r) + 1]),
                                        out.begin() + std::ptrdiff_t(dest[t][size_t(r)]));
                          std::vector<Brick>().swap(found[t]);
                      });
}

// The union of two canonical brick lists into the first, canonical, OR where both hold a brick, in a's own storage
// (its reservation usually holds the union already): a slab of brick x coordinates a part, each part's merged size
// counted in parallel, then the parts merged from the back, the last part first. A part's bricks only move towards
// the end (part p lands at or after where it starts), so the back-to-front merge never overwrites a brick it has yet
// to read. Memory written once instead of a second list: on the virtual machines we run on, fresh pages cost more
// than the merge.
void uniteInto(std::vector<Brick>& a, const std::vector<Brick>& b)
{
    const auto less = [](const Brick& p, const Brick& q) { return p.coord < q.coord; };
    int lo = INT32_MAX, hi = INT32_MIN;
    for (const std::vector<Brick>* list : {static_cast<const std::vector<Brick>*>(&a), &b})
        if (!list->empty())
        {
            lo = std::min(lo, list->front().coord[0]);
            hi = std::max(hi, list->back().coord[0]);
        }
    if (lo > hi)
        return;
    const int parts = std::min(64, hi - lo + 1);
    const auto startOf = [&](const std::vector<Brick>& list, int p) // first brick of part p's x slab
    {
        if (p == parts)
            return list.size();
        const int x = lo + int(int64_t(hi - lo + 1) * p / parts);
        return size_t(std::lower_bound(list.begin(), list.end(), x,
                                       [](const Brick& k, int v) { return k.coord[0] < v; }) -
                      list.begin());
    };
    std::vector<size_t> ia(size_t(parts) + 1), ib(size_t(parts) + 1), at(size_t(parts) + 1, 0);
    for (int p = 0; p <= parts; ++p)
    {
        ia[size_t(p)] = startOf(a, p);
        ib[size_t(p)] = startOf(b, p);
    }
    tbb::parallel_for(0, parts, [&](int p) {
        size_t n = 0, i = ia[size_t(p)], j = ib[size_t(p)];
        const size_t iEnd = ia[size_t(p) + 1], jEnd = ib[size_t(p) + 1];
        while (i < iEnd && j < jEnd)
        {
            ++n;
            if (less(a[i], b[j]))
                ++i;
            else if (less(b[j], a[i]))
                ++j;
            else
                ++i, ++j;
        }
        at[size_t(p) + 1] = n + (iEnd - i) + (jEnd - j);
    });
    for (int p = 0; p < parts; ++p)
        at[size_t(p) + 1] += at[size_t(p)];
    a.reserve(at[size_t(parts)]); // exactly, where the reservation falls short
    a.resize(at[size_t(parts)]);
    for (int p = parts - 1; p >= 0; --p)
    {
        size_t i = ia[size_t(p) + 1], j = ib[size_t(p) + 1], k = at[size_t(p) + 1];
        const size_t iBegin = ia[size_t(p)], jBegin = ib[size_t(p)];
        while (j > jBegin)
        {
            if (i > iBegin && less(b[j - 1], a[i - 1]))
                a[--k] = a[--i];
            else if (i > iBegin && !less(a[i - 1], b[j - 1]))
            {
                Brick m = a[--i];
                --j;
                for (int w = 0; w < 8; ++w)
                    m.bits[w] |= b[j].bits[w];
                a[--k] = m;
            }
            else
                a[--k] = b[--j];
        }
        for (; i > iBegin && k != i;) // the rest of a's part, shifted by the b-only bricks before it
            a[--k] = a[--i];
    }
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
    std::vector<SolidTri> tris = solidTriangles(mesh, grid);
    Vec3i lo, hi;
    if (tris.empty() || !meshVoxelBox(tris, grid, 0.0, lo, hi))
        return set;
    const Crossings cx = findCrossings(tris, grid);
    std::vector<SolidTri>().swap(tris); // the tiles need only the crossings: its memory serves theirs
    Vec3i count;
    const std::vector<Tile> tiles = boxTiles(lo, hi, kSolidTile, count);
    const VoteSummary summary = summarizeVotes(cx, grid, tiles.front().origin, count);
    // Each tile's kind, and from the kinds a bound on the set's bricks (a tile's 512 unless it is outside): the set
    // is reserved to it once, so that each x slab of tiles appends its bricks in place, in canonical order, while the
    // next slab runs, and the slab's own lists are freed (and their memory reused) instead of all being held until
    // one copy at the end. A reservation touches no page; the bound exceeds the set by the mixed tiles' empty bricks.
    std::vector<TileKind> kinds(tiles.size());
    tbb::parallel_for(size_t(0), tiles.size(),
                      [&](size_t i) { kinds[i] = classifyTile(summary, grid, tiles[i]); });
    size_t bound = 0;
    for (const TileKind k : kinds)
        bound += k == TileKind::Outside ? 0 : size_t(kTileBricks * kTileBricks * kTileBricks);
    std::vector<Brick>& out = set.mutableBricks();
    out.reserve(bound);
    tbb::enumerable_thread_specific<SolidScratch> scratch;
    std::vector<std::vector<Brick>> found(tiles.size());
    const size_t perSlab = size_t(count[1]) * size_t(count[2]);
    for (int i = 0; i <= count[0]; ++i)
        tbb::parallel_invoke(
            [&]
            {
                if (i < count[0])
                    tbb::parallel_for(size_t(i) * perSlab, size_t(i + 1) * perSlab,
                                      [&](size_t t)
                                      {
                                          throwIfCancelled();
                                          insideTile(cx, summary, grid, tiles[t], kinds[t], scratch.local(), found[t]);
                                      });
            },
            [&]
            {
                if (i > 0) // no brick is empty, none repeats
                    appendSlabCanonical(count, found.data() + size_t(i - 1) * perSlab, out);
            });
    return set;
}

VoxelSet fillSolid(const Mesh& mesh, const VoxelSet& surface)
{
    return fillSolid(insideVoxels(mesh, surface.grid()), surface);
}

VoxelSet fillSolid(VoxelSet inside, const VoxelSet& surface)
{
    if (!(inside.grid() == surface.grid()))
        throw std::invalid_argument("fillSolid: the inside set and the surface are on different grids");
    uniteInto(inside.mutableBricks(), surface.bricks());
    return inside;
}

int insideVote(const Mesh& mesh, const GridSpec& grid, const Vec3i& voxel)
{
    return bruteVote(solidTriangles(mesh, grid), grid, voxel);
}

} // namespace vox
