#pragma once
// The GPU distance pass (--sdf-on gpu, shaders/distance.comp): the band's squared distances of core/distance.cpp
// computed on the device, one workgroup per (tile, triangle) pair with 64-bit atomicMin into the touched bricks, then
// packed to the band's voxels (distance_pack.comp), in windows of touched bricks that fit one storage binding; the
// host makes the band's bricks from them as from its own (signedDistance with a BandDevice), while the inside rule
// runs on the CPU.
#include "core/distance.h"
#include "gpu/context.h"
#include "gpu/pipelines.h"

#include <string>

namespace vox::gpu
{

// Why the distance pass cannot run `in` on `info` ("" when it can): a missing device feature, or triangles or pairs
// over one storage binding.
std::string distancePassObstacle(const DeviceInfo& info, size_t triangles);

// The pass on one context; run() is a BandDevice's run.
class DistancePass
{
public:
    // `maxWindowBricks`: touched bricks one window holds at most (0: as many as a binding and 1 GiB allow; tests
    // set a few to split slabs over windows). `staged`: go through device-local memory, staging and read-back
    // buffers even on a CPU device, whose memory is the host's (tests run a GPU's path on lavapipe so).
    explicit DistancePass(Context& ctx, size_t maxWindowBricks = 0, bool staged = false);
    void run(const BandDeviceInput& in, const BandDevice::Done& done);

    struct Timings
    {
        double uploadMs = 0, deviceMs = 0, hostMs = 0; // host: making the bricks (the done callbacks)
        uint32_t windows = 0;
        uint64_t values = 0; // band voxels packed
    };
    const Timings& timings() const { return mTimings; }

private:
    struct Buffers;
    uint32_t runWindow(const BandDeviceInput& in, size_t begin, size_t end, bool direct, Buffers& b,
                       VkDescriptorSet distanceSet, VkDescriptorSet packSet);

    Context& mCtx;
    size_t mMaxWindowBricks;
    bool mStaged;
    ComputeProgram mProgram, mPack;
    Timings mTimings;
};

} // namespace vox::gpu
