// The one translation unit that compiles the single-header implementations (niagara's src/extern.cpp).
// Images are never decoded: voxelization needs geometry only. io/gltf_loader.cpp repeats the three TINYGLTF_NO_*
// switches, which change the TinyGLTF class itself; keep them the same in both.
#define TINYGLTF_IMPLEMENTATION
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>
