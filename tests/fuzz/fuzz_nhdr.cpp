// 'voxelize info' on a .nhdr and the .raw it names as a companion part (#@file in.raw).
#include "fuzz_support.h"

#include "io/voxel_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    if (!vox::fuzz::startsWith(data, size, "NRRD"))
        return -1;
    const vox::fuzz::InputFiles files(data, size, "in.nhdr");
    vox::fuzz::expectVoxError([&] { vox::fuzz::checkVoxelFile(vox::io::readVoxels(files.main())); });
    return 0;
}
