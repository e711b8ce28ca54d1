#include "gpu/tile_buffers.h"

#include "gpu/commands.h"

#include <algorithm>
#include <cstring>

namespace vox::gpu
{

namespace
{
constexpr VkDeviceSize kSlotBytes = VOX_COMPACT_SLOT_WORDS * 4;
constexpr VkBufferUsageFlags kStorageRW =
    VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT;

} // namespace

TileBuffers::TileBuffers(Context& ctx, const Pipelines& pipelines, const PassConfig& config,
                         const std::vector<TriSetup>& tris, const std::vector<uint32_t>& list)
    : mConfig(config)
{
    upload(ctx, tris, list);
    mBits = Buffer(ctx, config.tileBytes, kStorageRW,
                   config.scanInPlace ? MemoryIntent::Shared : MemoryIntent::DeviceLocal);
    mCompact = Buffer(ctx, 4 + config.compactCapacity * kSlotBytes, kStorageRW, MemoryIntent::DeviceLocal);
    // Host-visible memory is slow to allocate on a real GPU (it is pinned), so the compacted readback starts
    // small and grows to what a tile needs.
    if (config.compacting)
        compactReadback(ctx, std::max<uint64_t>(1, config.initialReadbackBricks));
    createSets(ctx.device(), pipelines);
}

void TileBuffers::upload(Context& ctx, const std::vector<TriSetup>& tris, const std::vector<uint32_t>& list)
{
    const VkBufferUsageFlags usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
    // On a CPU device every allocation is host memory: the records and lists are written where the driver reads
    // them (one copy, not two through a staging buffer).
    const bool direct = mConfig.cpuDevice;
    const MemoryIntent intent = direct ? MemoryIntent::Shared : MemoryIntent::DeviceLocal;
    mRecords = Buffer(ctx, mConfig.recordBufferBytes, usage, intent);
    mLists = Buffer(ctx, std::max<VkDeviceSize>(list.size(), 1) * 4, usage, intent);
    const VkDeviceSize recordBytes = mConfig.recordBytes;
    Buffer staging;
    if (!direct)
        staging = Buffer(ctx, recordBytes + mLists.size(), VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryIntent::Upload);
    char* recordDst = static_cast<char*>(direct ? mRecords.mapped() : staging.mapped());
    char* listDst = direct ? static_cast<char*>(mLists.mapped()) : recordDst + recordBytes;
    if (!tris.empty())
        std::memcpy(recordDst, tris.data(), tris.size() * sizeof(TriSetup));
    if (!list.empty())
        std::memcpy(listDst, list.data(), list.size() * 4);
    if (direct)
    {
        mRecords.flush();
        mLists.flush();
        return;
    }
    staging.flush();
    ctx.submit([&](VkCommandBuffer cmd) {
        const VkBufferCopy records{0, 0, recordBytes};
        vkCmdCopyBuffer(cmd, staging.handle(), mRecords.handle(), 1, &records);
        const VkBufferCopy lists{recordBytes, 0, mLists.size()};
        vkCmdCopyBuffer(cmd, staging.handle(), mLists.handle(), 1, &lists);
    });
}

void TileBuffers::createSets(VkDevice dev, const Pipelines& pipelines)
{
    const VkDescriptorPoolSize sizes[2] = {{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER_DYNAMIC, 1},
                                           {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 4}};
    VkDescriptorPoolCreateInfo dpi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    dpi.maxSets = 2;
    dpi.poolSizeCount = 2;
    dpi.pPoolSizes = sizes;
    mPool = DescriptorPool({dev});
    VOX_VK_CHECK(vkCreateDescriptorPool(dev, &dpi, nullptr, mPool.out()));
    const VkDescriptorSetLayout layouts[2] = {pipelines.tileSetLayout(), pipelines.compactSetLayout()};
    VkDescriptorSetAllocateInfo dsa{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
    dsa.descriptorPool = mPool.get();
    dsa.descriptorSetCount = 2;
    dsa.pSetLayouts = layouts;
    VkDescriptorSet sets[2];
    VOX_VK_CHECK(vkAllocateDescriptorSets(dev, &dsa, sets));
    mTileSet = sets[0];
    mCompactSet = sets[1];
    writeSet(dev, mTileSet, kTileBindings,
             {{mRecords.handle(), 0, mConfig.batchBytes},
              {mLists.handle(), 0, VK_WHOLE_SIZE},
              {mBits.handle(), 0, VK_WHOLE_SIZE}});
    writeSet(dev, mCompactSet, kCompactBindings,
             {{mBits.handle(), 0, VK_WHOLE_SIZE}, {mCompact.handle(), 0, VK_WHOLE_SIZE}});
}

const Buffer& TileBuffers::compactReadback(Context& ctx, uint64_t found)
{
    const auto bytes = [&](uint64_t bricks) { return 4 + std::min(mConfig.compactCapacity, bricks) * kSlotBytes; };
    if (!mReadback.handle() || bytes(found) > mReadback.size())
        mReadback = Buffer(ctx, bytes(std::max(found, 2 * (mReadback.size() / kSlotBytes))),
                           VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryIntent::Readback);
    return mReadback;
}

const Buffer& TileBuffers::wholeReadback(Context& ctx)
{
    if (!mWholeReadback.handle())
        mWholeReadback = Buffer(ctx, mConfig.tileBytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryIntent::Readback);
    return mWholeReadback;
}

} // namespace vox::gpu
