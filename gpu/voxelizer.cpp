#include "gpu/voxelizer.h"

#include "core/cancel.h"
#include "core/draw_plan.h"
#include "gpu/attribute_pass.h"
#include "gpu/commands.h"
#include "gpu/pipelines.h"
#include "gpu/tile_buffers.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <optional>

namespace vox::gpu
{

namespace
{
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0)
{
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// Entries of one small-triangle dispatch: within the guaranteed 65535 workgroups.
constexpr uint32_t kMaxDispatchEntries = 65535u * VOX_WORKGROUP_SIZE;
// Workgroups of one dispatch (the attribute pass: one per entry).
constexpr uint32_t kMaxDispatchGroups = 65535u;
// Device-side working set kept well under lavapipe's 2 GiB so tiles, records and lists fit together.
constexpr uint64_t kTileBudgetBytes = uint64_t(512) << 20;
constexpr VkDeviceSize kSlotBytes = VOX_COMPACT_SLOT_WORDS * 4;
// The most bytes of the attribute pass's finished values read back at once on a GPU (a million voxels): host-visible
// memory is pinned there, and pinning a whole window's (160 MB for 5 M voxels) cost more than the chunks' submits.
constexpr uint64_t kAttrReadbackBytes = uint64_t(32) << 20;
// Device memory the attribute pass's sums of one window may take.
constexpr uint64_t kAttrBudgetBytes = uint64_t(1) << 30;

uint32_t groupsFor(uint64_t invocations)
{
    return uint32_t((invocations + VOX_WORKGROUP_SIZE - 1) / VOX_WORKGROUP_SIZE);
}

// Tile dimensions: the padded grid, halving the longest axis until one tile's bits fit the budget, the
// storage-buffer range and the framebuffer.
Vec3i chooseTileDims(const GridSpec& grid, const DeviceInfo& info, int maxTileDim)
{
    const uint64_t maxBytes = std::min<uint64_t>({info.maxStorageBufferRange, info.maxAllocation, kTileBudgetBytes});
    int cap = int(std::min<uint32_t>(info.maxFramebufferSize, 1u << 15)) / kBrickDim * kBrickDim;
    if (maxTileDim > 0)
        cap = std::min(cap, std::max(kBrickDim, maxTileDim / kBrickDim * kBrickDim));
    Vec3i d;
    for (int a = 0; a < 3; ++a)
        d[a] = std::min(cap, (grid.dims[a] + kBrickDim - 1) / kBrickDim * kBrickDim);
    auto bytes = [&] { return uint64_t(d[0]) * d[1] * d[2] / 8; };
    while (bytes() > maxBytes)
    {
        const int a = int(std::max_element(d.begin(), d.end()) - d.begin());
        d[a] = std::max(kBrickDim, (d[a] / 2 + kBrickDim - 1) / kBrickDim * kBrickDim);
    }
    return d;
}

// Buffer sizes and strategies for `triCount` records on `grid`. Throws UnsupportedError when the records
// cannot be held by one allocation of the device.
// Voxels one attribute window holds: one storage binding of sums, at most kAttrBudgetBytes.
uint64_t attributeWindowSlots(const DeviceInfo& info)
{
    return std::min<uint64_t>(info.maxStorageBufferRange, kAttrBudgetBytes) / kAttrAccumBytes;
}

// With the attribute pass, tiles small enough that a surface through one (a few times its side squared voxels)
// fits one window, so each tile's draws run once more, not once per window.
int attributeTileCap(const DeviceInfo& info)
{
    int side = 64;
    const int most = 1 << 14;
    while (3 * uint64_t(2 * side) * uint64_t(2 * side) <= attributeWindowSlots(info) && side < most)
        side *= 2;
    return side;
}

// Pixels of an entry's box one workgroup of the attribute pass takes (attributeGroups): 4 an invocation on a GPU, so
// that a large triangle spreads over many workgroups; 64 on a CPU device, whose workgroups (8 invocations) run one
// after another anyway. That bound matters there: llvmpipe ends an invocation's loop once it has run 65535
// iterations, counted over all the times the invocation enters it, and each pixel's voxels run the clip's vertex
// loops up to some 160 times (up to 3 voxels, 6 planes, 9 vertices): 64 * 160 stays well under it. (With whole
// boxes a workgroup, tiles of 128 lost the parts of a 113^3 cube's last pixels: GpuAttributesPass.LargeTriangles...)
uint32_t attributeGroupPixels(const DeviceInfo& info, const Pipelines& pipelines)
{
    return pipelines.attrGroupSize() * (info.type == "cpu" ? 64u : 4u);
}

PassConfig configurePass(const DeviceInfo& info, const GridSpec& grid, uint64_t triCount, const GpuOptions& options,
                         bool attributes)
{
    PassConfig c;
    int maxTileDim = options.maxTileDim;
    if (attributes)
        maxTileDim = maxTileDim > 0 ? std::min(maxTileDim, attributeTileCap(info)) : attributeTileCap(info);
    c.tileDims = chooseTileDims(grid, info, maxTileDim);
    c.tileBytes = VkDeviceSize(c.tileDims[0]) * c.tileDims[1] * c.tileDims[2] / 8;
    c.batchTris = std::max<uint64_t>(1, info.maxStorageBufferRange / sizeof(TriSetup));
    const uint64_t records = std::max<uint64_t>(triCount, 1);
    c.recordBytes = records * sizeof(TriSetup);
    // Large meshes are bound one batch at a time (dynamic offset, range of a whole batch), so the buffer holds
    // whole batches: the last one's range must lie inside it too.
    const uint64_t batchCount = (records + c.batchTris - 1) / c.batchTris;
    c.recordBufferBytes = batchCount > 1 ? batchCount * c.batchTris * sizeof(TriSetup) : c.recordBytes;
    c.batchBytes = std::min<VkDeviceSize>(c.recordBytes, c.batchTris * sizeof(TriSetup));
    if (c.recordBufferBytes > info.maxAllocation)
        throw UnsupportedError(std::to_string(triCount) + " triangles need " + std::to_string(c.recordBufferBytes >> 20) +
                               " MiB of records, over the " + std::to_string(info.maxAllocation >> 20) +
                               " MiB one allocation of '" + info.name + "' may hold");
    c.cpuDevice = info.type == "cpu";
    c.compacting = options.compaction == GpuOptions::Compaction::On ||
                   (options.compaction == GpuOptions::Compaction::Auto && !c.cpuDevice);
    // On a CPU device the host reads the tile's bits where the driver wrote them: no copy at all.
    c.scanInPlace = c.cpuDevice && !c.compacting;
    // Capacity for every brick of a tile where the storage range allows; a tile with more bricks than fit (a
    // solid fill) is read back whole instead.
    const Vec3i bd{c.tileDims[0] / kBrickDim, c.tileDims[1] / kBrickDim, c.tileDims[2] / kBrickDim};
    c.compactCapacity = std::min<uint64_t>(uint64_t(bd[0]) * bd[1] * bd[2], (info.maxStorageBufferRange - 4) / kSlotBytes);
    if (options.maxCompactBricks > 0)
        c.compactCapacity = std::min(c.compactCapacity, options.maxCompactBricks);
    c.initialReadbackBricks = options.initialReadbackBricks;
    c.attrStaged = !c.cpuDevice || options.attributeStaging;
    c.attrReadbackBytes = options.attributeReadbackBytes > 0 ? options.attributeReadbackBytes : kAttrReadbackBytes;
    return c;
}

// Slots written by compact.comp: brick index within the tile, then its words (= Brick::bits, little-endian).
void appendCompacted(const uint32_t* slots, uint32_t count, const Tile& tile, std::vector<Brick>& out)
{
    const Vec3i bd = tile.brickDims();
    for (uint32_t s = 0; s < count; ++s)
    {
        const uint32_t* slot = slots + size_t(s) * VOX_COMPACT_SLOT_WORDS;
        const uint32_t index = slot[0];
        Brick b;
        b.coord = {tile.origin[0] / kBrickDim + int32_t(index / uint32_t(bd[1] * bd[2])),
                   tile.origin[1] / kBrickDim + int32_t(index / uint32_t(bd[2]) % uint32_t(bd[1])),
                   tile.origin[2] / kBrickDim + int32_t(index % uint32_t(bd[2]))};
        for (int q = 0; q < VOX_BRICK_WORDS / 2; ++q)
            b.bits[q] = uint64_t(slot[1 + 2 * q]) | uint64_t(slot[2 + 2 * q]) << 32;
        out.push_back(b);
    }
}

// One tile's GPU work, recorded into one command buffer.
struct TileRecording
{
    const TilePlan& plan;
    const PassConfig& config;
    const Pipelines& pipelines;
    const TileBuffers& buffers;
    VkQueryPool timestamps; // 2 queries around the work, or VK_NULL_HANDLE
    VkBuffer hostCopy;      // the tile's first copy to the host: the compaction counter or the whole bits

    void record(VkCommandBuffer cmd) const;
    void voxelize(VkCommandBuffer cmd) const;
    void attributes(VkCommandBuffer cmd, const shader::AttrPushConstants& attr, VkDescriptorSet attrSet,
                    const AttrGroups& groups, uint32_t groupPixels) const;
};

void TileRecording::record(VkCommandBuffer cmd) const
{
    const VkDeviceSize bytes = plan.tile.brickCount() * VOX_BRICK_WORDS * 4;
    if (timestamps)
    {
        vkCmdResetQueryPool(cmd, timestamps, 0, 2);
        vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, timestamps, 0);
    }
    vkCmdFillBuffer(cmd, buffers.bits().handle(), 0, bytes, 0);
    vkCmdFillBuffer(cmd, buffers.compact().handle(), 0, 4, 0);
    memoryBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT,
                  VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                  VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT);
    voxelize(cmd);
    if (config.scanInPlace)
    {
        memoryBarrier(cmd, kWriters, VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_HOST_BIT, VK_ACCESS_HOST_READ_BIT);
        if (timestamps)
            vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, timestamps, 1);
        return;
    }
    if (config.compacting)
    {
        memoryBarrier(cmd, kWriters, VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                      VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT);
        vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipelines.compact());
        const VkDescriptorSet set = buffers.compactSet();
        vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipelines.compactLayout(), 0, 1, &set, 0, nullptr);
        const shader::CompactPushConstants pc{uint32_t(plan.tile.brickCount()), uint32_t(config.compactCapacity)};
        vkCmdPushConstants(cmd, pipelines.compactLayout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof pc, &pc);
        vkCmdDispatch(cmd, groupsFor(plan.tile.brickCount()), 1, 1);
    }
    memoryBarrier(cmd, kWriters, VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_READ_BIT);
    if (timestamps)
        vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, timestamps, 1);
    // Compacting: only the counter now, the bricks it found in a second copy (readTile).
    copyToHost(cmd, config.compacting ? buffers.compact().handle() : buffers.bits().handle(), hostCopy,
               VkBufferCopy{0, 0, config.compacting ? 4 : bytes});
}

