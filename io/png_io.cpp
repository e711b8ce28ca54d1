// PNG output of the preview pictures (core/preview.h) through stb_image_write (Debian's libstb compiles the
// implementation), whose zlib stream depends only on the pixels: same picture, same bytes.
#include "io/atomic_file.h"
#include "io/png_io.h"
#include "core/error.h"

#include <stb_image_write.h>

namespace vox::io
{

void writePng(const std::string& path, const Image& image)
{
    std::string bytes;
    const auto sink = [](void* context, void* data, int size)
    { static_cast<std::string*>(context)->append(static_cast<const char*>(data), size_t(size)); };
    if (!stbi_write_png_to_func(sink, &bytes, image.width, image.height, 3, image.rgb.data(), image.width * 3))
        throw RuntimeError(path + ": stb_image_write could not encode the PNG");
    AtomicFile file(path);
    file.write(bytes);
    file.commit();
}

} // namespace vox::io
