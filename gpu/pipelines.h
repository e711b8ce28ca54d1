#pragma once
// The GPU pass's pipelines: the attachment-less rasterizer (vertex pulling, geometry stage choosing each
// triangle's dominant axis, fragment stage writing bits), the small-triangle compute pass and brick
// compaction, with their layouts. Only the pipelines a run uses are built, concurrently, through the
// persistent pipeline cache.
#include "core/settings.h"
#include "gpu/context.h"
#include "shaders/interface.h"

#include <cstdint>
#include <list>
#include <memory>

namespace vox::gpu
{

// Descriptor types of set 0 of the voxelization stages (records of one batch at a dynamic offset, tile
// list, tile bits) and of brick compaction (tile bits, compacted bricks): VOX_BINDING_* order.
inline constexpr VkDescriptorType kTileBindings[3] = {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER_DYNAMIC,
                                                      VK_DESCRIPTOR_TYPE_STORAGE_BUFFER,
                                                      VK_DESCRIPTOR_TYPE_STORAGE_BUFFER};
inline constexpr VkDescriptorType kCompactBindings[2] = {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER,
                                                         VK_DESCRIPTOR_TYPE_STORAGE_BUFFER};
// Set 1 of the attribute variants (shaders/attributes.glsl): VOX_BINDING_ATTR_* order.
inline constexpr VkDescriptorType kAttrBindings[VOX_ATTR_BINDINGS] = {
    VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER,
    VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER,
    VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER,
    VK_DESCRIPTOR_TYPE_STORAGE_BUFFER};
// Stages that see the voxelization stages' push constants (shader::TilePushConstants).
inline constexpr VkShaderStageFlags kTileStages =
    VK_SHADER_STAGE_GEOMETRY_BIT | VK_SHADER_STAGE_FRAGMENT_BIT | VK_SHADER_STAGE_COMPUTE_BIT;

// Values of the VOX_SPEC_MODE specialization constant.
int shaderMode(Mode mode);

// A compute pipeline of its own: set 0 of storage buffers, one push-constant range.
struct ComputeProgram
{
    SetLayout setLayout;
    PipelineLayout layout;
    Pipeline pipeline;
};

// The distance pass's programs, built through the persistent pipeline cache: shaders/distance.comp
// (VOX_SDF_BINDINGS buffers, shader::SdfPushConstants) and shaders/distance_pack.comp (VOX_PACK_BINDINGS buffers,
// shader::SdfPackPushConstants).
ComputeProgram distanceProgram(Context& ctx);
ComputeProgram distancePackProgram(Context& ctx);

struct PipelineSet
{
    bool raster = false;  // tiles with triangles for the rasterizer
    bool small = false;   // tiles with triangles for the compute pass
    bool compact = false; // brick compaction before readback
    bool attributes = false; // the attribute pass (attributes.comp)
};

class Pipelines
{
public:
    // `mode` resolved (not Auto); `viewport` is the square framebuffer's size in pixels (the largest tile side).
    Pipelines(Context& ctx, Mode mode, uint32_t samples, uint32_t viewport, PipelineSet build);

    VkDescriptorSetLayout tileSetLayout() const { return mTileSetLayout.get(); }
    VkPipelineLayout tileLayout() const { return mTileLayout.get(); }
    VkDescriptorSetLayout compactSetLayout() const { return mCompactSetLayout.get(); }
    VkPipelineLayout compactLayout() const { return mCompactLayout.get(); }
    VkRenderPass renderPass() const { return mRenderPass.get(); }
    VkFramebuffer framebuffer() const { return mFramebuffer.get(); }
    VkPipeline raster() const { return mRaster.get(); }
    VkPipeline small() const { return mSmall.get(); }
    VkPipeline compact() const { return mCompact.get(); }
    VkDescriptorSetLayout attrSetLayout() const { return mAttrSetLayout.get(); }
    VkPipelineLayout attrLayout() const { return mAttrLayout.get(); } // sets 0 (tile) and 1 (attributes)
    VkPipeline attributes() const { return mAttributes.get(); }
    VkPipeline attributesFinish() const { return mAttrFinish.get(); } // attributes_finish.comp, same layout
    uint32_t attrGroupSize() const { return mAttrGroupSize; }
    uint32_t viewport() const { return mViewport; }
    double buildMs() const { return mBuildMs; } // pipeline creation alone (from the cache when warm)

private:
    void createLayouts(VkDevice dev);
    // The rasterizer: modules, fixed-function state (conservative overestimation for hw, the MSAA samples).
    void createRaster(VkDevice dev, VkPipelineCache cache, Mode mode, uint32_t samples);

    uint32_t mViewport = 0;
    double mBuildMs = 0;
    SetLayout mTileSetLayout;
    PipelineLayout mTileLayout;
    SetLayout mCompactSetLayout;
    PipelineLayout mCompactLayout;
    SetLayout mAttrSetLayout;
    PipelineLayout mAttrLayout;
    RenderPass mRenderPass;
    Framebuffer mFramebuffer;
    Pipeline mRaster;
    Pipeline mSmall;
    Pipeline mCompact;
    Pipeline mAttributes;
    Pipeline mAttrFinish;
    uint32_t mAttrGroupSize = 64;
};

// Pipelines kept across the voxelizations of a batch (bake/batch.h), on one Context: building them is a pipeline
// JIT in a CPU driver (40-60 ms a set on lavapipe, which has no pipeline cache) and a cache lookup on a GPU, paid
// once per distinct (mode, samples, viewport) instead of once per asset. A set is built with the rasterizer and the
// compute pass both, since which of them an asset needs depends on its triangles. The least recently used set goes
// once `capacity` are held. Not thread-safe: one thread (the batch's GPU worker) uses a pool. Destroy it before
// its Context.
class PipelinePool
{
public:
    explicit PipelinePool(size_t capacity = 8) : mCapacity(capacity) {}

    // The set for (mode, samples, viewport) holding at least the pipelines of `need`.
    const Pipelines& get(Context& ctx, Mode mode, uint32_t samples, uint32_t viewport, PipelineSet need);
    uint64_t builds() const { return mBuilds; } // sets built so far (misses)
    uint64_t hits() const { return mHits; }

private:
    struct Entry
    {
        Mode mode;
        uint32_t samples, viewport;
        PipelineSet built;
        std::unique_ptr<Pipelines> pipelines;
    };
    size_t mCapacity;
    std::list<Entry> mEntries; // most recently used first
    uint64_t mBuilds = 0, mHits = 0;
};

} // namespace vox::gpu
