#pragma once
// Uploads the GPU passes share: read-only storage buffers filled in parallel, through one staging buffer and one
// submit (or in place on a CPU device).
#include "gpu/context.h"

#include <cstddef>
#include <functional>
#include <vector>

namespace vox::gpu
{

// Storage buffers that passes read, write and copy.
inline constexpr VkBufferUsageFlags kStorageUsage =
    VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT;

// A read-only storage buffer, `bytes` long (at least 16) and written by `fill`.
struct Upload
{
    Buffer* target;
    size_t bytes;
    std::function<void(void*)> fill;
};

// Creates and fills every upload's buffer: in place on a CPU device (`direct`), else through one staging buffer
// into device-local memory with one submit for all of them. The fills run in parallel.
void uploadAll(Context& ctx, bool direct, std::vector<Upload>& uploads);

// An upload of `bytes` from `data` as they are.
Upload copyOf(Buffer& target, const void* data, size_t bytes);

} // namespace vox::gpu