// The compute pass's dispatches, then the rasterizer's draws, each bound to its record batch.
void TileRecording::voxelize(VkCommandBuffer cmd) const
{
    const Tile& tile = plan.tile;
    const VkDescriptorSet set = buffers.tileSet();
    const uint32_t view = pipelines.viewport();
    auto bindBatch = [&](VkPipelineBindPoint point, const DrawRun& d) {
        const auto offset = uint32_t(uint64_t(d.batch) * config.batchTris * sizeof(TriSetup));
        vkCmdBindDescriptorSets(cmd, point, pipelines.tileLayout(), 0, 1, &set, 1, &offset);
    };
    auto push = [&](const DrawRun& d, uint32_t first, uint32_t count) {
        const shader::TilePushConstants pc{{tile.origin[0], tile.origin[1], tile.origin[2], 0},
                                           {tile.dims[0], tile.dims[1], tile.dims[2], int32_t(view)},
                                           d.listBase + first,
                                           uint32_t(uint64_t(d.batch) * config.batchTris),
                                           count,
                                           0};
        vkCmdPushConstants(cmd, pipelines.tileLayout(), kTileStages, 0, sizeof pc, &pc);
    };
    if (!plan.dispatches.empty())
        vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipelines.small());
    for (const DrawRun& d : plan.dispatches)
    {
        bindBatch(VK_PIPELINE_BIND_POINT_COMPUTE, d);
        for (uint32_t first = 0; first < d.count; first += kMaxDispatchEntries)
        {
            const uint32_t count = std::min(d.count - first, kMaxDispatchEntries);
            push(d, first, count);
            vkCmdDispatch(cmd, groupsFor(count), 1, 1);
        }
    }
    if (plan.draws.empty())
        return;
    VkRenderPassBeginInfo rbi{VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO};
    rbi.renderPass = pipelines.renderPass();
    rbi.framebuffer = pipelines.framebuffer();
    rbi.renderArea = {{0, 0}, {view, view}};
    vkCmdBeginRenderPass(cmd, &rbi, VK_SUBPASS_CONTENTS_INLINE);
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipelines.raster());
    for (const DrawRun& d : plan.draws)
    {
        bindBatch(VK_PIPELINE_BIND_POINT_GRAPHICS, d);
        push(d, 0, d.count);
        vkCmdDraw(cmd, d.count, 1, 0, 0);
    }
    vkCmdEndRenderPass(cmd);
}

