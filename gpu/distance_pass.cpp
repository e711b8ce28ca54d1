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
// A window's squared distances at most (the binding limit permitting); the packing's buffer is as large, and the
// packed band's host copy at most so.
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

DistancePass::DistancePass(Context& ctx, size_t maxWindowBricks, bool staged)
    : mCtx(ctx), mMaxWindowBricks(maxWindowBricks), mStaged(staged), mProgram(distanceProgram(ctx)),
      mPack(distancePackProgram(ctx))
{
}

namespace
{
// One descriptor set of `program`'s layout over `buffers`, from its own pool.
template <size_t N>
VkDescriptorSet bindBuffers(VkDevice dev, const ComputeProgram& program, const Buffer* const (&buffers)[N],
                            DescriptorPool& pool)
{
    const VkDescriptorSet set = allocateSet(dev, program.setLayout.get(), uint32_t(N), pool);
    VkDescriptorType types[N];
    VkDescriptorBufferInfo infos[N];
    for (size_t i = 0; i < N; ++i)
    {
        types[i] = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
        infos[i] = {buffers[i]->handle(), 0, VK_WHOLE_SIZE};
    }
    writeSet(dev, set, types, infos);
    return set;
}

// Workgroups along x of a 2-D dispatch of `count` (within maxComputeWorkGroupCount), and the dispatch.
uint32_t groupsAlongX(size_t count)
{
    return uint32_t(std::min<size_t>(std::max<size_t>(count, 1), kMaxGroupsX));
}
// `program` over `set` with push constants `push` (their groupsX for `count` workgroups), dispatched.
template <typename Push>
void dispatchGroups(VkCommandBuffer cmd, const ComputeProgram& program, VkDescriptorSet set, const Push& push,
                    size_t count)
{
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, program.pipeline.get());
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, program.layout.get(), 0, 1, &set, 0, nullptr);
    vkCmdPushConstants(cmd, program.layout.get(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof push, &push);
    if (count > 0)
        vkCmdDispatch(cmd, push.groupsX, uint32_t((count + push.groupsX - 1) / push.groupsX), 1);
}

void computeToCompute(VkCommandBuffer cmd)
{
    memoryBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                  VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                  VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT);
}
} // namespace

// The window's buffers: its pairs, the squared distances of its touched bricks, and the packed band (masks, offsets,
// values, their count); host-visible copies of what comes back unless the device's memory is the host's.
struct DistancePass::Buffers
{
    Buffer tris, tiles, touched, pairs, pairStaging, d2, masks, offsets, packed, count;
    Buffer masksBack, offsetsBack, countBack, packedBack;
};

void DistancePass::run(const BandDeviceInput& in, const BandDevice::Done& done)
{
    if (in.touched.empty())
        return;
    const std::string obstacle = distancePassObstacle(mCtx.info(), in.tris.size() / kBandTriDoubles);
    if (!obstacle.empty())
        throw UnsupportedError("--sdf-on gpu: '" + mCtx.info().name + "': " + obstacle);
    const bool direct = mCtx.info().type == "cpu" && !mStaged;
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
    Buffers b;
    std::vector<Upload> uploads{copyOf(b.tris, in.tris.data(), in.tris.size() * sizeof(double)),
                                copyOf(b.tiles, in.tiles.data(), in.tiles.size() * sizeof(int32_t)),
                                copyOf(b.touched, in.touched.data(), in.touched.size() * sizeof(uint64_t))};
    uploadAll(mCtx, direct, uploads);
    // The pairs go up a window at a time (they may exceed a binding where the bricks do not).
    const MemoryIntent work = direct ? MemoryIntent::Shared : MemoryIntent::DeviceLocal;
    // A working buffer, and its host-visible copy (`back`) where the device's memory is not the host's.
    const auto buffer = [&](Buffer& to, VkDeviceSize bytes, Buffer* back)
    {
        to = Buffer(mCtx, std::max<VkDeviceSize>(16, bytes), kStorageUsage, work);
        if (back && !direct)
            *back = Buffer(mCtx, to.size(), VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryIntent::Readback);
    };
    buffer(b.pairs, maxPairs * kPairBytes, nullptr);
    if (!direct)
        b.pairStaging = Buffer(mCtx, b.pairs.size(), VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryIntent::Upload);
    buffer(b.d2, maxBricks * kBrickBytes, nullptr);
    buffer(b.masks, maxBricks * 64, &b.masksBack);
    buffer(b.offsets, maxBricks * 4, &b.offsetsBack);
    buffer(b.packed, maxBricks * kBrickBytes, nullptr);
    buffer(b.count, 16, &b.countBack);
    const VkDevice dev = mCtx.device();
    DescriptorPool distancePool, packPool;
    const Buffer* distanceBuffers[VOX_SDF_BINDINGS] = {&b.tris, &b.pairs, &b.tiles, &b.touched, &b.d2};
    const Buffer* packBuffers[VOX_PACK_BINDINGS] = {&b.d2, &b.masks, &b.offsets, &b.packed, &b.count};
    const VkDescriptorSet distanceSet = bindBuffers(dev, mProgram, distanceBuffers, distancePool);
    const VkDescriptorSet packSet = bindBuffers(dev, mPack, packBuffers, packPool);
    mTimings.uploadMs += msSince(t0);

    for (size_t w = 0, begin = 0; w < ends.size(); begin = ends[w++])
    {
        t0 = Clock::now();
        const uint32_t count = runWindow(in, begin, ends[w], direct, b, distanceSet, packSet);
        const auto read = [&](const Buffer& device, const Buffer& back) -> const void*
        { return direct ? device.mapped() : back.mapped(); };
        mTimings.deviceMs += msSince(t0);
        t0 = Clock::now();
        done({begin, ends[w], static_cast<const uint32_t*>(read(b.masks, b.masksBack)),
              static_cast<const uint32_t*>(read(b.offsets, b.offsetsBack)),
              static_cast<const double*>(read(b.packed, b.packedBack))});
        mTimings.hostMs += msSince(t0);
        mTimings.values += count;
        ++mTimings.windows;
    }
    spdlog::debug("distance pass: {} window(s), {} touched bricks, {} pairs, {} band values; set-up {:.1f} ms, device "
                  "{:.1f} ms, bricks {:.1f} ms",
                  mTimings.windows, in.bricks, in.tilePairs.back(), mTimings.values, mTimings.uploadMs,
                  mTimings.deviceMs, mTimings.hostMs);
}

