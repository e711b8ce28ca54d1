#include "gpu/voxelizer.h"

#include "core/tiling.h"
#include "gpu/pipeline_cache.h"

#include "spirv/compact_comp.h"
#include "spirv/voxelize_frag.h"
#include "spirv/voxelize_geom.h"
#include "spirv/voxelize_small_comp.h"
#include "spirv/voxelize_vert.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <future>

namespace vox::gpu
{

namespace
{
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0)
{
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// Values of the shaders' kMode specialization constant (voxelize_common.glsl).
int shaderMode(Mode m)
{
    switch (m)
    {
    case Mode::None: return 0;
    case Mode::Msaa: return 1;
    case Mode::Edge: return 2;
    case Mode::Hw: return 3;
    default: return 2;
    }
}

// Stages that write a tile's bits: the small-triangle pass, the fragment stage, the compaction pass.
constexpr VkPipelineStageFlags kWriters = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT;
// Box areas the compute pass's ordering tells apart: every area it can be given (0..kMaxSmallArea).
constexpr uint32_t kAreaKeys = uint32_t(kMaxSmallArea) + 1;
// Entries of one small-triangle dispatch: 64 a workgroup, within the guaranteed 65535 workgroups.
constexpr uint32_t kMaxDispatchEntries = 65535u * 64u;

// Device-side working set kept well under lavapipe's 2 GiB so tiles, records and lists fit together.
constexpr uint64_t kTileBudgetBytes = uint64_t(512) << 20;

// A Vulkan handle destroyed with its device when the owner goes out of scope.
template <class T, void (*Destroy)(VkDevice, T, const VkAllocationCallbacks*)> class Handle
{
public:
    explicit Handle(VkDevice d) : mDevice(d) {}
    ~Handle()
    {
        if (mHandle)
            Destroy(mDevice, mHandle, nullptr);
    }
    Handle(const Handle&) = delete;
    Handle& operator=(const Handle&) = delete;
    T* out() { return &mHandle; }
    T get() const { return mHandle; }

private:
    VkDevice mDevice;
    T mHandle = VK_NULL_HANDLE;
};

using ShaderModule = Handle<VkShaderModule, vkDestroyShaderModule>;
using RenderPass = Handle<VkRenderPass, vkDestroyRenderPass>;
using Framebuffer = Handle<VkFramebuffer, vkDestroyFramebuffer>;
using SetLayout = Handle<VkDescriptorSetLayout, vkDestroyDescriptorSetLayout>;
using PipelineLayout = Handle<VkPipelineLayout, vkDestroyPipelineLayout>;
using Pipeline = Handle<VkPipeline, vkDestroyPipeline>;
using DescriptorPool = Handle<VkDescriptorPool, vkDestroyDescriptorPool>;
using QueryPool = Handle<VkQueryPool, vkDestroyQueryPool>;

struct PushConstants
{
    int32_t tileOrigin[4];
    int32_t tileDims[4]; // w: viewport size
    uint32_t listBase;
    uint32_t triBase;
    uint32_t listCount; // compute pass only
};
static_assert(sizeof(PushConstants) == 44);

// Pixels of a triangle's dominant-projection bounding box inside a tile: the compute pass's work for it.
uint64_t clippedArea(const TriSetup& t, const Tile& tile)
{
    const int w = t.lo[3];
    uint64_t area = 1;
    for (const int a : {(w + 1) % 3, (w + 2) % 3})
    {
        const int lo = std::max(t.lo[a], tile.origin[a]);
        const int hi = std::min(t.hi[a], tile.origin[a] + tile.dims[a] - 1);
        area *= uint64_t(std::max(0, hi - lo + 1));
    }
    return area;
}

void createModule(VkDevice dev, const uint32_t* code, size_t bytes, ShaderModule& out)
{
    VkShaderModuleCreateInfo ci{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
    ci.codeSize = bytes;
    ci.pCode = code;
    VOX_VK_CHECK(vkCreateShaderModule(dev, &ci, nullptr, out.out()));
}

void createComputePipeline(VkDevice dev, VkPipelineCache cache, VkShaderModule module, VkPipelineLayout layout,
                           Pipeline& out)
{
    VkComputePipelineCreateInfo ci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
    ci.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
    ci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
    ci.stage.module = module;
    ci.stage.pName = "main";
    ci.layout = layout;
    VOX_VK_CHECK(vkCreateComputePipelines(dev, cache, 1, &ci, nullptr, out.out()));
}

// Copies `region` of `src` into the host-visible `dst` and makes it visible to the host once the submit is done.
void copyToHost(VkCommandBuffer cmd, VkBuffer src, VkBuffer dst, const VkBufferCopy& region)
{
    vkCmdCopyBuffer(cmd, src, dst, 1, &region);
    const VkMemoryBarrier host{VK_STRUCTURE_TYPE_MEMORY_BARRIER, nullptr, VK_ACCESS_TRANSFER_WRITE_BIT,
                               VK_ACCESS_HOST_READ_BIT};
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &host, 0, nullptr, 0,
                         nullptr);
}

// A set layout of `n` buffer bindings 0..n-1.
void createSetLayout(VkDevice dev, const VkDescriptorType* types, const VkShaderStageFlags* stages, uint32_t n,
                     SetLayout& out)
{
    std::vector<VkDescriptorSetLayoutBinding> bindings(n);
    for (uint32_t b = 0; b < n; ++b)
        bindings[b] = {b, types[b], 1, stages[b], nullptr};
    VkDescriptorSetLayoutCreateInfo ci{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
    ci.bindingCount = n;
    ci.pBindings = bindings.data();
    VOX_VK_CHECK(vkCreateDescriptorSetLayout(dev, &ci, nullptr, out.out()));
}

// Points bindings 0..n-1 of `set` at `buffers`.
void writeSet(VkDevice dev, VkDescriptorSet set, const VkDescriptorType* types, const VkDescriptorBufferInfo* buffers,
              uint32_t n)
{
    std::vector<VkWriteDescriptorSet> writes(n);
    for (uint32_t b = 0; b < n; ++b)
    {
        writes[b] = {VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
        writes[b].dstSet = set;
        writes[b].dstBinding = b;
        writes[b].descriptorCount = 1;
        writes[b].descriptorType = types[b];
        writes[b].pBufferInfo = &buffers[b];
    }
    vkUpdateDescriptorSets(dev, n, writes.data(), 0, nullptr);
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
// Slots written by compact.comp: brick index within the tile, then its 16 words (= Brick::bits, little-endian).
void appendCompacted(const uint32_t* slots, uint32_t count, const Tile& tile, std::vector<Brick>& out)
{
    const Vec3i bd = tile.brickDims();
    for (uint32_t s = 0; s < count; ++s)
    {
        const uint32_t* slot = slots + size_t(s) * 17;
        const uint32_t index = slot[0];
        Brick b;
        b.coord = {tile.origin[0] / kBrickDim + int32_t(index / uint32_t(bd[1] * bd[2])),
                   tile.origin[1] / kBrickDim + int32_t(index / uint32_t(bd[2]) % uint32_t(bd[1])),
                   tile.origin[2] / kBrickDim + int32_t(index % uint32_t(bd[2]))};
        for (int q = 0; q < 8; ++q)
            b.bits[q] = uint64_t(slot[1 + 2 * q]) | uint64_t(slot[2 + 2 * q]) << 32;
        out.push_back(b);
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
    VkDevice dev = ctx.device();

    GpuResult result;
    result.mode = resolveMode(options.mode, info);
    result.samples = result.mode == Mode::Msaa ? info.maxMsaaSamples : 1;
    result.deviceName = info.name;
    result.deviceDriver = info.driver;
    if (result.mode == Mode::Msaa && !info.standardSampleLocations)
        throw UnsupportedError("device '" + info.name + "' has no standard sample locations, which msaa mode needs");
    spdlog::info("device: {} ({}), mode {}{}", info.name, info.driver, toString(result.mode),
                 result.mode == Mode::Msaa ? " with " + std::to_string(result.samples) + " samples" : "");

    // ---- tiles and triangle batches
    const auto tBin = Clock::now();
    const Vec3i tileDims = chooseTileDims(grid, info, options.maxTileDim);
    const TileLattice lattice = planTiles(grid, tileDims);
    const std::vector<BinnedTile> bins = binTriangles(tris, lattice);
    const uint64_t batchTris = std::max<uint64_t>(1, info.maxStorageBufferRange / sizeof(TriSetup));
    result.tiles = lattice.total();
    const uint64_t recordBytes = std::max<uint64_t>(tris.size(), 1) * sizeof(TriSetup);
    // Large meshes are bound one batch at a time (dynamic offset, range of a whole batch), so the buffer holds
    // whole batches: the last one's range must lie inside it too.
    const uint64_t batchCount = (std::max<uint64_t>(tris.size(), 1) + batchTris - 1) / batchTris;
    const uint64_t recordBufferBytes = batchCount > 1 ? batchCount * batchTris * sizeof(TriSetup) : recordBytes;
    if (recordBufferBytes > info.maxAllocation)
        throw UnsupportedError(std::to_string(tris.size()) + " triangles need " +
                               std::to_string(recordBufferBytes >> 20) +
                               " MiB of records, over the " + std::to_string(info.maxAllocation >> 20) +
                               " MiB one allocation of '" + info.name + "' may hold");

    // Each tile's triangles split into the compute pass (small: at most smallArea pixels of bounding box in the
    // tile) and the rasterizer (the rest), each in runs of one record batch.
    result.smallTriangleArea = resolveSmallTriangleArea(options.smallTriangleArea, result.mode);
    struct Draw
    {
        uint32_t listBase, count, batch;
    };
    std::vector<uint32_t> list;
    std::vector<std::vector<Draw>> draws(bins.size()), dispatches(bins.size());
    std::vector<uint32_t> small, large, smallKeys, sorted, counts;
    // End of the run of entries from `s` on that share a record batch (lists hold triangles in index order).
    const auto batchRunEnd = [&](const std::vector<uint32_t>& entries, size_t s) {
        size_t e = s;
        while (e < entries.size() && entries[e] / batchTris == entries[s] / batchTris)
            ++e;
        return e;
    };
    auto appendRuns = [&](const std::vector<uint32_t>& entries, std::vector<Draw>& out) {
        for (size_t s = 0, e = 0; s < entries.size(); s = e)
        {
            e = batchRunEnd(entries, s);
            out.push_back({uint32_t(list.size()), uint32_t(e - s), uint32_t(entries[s] / batchTris)});
            list.insert(list.end(), entries.begin() + long(s), entries.begin() + long(e));
        }
    };
    for (size_t i = 0; i < bins.size(); ++i)
    {
        small.clear();
        large.clear();
        smallKeys.clear();
        for (const uint32_t t : bins[i].tris)
        {
            const uint64_t area = clippedArea(tris[t], bins[i].tile);
            if (area > uint64_t(result.smallTriangleArea))
            {
                large.push_back(t);
                continue;
            }
            small.push_back(t);
            smallKeys.push_back(uint32_t(tris[t].lo[3]) * kAreaKeys + uint32_t(area)); // area <= kMaxSmallArea
        }
        // Neighbouring invocations of the compute pass run in lockstep (SIMD lanes, warps): group them by
        // dominant axis (one code path) and box area (one trip count), by a stable counting sort within each
        // record batch (the bin lists triangles in index order, so a batch is one run).
        sorted.resize(small.size());
        for (size_t s = 0, e = 0; s < small.size(); s = e)
        {
            e = batchRunEnd(small, s);
            counts.assign(3 * kAreaKeys + 1, 0);
            for (size_t k = s; k < e; ++k)
                ++counts[smallKeys[k] + 1];
            for (size_t k = 1; k < counts.size(); ++k)
                counts[k] += counts[k - 1];
            for (size_t k = s; k < e; ++k)
                sorted[s + counts[smallKeys[k]]++] = small[k];
        }
        small.swap(sorted);
        result.computeEntries += small.size();
        result.rasterEntries += large.size();
        appendRuns(small, dispatches[i]);
        appendRuns(large, draws[i]);
    }
    if (list.size() * 4 > info.maxStorageBufferRange)
        throw UnsupportedError("the tile lists need " + std::to_string(list.size() * 4 >> 20) + " MiB, over the " +
                               std::to_string(info.maxStorageBufferRange >> 20) + " MiB storage range of '" +
                               info.name + "'");

    result.timings.binMs = msSince(tBin);

    // ---- pipeline
    ShaderModule vs(dev), gs(dev), fs(dev);
    createModule(dev, k_voxelize_vert, sizeof(k_voxelize_vert), vs);
    createModule(dev, k_voxelize_geom, sizeof(k_voxelize_geom), gs);
    createModule(dev, k_voxelize_frag, sizeof(k_voxelize_frag), fs);

    // Records (dynamic offset: one batch of a large mesh at a time), tile lists, tile bits.
    const VkDescriptorType types[3] = {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER_DYNAMIC, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER,
                                       VK_DESCRIPTOR_TYPE_STORAGE_BUFFER};
    // One layout for the rasterizer and the small-triangle compute pass.
    const VkShaderStageFlags shared =
        VK_SHADER_STAGE_GEOMETRY_BIT | VK_SHADER_STAGE_FRAGMENT_BIT | VK_SHADER_STAGE_COMPUTE_BIT;
    const VkShaderStageFlags stagesOf[3] = {shared, shared, VK_SHADER_STAGE_FRAGMENT_BIT | VK_SHADER_STAGE_COMPUTE_BIT};
    SetLayout setLayout(dev);
    createSetLayout(dev, types, stagesOf, 3, setLayout);
    VkPushConstantRange pcr{shared, 0, sizeof(PushConstants)};
    PipelineLayout layout(dev);
    VkPipelineLayoutCreateInfo pli{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
    pli.setLayoutCount = 1;
    VkDescriptorSetLayout sl = setLayout.get();
    pli.pSetLayouts = &sl;
    pli.pushConstantRangeCount = 1;
    pli.pPushConstantRanges = &pcr;
    VOX_VK_CHECK(vkCreatePipelineLayout(dev, &pli, nullptr, layout.out()));

    VkSubpassDescription subpass{};
    subpass.pipelineBindPoint = VK_PIPELINE_BIND_POINT_GRAPHICS;
    RenderPass renderPass(dev);
    VkRenderPassCreateInfo rpi{VK_STRUCTURE_TYPE_RENDER_PASS_CREATE_INFO};
    rpi.subpassCount = 1;
    rpi.pSubpasses = &subpass;
    VOX_VK_CHECK(vkCreateRenderPass(dev, &rpi, nullptr, renderPass.out()));

    const uint32_t view = uint32_t(std::max({tileDims[0], tileDims[1], tileDims[2]}));
    const int32_t specData[2] = {shaderMode(result.mode), int32_t(result.samples)};
    const VkSpecializationMapEntry specEntries[2] = {{0, 0, 4}, {1, 4, 4}};
    VkSpecializationInfo spec{2, specEntries, sizeof(specData), specData};
    VkPipelineShaderStageCreateInfo stages[3]{};
    const VkShaderStageFlagBits stageBits[3] = {VK_SHADER_STAGE_VERTEX_BIT, VK_SHADER_STAGE_GEOMETRY_BIT,
                                                VK_SHADER_STAGE_FRAGMENT_BIT};
    const VkShaderModule modules[3] = {vs.get(), gs.get(), fs.get()};
    for (int i = 0; i < 3; ++i)
    {
        stages[i].sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
        stages[i].stage = stageBits[i];
        stages[i].module = modules[i];
        stages[i].pName = "main";
        stages[i].pSpecializationInfo = &spec;
    }
    VkPipelineVertexInputStateCreateInfo vin{VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO};
    VkPipelineInputAssemblyStateCreateInfo ia{VK_STRUCTURE_TYPE_PIPELINE_INPUT_ASSEMBLY_STATE_CREATE_INFO};
    ia.topology = VK_PRIMITIVE_TOPOLOGY_POINT_LIST;
    VkViewport viewport{0, 0, float(view), float(view), 0, 1};
    VkRect2D scissor{{0, 0}, {view, view}};
    VkPipelineViewportStateCreateInfo vp{VK_STRUCTURE_TYPE_PIPELINE_VIEWPORT_STATE_CREATE_INFO};
    vp.viewportCount = 1;
    vp.pViewports = &viewport;
    vp.scissorCount = 1;
    vp.pScissors = &scissor;
    VkPipelineRasterizationStateCreateInfo rs{VK_STRUCTURE_TYPE_PIPELINE_RASTERIZATION_STATE_CREATE_INFO};
    rs.polygonMode = VK_POLYGON_MODE_FILL;
    rs.cullMode = VK_CULL_MODE_NONE;
    rs.lineWidth = 1.0f;
    VkPipelineRasterizationConservativeStateCreateInfoEXT cons{
        VK_STRUCTURE_TYPE_PIPELINE_RASTERIZATION_CONSERVATIVE_STATE_CREATE_INFO_EXT};
    if (result.mode == Mode::Hw)
    {
        cons.conservativeRasterizationMode = VK_CONSERVATIVE_RASTERIZATION_MODE_OVERESTIMATE_EXT;
        cons.extraPrimitiveOverestimationSize = 0.0f;
        rs.pNext = &cons;
    }
    VkPipelineMultisampleStateCreateInfo ms{VK_STRUCTURE_TYPE_PIPELINE_MULTISAMPLE_STATE_CREATE_INFO};
    ms.rasterizationSamples = VkSampleCountFlagBits(result.samples);
    VkGraphicsPipelineCreateInfo gpi{VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO};
    gpi.stageCount = 3;
    gpi.pStages = stages;
    gpi.pVertexInputState = &vin;
    gpi.pInputAssemblyState = &ia;
    gpi.pViewportState = &vp;
    gpi.pRasterizationState = &rs;
    gpi.pMultisampleState = &ms;
    gpi.layout = layout.get();
    gpi.renderPass = renderPass.get();
    Pipeline pipeline(dev);
    PipelineCache cache(ctx);
    ShaderModule smallCs(dev);
    createModule(dev, k_voxelize_small_comp, sizeof(k_voxelize_small_comp), smallCs);
    Pipeline smallPipeline(dev);

    // Brick compaction (shaders/compact.comp).
    ShaderModule cs(dev);
    createModule(dev, k_compact_comp, sizeof(k_compact_comp), cs);
    const VkDescriptorType ctypes[2] = {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER};
    const VkShaderStageFlags cstages[2] = {VK_SHADER_STAGE_COMPUTE_BIT, VK_SHADER_STAGE_COMPUTE_BIT};
    SetLayout compactSetLayout(dev);
    createSetLayout(dev, ctypes, cstages, 2, compactSetLayout);
    const VkPushConstantRange cpcr{VK_SHADER_STAGE_COMPUTE_BIT, 0, 8};
    VkDescriptorSetLayout csl = compactSetLayout.get();
    PipelineLayout compactLayout(dev);
    VkPipelineLayoutCreateInfo cpli{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
    cpli.setLayoutCount = 1;
    cpli.pSetLayouts = &csl;
    cpli.pushConstantRangeCount = 1;
    cpli.pPushConstantRanges = &cpcr;
    VOX_VK_CHECK(vkCreatePipelineLayout(dev, &cpli, nullptr, compactLayout.out()));
    Pipeline compactPipeline(dev);

    // Only the pipelines this run uses, compiled concurrently (a CPU driver compiles on the calling thread; the
    // pipeline cache is internally synchronized).
    const bool cpuDevice = info.type == "cpu";
    const bool compacting = options.compaction == GpuOptions::Compaction::On ||
                            (options.compaction == GpuOptions::Compaction::Auto && !cpuDevice);
    const auto tPipelines = Clock::now();
    {
        std::vector<std::future<void>> builds;
        if (result.rasterEntries > 0)
            builds.push_back(std::async(std::launch::async, [&] {
                VOX_VK_CHECK(vkCreateGraphicsPipelines(dev, cache.handle(), 1, &gpi, nullptr, pipeline.out()));
            }));
        if (result.computeEntries > 0)
            builds.push_back(std::async(std::launch::async, [&] {
                createComputePipeline(dev, cache.handle(), smallCs.get(), layout.get(), smallPipeline);
            }));
        if (compacting)
            builds.push_back(std::async(std::launch::async, [&] {
                createComputePipeline(dev, cache.handle(), cs.get(), compactLayout.get(), compactPipeline);
            }));
        for (auto& b : builds)
            b.wait();
        for (auto& b : builds)
            b.get(); // rethrows the first failure
    }
    result.timings.pipelinesMs = msSince(tPipelines);

    Framebuffer framebuffer(dev);
    VkFramebufferCreateInfo fbi{VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO};
    fbi.renderPass = renderPass.get();
    fbi.width = view;
    fbi.height = view;
    fbi.layers = 1;
    VOX_VK_CHECK(vkCreateFramebuffer(dev, &fbi, nullptr, framebuffer.out()));

    QueryPool queries(dev);
    const bool timestamps = info.timestamps;
    if (timestamps)
    {
        VkQueryPoolCreateInfo qi{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
        qi.queryType = VK_QUERY_TYPE_TIMESTAMP;
        qi.queryCount = 2;
        VOX_VK_CHECK(vkCreateQueryPool(dev, &qi, nullptr, queries.out()));
    }
    result.timings.startupMs = msSince(tStart) - result.timings.binMs;

    // ---- upload
    const auto tUpload = Clock::now();
    const VkDeviceSize tileBytes = VkDeviceSize(tileDims[0]) * tileDims[1] * tileDims[2] / 8;
    const VkDeviceSize batchBytes = std::min<VkDeviceSize>(recordBytes, batchTris * sizeof(TriSetup));
    // On a CPU device every allocation is host memory: the records and lists are written where the driver reads
    // them (one copy, not two through a staging buffer). On a GPU they go through a staging buffer.
    const MemoryIntent inputIntent = cpuDevice ? MemoryIntent::Shared : MemoryIntent::DeviceLocal;
    Buffer records(ctx, recordBufferBytes, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT,
                   inputIntent);
    Buffer lists(ctx, std::max<VkDeviceSize>(list.size(), 1) * 4,
                 VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT, inputIntent);
    {
        Buffer staging;
        if (!cpuDevice)
            staging = Buffer(ctx, recordBytes + lists.size(), VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryIntent::Upload);
        char* recordDst = static_cast<char*>(cpuDevice ? records.mapped() : staging.mapped());
        char* listDst = cpuDevice ? static_cast<char*>(lists.mapped()) : recordDst + recordBytes;
        if (!tris.empty())
            std::memcpy(recordDst, tris.data(), tris.size() * sizeof(TriSetup));
        if (!list.empty())
            std::memcpy(listDst, list.data(), list.size() * 4);
        if (cpuDevice)
        {
            records.flush();
            lists.flush();
        }
        else
        {
            staging.flush();
            ctx.submit([&](VkCommandBuffer cmd) {
                VkBufferCopy a{0, 0, recordBytes};
                vkCmdCopyBuffer(cmd, staging.handle(), records.handle(), 1, &a);
                VkBufferCopy b{recordBytes, 0, lists.size()};
                vkCmdCopyBuffer(cmd, staging.handle(), lists.handle(), 1, &b);
            });
        }
    }
    // On a CPU device the host reads the tile's bits where the driver wrote them: no copy at all.
    const bool scanInPlace = cpuDevice && !compacting;
    Buffer bits(ctx, tileBytes,
                VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT,
                scanInPlace ? MemoryIntent::Shared : MemoryIntent::DeviceLocal);
    // Compacted bricks: a counter, then 17 words a brick. Capacity for every brick of a tile where the storage
    // range allows; a tile with more bricks than fit (a solid fill) is read back whole instead.
    constexpr VkDeviceSize kSlotBytes = 17 * 4;
    const uint64_t tileBricks = uint64_t(tileDims[0] / kBrickDim) * (tileDims[1] / kBrickDim) * (tileDims[2] / kBrickDim);
    uint64_t capacity = std::min<uint64_t>(tileBricks, (info.maxStorageBufferRange - 4) / kSlotBytes);
    if (options.maxCompactBricks > 0)
        capacity = std::min(capacity, options.maxCompactBricks);
    const VkDeviceSize compactBytes = 4 + capacity * kSlotBytes;
    Buffer compact(ctx, compactBytes,
                   VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT,
                   MemoryIntent::DeviceLocal);
    // Host copy of what crosses the bus: the compacted bricks, or whole tiles without compaction. Host-visible
    // memory is slow to allocate on a real GPU (it is pinned), so the compacted readback starts at 64 Ki
    // bricks and grows to what a tile needs; a compacted tile that overflows comes back whole into a second
    // buffer made when first needed (at 2048^3 a tile is 512 MiB that most runs never touch).
    const auto slotsBytes = [&](uint64_t bricks) { return 4 + std::min<uint64_t>(capacity, bricks) * kSlotBytes; };
    Buffer readback(ctx,
                    scanInPlace ? 4 : (compacting ? slotsBytes(std::max<uint64_t>(1, options.initialReadbackBricks))
                                                  : tileBytes),
                    VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryIntent::Readback);
    Buffer wholeReadback;

    DescriptorPool pool(dev);
    VkDescriptorPoolSize sizes[2] = {{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER_DYNAMIC, 1},
                                     {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 4}};
    VkDescriptorPoolCreateInfo dpi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    dpi.maxSets = 2;
    dpi.poolSizeCount = 2;
    dpi.pPoolSizes = sizes;
    VOX_VK_CHECK(vkCreateDescriptorPool(dev, &dpi, nullptr, pool.out()));
    VkDescriptorSet set = VK_NULL_HANDLE;
    VkDescriptorSetAllocateInfo dsa{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
    dsa.descriptorPool = pool.get();
    dsa.descriptorSetCount = 1;
    dsa.pSetLayouts = &sl;
    VOX_VK_CHECK(vkAllocateDescriptorSets(dev, &dsa, &set));
    VkDescriptorBufferInfo bufInfo[3] = {
        {records.handle(), 0, batchBytes}, {lists.handle(), 0, VK_WHOLE_SIZE}, {bits.handle(), 0, VK_WHOLE_SIZE}};
    writeSet(dev, set, types, bufInfo, 3);
    VkDescriptorSet compactSet = VK_NULL_HANDLE;
    dsa.pSetLayouts = &csl;
    VOX_VK_CHECK(vkAllocateDescriptorSets(dev, &dsa, &compactSet));
    VkDescriptorBufferInfo cinfo[2] = {{bits.handle(), 0, VK_WHOLE_SIZE}, {compact.handle(), 0, VK_WHOLE_SIZE}};
    writeSet(dev, compactSet, ctypes, cinfo, 2);
    result.timings.uploadMs = msSince(tUpload);

    // ---- tile passes
    result.set = VoxelSet(grid);
    auto& bricks = result.set.mutableBricks();
    result.tilesDrawn = uint32_t(bins.size()); // binning keeps only tiles some triangle touches
    for (size_t i = 0; i < bins.size(); ++i)
    {
        const Tile& tile = bins[i].tile;
        const VkDeviceSize bytes = tile.brickCount() * 64;
        const auto tPass = Clock::now();
        ctx.submit([&](VkCommandBuffer cmd) {
            if (timestamps)
            {
                vkCmdResetQueryPool(cmd, queries.get(), 0, 2);
                vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, queries.get(), 0);
            }
            vkCmdFillBuffer(cmd, bits.handle(), 0, bytes, 0);
            vkCmdFillBuffer(cmd, compact.handle(), 0, 4, 0);
            VkMemoryBarrier clear{VK_STRUCTURE_TYPE_MEMORY_BARRIER, nullptr, VK_ACCESS_TRANSFER_WRITE_BIT,
                                  VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT};
            vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT,
                                 VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1,
                                 &clear, 0, nullptr, 0, nullptr);
            auto bindBatch = [&](VkPipelineBindPoint point, const Draw& d) {
                const auto offset = uint32_t(uint64_t(d.batch) * batchTris * sizeof(TriSetup));
                vkCmdBindDescriptorSets(cmd, point, layout.get(), 0, 1, &set, 1, &offset);
            };
            auto push = [&](const Draw& d, uint32_t first, uint32_t count) {
                PushConstants pc{{tile.origin[0], tile.origin[1], tile.origin[2], 0},
                                 {tile.dims[0], tile.dims[1], tile.dims[2], int32_t(view)},
                                 d.listBase + first,
                                 uint32_t(uint64_t(d.batch) * batchTris),
                                 count};
                vkCmdPushConstants(cmd, layout.get(), pcr.stageFlags, 0, sizeof pc, &pc);
            };
            if (!dispatches[i].empty())
                vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, smallPipeline.get());
            for (const Draw& d : dispatches[i])
            {
                bindBatch(VK_PIPELINE_BIND_POINT_COMPUTE, d);
                for (uint32_t first = 0; first < d.count; first += kMaxDispatchEntries)
                {
                    const uint32_t count = std::min(d.count - first, kMaxDispatchEntries);
                    push(d, first, count);
                    vkCmdDispatch(cmd, (count + 63) / 64, 1, 1);
                }
            }
            if (!draws[i].empty())
            {
                VkRenderPassBeginInfo rbi{VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO};
                rbi.renderPass = renderPass.get();
                rbi.framebuffer = framebuffer.get();
                rbi.renderArea = {{0, 0}, {view, view}};
                vkCmdBeginRenderPass(cmd, &rbi, VK_SUBPASS_CONTENTS_INLINE);
                vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipeline.get());
                for (const Draw& d : draws[i])
                {
                    bindBatch(VK_PIPELINE_BIND_POINT_GRAPHICS, d);
                    push(d, 0, d.count);
                    vkCmdDraw(cmd, d.count, 1, 0, 0);
                }
                vkCmdEndRenderPass(cmd);
            }
            if (scanInPlace)
            {
                VkMemoryBarrier drawn{VK_STRUCTURE_TYPE_MEMORY_BARRIER, nullptr, VK_ACCESS_SHADER_WRITE_BIT,
                                      VK_ACCESS_HOST_READ_BIT};
                vkCmdPipelineBarrier(cmd, kWriters, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &drawn, 0, nullptr, 0, nullptr);
                if (timestamps)
                    vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, queries.get(), 1);
                return;
            }
            if (compacting)
            {
                VkMemoryBarrier drawn{VK_STRUCTURE_TYPE_MEMORY_BARRIER, nullptr, VK_ACCESS_SHADER_WRITE_BIT,
                                      VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT};
                vkCmdPipelineBarrier(cmd, kWriters, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &drawn, 0, nullptr, 0,
                                     nullptr);
                vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, compactPipeline.get());
                vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, compactLayout.get(), 0, 1, &compactSet,
                                        0, nullptr);
                const uint32_t cpc[2] = {uint32_t(tile.brickCount()), uint32_t(capacity)};
                vkCmdPushConstants(cmd, compactLayout.get(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof cpc, cpc);
                vkCmdDispatch(cmd, uint32_t((tile.brickCount() + 63) / 64), 1, 1);
            }
            VkMemoryBarrier done{VK_STRUCTURE_TYPE_MEMORY_BARRIER, nullptr, VK_ACCESS_SHADER_WRITE_BIT,
                                 VK_ACCESS_TRANSFER_READ_BIT};
            vkCmdPipelineBarrier(cmd, kWriters, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &done, 0, nullptr, 0, nullptr);
            if (timestamps)
                vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, queries.get(), 1);
            // Compacting: only the counter now, the bricks it found in a second copy below.
            copyToHost(cmd, compacting ? compact.handle() : bits.handle(), readback.handle(),
                       VkBufferCopy{0, 0, compacting ? 4 : bytes});
        });
        uint32_t found = 0;
        bool whole = !compacting;
        if (compacting)
        {
            readback.invalidate();
            found = *static_cast<const uint32_t*>(readback.mapped());
            // Only the bricks found cross to the host; a tile fuller than the compact buffer comes back whole.
            whole = found > capacity;
            if (whole && wholeReadback.handle() == VK_NULL_HANDLE)
                wholeReadback = Buffer(ctx, tileBytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryIntent::Readback);
            if (!whole && 4 + found * kSlotBytes > readback.size())
                readback = Buffer(ctx, slotsBytes(std::max<uint64_t>(found, 2 * (readback.size() / kSlotBytes))),
                                  VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryIntent::Readback);
            const VkBufferCopy copy = whole ? VkBufferCopy{0, 0, bytes} : VkBufferCopy{4, 0, found * kSlotBytes};
            if (copy.size > 0)
                ctx.submit([&](VkCommandBuffer cmd) {
                    copyToHost(cmd, whole ? bits.handle() : compact.handle(),
                               whole ? wholeReadback.handle() : readback.handle(), copy);
                });
        }
        result.timings.voxelizeMs += msSince(tPass);
        if (timestamps)
        {
            uint64_t ts[2] = {0, 0};
            VOX_VK_CHECK(vkGetQueryPoolResults(dev, queries.get(), 0, 2, sizeof ts, ts, sizeof(uint64_t),
                                               VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT));
            result.timings.gpuMs += double(ts[1] - ts[0]) * info.timestampPeriodNs * 1e-6;
        }
        const auto tRead = Clock::now();
        const Buffer& source = scanInPlace ? bits : (compacting && whole ? wholeReadback : readback);
        source.invalidate();
        if (scanInPlace || whole)
            appendBricks(static_cast<const uint64_t*>(source.mapped()), tile, bricks);
        else
            appendCompacted(static_cast<const uint32_t*>(source.mapped()), found, tile, bricks);
        result.timings.readbackMs += msSince(tRead);
        if (options.progress)
            options.progress(uint32_t(i + 1), result.tilesDrawn);
    }
    const auto tRead = Clock::now();
    result.set.canonicalize();
    result.timings.readbackMs += msSince(tRead);
    result.validationErrors = ctx.validationErrors();
    return result;
}

} // namespace vox::gpu
