#pragma once
// Standard base64 (RFC 4648, with padding), for the data: URIs the tests and the fuzz seeds write. Header-only, so
// the fuzz build (which has no GoogleTest and no test_support) shares it.
#include <cstdint>
#include <string>

namespace vox::test
{

inline std::string base64(const std::string& in)
{
    static const char* kDigits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    for (size_t i = 0; i < in.size(); i += 3)
    {
        uint32_t n = uint32_t(uint8_t(in[i])) << 16;
        if (i + 1 < in.size())
            n |= uint32_t(uint8_t(in[i + 1])) << 8;
        if (i + 2 < in.size())
            n |= uint8_t(in[i + 2]);
        out += kDigits[(n >> 18) & 63];
        out += kDigits[(n >> 12) & 63];
        out += i + 1 < in.size() ? kDigits[(n >> 6) & 63] : '=';
        out += i + 2 < in.size() ? kDigits[n & 63] : '=';
    }
    return out;
}

} // namespace vox::test