// The attribute pass over every (tile, triangle) entry of the tile, the compute pass's and the rasterizer's alike:
// `groups`' workgroups (attributes.comp), each run's bound to its record batch.
void TileRecording::attributes(VkCommandBuffer cmd, const shader::AttrPushConstants& attr, VkDescriptorSet attrSet,
                               const AttrGroups& groups, uint32_t groupPixels) const
{
    const Tile& tile = plan.tile;
    const VkDescriptorSet sets[2] = {buffers.tileSet(), attrSet};
    const VkPipelineLayout layout = pipelines.attrLayout();
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipelines.attributes());
    size_t run = 0;
    for (const auto* runs : {&plan.dispatches, &plan.draws})
        for (const DrawRun& d : *runs)
        {
            const uint32_t begin = groups.runStart[run], end = groups.runStart[run + 1];
            ++run;
            if (begin == end)
                continue;
            const auto offset = uint32_t(uint64_t(d.batch) * config.batchTris * sizeof(TriSetup));
            vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, layout, 0, 2, sets, 1, &offset);
            for (uint32_t first = begin; first < end; first += kMaxDispatchGroups)
            {
                const uint32_t count = std::min(end - first, kMaxDispatchGroups);
                const struct
                {
                    shader::TilePushConstants tile;
                    shader::AttrPushConstants attr;
                } pc{{{tile.origin[0], tile.origin[1], tile.origin[2], 0},
                      {tile.dims[0], tile.dims[1], tile.dims[2], int32_t(pipelines.viewport())},
                      first,
                      uint32_t(uint64_t(d.batch) * config.batchTris),
                      count,
                      groupPixels},
                     attr};
                vkCmdPushConstants(cmd, layout, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof pc, &pc);
                vkCmdDispatch(cmd, count, 1, 1);
            }
        }
}

