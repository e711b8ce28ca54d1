#pragma once
// Headless Vulkan: instance, one device and queue, buffers by intent, one-shot submit-and-wait.
// Small move-only owners destroy every handle in reverse creation order.
#include "gpu/vk_handle.h"

#include <cstdint>
#include <atomic>
#include <string>
#include <utility>
#include <vector>

namespace vox::gpu
{

// What a device offers the voxelization modes.
struct DeviceInfo
{
    uint32_t index = 0;
    std::string name;
    std::string type; // discrete, integrated, virtual, cpu, other
    std::string apiVersion;
    std::string driver;
    bool conservativeRaster = false; // VK_EXT_conservative_rasterization
    bool geometryShader = false;
    bool fragmentStoresAndAtomics = false;
    VkSampleCountFlags noAttachmentSamples = 0;
    uint32_t maxMsaaSamples = 1; // largest of noAttachmentSamples, up to 8
    uint64_t maxStorageBufferRange = 0;
    uint32_t maxFramebufferSize = 0; // min(maxFramebufferWidth, maxFramebufferHeight, viewport)
    uint64_t deviceLocalBytes = 0;
    uint64_t maxAllocation = 0;
    bool standardSampleLocations = false;
    float timestampPeriodNs = 0;
    bool timestamps = false;
    // shaderFloat64, shaderInt64 and shaderBufferInt64Atomics: what the attribute pass (shaders/attributes.glsl) needs.
    bool attributePass = false;
};

enum class MemoryIntent
{
    DeviceLocal, // GPU-only working memory
    Upload,      // host-visible, written by the CPU once
    Readback,    // host-visible and cached, read by the CPU
    Shared,      // device-local and host-visible (CPU devices such as lavapipe, where all memory is both)
};

class Context;

// A buffer and its own memory. Every handle has an owner, so a constructor that throws half-way (no memory
// type, allocation, bind or map failing) frees what it made.
class Buffer
{
public:
    Buffer() = default;
    // Throws UnsupportedError when the device is out of memory or has no memory type for `intent`.
    Buffer(Context& ctx, VkDeviceSize size, VkBufferUsageFlags usage, MemoryIntent intent);
    // The same with explicit memory properties: `want` all of them, `avoid` these where another type fits.
    // Host-visible memory is mapped.
    Buffer(Context& ctx, VkDeviceSize size, VkBufferUsageFlags usage, VkMemoryPropertyFlags want,
           VkMemoryPropertyFlags avoid = 0);

    VkBuffer handle() const { return mBuffer.get(); }
    VkDeviceSize size() const { return mSize; }
    void* mapped() const { return mMapped; } // host-visible intents only
    // Makes host writes visible (non-coherent memory) / device writes visible to the host.
    void flush() const;
    void invalidate() const;

private:
    VkDevice mDevice = VK_NULL_HANDLE;
    BufferHandle mBuffer;
    MemoryHandle mMemory;
    VkDeviceSize mSize = 0;
    void* mMapped = nullptr; // unmapped by vkFreeMemory
    bool mCoherent = true;
};

struct ContextOptions
{
    std::string device; // index, or a case-insensitive substring of the name; empty = first GPU, else first device
    bool validation = false;
};

class Context
{
public:
    explicit Context(const ContextOptions& options);
    ~Context();
    Context(const Context&) = delete;
    Context& operator=(const Context&) = delete;

    VkDevice device() const { return mDevice.get(); }
    VkPhysicalDevice physicalDevice() const { return mPhysical; }
    const DeviceInfo& info() const { return mInfo; }
    uint32_t memoryType(uint32_t typeBits, VkMemoryPropertyFlags want, VkMemoryPropertyFlags avoid = 0) const;

    // Records with `record`, submits, waits. The command buffer is reset before each use.
    template <class F> void submit(F&& record)
    {
        begin();
        record(mCmd);
        endAndWait();
    }
    // Validation messages of severity error seen so far (always 0 without validation).
    uint32_t validationErrors() const { return mValidationErrors.load(); }

    // Lists every device of the process's Vulkan instance.
    static std::vector<DeviceInfo> enumerate();
    // Validation errors reported to any Context of the process, including those raised while one was being
    // destroyed (objects it leaked): tests check this after a Context is gone.
    static uint32_t processValidationErrors();

private:
    void begin();
    void endAndWait();
    void createDevice();

    // Declared in creation order: destroyed in reverse (fence, pool, device after waiting idle, messenger).
    VkInstance mInstance = VK_NULL_HANDLE; // shared by the process, never destroyed (context.cpp)
    MessengerOwner mMessenger;
    VkPhysicalDevice mPhysical = VK_NULL_HANDLE;
    DeviceOwner mDevice;
    VkQueue mQueue = VK_NULL_HANDLE;
    uint32_t mQueueFamily = 0;
    CommandPool mPool;
    VkCommandBuffer mCmd = VK_NULL_HANDLE; // freed with the pool
    Fence mFence;
    DeviceInfo mInfo;
    VkPhysicalDeviceMemoryProperties mMemory{};
    // Atomic: the callback may run on the threads that build pipelines. Contexts share one instance (context.cpp),
    // so a message about another live Context's objects lands here too; this program uses one at a time.
    std::atomic<uint32_t> mValidationErrors{0};

    friend VKAPI_ATTR VkBool32 VKAPI_CALL debugCallback(VkDebugUtilsMessageSeverityFlagBitsEXT,
                                                        VkDebugUtilsMessageTypeFlagsEXT,
                                                        const VkDebugUtilsMessengerCallbackDataEXT*, void*);
};

} // namespace vox::gpu
