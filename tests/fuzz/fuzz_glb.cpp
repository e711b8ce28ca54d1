// Binary glTF through io::loadMesh, without and with attributes; companion parts stand for external buffers and
// images a .glb may also name.
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    if (!vox::fuzz::startsWith(data, size, "glTF"))
        return -1;
    const vox::fuzz::InputFiles files(data, size, "in.glb");
    vox::fuzz::checkMeshLoads(files.main());
    return 0;
}
