#include "gpu/upload.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstring>

namespace vox::gpu
{

void uploadAll(Context& ctx, bool direct, std::vector<Upload>& uploads)
{
    std::vector<VkDeviceSize> offset(uploads.size());
    VkDeviceSize total = 0;
    for (size_t i = 0; i < uploads.size(); ++i)
    {
        const VkDeviceSize size = std::max<VkDeviceSize>(16, (uploads[i].bytes + 15) / 16 * 16);
        const MemoryIntent intent = direct ? MemoryIntent::Shared : MemoryIntent::DeviceLocal;
        *uploads[i].target = Buffer(ctx, size, kStorageUsage, intent);
        offset[i] = total;
        total += size;
    }
    Buffer staging;
    if (!direct)
        staging =
            Buffer(ctx, std::max<VkDeviceSize>(total, 16), VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryIntent::Upload);
    tbb::parallel_for(size_t(0), uploads.size(), [&](size_t i) {
        if (uploads[i].bytes == 0)
            return;
        uploads[i].fill(direct ? uploads[i].target->mapped() : static_cast<char*>(staging.mapped()) + offset[i]);
        if (direct)
            uploads[i].target->flush();
    });
    if (direct)
        return;
    staging.flush();
    ctx.submit([&](VkCommandBuffer cmd) {
        for (size_t i = 0; i < uploads.size(); ++i)
            if (uploads[i].bytes != 0)
            {
                const VkBufferCopy copy{offset[i], 0, uploads[i].bytes};
                vkCmdCopyBuffer(cmd, staging.handle(), uploads[i].target->handle(), 1, &copy);
            }
    });
}

Upload copyOf(Buffer& target, const void* data, size_t bytes)
{
    return {&target, bytes, [data, bytes](void* to) { std::memcpy(to, data, bytes); }};
}

} // namespace vox::gpu
