#pragma once
// Move-only owners of Vulkan handles (niagara/Granite style): each destroys its handle when it goes out of
// scope, so any throw on any path frees what was made. Members declared in creation order are destroyed in
// reverse, which is the order Vulkan wants (children before their device).
#include "gpu/vk.h"

#include <utility>

namespace vox::gpu
{

// Owns one handle; `Deleter` holds what destroying it needs (the parent device or instance).
template <class T, class Deleter> class Owned
{
public:
    Owned() = default;
    explicit Owned(Deleter deleter, T handle = VK_NULL_HANDLE) : mDeleter(deleter), mHandle(handle) {}
    Owned(Owned&& o) noexcept : mDeleter(o.mDeleter), mHandle(std::exchange(o.mHandle, T(VK_NULL_HANDLE))) {}
    Owned& operator=(Owned&& o) noexcept
    {
        if (this != &o)
        {
            reset();
            mDeleter = o.mDeleter;
            mHandle = std::exchange(o.mHandle, T(VK_NULL_HANDLE));
        }
        return *this;
    }
    Owned(const Owned&) = delete;
    Owned& operator=(const Owned&) = delete;
    ~Owned() { reset(); }

    void reset()
    {
        if (mHandle != VK_NULL_HANDLE)
            mDeleter(mHandle);
        mHandle = VK_NULL_HANDLE;
    }
    // For vkCreate*: the owner must be empty (made with its parent).
    T* out() { return &mHandle; }
    T get() const { return mHandle; }
    explicit operator bool() const { return mHandle != VK_NULL_HANDLE; }

private:
    Deleter mDeleter{};
    T mHandle = VK_NULL_HANDLE;
};

// Children of a device, destroyed with `Destroy(device, handle, nullptr)`.
template <class T, auto Destroy> struct DeviceChildDeleter
{
    VkDevice device = VK_NULL_HANDLE;
    void operator()(T handle) const { Destroy(device, handle, nullptr); }
};
template <class T, auto Destroy> using DeviceHandle = Owned<T, DeviceChildDeleter<T, Destroy>>;

using BufferHandle = DeviceHandle<VkBuffer, vkDestroyBuffer>;
using MemoryHandle = DeviceHandle<VkDeviceMemory, vkFreeMemory>;
using ShaderModule = DeviceHandle<VkShaderModule, vkDestroyShaderModule>;
using RenderPass = DeviceHandle<VkRenderPass, vkDestroyRenderPass>;
using Framebuffer = DeviceHandle<VkFramebuffer, vkDestroyFramebuffer>;
using SetLayout = DeviceHandle<VkDescriptorSetLayout, vkDestroyDescriptorSetLayout>;
using PipelineLayout = DeviceHandle<VkPipelineLayout, vkDestroyPipelineLayout>;
using Pipeline = DeviceHandle<VkPipeline, vkDestroyPipeline>;
using DescriptorPool = DeviceHandle<VkDescriptorPool, vkDestroyDescriptorPool>;
using QueryPool = DeviceHandle<VkQueryPool, vkDestroyQueryPool>;
using CommandPool = DeviceHandle<VkCommandPool, vkDestroyCommandPool>;
using Fence = DeviceHandle<VkFence, vkDestroyFence>;
using PipelineCacheHandle = DeviceHandle<VkPipelineCache, vkDestroyPipelineCache>;

// The logical device: waits until it is idle, then destroys it.
struct DeviceDeleter
{
    void operator()(VkDevice device) const
    {
        vkDeviceWaitIdle(device);
        vkDestroyDevice(device, nullptr);
    }
};
using DeviceOwner = Owned<VkDevice, DeviceDeleter>;

// The validation layer's messenger, an instance child made through an extension entry point.
struct MessengerDeleter
{
    VkInstance instance = VK_NULL_HANDLE;
    void operator()(VkDebugUtilsMessengerEXT messenger) const
    {
        auto destroy = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
            vkGetInstanceProcAddr(instance, "vkDestroyDebugUtilsMessengerEXT"));
        if (destroy)
            destroy(instance, messenger, nullptr);
    }
};
using MessengerOwner = Owned<VkDebugUtilsMessengerEXT, MessengerDeleter>;

} // namespace vox::gpu
