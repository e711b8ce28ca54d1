// Vulkan ownership (gpu/vk_handle.h, gpu/context.h): a constructor that throws half-way frees what it made, so
// the validation layer finds nothing left when the device goes.
#include "core/error.h"
#include "gpu/context.h"

#include <gtest/gtest.h>
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>

#include <memory>

using namespace vox;

namespace
{
// Collects what the validation layer reports (it logs through spdlog) while in scope.
class LogCapture
{
public:
    LogCapture() : mSink(std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(256))
    {
        spdlog::default_logger()->sinks().push_back(mSink);
    }
    ~LogCapture()
    {
        auto& sinks = spdlog::default_logger()->sinks();
        sinks.erase(std::remove(sinks.begin(), sinks.end(), mSink), sinks.end());
    }
    std::string joined() const
    {
        std::string all;
        for (const auto& line : mSink->last_formatted())
            all += line;
        return all;
    }

private:
    std::shared_ptr<spdlog::sinks::ringbuffer_sink_mt> mSink;
};
} // namespace

TEST(GpuContext, BufferThatFailsHalfWayLeavesNothingBehind)
{
    LogCapture log;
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
    const std::string messages = log.joined();
    EXPECT_EQ(messages.find("has not been destroyed"), std::string::npos) << messages;
    EXPECT_EQ(messages.find("vkDestroyDevice"), std::string::npos) << messages;
}
