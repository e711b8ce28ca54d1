#pragma once
// The one header through which Vulkan comes into the project.
#include "core/error.h"

#include <vulkan/vulkan.h>

#include <string>

namespace vox::gpu
{

const char* resultName(VkResult r);

[[noreturn]] void throwVkError(const char* call, const char* file, int line, VkResult r);

} // namespace vox::gpu

// Always on, also in Release: throws vox::RuntimeError naming the call, file, line and VkResult.
#define VOX_VK_CHECK(call)                                                                                             \
    do                                                                                                                 \
    {                                                                                                                  \
        const VkResult voxResult_ = (call);                                                                            \
        if (voxResult_ != VK_SUCCESS)                                                                                  \
            ::vox::gpu::throwVkError(#call, __FILE__, __LINE__, voxResult_);                                           \
    } while (0)
