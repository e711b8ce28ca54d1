// Binary glTF through io::loadMesh; companion parts stand for external buffers a .glb may also name.
#include "fuzz_support.h"

#include "io/mesh_loader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    if (!vox::fuzz::startsWith(data, size, "glTF"))
        return -1;
    const vox::fuzz::InputFiles files(data, size, "in.glb");
    vox::fuzz::expectVoxError([&] { vox::fuzz::checkMesh(vox::io::loadMesh(files.main())); });
    return 0;
}