// After a tile's submit: its bricks onto `bricks`. Compacted tiles bring only the bricks found across the bus
// (a second copy), or the whole tile when they overflowed the compaction buffer.
void readTile(Context& ctx, const Tile& tile, const PassConfig& config, TileBuffers& buffers, std::vector<Brick>& bricks)
{
    if (!config.compacting)
    {
        const Buffer& source = buffers.uncompactedReadback(ctx);
        source.invalidate();
        appendBricks(static_cast<const uint64_t*>(source.mapped()), tile, bricks);
        return;
    }
    const Buffer& counter = buffers.compactReadback(ctx, 0);
    counter.invalidate();
    const uint32_t found = *static_cast<const uint32_t*>(counter.mapped());
    const bool whole = found > config.compactCapacity;
    const Buffer& dst = whole ? buffers.wholeReadback(ctx) : buffers.compactReadback(ctx, found);
    const VkDeviceSize bytes = tile.brickCount() * VOX_BRICK_WORDS * 4;
    const VkBufferCopy copy = whole ? VkBufferCopy{0, 0, bytes} : VkBufferCopy{4, 0, found * kSlotBytes};
    if (copy.size > 0)
        ctx.submit([&](VkCommandBuffer cmd) {
            copyToHost(cmd, whole ? buffers.bits().handle() : buffers.compact().handle(), dst.handle(), copy);
        });
    dst.invalidate();
    if (whole)
        appendBricks(static_cast<const uint64_t*>(dst.mapped()), tile, bricks);
    else
        appendCompacted(static_cast<const uint32_t*>(dst.mapped()), found, tile, bricks);
}
// Every planned tile: its occupancy pass, readback, then its attribute pass. Polls for cancellation between tiles.
void drawTiles(Context& ctx, const std::vector<TriSetup>& tris, const DrawPlan& plan, const PassConfig& config,
               const Pipelines& pipelines, TileBuffers& buffers, VkQueryPool queries, AttributePass* attrPass,
               const GpuOptions& options, GpuResult& result)
{
    const DeviceInfo& info = ctx.info();
    const uint32_t groupPixels = attributeGroupPixels(info, pipelines);
    auto& bricks = result.set.mutableBricks();
    result.tilesDrawn = uint32_t(plan.tiles.size()); // the plan keeps only tiles some triangle touches
    for (size_t i = 0; i < plan.tiles.size(); ++i)
    {
        throwIfCancelled();
        const TilePlan& tile = plan.tiles[i];
        const auto tPass = Clock::now();
        const VkBuffer hostCopy = config.scanInPlace ? VK_NULL_HANDLE
                                  : config.compacting ? buffers.compactReadback(ctx, 0).handle()
                                                      : buffers.wholeReadback(ctx).handle();
        const TileRecording recording{tile, config, pipelines, buffers, queries, hostCopy};
        ctx.submit([&](VkCommandBuffer cmd) { recording.record(cmd); });
        if (queries)
        {
            uint64_t ts[2] = {0, 0};
            VOX_VK_CHECK(vkGetQueryPoolResults(ctx.device(), queries, 0, 2, sizeof ts, ts, sizeof(uint64_t),
                                               VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT));
            result.timings.gpuMs += double(ts[1] - ts[0]) * info.timestampPeriodNs * 1e-6;
        }
        const auto tRead = Clock::now();
        result.timings.voxelizeMs += msSince(tPass);
        const size_t tileFirst = bricks.size();
        readTile(ctx, tile.tile, config, buffers, bricks);
        result.timings.readbackMs += msSince(tRead);
        if (attrPass)
        {
            const auto tAttr = Clock::now();
            const AttrGroups groups = attributeGroups(tile, plan.list, tris, groupPixels);
            attrPass->runTile(ctx, tile.tile, bricks.begin() + std::ptrdiff_t(tileFirst), bricks.end(), groups,
                              [&](VkCommandBuffer cmd, const shader::AttrPushConstants& apc, VkDescriptorSet set) {
                                  recording.attributes(cmd, apc, set, groups, groupPixels);
                              });
            result.timings.attributesMs += msSince(tAttr);
        }
        if (options.progress)
            options.progress(uint32_t(i + 1), result.tilesDrawn);
    }
}

} // namespace