// One window: its pairs up, the distances and the packing in one submit with the masks, offsets and count back,
// then (on a GPU) the packed values back in a second, only as many as there are. Returns their count.
uint32_t DistancePass::runWindow(const BandDeviceInput& in, size_t begin, size_t end, bool direct, Buffers& b,
                                 VkDescriptorSet distanceSet, VkDescriptorSet packSet)
{
    const size_t first = firstBrick(in, begin), bricks = firstBrick(in, end) - first;
    const size_t pairBegin = in.tilePairs[begin], pairCount = in.tilePairs[end] - pairBegin;
    std::memcpy(direct ? b.pairs.mapped() : b.pairStaging.mapped(), in.pairs.data() + pairBegin * 2,
                pairCount * kPairBytes);
    (direct ? b.pairs : b.pairStaging).flush();
    const double hw = in.halfWidth, hw2 = hw * hw;
    uint64_t hwBits, hw2Bits;
    std::memcpy(&hwBits, &hw, sizeof hwBits);
    std::memcpy(&hw2Bits, &hw2, sizeof hw2Bits);
    shader::SdfPushConstants pc{};
    pc.pairCount = uint32_t(pairCount);
    pc.brickBase = uint32_t(first);
    pc.hwLo = uint32_t(hwBits);
    pc.hwHi = uint32_t(hwBits >> 32);
    shader::SdfPackPushConstants pk{};
    pk.brickCount = uint32_t(bricks);
    pk.hw2Lo = uint32_t(hw2Bits);
    pk.hw2Hi = uint32_t(hw2Bits >> 32);
    pc.groupsX = groupsAlongX(pairCount);
    pk.groupsX = groupsAlongX(bricks);
    mCtx.submit(
        [&](VkCommandBuffer cmd)
        {
            if (!direct)
            {
                const VkBufferCopy copy{0, 0, std::max<VkDeviceSize>(16, pairCount * kPairBytes)};
                vkCmdCopyBuffer(cmd, b.pairStaging.handle(), b.pairs.handle(), 1, &copy);
            }
            vkCmdFillBuffer(cmd, b.d2.handle(), 0, bricks * kBrickBytes, 0xffffffffu); // NaN: not in the band
            vkCmdFillBuffer(cmd, b.count.handle(), 0, 16, 0);
            computeToCompute(cmd);
            dispatchGroups(cmd, mProgram, distanceSet, pc, pairCount);
            computeToCompute(cmd);
            dispatchGroups(cmd, mPack, packSet, pk, bricks);
            if (direct)
            {
                memoryBarrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                              VK_PIPELINE_STAGE_HOST_BIT, VK_ACCESS_HOST_READ_BIT);
                return;
            }
            memoryBarrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                          VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_READ_BIT);
            const VkBufferCopy masks{0, 0, bricks * 64}, offsets{0, 0, bricks * 4};
            vkCmdCopyBuffer(cmd, b.masks.handle(), b.masksBack.handle(), 1, &masks);
            vkCmdCopyBuffer(cmd, b.offsets.handle(), b.offsetsBack.handle(), 1, &offsets);
            copyToHost(cmd, b.count.handle(), b.countBack.handle(), {0, 0, 16});
        });
    const Buffer& countAt = direct ? b.count : b.countBack;
    countAt.invalidate();
    const uint32_t count = *static_cast<const uint32_t*>(countAt.mapped());
    if (direct)
    {
        b.masks.invalidate();
        b.offsets.invalidate();
        b.packed.invalidate();
        return count;
    }
    b.masksBack.invalidate();
    b.offsetsBack.invalidate();
    const VkDeviceSize bytes = std::max<VkDeviceSize>(16, VkDeviceSize(count) * sizeof(double));
    if (b.packedBack.size() < bytes)
        b.packedBack = Buffer(mCtx, bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryIntent::Readback);
    mCtx.submit([&](VkCommandBuffer cmd)
                { copyToHost(cmd, b.packed.handle(), b.packedBack.handle(), {0, 0, bytes}); });
    b.packedBack.invalidate();
    return count;
}

} // namespace vox::gpu
