#include "gpu/attribute_pass.h"

#include "core/error.h"
#include "gpu/commands.h"
#include "gpu/upload.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <functional>
#include <future>

namespace vox::gpu
{

namespace
{

// The arrays of a's attributes (its mask) to n voxels each.
void resizeArrays(VoxelAttributes& a, uint64_t n)
{
    if (a.mask & kAttrColor)
        a.color.resize(n);
    if (a.mask & kAttrNormal)
        a.normal.resize(n);
    if (a.mask & kAttrMaterial)
        a.material.resize(n);
}

uint64_t texelCount(const Mesh& mesh)
{
    uint64_t n = 0;
    for (const Texture& t : mesh.textures)
        n += uint64_t(t.width) * t.height;
    return n;
}

// The mesh triangle of record r: source[r], or r itself where there is no map (null or empty).
size_t meshTriangle(const std::vector<uint32_t>* source, size_t r)
{
    return source && !source->empty() ? (*source)[r] : r;
}

// The per-record data into `out` (one AttrTri a record), in parallel.
void attrTris(const Mesh& mesh, const std::vector<TriSetup>& tris, const std::vector<uint32_t>* source,
              shader::AttrTri* out)
{
    tbb::parallel_for(size_t(0), tris.size(), [&](size_t r) {
        const TriangleNormal n = triangleNormal(tris[r]);
        const size_t tri = meshTriangle(source, r);
        shader::AttrTri& a = out[r];
        for (int k = 0; k < 3; ++k)
            a.normalQ[k] = int32_t(n.fixed[k]);
        a.normalQ[3] = mesh.triangleMaterial.empty() ? -1 : mesh.triangleMaterial[tri];
        uint32_t words[6];
        std::memcpy(words, n.unit.data(), sizeof words);
        for (int k = 0; k < 4; ++k)
            a.normalBits[k] = int32_t(words[k]);
        a.extra[0] = int32_t(words[4]);
        a.extra[1] = int32_t(words[5]);
        a.extra[2] = int32_t(tri);
        a.extra[3] = 0;
    });
}

std::vector<shader::AttrMaterial> attrMaterials(const Mesh& mesh)
{
    std::vector<uint64_t> firstTexel(mesh.textures.size());
    uint64_t texels = 0;
    for (size_t i = 0; i < mesh.textures.size(); ++i)
    {
        firstTexel[i] = texels;
        texels += uint64_t(mesh.textures[i].width) * mesh.textures[i].height;
    }
    std::vector<shader::AttrMaterial> out(mesh.materials.size());
    for (size_t i = 0; i < out.size(); ++i)
    {
        const Material& m = mesh.materials[i];
        shader::AttrMaterial& a = out[i];
        for (int c = 0; c < 4; ++c)
            a.baseColor[c] = m.baseColor[c];
        const TextureRef& ref = m.baseColorTexture;
        // sampleTexture reads an empty or short texture as white: so does an untextured material.
        const Texture* t =
            ref.texture >= 0 && size_t(ref.texture) < mesh.textures.size() ? &mesh.textures[size_t(ref.texture)] : nullptr;
        const bool textured = t && t->width > 0 && t->height > 0 && t->rgba.size() >= size_t(t->width) * t->height * 4;
        a.texture[0] = textured ? int32_t(firstTexel[size_t(ref.texture)]) : -1;
        a.texture[1] = textured ? int32_t(t->width) : 0;
        a.texture[2] = textured ? int32_t(t->height) : 0;
        a.texture[3] = int32_t(ref.wrapS) | int32_t(ref.wrapT) << 8;
        for (int k = 0; k < 3; ++k)
        {
            a.transform0[k] = ref.transform[size_t(k)];
            a.transform1[k] = ref.transform[size_t(3 + k)];
        }
        a.transform0[3] = a.transform1[3] = 0;
    }
    return out;
}

// Every texture's RGBA bytes one after another (R in the low byte of a texel's word), into `out`.
void packTexels(const Mesh& mesh, void* out)
{
    size_t at = 0;
    for (const Texture& t : mesh.textures)
    {
        const size_t n = size_t(t.width) * t.height * 4;
        if (t.rgba.size() >= n)
            std::memcpy(static_cast<char*>(out) + at, t.rgba.data(), n);
        else
            std::memset(static_cast<char*>(out) + at, 0, n);
        at += n;
    }
}

} // namespace

AttrGroups attributeGroups(const TilePlan& plan, const std::vector<uint32_t>& list, const std::vector<TriSetup>& tris,
                           uint32_t pixels)
{
    AttrGroups g;
    pixels = std::max(pixels, 1u);
    g.runStart.push_back(0);
    for (const auto* runs : {&plan.dispatches, &plan.draws})
        for (const DrawRun& d : *runs)
        {
            for (uint32_t e = d.listBase; e < d.listBase + d.count; ++e)
            {
                const uint64_t area = clippedArea(tris[list[e]], plan.tile);
                for (uint64_t first = 0; first < area; first += pixels)
                {
                    g.words.push_back(e);
                    g.words.push_back(uint32_t(first));
                }
            }
            g.runStart.push_back(uint32_t(g.words.size() / 2));
        }
    return g;
}

std::string attributePassObstacle(const DeviceInfo& info, const AttributeInput& input,
                                  size_t records)
{
    if (!info.attributePass)
        return "device '" + info.name + "' lacks shaderFloat64, shaderInt64 or shaderBufferInt64Atomics";
    const uint64_t range = info.maxStorageBufferRange;
    const Mesh& mesh = *input.mesh;
    const auto over = [&](uint64_t bytes) { return bytes > range; };
    if (over(records * sizeof(shader::AttrTri)))
        return std::to_string(records) + " triangles' attribute records exceed one storage binding";
    if (over(texelCount(mesh) * 4))
        return "the textures (" + std::to_string(texelCount(mesh) * 4 >> 20) + " MiB) exceed one storage binding (" +
               std::to_string(range >> 20) + " MiB)";
    if (texelCount(mesh) > UINT32_MAX)
        return "the textures hold more than 2^32 texels";
    if (over(mesh.cornerColor.size() * 16) || over(mesh.cornerUv.size() * 8))
        return "the per-corner colours or texture coordinates exceed one storage binding";
    return "";
}

AttributePass::AttributePass(Context& ctx, const Pipelines& pipelines, const PassConfig& config,
                             const AttributeInput& input, const std::vector<TriSetup>& tris, uint64_t windowSlots)
    : mConfig(config), mInput(input), mWindowSlots(std::max<uint64_t>(windowSlots, 1)),
      mSetLayout(pipelines.attrSetLayout()), mFinishPipeline(pipelines.attributesFinish()),
      mLayout(pipelines.attrLayout())
{
    const Mesh& mesh = *input.mesh;
    const bool direct = !config.attrStaged;
    const std::vector<shader::AttrMaterial> materials = attrMaterials(mesh);
    std::vector<float> lut(256);
    for (int i = 0; i < 256; ++i)
        lut[size_t(i)] = srgbToLinear(float(i) / 255.0f);
    const bool color = input.mask & kAttrColor;
    std::vector<Upload> uploads{
        {&mTris, tris.size() * sizeof(shader::AttrTri),
         [&](void* to) { attrTris(mesh, tris, input.source, static_cast<shader::AttrTri*>(to)); }},
        copyOf(mMaterials, materials.data(), materials.size() * sizeof(shader::AttrMaterial)),
        copyOf(mLut, lut.data(), lut.size() * sizeof(float)),
        {&mTexels, color ? size_t(texelCount(mesh)) * 4 : 0, [&](void* to) { packTexels(mesh, to); }},
        copyOf(mUv, mesh.cornerUv.data(), color ? mesh.cornerUv.size() * 8 : 0),
        copyOf(mColors, mesh.cornerColor.data(), color ? mesh.cornerColor.size() * 16 : 0)};
    uploadAll(ctx, direct, uploads);
    const VkDeviceSize slotBytes = std::max<VkDeviceSize>(16, config.tileBytes / 64 * 4); // a word per brick
    mSlots = Buffer(ctx, slotBytes, kStorageUsage, direct ? MemoryIntent::Shared : MemoryIntent::DeviceLocal);
    if (!direct)
        mSlotStaging = Buffer(ctx, slotBytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryIntent::Upload);

    mSet = allocateSet(ctx.device(), mSetLayout, VOX_ATTR_BINDINGS, mPool);
    growGroups(ctx, 8);
    accumFor(ctx, std::min<uint64_t>(mWindowSlots, 1 << 16));
    mFlat.mask = input.mask;
}

// The device sums and finished values for `slots` voxels (grown on demand; the descriptor set follows). Only the
// finished values have a host-visible copy: the sums never leave the device.
const Buffer& AttributePass::accumFor(Context& ctx, uint64_t slots)
{
    const VkDeviceSize bytes = slots * kAttrAccumBytes;
    if (mAccum.handle() && mAccum.size() >= bytes)
        return mAccum;
    const VkDeviceSize size = std::max<VkDeviceSize>(bytes, mAccum.size() * 2);
    const VkDeviceSize capped = std::min<VkDeviceSize>(size, mWindowSlots * kAttrAccumBytes);
    const VkDeviceSize accumBytes = std::max(capped, bytes);
    const VkDeviceSize finishedBytes = accumBytes / kAttrAccumBytes * kAttrFinishedBytes;
    mAccum = Buffer(ctx, accumBytes, kStorageUsage, MemoryIntent::DeviceLocal);
    mFinished = Buffer(ctx, finishedBytes, kStorageUsage,
                       mConfig.attrStaged ? MemoryIntent::DeviceLocal : MemoryIntent::Shared);
    // Staged, the finished values come back through a readback buffer of at most attrReadbackBytes, a chunk at a
    // time (readFinished).
    const VkDeviceSize chunk = std::min<VkDeviceSize>(
        finishedBytes, std::max<VkDeviceSize>(mConfig.attrReadbackBytes / kAttrFinishedBytes, 1) * kAttrFinishedBytes);
    if (mConfig.attrStaged && mFinishedReadback.size() < chunk)
        mFinishedReadback = Buffer(ctx, chunk, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryIntent::Readback);
    writeDescriptors(ctx.device());
    return mAccum;
}

void AttributePass::writeDescriptors(VkDevice dev)
{
    const auto info = [](const Buffer& b) { return VkDescriptorBufferInfo{b.handle(), 0, VK_WHOLE_SIZE}; };
    writeSet(dev, mSet, kAttrBindings,
             {info(mSlots), info(mTris), info(mMaterials), info(mLut), info(mTexels), info(mUv), info(mColors),
              info(mAccum), info(mFinished), info(mGroups)});
}

// Room for `bytes` of workgroup table; whether the buffers were replaced (the descriptor set must then follow).
bool AttributePass::growGroups(Context& ctx, VkDeviceSize bytes)
{
    if (mGroups.handle() && mGroups.size() >= bytes)
        return false;
    const VkDeviceSize size = std::max(bytes, mGroups.size() * 2);
    mGroups = Buffer(ctx, size, kStorageUsage, mConfig.attrStaged ? MemoryIntent::DeviceLocal : MemoryIntent::Shared);
    if (mConfig.attrStaged)
        mGroupStaging = Buffer(ctx, size, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryIntent::Upload);
    return true;
}

// The tile's workgroup table where the pass reads it. On a GPU the staging copy goes to the device in the tile's
// first submit.
void AttributePass::uploadGroups(Context& ctx, const AttrGroups& groups)
{
    if (growGroups(ctx, std::max<size_t>(groups.words.size(), 2) * 4))
        writeDescriptors(ctx.device());
    Buffer& host = mConfig.attrStaged ? mGroupStaging : mGroups;
    if (!groups.words.empty())
        std::memcpy(host.mapped(), groups.words.data(), groups.words.size() * 4);
    host.flush();
}

// attributes_finish.comp over the window's slots: a 2-D grid of workgroups, as a window can need more than the
// 65535 of one dimension every device offers.
void AttributePass::recordFinish(VkCommandBuffer cmd, const shader::AttrPushConstants& apc) const
{
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, mFinishPipeline);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, mLayout, 1, 1, &mSet, 0, nullptr);
    vkCmdPushConstants(cmd, mLayout, VK_SHADER_STAGE_COMPUTE_BIT, sizeof(shader::TilePushConstants), sizeof apc,
                       &apc);
    const uint32_t groups = (apc.slotCount + VOX_WORKGROUP_SIZE - 1) / VOX_WORKGROUP_SIZE;
    const uint32_t x = std::min<uint32_t>(groups, 65535);
    vkCmdDispatch(cmd, x, (groups + x - 1) / x, 1);
}

