#include "gpu/pipeline_cache.h"

#include <spdlog/spdlog.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include <unistd.h>

namespace vox::gpu
{

namespace
{
std::string cacheDir()
{
    if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg)
        return std::string(xdg) + "/voxelize";
    if (const char* home = std::getenv("HOME"); home && *home)
        return std::string(home) + "/.cache/voxelize";
    return {};
}
} // namespace

PipelineCache::PipelineCache(Context& ctx) : mDevice(ctx.device()), mCache({ctx.device()})
{
    VkPhysicalDeviceProperties p;
    vkGetPhysicalDeviceProperties(ctx.physicalDevice(), &p);
    const std::string dir = cacheDir();
    std::vector<char> data;
    if (!dir.empty())
    {
        char name[96];
        std::snprintf(name, sizeof name, "pipelines-%04x-%04x-%08x.bin", p.vendorID, p.deviceID, p.driverVersion);
        mPath = dir + "/" + name;
        std::ifstream in(mPath, std::ios::binary);
        if (in)
            data.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
    VkPipelineCacheCreateInfo ci{VK_STRUCTURE_TYPE_PIPELINE_CACHE_CREATE_INFO};
    ci.initialDataSize = data.size();
    ci.pInitialData = data.empty() ? nullptr : data.data();
    if (vkCreatePipelineCache(mDevice, &ci, nullptr, mCache.out()) != VK_SUCCESS)
    {
        // Rejected data: start empty.
        ci.initialDataSize = 0;
        ci.pInitialData = nullptr;
        VOX_VK_CHECK(vkCreatePipelineCache(mDevice, &ci, nullptr, mCache.out()));
        data.clear();
    }
    mLoadedBytes = data.size();
    spdlog::debug("pipeline cache {}: {} bytes loaded", mPath, mLoadedBytes);
}

// Saves the cache if it grew; the handle's owner then destroys it.
PipelineCache::~PipelineCache()
{
    if (!mCache)
        return;
    size_t size = 0;
    if (!mPath.empty() && vkGetPipelineCacheData(mDevice, mCache.get(), &size, nullptr) == VK_SUCCESS &&
        size != mLoadedBytes)
    {
        std::vector<char> data(size);
        if (vkGetPipelineCacheData(mDevice, mCache.get(), &size, data.data()) == VK_SUCCESS)
        {
            std::error_code ec;
            std::filesystem::create_directories(std::filesystem::path(mPath).parent_path(), ec);
            // Write beside and rename: concurrent runs never see a half-written cache.
            const std::string tmp = mPath + ".tmp." + std::to_string(::getpid());
            std::ofstream out(tmp, std::ios::binary);
            out.write(data.data(), std::streamsize(size));
            out.close();
            if (out && std::rename(tmp.c_str(), mPath.c_str()) == 0)
                spdlog::debug("pipeline cache {}: {} bytes saved", mPath, size);
            else
                std::remove(tmp.c_str());
        }
    }
}

} // namespace vox::gpu
