#pragma once
// Command-buffer helpers the GPU passes share.
#include "gpu/vk.h"
#include "gpu/vk_handle.h"

#include <cstddef>

namespace vox::gpu
{

inline void memoryBarrier(VkCommandBuffer cmd, VkPipelineStageFlags srcStages, VkAccessFlags src,
                          VkPipelineStageFlags dstStages, VkAccessFlags dst)
{
    const VkMemoryBarrier b{VK_STRUCTURE_TYPE_MEMORY_BARRIER, nullptr, src, dst};
    vkCmdPipelineBarrier(cmd, srcStages, dstStages, 0, 1, &b, 0, nullptr, 0, nullptr);
}

// Copies `region` of `src` into the host-visible `dst` and makes it visible to the host once the submit is done.
inline void copyToHost(VkCommandBuffer cmd, VkBuffer src, VkBuffer dst, const VkBufferCopy& region)
{
    vkCmdCopyBuffer(cmd, src, dst, 1, &region);
    memoryBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_HOST_BIT,
                  VK_ACCESS_HOST_READ_BIT);
}

// Stages that write a tile's buffers: the compute pass and the fragment stage.
inline constexpr VkPipelineStageFlags kWriters =
    VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT;

// Points bindings 0..N-1 of `set` at `buffers`.
template <size_t N>
void writeSet(VkDevice dev, VkDescriptorSet set, const VkDescriptorType (&types)[N],
              const VkDescriptorBufferInfo (&buffers)[N])
{
    VkWriteDescriptorSet writes[N];
    for (uint32_t b = 0; b < N; ++b)
    {
        writes[b] = {VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
        writes[b].dstSet = set;
        writes[b].dstBinding = b;
        writes[b].descriptorCount = 1;
        writes[b].descriptorType = types[b];
        writes[b].pBufferInfo = &buffers[b];
    }
    vkUpdateDescriptorSets(dev, uint32_t(N), writes, 0, nullptr);
}

// One descriptor set of `layout` holding `buffers` storage buffers, from a pool of its own (into `pool`).
inline VkDescriptorSet allocateSet(VkDevice dev, VkDescriptorSetLayout layout, uint32_t buffers, DescriptorPool& pool)
{
    const VkDescriptorPoolSize size{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, buffers};
    VkDescriptorPoolCreateInfo dpi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    dpi.maxSets = 1;
    dpi.poolSizeCount = 1;
    dpi.pPoolSizes = &size;
    pool = DescriptorPool({dev});
    VOX_VK_CHECK(vkCreateDescriptorPool(dev, &dpi, nullptr, pool.out()));
    VkDescriptorSetAllocateInfo dsa{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
    dsa.descriptorPool = pool.get();
    dsa.descriptorSetCount = 1;
    dsa.pSetLayouts = &layout;
    VkDescriptorSet set = VK_NULL_HANDLE;
    VOX_VK_CHECK(vkAllocateDescriptorSets(dev, &dsa, &set));
    return set;
}

} // namespace vox::gpu