void AttributePass::runTile(Context& ctx, const Tile& tile, std::vector<Brick>::iterator first,
                            std::vector<Brick>::iterator last, const AttrGroups& groups, const RecordDraws& draw)
{
    uploadGroups(ctx, groups);
    const auto tSetUp = std::chrono::steady_clock::now();
    std::sort(first, last, [](const Brick& a, const Brick& b) { return a.coord < b.coord; });
    const Vec3i bd = tile.brickDims();
    const Vec3i b0{tile.origin[0] / kBrickDim, tile.origin[1] / kBrickDim, tile.origin[2] / kBrickDim};
    auto* starts = static_cast<uint32_t*>(mConfig.attrStaged ? mSlotStaging.mapped() : mSlots.mapped());
    std::fill(starts, starts + tile.brickCount(), VOX_NO_SLOT);
    const uint64_t tileBase = mFlat.mask & kAttrColor ? mFlat.color.size()
                              : mFlat.mask & kAttrNormal ? mFlat.normal.size()
                                                         : mFlat.material.size();
    uint64_t slots = 0;
    mTileBricks.clear();
    for (auto it = first; it != last; ++it)
    {
        const size_t local =
            (size_t(it->coord[0] - b0[0]) * bd[1] + size_t(it->coord[1] - b0[1])) * bd[2] + size_t(it->coord[2] - b0[2]);
        const uint32_t n = it->count();
        if (slots + n >= VOX_NO_SLOT)
            throw UnsupportedError("a tile holds over 2^32 occupied voxels, more than the attribute pass numbers");
        starts[local] = uint32_t(slots);
        mTileBricks.push_back({it->coord, tileBase + slots, n});
        mEntries.push_back(mTileBricks.back());
        slots += n;
    }
    if (mConfig.attrStaged)
        mSlotStaging.flush();
    else
        mSlots.flush();
    spdlog::debug("attribute tile: {} voxels, {} workgroups; numbering {:.1f} ms", slots, groups.runStart.back(),
                  std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tSetUp).count());
    // The flat arrays grow (fresh memory, zeroed: dear on the machines we run on) while the device runs the first
    // window; the values are copied in once both are done.
    std::future<void> grown =
        std::async(std::launch::async, [this, size = tileBase + slots] { resizeArrays(mFlat, size); });
    uint32_t flags = 0;
    if (!mInput.mesh->cornerUv.empty())
        flags |= 1;
    if (!mInput.mesh->cornerColor.empty())
        flags |= 2;
    for (uint64_t begin = 0; begin < slots; begin += mWindowSlots)
    {
        const uint64_t count = std::min(mWindowSlots, slots - begin);
        const auto t0 = std::chrono::steady_clock::now();
        const Buffer& accum = accumFor(ctx, count);
        const auto t1 = std::chrono::steady_clock::now();
        const VkDeviceSize bytes = count * kAttrAccumBytes;
        const shader::AttrPushConstants apc{uint32_t(begin), uint32_t(count), mInput.mask, flags};
        ctx.submit([&](VkCommandBuffer cmd) {
            if (mConfig.attrStaged && begin == 0)
            {
                const VkBufferCopy copy{0, 0, tile.brickCount() * 4};
                vkCmdCopyBuffer(cmd, mSlotStaging.handle(), mSlots.handle(), 1, &copy);
                const VkBufferCopy table{0, 0, std::max<VkDeviceSize>(groups.words.size(), 2) * 4};
                vkCmdCopyBuffer(cmd, mGroupStaging.handle(), mGroups.handle(), 1, &table);
            }
            vkCmdFillBuffer(cmd, accum.handle(), 0, bytes, 0);
            memoryBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT,
                          VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                          VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT);
            draw(cmd, apc, mSet);
            memoryBarrier(cmd, kWriters, VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                          VK_ACCESS_SHADER_READ_BIT);
            recordFinish(cmd, apc);
            if (!mConfig.attrStaged)
            {
                memoryBarrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                              VK_PIPELINE_STAGE_HOST_BIT, VK_ACCESS_HOST_READ_BIT);
                return;
            }
            memoryBarrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                          VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_READ_BIT);
            copyToHost(cmd, mFinished.handle(), mFinishedReadback.handle(), finishedChunk(0, count));
        });
        const auto t2 = std::chrono::steady_clock::now();
        if (grown.valid())
            grown.get();
        if (!mConfig.attrStaged)
        {
            mFinished.invalidate();
            finishWindow(static_cast<const shader::AttrFinished*>(mFinished.mapped()), begin, count);
        }
        else
            readFinished(ctx, begin, count);
        ++mWindows;
        // Where a window's time goes (-vv), for tuning the pass.
        const auto ms = [](auto a, auto b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
        spdlog::debug("attribute window: {} voxels; sums' buffers {:.1f} ms, device (clear, pass, first copy) "
                      "{:.1f} ms, flat arrays and read back {:.1f} ms",
                      count, ms(t0, t1), ms(t1, t2), ms(t2, std::chrono::steady_clock::now()));
    }
}

