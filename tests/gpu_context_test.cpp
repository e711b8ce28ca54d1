// Vulkan ownership (gpu/vk_handle.h, gpu/context.h): a constructor that throws half-way frees what it made, so
// the validation layer finds nothing left when the device goes.
#include "core/error.h"
#include "gpu/context.h"

#include "log_capture.h"

#include <gtest/gtest.h>

#include <memory>

using namespace vox;

namespace
{
} // namespace

TEST(GpuContext, BufferThatFailsHalfWayLeavesNothingBehind)
{
    test::LogCapture log;
    {
        gpu::ContextOptions co;
        co.validation = true;
        gpu::Context ctx(co);
        // The VkBuffer is made, then no memory type fits (lavapipe has no protected memory): the constructor
        // throws half-way and its owners free the buffer.
        EXPECT_THROW(gpu::Buffer(ctx, 4096, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, VK_MEMORY_PROPERTY_PROTECTED_BIT),
                     UnsupportedError);
        // Far over what the device can hold: refused when the buffer is made or its memory allocated.
        EXPECT_THROW(gpu::Buffer(ctx, ctx.info().deviceLocalBytes * 64, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT,
                                 gpu::MemoryIntent::DeviceLocal),
                     Error);
        // A buffer that works, moved twice: one owner destroys it once.
        gpu::Buffer a(ctx, 256, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, gpu::MemoryIntent::Readback);
        gpu::Buffer b = std::move(a);
        a = std::move(b);
        EXPECT_NE(a.handle(), VkBuffer(VK_NULL_HANDLE));
        EXPECT_NE(a.mapped(), nullptr);
    }
    // The device is gone: anything leaked would have been reported when it was destroyed.
    const std::string messages = log.text();
    EXPECT_EQ(messages.find("has not been destroyed"), std::string::npos) << messages;
    EXPECT_EQ(messages.find("vkDestroyDevice"), std::string::npos) << messages;
}
