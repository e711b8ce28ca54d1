#pragma once
// Internal to bake/: the stages of bake::bake, which bake/batch.cpp runs on different threads for different assets
// (load on loader threads, voxelize on the one GPU worker, write on writer threads). bake() runs them in order, so a
// batch's outputs are the bytes of single runs by construction.
#include "bake/bake.h"
#include "core/attributes.h"
#include "core/distance.h"
#include "core/voxel_set.h"

#include <optional>

namespace vox::gpu
{
class Context;
class PipelinePool;
} // namespace vox::gpu

namespace vox::bake::detail
{

// Where the GPU stage gets its device. A single bake makes the Context on a thread while the mesh loads and frees it
// before the write; a batch keeps one Context and one pool of pipelines for all its assets.
class Device
{
public:
    virtual ~Device() = default;
    // The Context, and how long the caller waited for it (it may still be being made). Throws what making it threw.
    virtual gpu::Context& acquire(double& waitMs) = 0;
    // After the voxelization (a single bake frees the device's memory before the write).
    virtual void release() {}
    // Milliseconds making the Context took, for this asset's "startup_context" (0 when it was made for another).
    virtual double createMs() = 0;
    // Pipelines kept across assets, or null.
    virtual gpu::PipelinePool* pipelines() { return nullptr; }
};

// The checks before any work: the option rules, the output format (r.format), never overwriting an input.
void prepare(const Settings& settings, Result& r);

// Every input, in world space, sanitized (r.ms "load", r.sanitize, r.skippedPrimitives, warnings). Throws the
// loaders' errors, and InputError when no usable triangle is left.
Mesh loadInputs(const Settings& settings, Result& r);

struct Voxels
{
    VoxelSet set;
    VoxelAttributes attrs;
    std::optional<DistanceField> distance; // --sdf: the field instead of the set
};

// Grid placement, the pre-flight checks on it (writable, voxel budget), triangle setup, the voxelization (GPU through
// `device`, or the reference) and the attributes; r gets the grid, the counts and the stage times. Consumes the mesh.
// Polls for cancellation between stages (the caller holds the CancelScope). `device` may be null with --reference.
Voxels voxelize(const Settings& settings, const Hooks& hooks, Mesh&& mesh, Device* device, Result& r);

// The output's metadata and the write (r.ms "write"); consumes the voxels.
void write(const Settings& settings, Voxels&& voxels, Result& r);

} // namespace vox::bake::detail
