#pragma once
// The GPU pass's memory: triangle records and tile lists (uploaded once), one tile's occupancy bits, the
// compacted bricks and the host-visible readback, with the descriptor sets that point at them. Sized from a
// PassConfig, so a tile of any grid reuses the same buffers.
#include "core/draw_plan.h"
#include "gpu/context.h"
#include "gpu/pipelines.h"

#include <cstdint>
#include <vector>

namespace vox::gpu
{

// Sizes and strategies of one run's GPU pass, derived from the device and the grid (voxelizer.cpp).
struct PassConfig
{
    Vec3i tileDims{0, 0, 0};
    VkDeviceSize tileBytes = 0;         // one tile's bits
    uint64_t batchTris = 1;             // records one binding holds (storage range)
    VkDeviceSize recordBytes = 0;       // the records themselves
    VkDeviceSize recordBufferBytes = 0; // whole batches: the last batch's bound range lies inside too
    VkDeviceSize batchBytes = 0;        // the bound range
    bool cpuDevice = false;             // device memory is host memory (lavapipe)
    bool compacting = false;            // bricks listed on the device before readback (compact.comp)
    bool scanInPlace = false;           // the host reads the bits where the device wrote them
    uint64_t compactCapacity = 0;       // bricks compact.comp may list; a fuller tile comes back whole
    uint64_t initialReadbackBricks = 1; // compacted bricks the host readback holds at first
    bool attrStaged = false;            // the attribute pass stages its uploads and reads back in chunks (GPUs)
    uint64_t attrReadbackBytes = 0;     // bytes of the attribute pass's finished values read back at once
};

class TileBuffers
{
public:
    // Allocates everything and uploads the records and the plan's lists (on a CPU device straight into the
    // memory the driver reads; on a GPU through a staging buffer).
    TileBuffers(Context& ctx, const Pipelines& pipelines, const PassConfig& config, const std::vector<TriSetup>& tris,
                const std::vector<uint32_t>& list);

    const Buffer& bits() const { return mBits; }
    const Buffer& compact() const { return mCompact; }
    VkDescriptorSet tileSet() const { return mTileSet; }
    VkDescriptorSet compactSet() const { return mCompactSet; }

    // Host-visible buffer for `found` compacted bricks (grown when they do not fit), or for a whole tile's bits.
    const Buffer& compactReadback(Context& ctx, uint64_t found);
    const Buffer& wholeReadback(Context& ctx);
    // Where the host reads a tile's bits without compaction: the bits themselves on a CPU device, else the
    // whole-tile readback.
    const Buffer& uncompactedReadback(Context& ctx) { return mConfig.scanInPlace ? mBits : wholeReadback(ctx); }

private:
    void upload(Context& ctx, const std::vector<TriSetup>& tris, const std::vector<uint32_t>& list);
    void createSets(VkDevice dev, const Pipelines& pipelines);

    PassConfig mConfig;
    Buffer mRecords;
    Buffer mLists;
    Buffer mBits;
    Buffer mCompact;       // a counter, then VOX_COMPACT_SLOT_WORDS words a brick
    Buffer mReadback;      // compacted bricks, grown on demand
    Buffer mWholeReadback; // a whole tile, made when first needed (at 2048^3 a tile is 512 MiB most runs never use)
    DescriptorPool mPool;
    VkDescriptorSet mTileSet = VK_NULL_HANDLE;    // freed with the pool
    VkDescriptorSet mCompactSet = VK_NULL_HANDLE; // freed with the pool
};

} // namespace vox::gpu
