// OBJ through io::loadMesh, with the .mtl files it names as companion parts (#@file m.mtl).
#include "fuzz_support.h"

#include "io/mesh_loader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const vox::fuzz::InputFiles files(data, size, "in.obj");
    vox::fuzz::expectVoxError([&] { vox::fuzz::checkMesh(vox::io::loadMesh(files.main())); });
    return 0;
}
