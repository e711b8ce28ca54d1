#include "gpu/pipelines.h"

#include "gpu/pipeline_cache.h"

#include "spirv/compact_comp.h"
#include "spirv/distance_comp.h"
#include "spirv/distance_pack_comp.h"
#include "spirv/attributes_comp.h"
#include "spirv/attributes_finish_comp.h"
#include "spirv/voxelize_frag.h"
#include "spirv/voxelize_geom.h"
#include "spirv/voxelize_small_comp.h"
#include "spirv/voxelize_vert.h"

#include <chrono>
#include <future>
#include <initializer_list>
#include <vector>

namespace vox::gpu
{

namespace
{
template <size_t N> ShaderModule createModule(VkDevice dev, const uint32_t (&code)[N])
{
    VkShaderModuleCreateInfo ci{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
    ci.codeSize = sizeof code;
    ci.pCode = code;
    ShaderModule module({dev});
    VOX_VK_CHECK(vkCreateShaderModule(dev, &ci, nullptr, module.out()));
    return module;
}

template <size_t N>
void createCompute(VkDevice dev, VkPipelineCache cache, const uint32_t (&code)[N], VkPipelineLayout layout,
                   Pipeline& out, const VkSpecializationInfo* spec = nullptr)
{
    const ShaderModule module = createModule(dev, code);
    VkComputePipelineCreateInfo ci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
    ci.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
    ci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
    ci.stage.module = module.get();
    ci.stage.pName = "main";
    ci.stage.pSpecializationInfo = spec;
    ci.layout = layout;
    VOX_VK_CHECK(vkCreateComputePipelines(dev, cache, 1, &ci, nullptr, out.out()));
}

// A set layout of buffer bindings 0..N-1.
template <size_t N>
void createSetLayout(VkDevice dev, const VkDescriptorType (&types)[N], const VkShaderStageFlags (&stages)[N],
                     SetLayout& setLayout)
{
    VkDescriptorSetLayoutBinding bindings[N];
    for (uint32_t b = 0; b < N; ++b)
        bindings[b] = {b, types[b], 1, stages[b], nullptr};
    VkDescriptorSetLayoutCreateInfo si{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
    si.bindingCount = uint32_t(N);
    si.pBindings = bindings;
    setLayout = SetLayout({dev});
    VOX_VK_CHECK(vkCreateDescriptorSetLayout(dev, &si, nullptr, setLayout.out()));
}

// A pipeline layout over `sets` with one push-constant range.
void createPipelineLayout(VkDevice dev, std::initializer_list<VkDescriptorSetLayout> sets, VkPushConstantRange push,
                          PipelineLayout& layout)
{
    VkPipelineLayoutCreateInfo li{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
    li.setLayoutCount = uint32_t(sets.size());
    li.pSetLayouts = sets.begin();
    li.pushConstantRangeCount = 1;
    li.pPushConstantRanges = &push;
    layout = PipelineLayout({dev});
    VOX_VK_CHECK(vkCreatePipelineLayout(dev, &li, nullptr, layout.out()));
}

// A set layout of buffer bindings 0..N-1 and a pipeline layout over it with one push-constant range.
template <size_t N>
void createLayout(VkDevice dev, const VkDescriptorType (&types)[N], const VkShaderStageFlags (&stages)[N],
                  VkPushConstantRange push, SetLayout& setLayout, PipelineLayout& layout)
{
    createSetLayout(dev, types, stages, setLayout);
    createPipelineLayout(dev, {setLayout.get()}, push, layout);
}
} // namespace

int shaderMode(Mode m)
{
    switch (m)
    {
    case Mode::None: return VOX_MODE_NONE;
    case Mode::Msaa: return VOX_MODE_MSAA;
    case Mode::Hw: return VOX_MODE_HW;
    default: return VOX_MODE_EDGE;
    }
}

namespace
{
// A compute program of N storage buffers (bindings 0..N-1) and `pushBytes` of push constants.
template <size_t N, size_t C>
ComputeProgram computeProgram(Context& ctx, const uint32_t (&code)[C], uint32_t pushBytes)
{
    const VkDevice dev = ctx.device();
    VkDescriptorType types[N];
    VkShaderStageFlags stages[N];
    for (size_t b = 0; b < N; ++b)
    {
        types[b] = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
        stages[b] = VK_SHADER_STAGE_COMPUTE_BIT;
    }
    ComputeProgram p;
    createLayout(dev, types, stages, {VK_SHADER_STAGE_COMPUTE_BIT, 0, pushBytes}, p.setLayout, p.layout);
    PipelineCache cache(ctx);
    p.pipeline = Pipeline({dev});
    createCompute(dev, cache.handle(), code, p.layout.get(), p.pipeline);
    return p;
}
} // namespace

ComputeProgram distanceProgram(Context& ctx)
{
    return computeProgram<VOX_SDF_BINDINGS>(ctx, k_distance_comp, sizeof(shader::SdfPushConstants));
}

ComputeProgram distancePackProgram(Context& ctx)
{
    return computeProgram<VOX_PACK_BINDINGS>(ctx, k_distance_pack_comp, sizeof(shader::SdfPackPushConstants));
}

Pipelines::Pipelines(Context& ctx, Mode mode, uint32_t samples, uint32_t viewport, PipelineSet build)
    : mViewport(viewport)
{
    const VkDevice dev = ctx.device();
    createLayouts(dev);

    VkSubpassDescription subpass{};
    subpass.pipelineBindPoint = VK_PIPELINE_BIND_POINT_GRAPHICS;
    VkRenderPassCreateInfo rpi{VK_STRUCTURE_TYPE_RENDER_PASS_CREATE_INFO};
    rpi.subpassCount = 1;
    rpi.pSubpasses = &subpass;
    mRenderPass = RenderPass({dev});
    VOX_VK_CHECK(vkCreateRenderPass(dev, &rpi, nullptr, mRenderPass.out()));
    VkFramebufferCreateInfo fbi{VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO};
    fbi.renderPass = mRenderPass.get();
    fbi.width = viewport;
    fbi.height = viewport;
    fbi.layers = 1;
    mFramebuffer = Framebuffer({dev});
    VOX_VK_CHECK(vkCreateFramebuffer(dev, &fbi, nullptr, mFramebuffer.out()));

    // Only the pipelines this run uses, compiled concurrently (a CPU driver compiles on the calling thread; the
    // pipeline cache is internally synchronized).
    PipelineCache cache(ctx);
    mRaster = Pipeline({dev});
    mSmall = Pipeline({dev});
    mCompact = Pipeline({dev});
    mAttributes = Pipeline({dev});
    mAttrFinish = Pipeline({dev});
    // The attribute pass's workgroup: one SIMD row of a CPU device (lavapipe runs 8 invocations at once), so a
    // triangle of a few pixels does not step through idle invocations; 64 on a GPU.
    mAttrGroupSize = ctx.info().type == "cpu" ? 8 : 64;
    const int32_t attrSpec[2] = {shaderMode(mode), int32_t(mAttrGroupSize)};
    const VkSpecializationMapEntry attrEntries[2] = {{VOX_SPEC_MODE, 0, 4}, {VOX_SPEC_ATTR_GROUP, 4, 4}};
    const VkSpecializationInfo attrInfo{2, attrEntries, sizeof attrSpec, attrSpec};
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<std::future<void>> builds;
    if (build.raster)
        builds.push_back(std::async(std::launch::async, [&] { createRaster(dev, cache.handle(), mode, samples); }));
    if (build.attributes)
        builds.push_back(std::async(std::launch::async, [&] {
            createCompute(dev, cache.handle(), k_attributes_comp, mAttrLayout.get(), mAttributes, &attrInfo);
        }));
    if (build.attributes)
        builds.push_back(std::async(std::launch::async, [&] {
            createCompute(dev, cache.handle(), k_attributes_finish_comp, mAttrLayout.get(), mAttrFinish);
        }));
    if (build.small)
        builds.push_back(std::async(std::launch::async, [&] {
            createCompute(dev, cache.handle(), k_voxelize_small_comp, mTileLayout.get(), mSmall);
        }));
    if (build.compact)
        builds.push_back(std::async(std::launch::async, [&] {
            createCompute(dev, cache.handle(), k_compact_comp, mCompactLayout.get(), mCompact);
        }));
    for (auto& b : builds)
        b.wait();
    for (auto& b : builds)
        b.get(); // rethrows the first failure
    mBuildMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void Pipelines::createLayouts(VkDevice dev)
{
    // One layout for the rasterizer and the small-triangle compute pass; the bits are written by the fragment
    // stage and the compute pass only.
    const VkShaderStageFlags tileStages[3] = {kTileStages, kTileStages,
                                              VK_SHADER_STAGE_FRAGMENT_BIT | VK_SHADER_STAGE_COMPUTE_BIT};
    createLayout(dev, kTileBindings, tileStages, {kTileStages, 0, sizeof(shader::TilePushConstants)},
                 mTileSetLayout, mTileLayout);
    const VkShaderStageFlags compactStages[2] = {VK_SHADER_STAGE_COMPUTE_BIT, VK_SHADER_STAGE_COMPUTE_BIT};
    createLayout(dev, kCompactBindings, compactStages,
                 {VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(shader::CompactPushConstants)}, mCompactSetLayout,
                 mCompactLayout);
    VkShaderStageFlags attrStages[VOX_ATTR_BINDINGS];
    for (auto& st : attrStages)
        st = VK_SHADER_STAGE_COMPUTE_BIT;
    createSetLayout(dev, kAttrBindings, attrStages, mAttrSetLayout);
    createPipelineLayout(
        dev, {mTileSetLayout.get(), mAttrSetLayout.get()},
        {VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(shader::TilePushConstants) + sizeof(shader::AttrPushConstants)},
        mAttrLayout);
}

void Pipelines::createRaster(VkDevice dev, VkPipelineCache cache, Mode mode, uint32_t samples)
{
    const ShaderModule vs = createModule(dev, k_voxelize_vert);
    const ShaderModule gs = createModule(dev, k_voxelize_geom);
    const ShaderModule fs = createModule(dev, k_voxelize_frag);
    const int32_t specData[2] = {shaderMode(mode), int32_t(samples)};
    const VkSpecializationMapEntry specEntries[2] = {{VOX_SPEC_MODE, 0, 4}, {VOX_SPEC_SAMPLES, 4, 4}};
    const VkSpecializationInfo spec{2, specEntries, sizeof(specData), specData};
    VkPipelineShaderStageCreateInfo stages[3]{};
    const VkShaderStageFlagBits stageBits[3] = {VK_SHADER_STAGE_VERTEX_BIT, VK_SHADER_STAGE_GEOMETRY_BIT,
                                                VK_SHADER_STAGE_FRAGMENT_BIT};
    const VkShaderModule modules[3] = {vs.get(), gs.get(), fs.get()};
    for (int i = 0; i < 3; ++i)
    {
        stages[i].sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
        stages[i].stage = stageBits[i];
        stages[i].module = modules[i];
        stages[i].pName = "main";
        stages[i].pSpecializationInfo = &spec;
    }
    // Vertex pulling: one point per triangle, the geometry stage reads its record.
    VkPipelineVertexInputStateCreateInfo vin{VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO};
    VkPipelineInputAssemblyStateCreateInfo ia{VK_STRUCTURE_TYPE_PIPELINE_INPUT_ASSEMBLY_STATE_CREATE_INFO};
    ia.topology = VK_PRIMITIVE_TOPOLOGY_POINT_LIST;
    const VkViewport viewport{0, 0, float(mViewport), float(mViewport), 0, 1};
    const VkRect2D scissor{{0, 0}, {mViewport, mViewport}};
    VkPipelineViewportStateCreateInfo vp{VK_STRUCTURE_TYPE_PIPELINE_VIEWPORT_STATE_CREATE_INFO};
    vp.viewportCount = 1;
    vp.pViewports = &viewport;
    vp.scissorCount = 1;
    vp.pScissors = &scissor;
    VkPipelineRasterizationStateCreateInfo rs{VK_STRUCTURE_TYPE_PIPELINE_RASTERIZATION_STATE_CREATE_INFO};
    rs.polygonMode = VK_POLYGON_MODE_FILL;
    rs.cullMode = VK_CULL_MODE_NONE;
    rs.lineWidth = 1.0f;
    VkPipelineRasterizationConservativeStateCreateInfoEXT cons{
        VK_STRUCTURE_TYPE_PIPELINE_RASTERIZATION_CONSERVATIVE_STATE_CREATE_INFO_EXT};
    if (mode == Mode::Hw)
    {
        cons.conservativeRasterizationMode = VK_CONSERVATIVE_RASTERIZATION_MODE_OVERESTIMATE_EXT;
        cons.extraPrimitiveOverestimationSize = 0.0f;
        rs.pNext = &cons;
    }
    VkPipelineMultisampleStateCreateInfo ms{VK_STRUCTURE_TYPE_PIPELINE_MULTISAMPLE_STATE_CREATE_INFO};
    ms.rasterizationSamples = VkSampleCountFlagBits(samples);
    VkGraphicsPipelineCreateInfo gpi{VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO};
    gpi.stageCount = 3;
    gpi.pStages = stages;
    gpi.pVertexInputState = &vin;
    gpi.pInputAssemblyState = &ia;
    gpi.pViewportState = &vp;
    gpi.pRasterizationState = &rs;
    gpi.pMultisampleState = &ms;
    gpi.layout = mTileLayout.get();
    gpi.renderPass = mRenderPass.get();
    VOX_VK_CHECK(vkCreateGraphicsPipelines(dev, cache, 1, &gpi, nullptr, mRaster.out()));
}

const Pipelines& PipelinePool::get(Context& ctx, Mode mode, uint32_t samples, uint32_t viewport, PipelineSet need)
{
    for (auto it = mEntries.begin(); it != mEntries.end(); ++it)
    {
        const PipelineSet& b = it->built;
        if (it->mode != mode || it->samples != samples || it->viewport != viewport)
            continue;
        if ((need.raster && !b.raster) || (need.small && !b.small) || (need.compact && !b.compact) ||
            (need.attributes && !b.attributes))
        {
            need = {true, true, need.compact || b.compact, need.attributes || b.attributes}; // rebuilt below with
                                                                                           // what both needed
            mEntries.erase(it);
            break;
        }
        mEntries.splice(mEntries.begin(), mEntries, it);
        ++mHits;
        return *mEntries.front().pipelines;
    }
    const PipelineSet build{true, true, need.compact, need.attributes};
    mEntries.push_front(
        {mode, samples, viewport, build, std::make_unique<Pipelines>(ctx, mode, samples, viewport, build)});
    ++mBuilds;
    while (mEntries.size() > std::max<size_t>(mCapacity, 1))
        mEntries.pop_back();
    return *mEntries.front().pipelines;
}

} // namespace vox::gpu
