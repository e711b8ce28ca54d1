#pragma once
// GPU voxelization by rasterization (the method of the seed article): each triangle is projected along its
// dominant axis onto an attachment-less render pass whose viewport is that face of the tile, and the
// fragment shader writes bit-packed occupancy. Large grids are split into tiles that fit the device.
#include "core/attributes.h"
#include "core/draw_plan.h"
#include "core/mesh.h"
#include "core/settings.h"
#include "core/triangle_setup.h"
#include "core/voxel_set.h"
#include "gpu/context.h"

#include <functional>
#include <string>
#include <vector>

namespace vox::gpu
{

// What the attribute pass (gpu/attribute_pass.h) reads besides the records: the mesh's materials, textures and
// corner data.
struct AttributeInput
{
    const Mesh* mesh = nullptr;                    // null: no attribute pass
    const std::vector<uint32_t>* source = nullptr; // record -> mesh triangle (null or empty: the identity)
    uint32_t mask = 0;                             // AttributeBits
};
class PipelinePool; // gpu/pipelines.h

struct GpuOptions
{
    Mode mode = Mode::Auto;
    std::string device;
    bool validation = false;
    // Upper bound on a tile's voxels per axis (0 = as large as the device allows). Tests use small tiles.
    int maxTileDim = 0;
    // Brick compaction on the GPU before readback (shaders/compact.comp): Auto = on real GPUs, where only the
    // non-empty bricks should cross the bus; off on CPU devices (lavapipe), where device memory is host
    // memory and the host scans the tile in place faster than a compute pass lists it.
    enum class Compaction
    {
        Auto,
        On,
        Off
    } compaction = Compaction::Auto;
    // Upper bound on the bricks a tile's compaction may list (0 = as many as the tile has, within the storage
    // range); a tile with more comes back whole. Tests force that path with a small value.
    uint64_t maxCompactBricks = 0;
    // Bricks the host-visible readback of compacted tiles holds at first; it grows to what a tile needs. Tests
    // use a small value to exercise the growth.
    uint64_t initialReadbackBricks = uint64_t(1) << 16;
    // Hybrid pipeline (exact modes): a tile's triangles whose dominant-projection bounding box covers at most
    // this many of the tile's pixels go through a compute pass (shaders/voxelize_small.comp) instead of the
    // rasterizer; the voxels are the same either way. 0 = rasterize every triangle; -1 = the default
    // (kAutoSmallArea); at most kMaxSmallArea (larger values are clamped). none and msaa always rasterize.
    int smallTriangleArea = -1;
    // Called after each drawn tile with (tiles done, tiles to draw); empty = silent. Between tiles the loop also
    // polls for cancellation (core/cancel.h) and throws CancelledError.
    std::function<void(uint32_t, uint32_t)> progress;
    // --attributes: computed by the attribute pass after each tile's occupancy (exact modes), when the device and
    // the data allow it (GpuResult::attributeObstacle says why not).
    AttributeInput attributes;
    // Auto: the pass on GPUs, none on CPU devices (the caller runs the CPU rule); Gpu: the pass wherever it can run,
    // else UnsupportedError; Cpu: no pass.
    AttributeDevice attributeDevice = AttributeDevice::Auto;
    // Voxels one attribute pass accumulates at most (0: as many as one storage binding holds). Tests use small
    // values to run a tile's draws over several windows.
    uint64_t maxAttributeSlots = 0;
    // The attribute pass as on a GPU on any device: uploads through staging buffers, finished values read back
    // through a readback buffer of attributeReadbackBytes (0: 32 MiB), a chunk at a time. Tests run that path on
    // lavapipe, with a small chunk.
    bool attributeStaging = false;
    uint64_t attributeReadbackBytes = 0;
    // Pipelines kept across calls on the same Context (a batch, bake/batch.h); null: built for this call alone.
    // The voxels are the same either way.
    PipelinePool* pipelinePool = nullptr;
};

struct GpuTimings
{
    double startupMs = 0;   // instance, device, pipelines
    double contextMs = 0;   //   of which: instance and device (0 when the caller made the Context)
    double pipelinesMs = 0; //   of which: pipeline creation (from the pipeline cache when warm)
    double binMs = 0;       // triangles to tiles, tile lists split between the compute pass and the rasterizer
    double uploadMs = 0;    // triangle records and tile lists to the device
    double voxelizeMs = 0;  // host wall time of the tile passes (clear, draw, copy)
    double gpuMs = 0;       // GPU timestamps around the draws (0 if the device has no timestamps)
    double readbackMs = 0;  // brick extraction from the read-back tiles
    double attributesMs = 0; // the attribute pass: numbering, draws, finishing, CPU recomputation
};

struct GpuResult
{
    VoxelSet set;
    Mode mode = Mode::Edge; // the mode actually run (Auto resolved)
    uint32_t samples = 1;
    std::string deviceName;
    std::string deviceDriver;
    uint64_t tiles = 0;      // tiles in the grid
    uint32_t tilesDrawn = 0; // tiles with at least one triangle
    uint32_t validationErrors = 0;
    int smallTriangleArea = 0;   // the hybrid threshold used (options resolved)
    uint64_t computeEntries = 0; // (tile, triangle) pairs voxelized by the compute pass
    uint64_t rasterEntries = 0;  // (tile, triangle) pairs rasterized
    // With GpuOptions::attributes: the attributes of `set` (mask 0 when the pass did not run, and attributeObstacle
    // says why when it could not), the voxels recomputed by the CPU rule, the attribute pass's windows.
    VoxelAttributes attributes;
    std::string attributeObstacle;
    uint64_t attributeRecomputed = 0;
    uint64_t attributeWindows = 0;
    GpuTimings timings;
};

// Throws UnsupportedError when the mode or grid cannot run on the device, RuntimeError on Vulkan failures,
// CancelledError when a cancellation was requested.
GpuResult voxelize(const std::vector<TriSetup>& tris, const GridSpec& grid, const GpuOptions& options);
// The same on a Context made beforehand (from contextOptions(options)), e.g. while the mesh was loading; its
// creation time is then the caller's to report (timings.contextMs stays 0).
GpuResult voxelize(Context& ctx, const std::vector<TriSetup>& tris, const GridSpec& grid, const GpuOptions& options);
// The device and validation settings of `options`, for a Context.
ContextOptions contextOptions(const GpuOptions& options);

// Resolves Auto and checks that `mode` can run on `info`; throws UnsupportedError naming the device and
// the modes it has otherwise.
Mode resolveMode(Mode mode, const DeviceInfo& info);

// The hybrid threshold `requested` (GpuOptions::smallTriangleArea) resolves to for `mode`.
int resolveSmallTriangleArea(int requested, Mode mode);

// "none, msaa (4x), edge" for a device.
std::string availableModes(const DeviceInfo& info);

} // namespace vox::gpu