// The copy of the window's finished values [at, at + the readback buffer's slots) into the readback buffer.
VkBufferCopy AttributePass::finishedChunk(uint64_t at, uint64_t count) const
{
    const uint64_t slots = std::min(count - at, mFinishedReadback.size() / kAttrFinishedBytes);
    return VkBufferCopy{at * kAttrFinishedBytes, 0, slots * kAttrFinishedBytes};
}

// A GPU window's finished values onto the flat arrays, chunk by chunk: the first chunk is already in the readback
// buffer (copied in the window's submit), each further one is copied after the host has read the one before.
void AttributePass::readFinished(Context& ctx, uint64_t begin, uint64_t count)
{
    for (uint64_t at = 0; at < count;)
    {
        const VkBufferCopy chunk = finishedChunk(at, count);
        if (at > 0)
            ctx.submit([&](VkCommandBuffer cmd) {
                copyToHost(cmd, mFinished.handle(), mFinishedReadback.handle(), chunk);
            });
        mFinishedReadback.invalidate();
        const uint64_t slots = chunk.size / kAttrFinishedBytes;
        finishWindow(static_cast<const shader::AttrFinished*>(mFinishedReadback.mapped()), begin + at, slots);
        at += slots;
    }
}

void AttributePass::finishWindow(const shader::AttrFinished* done, uint64_t slotBegin, uint64_t count)
{
    const uint64_t tileBase = mTileBricks.empty() ? 0 : mTileBricks.front().offset;
    const auto flagged = [](const shader::AttrFinished& f) { return f.material == VOX_ATTR_FLAGGED; };
    tbb::parallel_for(tbb::blocked_range<uint64_t>(0, count, 1 << 14), [&](const tbb::blocked_range<uint64_t>& range) {
        for (uint64_t s = range.begin(); s != range.end(); ++s)
        {
            const shader::AttrFinished& f = done[s];
            if (flagged(f))
                continue;
            const uint64_t flat = tileBase + slotBegin + s;
            if (mFlat.mask & kAttrColor)
                mFlat.color[flat] = {f.color[0], f.color[1], f.color[2], f.color[3]};
            if (mFlat.mask & kAttrNormal)
                mFlat.normal[flat] = {f.normalX, f.normalY, f.normalZ};
            if (mFlat.mask & kAttrMaterial)
                mFlat.material[flat] = f.material;
        }
    });
    // The flagged ones in slot order, for the CPU rule in finish(): their brick (running offsets ascend).
    for (uint64_t s = 0; s < count; ++s)
        if (flagged(done[s]))
        {
            const uint64_t flat = tileBase + slotBegin + s;
            auto it = std::upper_bound(mTileBricks.begin(), mTileBricks.end(), flat,
                                       [](uint64_t f, const BrickEntry& e) { return f < e.offset; });
            --it;
            mRecompute.push_back({it->coord, flat});
        }
}

