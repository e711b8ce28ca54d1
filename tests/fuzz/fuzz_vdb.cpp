// 'voxelize info' on a .vdb: io::readVoxels, then the digest and a round trip (fuzz_support.cpp).
#include "fuzz_support.h"

#include "io/voxel_io.h"

#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    if (!vox::fuzz::startsWith(data, size, std::string_view("\x20\x42\x44\x56\0\0\0\0", 8))) // OPENVDB_MAGIC
        return -1;
    const vox::fuzz::InputFiles files(data, size, "in.vdb");
    vox::fuzz::expectVoxError([&] { vox::fuzz::checkVoxelFile(vox::io::readVoxels(files.main())); });
    return 0;
}
