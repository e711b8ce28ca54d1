#include "core/draw_plan.h"

#include <algorithm>

namespace vox
{

namespace
{
// Box areas the compute pass's ordering tells apart: every area it can be given (0..kMaxSmallArea).
constexpr uint32_t kAreaKeys = uint32_t(kMaxSmallArea) + 1;

// End of the run of entries from `s` on that share a record batch (lists hold triangles in index order).
size_t batchRunEnd(const std::vector<uint32_t>& entries, size_t s, uint64_t batchTris)
{
    size_t e = s;
    while (e < entries.size() && entries[e] / batchTris == entries[s] / batchTris)
        ++e;
    return e;
}

void appendRuns(const std::vector<uint32_t>& entries, uint64_t batchTris, DrawPlan& plan, std::vector<DrawRun>& out)
{
    for (size_t s = 0, e = 0; s < entries.size(); s = e)
    {
        e = batchRunEnd(entries, s, batchTris);
        out.push_back({uint32_t(plan.list.size()), uint32_t(e - s), uint32_t(entries[s] / batchTris)});
        plan.list.insert(plan.list.end(), entries.begin() + long(s), entries.begin() + long(e));
    }
}

// Neighbouring invocations of the compute pass run in lockstep (SIMD lanes, warps): group them by dominant axis
// (one code path) and box area (one trip count), by a stable counting sort within each record batch (the bin
// lists triangles in index order, so a batch is one run).
void sortSmall(std::vector<uint32_t>& small, const std::vector<uint32_t>& keys, uint64_t batchTris,
               std::vector<uint32_t>& sorted, std::vector<uint32_t>& counts)
{
    sorted.resize(small.size());
    for (size_t s = 0, e = 0; s < small.size(); s = e)
    {
        e = batchRunEnd(small, s, batchTris);
        counts.assign(3 * kAreaKeys + 1, 0);
        for (size_t k = s; k < e; ++k)
            ++counts[keys[k] + 1];
        for (size_t k = 1; k < counts.size(); ++k)
            counts[k] += counts[k - 1];
        for (size_t k = s; k < e; ++k)
            sorted[s + counts[keys[k]]++] = small[k];
    }
    small.swap(sorted);
}
} // namespace

uint64_t clippedArea(const TriSetup& t, const Tile& tile)
{
    int u, v;
    projectionAxes(t.lo[3], u, v);
    uint64_t area = 1;
    for (const int a : {u, v})
    {
        const int lo = std::max(t.lo[a], tile.origin[a]);
        const int hi = std::min(t.hi[a], tile.origin[a] + tile.dims[a] - 1);
        area *= uint64_t(std::max(0, hi - lo + 1));
    }
    return area;
}

DrawPlan planDraws(const std::vector<TriSetup>& tris, const TileLattice& lattice, int smallArea, uint64_t batchTris)
{
    const uint64_t threshold = uint64_t(std::clamp(smallArea, 0, kMaxSmallArea));
    batchTris = std::max<uint64_t>(batchTris, 1);
    DrawPlan plan;
    std::vector<BinnedTile> bins = binTriangles(tris, lattice);
    plan.tiles.reserve(bins.size());
    std::vector<uint32_t> small, large, keys, sorted, counts;
    for (BinnedTile& bin : bins)
    {
        small.clear();
        large.clear();
        keys.clear();
        for (const uint32_t t : bin.tris)
        {
            const uint64_t area = clippedArea(tris[t], bin.tile);
            if (area > threshold)
            {
                large.push_back(t);
                continue;
            }
            small.push_back(t);
            keys.push_back(uint32_t(tris[t].lo[3]) * kAreaKeys + uint32_t(area)); // area <= kMaxSmallArea
        }
        sortSmall(small, keys, batchTris, sorted, counts);
        plan.computeEntries += small.size();
        plan.rasterEntries += large.size();
        TilePlan& tile = plan.tiles.emplace_back();
        tile.tile = bin.tile;
        appendRuns(small, batchTris, plan, tile.dispatches);
        appendRuns(large, batchTris, plan, tile.draws);
        bin.tris = {}; // the lists now live in plan.list
    }
    return plan;
}

} // namespace vox
