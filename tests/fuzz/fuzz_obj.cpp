// OBJ through io::loadMesh, without and with attributes, with the .mtl and texture files it names as companion
// parts (#@file m.mtl).
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const vox::fuzz::InputFiles files(data, size, "in.obj");
    vox::fuzz::checkMeshLoads(files.main());
    return 0;
}
