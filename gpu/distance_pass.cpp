#include "gpu/distance_pass.h"

#include "core/error.h"
#include "gpu/commands.h"
#include "gpu/upload.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstring>

namespace vox::gpu
{

namespace
{
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

constexpr VkDeviceSize kBrickBytes = VkDeviceSize(kBrickVoxels) * sizeof(double);
constexpr VkDeviceSize kPairBytes = 2 * sizeof(uint32_t);
// A window's squared distances at most (the binding limit permitting): a few hundred MB of device memory at most.
constexpr VkDeviceSize kMaxWindowBytes = VkDeviceSize(1) << 30;
constexpr uint32_t kMaxGroupsX = 65535; // maxComputeWorkGroupCount[0] is at least this

VkDeviceSize bindingLimit(const DeviceInfo& info)
{
    return std::min<VkDeviceSize>(info.maxStorageBufferRange, info.maxAllocation ? info.maxAllocation : ~0ull);
}

// The first touched brick of tile g (g = the tile count: all of them).
size_t firstBrick(const BandDeviceInput& in, size_t g)
{
    return g < in.touched.size() ? size_t(in.tiles[g * 4 + 3]) : in.bricks;
}

// Consecutive ranges of tiles whose touched bricks and pairs each fit one window.
std::vector<size_t> windowEnds(const BandDeviceInput& in, VkDeviceSize brickCapacity, VkDeviceSize pairCapacity)
{
    std::vector<size_t> ends;
    const size_t tiles = in.touched.size();
    size_t begin = 0;
    while (begin < tiles)
    {
        size_t end = begin;
        while (end < tiles)
        {
            const size_t next = end + 1;
            const size_t bricks = firstBrick(in, next) - firstBrick(in, begin);
            const size_t pairs = in.tilePairs[next] - in.tilePairs[begin];
            if (end > begin && (bricks > brickCapacity || pairs > pairCapacity))
                break;
            end = next;
        }
        ends.push_back(end);
        begin = end;
    }
    return ends;
}
} // namespace

std::string distancePassObstacle(const DeviceInfo& info, size_t triangles)
{
    if (!info.attributePass)
        return "the device lacks shaderFloat64, shaderInt64 or shaderBufferInt64Atomics";
    const VkDeviceSize bytes = VkDeviceSize(triangles) * kBandTriDoubles * sizeof(double);
    if (bytes > bindingLimit(info))
        return std::to_string(triangles) + " triangles take " + std::to_string(bytes >> 20) +
               " MiB, over one storage binding (" + std::to_string(bindingLimit(info) >> 20) + " MiB)";
    return "";
}

DistancePass::DistancePass(Context& ctx, size_t maxWindowBricks)
    : mCtx(ctx), mMaxWindowBricks(maxWindowBricks), mProgram(distanceProgram(ctx))
{
}

void DistancePass::run(const BandDeviceInput& in, const BandDevice::Done& done)
{
    if (in.touched.empty())
        return;
    const std::string obstacle = distancePassObstacle(mCtx.info(), in.tris.size() / kBandTriDoubles);
    if (!obstacle.empty())
        throw UnsupportedError("--sdf-on gpu: " + obstacle);
    const bool direct = mCtx.info().type == "cpu";
    const VkDeviceSize limit = bindingLimit(mCtx.info());
    VkDeviceSize brickCapacity = std::min(limit, kMaxWindowBytes) / kBrickBytes;
    if (mMaxWindowBricks)
        brickCapacity = std::min<VkDeviceSize>(brickCapacity, mMaxWindowBricks);
    const std::vector<size_t> ends = windowEnds(in, brickCapacity, limit / kPairBytes);
    size_t maxBricks = 0, maxPairs = 0;
    for (size_t w = 0, begin = 0; w < ends.size(); begin = ends[w++])
    {
        maxBricks = std::max(maxBricks, firstBrick(in, ends[w]) - firstBrick(in, begin));
        maxPairs = std::max(maxPairs, in.tilePairs[ends[w]] - in.tilePairs[begin]);
    }

    auto t0 = Clock::now();
    Buffer tris, tiles, touched;
    std::vector<Upload> uploads{copyOf(tris, in.tris.data(), in.tris.size() * sizeof(double)),
                                copyOf(tiles, in.tiles.data(), in.tiles.size() * sizeof(int32_t)),
                                copyOf(touched, in.touched.data(), in.touched.size() * sizeof(uint64_t))};
    uploadAll(mCtx, direct, uploads);
    // The pairs go up a window at a time (they may exceed a binding where the bricks do not).
    const MemoryIntent work = direct ? MemoryIntent::Shared : MemoryIntent::DeviceLocal;
    Buffer pairs(mCtx, std::max<VkDeviceSize>(16, maxPairs * kPairBytes), kStorageUsage, work);
    Buffer pairStaging;
    if (!direct)
        pairStaging = Buffer(mCtx, pairs.size(), VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryIntent::Upload);
    Buffer d2(mCtx, std::max<VkDeviceSize>(16, maxBricks * kBrickBytes), kStorageUsage, work);
    Buffer readback;
    if (!direct)
        readback = Buffer(mCtx, d2.size(), VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryIntent::Readback);
    mTimings.uploadMs += msSince(t0);

    const VkDevice dev = mCtx.device();
    const VkDescriptorPoolSize size{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, VOX_SDF_BINDINGS};
    VkDescriptorPoolCreateInfo dpi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    dpi.maxSets = 1;
    dpi.poolSizeCount = 1;
    dpi.pPoolSizes = &size;
    DescriptorPool pool({dev});
    VOX_VK_CHECK(vkCreateDescriptorPool(dev, &dpi, nullptr, pool.out()));
    VkDescriptorSetAllocateInfo dsa{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
    dsa.descriptorPool = pool.get();
    dsa.descriptorSetCount = 1;
    const VkDescriptorSetLayout layout = mProgram.setLayout.get();
    dsa.pSetLayouts = &layout;
    VkDescriptorSet set = VK_NULL_HANDLE;
    VOX_VK_CHECK(vkAllocateDescriptorSets(dev, &dsa, &set));
    VkDescriptorType types[VOX_SDF_BINDINGS];
    std::fill_n(types, VOX_SDF_BINDINGS, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER);
    const VkDescriptorBufferInfo buffers[VOX_SDF_BINDINGS] = {{tris.handle(), 0, VK_WHOLE_SIZE},
                                                             {pairs.handle(), 0, VK_WHOLE_SIZE},
                                                             {tiles.handle(), 0, VK_WHOLE_SIZE},
                                                             {touched.handle(), 0, VK_WHOLE_SIZE},
                                                             {d2.handle(), 0, VK_WHOLE_SIZE}};
    writeSet(dev, set, types, buffers);

    const double hw2 = in.halfWidth * in.halfWidth;
    uint64_t hw2Bits;
    std::memcpy(&hw2Bits, &hw2, sizeof hw2Bits);
    for (size_t w = 0, begin = 0; w < ends.size(); begin = ends[w++])
    {
        const size_t end = ends[w];
        const size_t first = firstBrick(in, begin), bricks = firstBrick(in, end) - first;
        const size_t pairBegin = in.tilePairs[begin], pairCount = in.tilePairs[end] - pairBegin;
        t0 = Clock::now();
        void* pairTo = direct ? pairs.mapped() : pairStaging.mapped();
        std::memcpy(pairTo, in.pairs.data() + pairBegin * 2, pairCount * kPairBytes);
        (direct ? pairs : pairStaging).flush();
        shader::SdfPushConstants pc{};
        pc.pairBegin = 0; // the window's pairs are uploaded from its first
        pc.pairCount = uint32_t(pairCount);
        pc.brickBase = uint32_t(first);
        pc.groupsX = uint32_t(std::min<size_t>(std::max<size_t>(pairCount, 1), kMaxGroupsX));
        pc.hw2Lo = uint32_t(hw2Bits);
        pc.hw2Hi = uint32_t(hw2Bits >> 32);
        const uint32_t groupsY = uint32_t((pairCount + pc.groupsX - 1) / pc.groupsX);
        const VkDeviceSize bytes = bricks * kBrickBytes;
        mCtx.submit(
            [&](VkCommandBuffer cmd)
            {
                if (!direct)
                {
                    const VkBufferCopy copy{0, 0, pairCount * kPairBytes};
                    vkCmdCopyBuffer(cmd, pairStaging.handle(), pairs.handle(), 1, &copy);
                }
                vkCmdFillBuffer(cmd, d2.handle(), 0, bytes, 0xffffffffu); // NaN bits: above every squared distance
                memoryBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT,
                              VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                              VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT);
                vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, mProgram.pipeline.get());
                vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, mProgram.layout.get(), 0, 1, &set, 0,
                                        nullptr);
                vkCmdPushConstants(cmd, mProgram.layout.get(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof pc, &pc);
                if (pairCount > 0)
                    vkCmdDispatch(cmd, pc.groupsX, groupsY, 1);
                if (direct)
                    memoryBarrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                                  VK_PIPELINE_STAGE_HOST_BIT, VK_ACCESS_HOST_READ_BIT);
                else
                {
                    memoryBarrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                                  VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_READ_BIT);
                    copyToHost(cmd, d2.handle(), readback.handle(), {0, 0, bytes});
                }
            });
        const Buffer& out = direct ? d2 : readback;
        out.invalidate();
        mTimings.deviceMs += msSince(t0);
        t0 = Clock::now();
        done(begin, end, static_cast<const double*>(out.mapped()));
        mTimings.hostMs += msSince(t0);
        ++mTimings.windows;
    }
    spdlog::debug("distance pass: {} window(s), {} touched bricks, {} pairs; upload {:.1f} ms, device {:.1f} ms, "
                  "bricks {:.1f} ms",
                  mTimings.windows, in.bricks, in.tilePairs.back(), mTimings.uploadMs, mTimings.deviceMs,
                  mTimings.hostMs);
}

} // namespace vox::gpu
