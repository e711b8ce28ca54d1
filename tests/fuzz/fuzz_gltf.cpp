// glTF JSON through io::loadMesh, without and with attributes, with the external .bin buffers and images it names
// as companion parts (#@file b.bin).
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    if (vox::fuzz::startsWith(data, size, "glTF")) // fuzz_glb's
        return -1;
    const vox::fuzz::InputFiles files(data, size, "in.gltf");
    vox::fuzz::checkMeshLoads(files.main());
    return 0;
}
