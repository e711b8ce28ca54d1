// 'voxelize info' on a .vox file (issue 12): io::readVoxels, then the digest and a round trip.
#include "fuzz_support.h"

#include "io/voxel_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    if (!vox::fuzz::startsWith(data, size, "VOX "))
        return -1;
    const vox::fuzz::InputFiles files(data, size, "in.vox");
    vox::fuzz::expectVoxError([&] { vox::fuzz::checkVoxelFile(vox::io::readVoxels(files.main())); });
    return 0;
}