std::string availableModes(const DeviceInfo& info)
{
    std::string s = "none, msaa (" + std::to_string(info.maxMsaaSamples) + "x), edge";
    if (info.conservativeRaster)
        s += ", hw";
    return s;
}

Mode resolveMode(Mode mode, const DeviceInfo& info)
{
    if (mode == Mode::Auto)
        return info.conservativeRaster ? Mode::Hw : Mode::Edge;
    if (mode == Mode::Hw && !info.conservativeRaster)
        throw UnsupportedError("--conservative hw needs VK_EXT_conservative_rasterization, which device '" + info.name +
                               "' does not have; its modes: " + availableModes(info) +
                               " (auto picks edge here)");
    if (mode == Mode::Msaa && info.maxMsaaSamples < 2)
        throw UnsupportedError("--conservative msaa: device '" + info.name +
                               "' supports no multisampling without attachments; its modes: " + availableModes(info));
    return mode;
}

int resolveSmallTriangleArea(int requested, Mode mode)
{
    if (mode != Mode::Edge && mode != Mode::Hw)
        return 0; // none and msaa are defined by the rasterizer's coverage
    if (requested >= 0)
        return std::min(requested, kMaxSmallArea);
    return kAutoSmallArea;
}

ContextOptions contextOptions(const GpuOptions& options)
{
    ContextOptions co;
    co.device = options.device;
    co.validation = options.validation;
    return co;
}

GpuResult voxelize(const std::vector<TriSetup>& tris, const GridSpec& grid, const GpuOptions& options)
{
    const auto t0 = Clock::now();
    Context ctx(contextOptions(options));
    const double contextMs = msSince(t0);
    GpuResult r = voxelize(ctx, tris, grid, options);
    r.timings.contextMs = contextMs;
    r.timings.startupMs += contextMs;
    return r;
}

