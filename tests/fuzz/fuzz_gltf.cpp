// glTF JSON through io::loadMesh, with the external .bin buffers it names as companion parts (#@file b.bin).
#include "fuzz_support.h"

#include "io/mesh_loader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    if (vox::fuzz::startsWith(data, size, "glTF")) // fuzz_glb's
        return -1;
    const vox::fuzz::InputFiles files(data, size, "in.gltf");
    vox::fuzz::expectVoxError([&] { vox::fuzz::checkMesh(vox::io::loadMesh(files.main())); });
    return 0;
}
