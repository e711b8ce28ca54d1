// .ply meshes through io::loadMesh, without and with attributes (io/ply_loader.cpp).
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const vox::fuzz::InputFiles files(data, size, "in.ply");
    vox::fuzz::checkMeshLoads(files.main());
    return 0;
}