GpuResult voxelize(Context& ctx, const std::vector<TriSetup>& tris, const GridSpec& grid, const GpuOptions& options)
{
    const auto tStart = Clock::now();
    const DeviceInfo& info = ctx.info();
    GpuResult result;
    result.mode = resolveMode(options.mode, info);
    result.samples = result.mode == Mode::Msaa ? info.maxMsaaSamples : 1;
    result.deviceName = info.name;
    result.deviceDriver = info.driver;
    if (result.mode == Mode::Msaa && !info.standardSampleLocations)
        throw UnsupportedError("device '" + info.name + "' has no standard sample locations, which msaa mode needs");
    spdlog::info("device: {} ({}), mode {}{}", info.name, info.driver, toString(result.mode),
                 result.mode == Mode::Msaa ? " with " + std::to_string(result.samples) + " samples" : "");

    const auto tBin = Clock::now();
    const AttributeInput& attrIn = options.attributes;
    const bool exact = result.mode == Mode::Edge || result.mode == Mode::Hw;
    const bool cpuDevice = info.type == "cpu";
    bool attributes = attrIn.mesh && attrIn.mask && exact &&
                      (options.attributeDevice == AttributeDevice::Gpu ||
                       (options.attributeDevice == AttributeDevice::Auto && !cpuDevice));
    const PassConfig config = configurePass(info, grid, tris.size(), options, attributes);
    if (attributes)
    {
        result.attributeObstacle = attributePassObstacle(info, attrIn, tris.size());
        attributes = result.attributeObstacle.empty();
        if (!attributes && options.attributeDevice == AttributeDevice::Gpu)
            throw UnsupportedError("--attributes-on gpu: " + result.attributeObstacle +
                                   "; --attributes-on cpu computes them on the CPU");
    }
    const TileLattice lattice = planTiles(grid, config.tileDims);
    result.tiles = lattice.total();
    result.smallTriangleArea = resolveSmallTriangleArea(options.smallTriangleArea, result.mode);
    const DrawPlan plan = planDraws(tris, lattice, result.smallTriangleArea, config.batchTris);
    result.computeEntries = plan.computeEntries;
    result.rasterEntries = plan.rasterEntries;
    if (plan.list.size() * 4 > info.maxStorageBufferRange)
        throw UnsupportedError("the tile lists need " + std::to_string(plan.list.size() * 4 >> 20) + " MiB, over the " +
                               std::to_string(info.maxStorageBufferRange >> 20) + " MiB storage range of '" +
                               info.name + "'");
    result.timings.binMs = msSince(tBin);

    const uint32_t view = uint32_t(std::max({config.tileDims[0], config.tileDims[1], config.tileDims[2]}));
    const PipelineSet need{plan.rasterEntries > 0, plan.computeEntries > 0, config.compacting, attributes};
    std::optional<Pipelines> own;
    const auto tPipelines = Clock::now();
    const Pipelines& pipelines = options.pipelinePool
                                     ? options.pipelinePool->get(ctx, result.mode, result.samples, view, need)
                                     : own.emplace(ctx, result.mode, result.samples, view, need);
    result.timings.pipelinesMs = options.pipelinePool ? msSince(tPipelines) : pipelines.buildMs();
    QueryPool queries({ctx.device()});
    if (info.timestamps)
    {
        VkQueryPoolCreateInfo qi{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
        qi.queryType = VK_QUERY_TYPE_TIMESTAMP;
        qi.queryCount = 2;
        VOX_VK_CHECK(vkCreateQueryPool(ctx.device(), &qi, nullptr, queries.out()));
    }
    result.timings.startupMs = msSince(tStart) - result.timings.binMs;

    const auto tUpload = Clock::now();
    TileBuffers buffers(ctx, pipelines, config, tris, plan.list);
    result.timings.uploadMs = msSince(tUpload);
    std::optional<AttributePass> attrPass;
    if (attributes)
    {
        const auto tAttr = Clock::now();
        const uint64_t window = options.maxAttributeSlots > 0 ? options.maxAttributeSlots : attributeWindowSlots(info);
        attrPass.emplace(ctx, pipelines, config, attrIn, tris, window);
        result.timings.attributesMs += msSince(tAttr);
        spdlog::debug("attribute pass: set-up (uploads) {:.1f} ms", msSince(tAttr));
    }

    result.set = VoxelSet(grid);
    drawTiles(ctx, tris, plan, config, pipelines, buffers, queries.get(), attrPass ? &*attrPass : nullptr, options,
              result);
    const auto tRead = Clock::now();
    result.set.canonicalize();
    result.timings.readbackMs += msSince(tRead);
    if (attrPass)
    {
        const auto tAttr = Clock::now();
        result.attributes = attrPass->finish(result.set, tris, grid);
        result.attributeRecomputed = attrPass->recomputed();
        result.attributeWindows = attrPass->windows();
        result.timings.attributesMs += msSince(tAttr);
        spdlog::debug("attribute pass: finish (canonical order, {} voxels recomputed) {:.1f} ms",
                      result.attributeRecomputed, msSince(tAttr));
    }
    result.validationErrors = ctx.validationErrors();
    return result;
}

} // namespace vox::gpu
