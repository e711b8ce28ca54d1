#pragma once
// A VkPipelineCache persisted under $XDG_CACHE_HOME/voxelize (else ~/.cache/voxelize), one file per device
// and driver, so pipelines compile once per machine. Any failure to read or write it only costs start-up
// time: it never fails a run. The driver validates the data's header, so a stale or corrupt file is ignored.
#include "gpu/context.h"

#include <string>

namespace vox::gpu
{

class PipelineCache
{
public:
    explicit PipelineCache(Context& ctx);
    ~PipelineCache(); // saves the cache if it grew
    PipelineCache(const PipelineCache&) = delete;
    PipelineCache& operator=(const PipelineCache&) = delete;

    VkPipelineCache handle() const { return mCache.get(); }
    bool loaded() const { return mLoadedBytes > 0; }

private:
    VkDevice mDevice;
    PipelineCacheHandle mCache;
    std::string mPath;
    size_t mLoadedBytes = 0;
};

} // namespace vox::gpu
