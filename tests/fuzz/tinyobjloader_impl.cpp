// Debian ships tinyobjloader compiled (gcc, no sanitizers, no coverage), so the OBJ and MTL parser itself would be
// invisible to ASan and to libFuzzer's guidance. The package's header holds the same implementation: compiled here
// into every fuzz target, its definitions take precedence over libtinyobjloader.so's, which voxio still links.
#define TINYOBJLOADER_IMPLEMENTATION
#include <tiny_obj_loader.h>
