#include "io/file_digest.h"

#include "io/input_file.h"

#include <array>

namespace vox::io
{

uint64_t fileDigest(const std::vector<std::string>& paths)
{
    constexpr uint64_t kPrime = 1099511628211ull;
    uint64_t h = 14695981039346656037ull;
    std::array<unsigned char, 1 << 16> buf;
    for (const std::string& path : paths)
    {
        detail::InFile in(path);
        for (int b = 0; b < 8; ++b)
            h = (h ^ ((in.size() >> (8 * b)) & 0xFF)) * kPrime;
        while (const size_t n = in.readSome(buf.data(), buf.size()))
            for (size_t i = 0; i < n; ++i)
                h = (h ^ buf[i]) * kPrime;
    }
    return h;
}

} // namespace vox::io
