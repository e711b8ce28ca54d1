#include "gpu/context.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <mutex>
#include <cctype>
#include <cstring>

namespace vox::gpu
{

const char* resultName(VkResult r)
{
    switch (r)
    {
#define VOX_CASE(x)                                                                                                    \
    case x: return #x;
        VOX_CASE(VK_SUCCESS)
        VOX_CASE(VK_NOT_READY)
        VOX_CASE(VK_TIMEOUT)
        VOX_CASE(VK_INCOMPLETE)
        VOX_CASE(VK_ERROR_OUT_OF_HOST_MEMORY)
        VOX_CASE(VK_ERROR_OUT_OF_DEVICE_MEMORY)
        VOX_CASE(VK_ERROR_INITIALIZATION_FAILED)
        VOX_CASE(VK_ERROR_DEVICE_LOST)
        VOX_CASE(VK_ERROR_MEMORY_MAP_FAILED)
        VOX_CASE(VK_ERROR_LAYER_NOT_PRESENT)
        VOX_CASE(VK_ERROR_EXTENSION_NOT_PRESENT)
        VOX_CASE(VK_ERROR_FEATURE_NOT_PRESENT)
        VOX_CASE(VK_ERROR_INCOMPATIBLE_DRIVER)
        VOX_CASE(VK_ERROR_TOO_MANY_OBJECTS)
        VOX_CASE(VK_ERROR_FORMAT_NOT_SUPPORTED)
        VOX_CASE(VK_ERROR_FRAGMENTED_POOL)
        VOX_CASE(VK_ERROR_OUT_OF_POOL_MEMORY)
        VOX_CASE(VK_ERROR_UNKNOWN)
#undef VOX_CASE
    default: return "VK_ERROR_(unnamed)";
    }
}

void throwVkError(const char* call, const char* file, int line, VkResult r)
{
    const ExitCode code = r == VK_ERROR_OUT_OF_DEVICE_MEMORY ? ExitCode::Unsupported : ExitCode::Runtime;
    throw Error(code, std::string("Vulkan call failed: ") + call + " returned " + resultName(r) + " (" + file + ":" +
                          std::to_string(line) + ")");
}

namespace
{
std::atomic<uint32_t> gProcessValidationErrors{0};
}

uint32_t Context::processValidationErrors()
{
    return gProcessValidationErrors.load();
}

VKAPI_ATTR VkBool32 VKAPI_CALL debugCallback(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                             VkDebugUtilsMessageTypeFlagsEXT,
                                             const VkDebugUtilsMessengerCallbackDataEXT* data, void* user)
{
    auto* ctx = static_cast<Context*>(user);
    if (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT)
    {
        ++ctx->mValidationErrors;
        ++gProcessValidationErrors;
        spdlog::error("validation: {}", data->pMessage);
    }
    else
        spdlog::warn("validation: {}", data->pMessage);
    return VK_FALSE;
}

namespace
{
std::string lower(std::string s)
{
    for (char& c : s)
        c = char(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

const char* typeName(VkPhysicalDeviceType t)
{
    switch (t)
    {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete";
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual";
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return "cpu";
    default: return "other";
    }
}

std::string versionString(uint32_t v)
{
    return std::to_string(VK_API_VERSION_MAJOR(v)) + "." + std::to_string(VK_API_VERSION_MINOR(v)) + "." +
           std::to_string(VK_API_VERSION_PATCH(v));
}

bool hasExtension(VkPhysicalDevice pd, const char* name)
{
    uint32_t n = 0;
    vkEnumerateDeviceExtensionProperties(pd, nullptr, &n, nullptr);
    std::vector<VkExtensionProperties> exts(n);
    vkEnumerateDeviceExtensionProperties(pd, nullptr, &n, exts.data());
    return std::any_of(exts.begin(), exts.end(), [&](const auto& e) { return std::strcmp(e.extensionName, name) == 0; });
}

DeviceInfo describe(VkPhysicalDevice pd, uint32_t index)
{
    VkPhysicalDeviceDriverProperties driver{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES};
    VkPhysicalDeviceProperties2 props2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2, &driver};
    vkGetPhysicalDeviceProperties2(pd, &props2);
    const VkPhysicalDeviceProperties& p = props2.properties;
    VkPhysicalDeviceShaderAtomicInt64Features atomics{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SHADER_ATOMIC_INT64_FEATURES};
    VkPhysicalDeviceFeatures2 f2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2, &atomics};
    vkGetPhysicalDeviceFeatures2(pd, &f2);
    const VkPhysicalDeviceFeatures& f = f2.features;
    VkPhysicalDeviceMemoryProperties mem{};
    vkGetPhysicalDeviceMemoryProperties(pd, &mem);
    VkPhysicalDeviceMaintenance3Properties m3{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_MAINTENANCE_3_PROPERTIES};
    VkPhysicalDeviceProperties2 props3{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2, &m3};
    vkGetPhysicalDeviceProperties2(pd, &props3);

    DeviceInfo info;
    info.index = index;
    info.name = p.deviceName;
    info.type = typeName(p.deviceType);
    info.apiVersion = versionString(p.apiVersion);
    info.driver = std::string(driver.driverName) + " " + driver.driverInfo;
    info.conservativeRaster = hasExtension(pd, VK_EXT_CONSERVATIVE_RASTERIZATION_EXTENSION_NAME);
    info.geometryShader = f.geometryShader;
    info.fragmentStoresAndAtomics = f.fragmentStoresAndAtomics;
    info.attributePass = f.shaderFloat64 && f.shaderInt64 && atomics.shaderBufferInt64Atomics;
    info.noAttachmentSamples = p.limits.framebufferNoAttachmentsSampleCounts;
    for (uint32_t s : {8u, 4u, 2u, 1u})
        if (info.noAttachmentSamples & s)
        {
            info.maxMsaaSamples = s;
            break;
        }
    info.maxStorageBufferRange = p.limits.maxStorageBufferRange;
    info.maxFramebufferSize = std::min({p.limits.maxFramebufferWidth, p.limits.maxFramebufferHeight,
                                        p.limits.maxViewportDimensions[0], p.limits.maxViewportDimensions[1]});
    for (uint32_t i = 0; i < mem.memoryHeapCount; ++i)
        if (mem.memoryHeaps[i].flags & VK_MEMORY_HEAP_DEVICE_LOCAL_BIT)
            info.deviceLocalBytes = std::max<uint64_t>(info.deviceLocalBytes, mem.memoryHeaps[i].size);
    info.maxAllocation = m3.maxMemoryAllocationSize;
    info.standardSampleLocations = p.limits.standardSampleLocations;
    info.timestampPeriodNs = p.limits.timestampPeriod;
    info.timestamps = p.limits.timestampComputeAndGraphics;
    return info;
}

VkInstance createInstanceRaw(bool validation, VkResult& result);

VkInstance createInstance(bool validation)
{
    VkResult r = VK_SUCCESS;
    VkInstance instance = createInstanceRaw(validation, r);
    if (r == VK_ERROR_INCOMPATIBLE_DRIVER || r == VK_ERROR_INITIALIZATION_FAILED)
        throw UnsupportedError(std::string("no Vulkan driver found (") + resultName(r) +
                               "; install mesa-vulkan-drivers for lavapipe, or use --reference)");
    if (r == VK_ERROR_LAYER_NOT_PRESENT)
        throw UnsupportedError("the Vulkan validation layer is not installed (package vulkan-validationlayers)");
    VOX_VK_CHECK(r);
    return instance;
}

// One instance per process (per validation setting), shared by every Context and never destroyed. The Vulkan
// loader unloads the driver when the last instance is destroyed and loads it again for the next; NVIDIA's
// driver does not survive many such cycles in one process (after ~40 Contexts in gpu_tests, vkCreateInstance
// failed on 580.159), and instance creation is a good part of start-up on a real GPU, so it is paid once.
VkInstance sharedInstance(bool validation)
{
    static std::mutex mutex;
    static VkInstance instances[2] = {VK_NULL_HANDLE, VK_NULL_HANDLE};
    std::lock_guard<std::mutex> lock(mutex);
    VkInstance& instance = instances[validation ? 1 : 0];
    if (instance == VK_NULL_HANDLE)
        instance = createInstance(validation);
    return instance;
}

VkInstance createInstanceRaw(bool validation, VkResult& result)
{
    VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
    app.pApplicationName = "voxelize";
    app.apiVersion = VK_API_VERSION_1_2;
    std::vector<const char*> layers, exts;
    if (validation)
    {
        layers.push_back("VK_LAYER_KHRONOS_validation");
        exts.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
    }
    VkInstanceCreateInfo ci{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
    ci.pApplicationInfo = &app;
    ci.enabledLayerCount = uint32_t(layers.size());
    ci.ppEnabledLayerNames = layers.data();
    ci.enabledExtensionCount = uint32_t(exts.size());
    ci.ppEnabledExtensionNames = exts.data();
    VkInstance instance = VK_NULL_HANDLE;
    result = vkCreateInstance(&ci, nullptr, &instance);
    return instance;
}

std::vector<VkPhysicalDevice> physicalDevices(VkInstance instance)
{
    uint32_t n = 0;
    VOX_VK_CHECK(vkEnumeratePhysicalDevices(instance, &n, nullptr));
    std::vector<VkPhysicalDevice> devices(n);
    VOX_VK_CHECK(vkEnumeratePhysicalDevices(instance, &n, devices.data()));
    return devices;
}
} // namespace

std::vector<DeviceInfo> Context::enumerate()
{
    const auto devices = physicalDevices(sharedInstance(false));
    std::vector<DeviceInfo> out;
    for (uint32_t i = 0; i < devices.size(); ++i)
        out.push_back(describe(devices[i], i));
    return out;
}

namespace
{
// The device `wanted` names (index, or a case-insensitive name substring; empty: the first GPU, else the first
// device). Throws UsageError listing the devices when nothing matches.
uint32_t chooseDevice(const std::vector<DeviceInfo>& infos, const std::string& wanted)
{
    if (wanted.empty())
    {
        for (const char* type : {"discrete", "integrated", "virtual", "other", "cpu"})
            for (const auto& d : infos)
                if (d.type == type)
                    return d.index;
    }
    else if (std::all_of(wanted.begin(), wanted.end(), ::isdigit))
    {
        const unsigned long idx = std::stoul(wanted);
        if (idx < infos.size())
            return uint32_t(idx);
    }
    else
    {
        for (const auto& d : infos)
            if (lower(d.name).find(lower(wanted)) != std::string::npos)
                return d.index;
    }
    std::string names;
    for (const auto& d : infos)
        names += (names.empty() ? "" : ", ") + std::to_string(d.index) + ": " + d.name;
    throw UsageError("--device '" + wanted + "' matches no Vulkan device (have " + names +
                     "); see 'voxelize --list-devices'");
}
} // namespace

Context::Context(const ContextOptions& options)
{
    mInstance = sharedInstance(options.validation);
    if (options.validation)
    {
        VkDebugUtilsMessengerCreateInfoEXT mi{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
        mi.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
        mi.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                         VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
        mi.pfnUserCallback = debugCallback;
        mi.pUserData = this;
        auto create = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
            vkGetInstanceProcAddr(mInstance, "vkCreateDebugUtilsMessengerEXT"));
        mMessenger = MessengerOwner({mInstance});
        if (create)
            VOX_VK_CHECK(create(mInstance, &mi, nullptr, mMessenger.out()));
    }

    const auto devices = physicalDevices(mInstance);
    if (devices.empty())
        throw UnsupportedError("no Vulkan device found (install mesa-vulkan-drivers for lavapipe, or use --reference)");
    std::vector<DeviceInfo> infos;
    for (uint32_t i = 0; i < devices.size(); ++i)
        infos.push_back(describe(devices[i], i));
    const uint32_t chosen = chooseDevice(infos, options.device);
    mPhysical = devices[chosen];
    mInfo = infos[chosen];
    vkGetPhysicalDeviceMemoryProperties(mPhysical, &mMemory);
    if (!mInfo.geometryShader || !mInfo.fragmentStoresAndAtomics)
        throw UnsupportedError("device '" + mInfo.name +
                               "' lacks geometryShader or fragmentStoresAndAtomics, which voxelization needs");
    createDevice();
}

// The device with one graphics queue, the features and extensions voxelization uses, a command buffer and a fence.
void Context::createDevice()
{
    uint32_t nq = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(mPhysical, &nq, nullptr);
    std::vector<VkQueueFamilyProperties> families(nq);
    vkGetPhysicalDeviceQueueFamilyProperties(mPhysical, &nq, families.data());
    const auto graphics = std::find_if(families.begin(), families.end(),
                                       [](const auto& f) { return (f.queueFlags & VK_QUEUE_GRAPHICS_BIT) != 0; });
    if (graphics == families.end())
        throw UnsupportedError("device '" + mInfo.name + "' has no graphics queue");
    mQueueFamily = uint32_t(graphics - families.begin());

    const float priority = 1.0f;
    VkDeviceQueueCreateInfo qi{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
    qi.queueFamilyIndex = mQueueFamily;
    qi.queueCount = 1;
    qi.pQueuePriorities = &priority;
    VkPhysicalDeviceShaderAtomicInt64Features atomics{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SHADER_ATOMIC_INT64_FEATURES};
    atomics.shaderBufferInt64Atomics = mInfo.attributePass;
    VkPhysicalDeviceFeatures2 features2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2, &atomics};
    VkPhysicalDeviceFeatures& features = features2.features;
    features.geometryShader = VK_TRUE;
    features.fragmentStoresAndAtomics = VK_TRUE;
    features.shaderFloat64 = mInfo.attributePass;
    features.shaderInt64 = mInfo.attributePass;
    std::vector<const char*> exts;
    if (mInfo.conservativeRaster)
        exts.push_back(VK_EXT_CONSERVATIVE_RASTERIZATION_EXTENSION_NAME);
    VkDeviceCreateInfo di{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
    di.queueCreateInfoCount = 1;
    di.pQueueCreateInfos = &qi;
    di.pNext = &features2;
    di.enabledExtensionCount = uint32_t(exts.size());
    di.ppEnabledExtensionNames = exts.data();
    VOX_VK_CHECK(vkCreateDevice(mPhysical, &di, nullptr, mDevice.out()));
    const VkDevice dev = mDevice.get();
    vkGetDeviceQueue(dev, mQueueFamily, 0, &mQueue);

    VkCommandPoolCreateInfo pi{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    pi.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    pi.queueFamilyIndex = mQueueFamily;
    mPool = CommandPool({dev});
    VOX_VK_CHECK(vkCreateCommandPool(dev, &pi, nullptr, mPool.out()));
    VkCommandBufferAllocateInfo ai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    ai.commandPool = mPool.get();
    ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    ai.commandBufferCount = 1;
    VOX_VK_CHECK(vkAllocateCommandBuffers(dev, &ai, &mCmd));
    VkFenceCreateInfo fi{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    mFence = Fence({dev});
    VOX_VK_CHECK(vkCreateFence(dev, &fi, nullptr, mFence.out()));
}

Context::~Context() = default;

uint32_t Context::memoryType(uint32_t typeBits, VkMemoryPropertyFlags want, VkMemoryPropertyFlags avoid) const
{
    for (int pass = 0; pass < 2; ++pass)
        for (uint32_t i = 0; i < mMemory.memoryTypeCount; ++i)
        {
            const VkMemoryPropertyFlags f = mMemory.memoryTypes[i].propertyFlags;
            if ((typeBits & (1u << i)) && (f & want) == want && (pass == 1 || (f & avoid) == 0))
                return i;
        }
    throw UnsupportedError("device '" + mInfo.name + "' has no suitable memory type");
}

void Context::begin()
{
    VOX_VK_CHECK(vkResetCommandBuffer(mCmd, 0));
    VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    VOX_VK_CHECK(vkBeginCommandBuffer(mCmd, &bi));
}

void Context::endAndWait()
{
    VOX_VK_CHECK(vkEndCommandBuffer(mCmd));
    VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
    si.commandBufferCount = 1;
    si.pCommandBuffers = &mCmd;
    const VkFence fence = mFence.get();
    VOX_VK_CHECK(vkResetFences(mDevice.get(), 1, &fence));
    VOX_VK_CHECK(vkQueueSubmit(mQueue, 1, &si, fence));
    VOX_VK_CHECK(vkWaitForFences(mDevice.get(), 1, &fence, VK_TRUE, UINT64_MAX));
}

namespace
{
// Memory properties an intent wants, and those it would rather avoid.
std::pair<VkMemoryPropertyFlags, VkMemoryPropertyFlags> memoryFlags(MemoryIntent intent)
{
    switch (intent)
    {
    case MemoryIntent::DeviceLocal: return {VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, 0};
    case MemoryIntent::Upload: return {VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT, VK_MEMORY_PROPERTY_HOST_CACHED_BIT};
    case MemoryIntent::Readback: return {VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_CACHED_BIT, 0};
    case MemoryIntent::Shared:
        return {VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT | VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT |
                    VK_MEMORY_PROPERTY_HOST_CACHED_BIT,
                0};
    }
    return {0, 0};
}
} // namespace

Buffer::Buffer(Context& ctx, VkDeviceSize size, VkBufferUsageFlags usage, MemoryIntent intent)
    : Buffer(ctx, size, usage, memoryFlags(intent).first, memoryFlags(intent).second)
{
}

Buffer::Buffer(Context& ctx, VkDeviceSize size, VkBufferUsageFlags usage, VkMemoryPropertyFlags want,
               VkMemoryPropertyFlags avoid)
    : mDevice(ctx.device()), mBuffer({ctx.device()}), mMemory({ctx.device()}), mSize(size)
{
    const VkDevice dev = ctx.device();
    VkBufferCreateInfo bi{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    bi.size = std::max<VkDeviceSize>(size, 4);
    bi.usage = usage;
    bi.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    VOX_VK_CHECK(vkCreateBuffer(dev, &bi, nullptr, mBuffer.out()));
    VkMemoryRequirements req;
    vkGetBufferMemoryRequirements(dev, mBuffer.get(), &req);
    uint32_t type;
    try
    {
        type = ctx.memoryType(req.memoryTypeBits, want, avoid);
    }
    catch (const Error&)
    {
        // Cached host memory is a preference (faster reads), not a need.
        if (!(want & VK_MEMORY_PROPERTY_HOST_CACHED_BIT))
            throw;
        type = ctx.memoryType(req.memoryTypeBits, want & ~VK_MEMORY_PROPERTY_HOST_CACHED_BIT);
    }
    VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    ai.allocationSize = req.size;
    ai.memoryTypeIndex = type;
    const VkResult r = vkAllocateMemory(dev, &ai, nullptr, mMemory.out());
    if (r == VK_ERROR_OUT_OF_DEVICE_MEMORY || r == VK_ERROR_OUT_OF_HOST_MEMORY)
        throw UnsupportedError("out of memory allocating " + std::to_string(req.size) + " bytes on '" +
                               ctx.info().name + "'");
    VOX_VK_CHECK(r);
    VOX_VK_CHECK(vkBindBufferMemory(dev, mBuffer.get(), mMemory.get(), 0));
    if (want & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT)
    {
        VOX_VK_CHECK(vkMapMemory(dev, mMemory.get(), 0, VK_WHOLE_SIZE, 0, &mMapped));
        VkPhysicalDeviceMemoryProperties mp;
        vkGetPhysicalDeviceMemoryProperties(ctx.physicalDevice(), &mp);
        mCoherent = mp.memoryTypes[type].propertyFlags & VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
    }
}

void Buffer::flush() const
{
    if (mMapped && !mCoherent)
    {
        VkMappedMemoryRange r{VK_STRUCTURE_TYPE_MAPPED_MEMORY_RANGE, nullptr, mMemory.get(), 0, VK_WHOLE_SIZE};
        VOX_VK_CHECK(vkFlushMappedMemoryRanges(mDevice, 1, &r));
    }
}

void Buffer::invalidate() const
{
    if (mMapped && !mCoherent)
    {
        VkMappedMemoryRange r{VK_STRUCTURE_TYPE_MAPPED_MEMORY_RANGE, nullptr, mMemory.get(), 0, VK_WHOLE_SIZE};
        VOX_VK_CHECK(vkInvalidateMappedMemoryRanges(mDevice, 1, &r));
    }
}

} // namespace vox::gpu