// The flat arrays (tiles in the order they ran) into `out` in the set's canonical order; returns the map from flat
// index to canonical index.
std::vector<uint64_t> AttributePass::reorder(VoxelAttributes& out) const
{
    uint64_t total = 0;
    for (const BrickEntry& e : mEntries)
        total += e.count;
    resizeArrays(out, total);
    std::vector<uint64_t> canonical(total);
    uint64_t at = 0;
    for (const BrickEntry& e : mEntries) // sorted into the set's brick order
    {
        for (uint32_t k = 0; k < e.count; ++k)
            canonical[e.offset + k] = at + k;
        at += e.count;
    }
    tbb::parallel_for(tbb::blocked_range<size_t>(0, canonical.size(), 1 << 14), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t f = r.begin(); f != r.end(); ++f)
        {
            const uint64_t c = canonical[f];
            if (out.mask & kAttrColor)
                out.color[c] = mFlat.color[f];
            if (out.mask & kAttrNormal)
                out.normal[c] = mFlat.normal[f];
            if (out.mask & kAttrMaterial)
                out.material[c] = mFlat.material[f];
        }
    });
    return canonical;
}

// The records whose box meets a brick of `set` (in their order) and the mesh triangle of each: all that can touch
// one of its voxels, so the CPU rule over them equals the rule over every record (its sums are integers, in any
// order) at the cost of the few hundred flagged voxels instead of a pass over the whole mesh.
void AttributePass::recordsNear(const VoxelSet& set, const std::vector<TriSetup>& tris, std::vector<TriSetup>& near,
                                std::vector<uint32_t>& nearSource) const
{
    const auto& bricks = set.bricks(); // canonical: sorted by coordinate
    // One search per brick column (x, y) of the record's box, for its first brick at z >= the box's: the work is
    // the box's area in bricks, however many flagged bricks share its x or y.
    const auto meets = [&](const TriSetup& t)
    {
        Vec3i lo, hi;
        for (int a = 0; a < 3; ++a)
        {
            lo[a] = t.lo[a] >> kBrickLog2;
            hi[a] = t.hi[a] >> kBrickLog2;
            if (t.lo[a] > t.hi[a])
                return false;
        }
        for (int x = lo[0]; x <= hi[0]; ++x)
            for (int y = lo[1]; y <= hi[1]; ++y)
            {
                const auto it = std::lower_bound(bricks.begin(), bricks.end(), Vec3i{x, y, lo[2]},
                                                 [](const Brick& b, const Vec3i& c) { return b.coord < c; });
                if (it != bricks.end() && it->coord[0] == x && it->coord[1] == y && it->coord[2] <= hi[2])
                    return true;
            }
        return false;
    };
    std::vector<char> keep(tris.size(), 0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, tris.size(), 4096), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i)
            keep[i] = meets(tris[i]);
    });
    for (size_t i = 0; i < tris.size(); ++i)
        if (keep[i])
        {
            near.push_back(tris[i]);
            nearSource.push_back(uint32_t(meshTriangle(mInput.source, i)));
        }
}

