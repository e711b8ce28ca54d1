#pragma once
// The GPU pass's work list, planned on the CPU before any Vulkan call: which tiles are drawn, and for each
// tile which triangles go to the small-triangle compute pass and which to the rasterizer (the hybrid pipeline
// of Rauwendaal & Bailey 2013), in runs that each read one batch of records. Pure CPU, so the split and its
// invariants are unit-tested without a device.
#include "core/tiling.h"

#include <cstdint>
#include <vector>

namespace vox
{

// Default hybrid threshold, in pixels of a triangle's dominant-projection bounding box within a tile (from the
// sweeps in scripts/device-session.sh and scripts/bench.sh: on lavapipe the rasterizer's front end runs on one
// thread, so the compute pass wins up to large boxes; on an H100 1024 was fastest or within noise of it on the
// bunny, the engine, a 1M-triangle sphere and huge triangles at 1024^3 and 2048^3).
constexpr int kAutoSmallArea = 1024;
// The largest threshold accepted: one invocation walks a whole box (about 5 loop iterations a pixel, up to ~30),
// and llvmpipe ends any invocation after 65535 loop iterations (LP_MAX_TGSI_LOOP_ITERATIONS), silently losing
// the rest; larger boxes always go to the rasterizer.
constexpr int kMaxSmallArea = 1024;

// One draw or dispatch: `count` entries of DrawPlan::list from `listBase`, all records of batch `batch`.
struct DrawRun
{
    uint32_t listBase = 0;
    uint32_t count = 0;
    uint32_t batch = 0;
};

struct TilePlan
{
    Tile tile;
    std::vector<DrawRun> dispatches; // compute pass: triangles ordered by dominant axis, then box area
    std::vector<DrawRun> draws;      // rasterizer: triangles in index order
};

struct DrawPlan
{
    std::vector<TilePlan> tiles; // only tiles some triangle can touch, in lattice order
    std::vector<uint32_t> list;  // record indices (whole mesh), the runs' entries back to back
    uint64_t computeEntries = 0; // (tile, triangle) pairs of the compute pass
    uint64_t rasterEntries = 0;  // (tile, triangle) pairs of the rasterizer
};

// Pixels of a triangle's dominant-projection bounding box inside a tile: the compute pass's work for it.
uint64_t clippedArea(const TriSetup& t, const Tile& tile);

// Bins the records to the lattice's tiles and splits each tile's list: a triangle whose clippedArea is at most
// `smallArea` (0..kMaxSmallArea; 0 rasterizes everything) goes to the compute pass. `batchTris` is how many
// records one binding holds (the device's storage range); no run crosses a batch.
DrawPlan planDraws(const std::vector<TriSetup>& tris, const TileLattice& lattice, int smallArea, uint64_t batchTris);

} // namespace vox
