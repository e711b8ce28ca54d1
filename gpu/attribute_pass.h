#pragma once
// The GPU attribute pass (--attributes). Once a tile's occupancy is read back, the host numbers the tile's occupied
// voxels (a slot per voxel, in the set's canonical order within the tile), and a compute pass (attributes.comp) runs
// over every (tile, triangle) entry of the tile's draws, whichever path drew it, in pieces of its pixel box
// (attributeGroups): the same exact per-pixel work as the voxelization visits exactly the (triangle, voxel) pairs
// that made the voxels, and adds each triangle's part to its voxel's fixed-point sums with 64-bit integer atomics. A second compute pass (attributes_finish.comp) turns the sums into values by the
// CPU reference's own expressions (core/attributes.h), so both give the same attributes, and only those values come
// back to the host (32 bytes a voxel instead of the 128 of its sums); voxels the GPU flags (only touched, more
// materials than a voxel's sums hold) are recomputed by the CPU rule.
#include "core/attributes.h"
#include "core/draw_plan.h"
#include "core/mesh.h"
#include "core/tiling.h"
#include "gpu/context.h"
#include "gpu/pipelines.h"
#include "gpu/tile_buffers.h"
#include "gpu/voxelizer.h"

#include <functional>
#include <string>
#include <vector>

namespace vox::gpu
{

// Bytes of one voxel's sums on the device, and of its finished values.
inline constexpr uint64_t kAttrAccumBytes = sizeof(shader::AttrAccum);
inline constexpr uint64_t kAttrFinishedBytes = sizeof(shader::AttrFinished);

// Why the attribute pass cannot run for `input` on `info` ("" when it can): a missing device feature,
// or data over one storage binding.
std::string attributePassObstacle(const DeviceInfo& info, const AttributeInput& input,
                                  size_t records);

// The attribute pass's workgroups over one tile's entries (attributes.comp): each a piece of at most `pixels` pixels
// of an entry's pixel box within the tile (clippedArea), as (tile list index, first pixel), run by run in the order the
// pass dispatches them (the compute pass's runs, then the rasterizer's); run r's workgroups begin at runStart[r],
// runStart.back() is their number.
struct AttrGroups
{
    std::vector<uint32_t> words; // 2 a workgroup
    std::vector<uint32_t> runStart;
};
AttrGroups attributeGroups(const TilePlan& plan, const std::vector<uint32_t>& list, const std::vector<TriSetup>& tris,
                           uint32_t pixels);

class AttributePass
{
public:
    // Uploads the per-record and per-material data. `windowSlots`: voxels one pass accumulates at most (a tile with
    // more runs its draws once per window).
    AttributePass(Context& ctx, const Pipelines& pipelines, const PassConfig& config, const AttributeInput& input,
                  const std::vector<TriSetup>& tris, uint64_t windowSlots);

    // Draws of one tile through the attribute variants, with these push constants after TilePushConstants.
    using RecordDraws = std::function<void(VkCommandBuffer, const shader::AttrPushConstants&, VkDescriptorSet)>;
    // The tile's bricks are [first, last) of the occupancy pass's output (sorted here by coordinate); the tile's bits
    // are still in the occupancy buffer the draws read; `groups` the tile's workgroups the draws dispatch.
    void runTile(Context& ctx, const Tile& tile, std::vector<Brick>::iterator first, std::vector<Brick>::iterator last,
                 const AttrGroups& groups, const RecordDraws& draw);

    // The attributes of `set` (every tile run), in its canonical order; flagged voxels recomputed on the CPU.
    VoxelAttributes finish(const VoxelSet& set, const std::vector<TriSetup>& tris, const GridSpec& grid);
    uint64_t recomputed() const { return mRecompute.size(); }
    uint64_t windows() const { return mWindows; }

private:
    void finishWindow(const shader::AttrFinished* done, uint64_t slotBegin, uint64_t count);
    VkBufferCopy finishedChunk(uint64_t at, uint64_t count) const;
    void readFinished(Context& ctx, uint64_t begin, uint64_t count);
    void recordFinish(VkCommandBuffer cmd, const shader::AttrPushConstants& apc) const;
    const Buffer& accumFor(Context& ctx, uint64_t slots);
    bool growGroups(Context& ctx, VkDeviceSize bytes);
    void uploadGroups(Context& ctx, const AttrGroups& groups);
    void writeDescriptors(VkDevice dev);
    std::vector<uint64_t> reorder(VoxelAttributes& out) const;
    void recordsNear(const VoxelSet& set, const std::vector<TriSetup>& tris, std::vector<TriSetup>& near,
                     std::vector<uint32_t>& nearSource) const;

    struct BrickEntry
    {
        Vec3i coord;
        uint64_t offset; // first voxel in the flat arrays
        uint32_t count;
    };
    PassConfig mConfig;
    AttributeInput mInput;
    uint64_t mWindowSlots = 0;
    uint64_t mWindows = 0;
    Buffer mTris, mMaterials, mLut, mTexels, mUv, mColors;
    Buffer mSlots, mSlotStaging;
    Buffer mGroups, mGroupStaging; // the tile's AttrGroups words (staged on a GPU)
    Buffer mAccum, mFinished, mFinishedReadback;
    DescriptorPool mPool;
    VkDescriptorSet mSet = VK_NULL_HANDLE; // freed with the pool
    VkDescriptorSetLayout mSetLayout = VK_NULL_HANDLE;
    VkPipeline mFinishPipeline = VK_NULL_HANDLE;
    VkPipelineLayout mLayout = VK_NULL_HANDLE;
    // Finished voxels in tile order; the current tile's bricks with their running slot numbers.
    std::vector<BrickEntry> mEntries;
    std::vector<BrickEntry> mTileBricks;
    VoxelAttributes mFlat;
    std::vector<std::pair<Vec3i, uint64_t>> mRecompute; // voxel, index in the flat arrays
};

} // namespace vox::gpu