VoxelAttributes AttributePass::finish(const VoxelSet& set, const std::vector<TriSetup>& tris, const GridSpec& grid)
{
    std::sort(mEntries.begin(), mEntries.end(),
              [](const BrickEntry& a, const BrickEntry& b) { return a.coord < b.coord; });
    const auto& bricks = set.bricks();
    if (mEntries.size() != bricks.size())
        throw RuntimeError("attribute pass: " + std::to_string(mEntries.size()) + " bricks numbered, the set has " +
                           std::to_string(bricks.size()));
    // Where each tile's voxels went in the flat arrays against their canonical place. With one tile (or tiles in
    // canonical order) they are the same, and the flat arrays become the result as they are.
    bool identity = true;
    uint64_t at = 0;
    for (size_t i = 0; i < bricks.size(); ++i)
    {
        const BrickEntry& e = mEntries[i];
        if (e.coord != bricks[i].coord || e.count != bricks[i].count())
            throw RuntimeError("attribute pass: the numbered bricks differ from the set's");
        identity = identity && e.offset == at;
        at += e.count;
    }
    VoxelAttributes out;
    out.mask = mFlat.mask;
    std::vector<uint64_t> canonical; // flat index -> canonical index, when they differ
    if (identity)
    {
        out.color = std::move(mFlat.color);
        out.normal = std::move(mFlat.normal);
        out.material = std::move(mFlat.material);
    }
    else
        canonical = reorder(out);
    const auto canonicalOf = [&](uint64_t flat) { return identity ? flat : canonical[flat]; };
    if (mRecompute.empty())
        return out;
    // The flagged voxels, by the CPU rule: a set of just them, then back to their canonical places.
    VoxelSet flagged(grid);
    std::vector<uint64_t> targets;
    for (const auto& [coord, flat] : mRecompute)
    {
        // The voxel is the rank-th set bit of its brick.
        const auto it = std::lower_bound(bricks.begin(), bricks.end(), coord,
                                         [](const Brick& b, const Vec3i& v) { return b.coord < v; });
        auto rank = uint32_t(flat - mEntries[size_t(it - bricks.begin())].offset);
        Brick b;
        b.coord = coord;
        for (uint32_t bit = 0; bit < 512; ++bit)
            if ((it->bits[bit >> 6] >> (bit & 63)) & 1u)
            {
                if (rank-- == 0)
                {
                    b.bits[bit >> 6] |= uint64_t(1) << (bit & 63);
                    break;
                }
            }
        flagged.mutableBricks().push_back(b);
        targets.push_back(canonicalOf(flat));
    }
    flagged.canonicalize();
    std::sort(targets.begin(), targets.end()); // the flagged set's canonical order is the global one restricted
    std::vector<TriSetup> near;
    std::vector<uint32_t> nearSource;
    recordsNear(flagged, tris, near, nearSource);
    const VoxelAttributes fixed = computeAttributes(*mInput.mesh, near, nearSource, grid, flagged, out.mask);
    for (size_t i = 0; i < targets.size(); ++i)
    {
        if (out.mask & kAttrColor)
            out.color[targets[i]] = fixed.color[i];
        if (out.mask & kAttrNormal)
            out.normal[targets[i]] = fixed.normal[i];
        if (out.mask & kAttrMaterial)
            out.material[targets[i]] = fixed.material[i];
    }
    return out;
}

} // namespace vox::gpu
