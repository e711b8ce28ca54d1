#include "core/printable.h"

#include <algorithm>
#include <cstdint>

namespace vox
{

namespace
{

// Length of the well-formed UTF-8 sequence at text[i] (RFC 3629: no overlong forms, no surrogates, at most
// U+10FFFF) and its code point, or 0 when the byte there does not start one.
size_t utf8Length(std::string_view text, size_t i, uint32_t& codePoint)
{
    const auto byte = [&](size_t k) { return uint8_t(text[k]); };
    const uint8_t b0 = byte(i);
    size_t n = 0;
    uint32_t c = 0;
    uint32_t min = 0;
    if (b0 >= 0xC2 && b0 <= 0xDF)
    {
        n = 2;
        c = b0 & 0x1F;
        min = 0x80;
    }
    else if (b0 >= 0xE0 && b0 <= 0xEF)
    {
        n = 3;
        c = b0 & 0x0F;
        min = 0x800;
    }
    else if (b0 >= 0xF0 && b0 <= 0xF4)
    {
        n = 4;
        c = b0 & 0x07;
        min = 0x10000;
    }
    else
        return 0;
    if (i + n > text.size())
        return 0;
    for (size_t k = 1; k < n; ++k)
    {
        if ((byte(i + k) & 0xC0) != 0x80)
            return 0;
        c = c << 6 | (byte(i + k) & 0x3F);
    }
    if (c < min || c > 0x10FFFF || (c >= 0xD800 && c < 0xE000))
        return 0;
    codePoint = c;
    return n;
}

// Characters that change how a terminal shows what follows: C1 controls (xterm reads U+009B as CSI), line and
// paragraph separators, and the bidirectional marks, embeddings, overrides and isolates ("Trojan Source",
// CVE-2021-42574).
bool isFormatting(uint32_t c)
{
    return (c >= 0x80 && c <= 0x9F) || c == 0x200E || c == 0x200F || (c >= 0x2028 && c <= 0x202E) ||
           (c >= 0x2066 && c <= 0x2069) || c == 0x061C;
}

void appendHex(std::string& out, uint8_t b)
{
    static const char kDigits[] = "0123456789abcdef";
    out += "\\x";
    out += kDigits[b >> 4];
    out += kDigits[b & 15];
}

} // namespace

std::string printable(std::string_view text, size_t maxBytes)
{
    std::string out;
    out.reserve(std::min(text.size(), maxBytes) + 16);
    size_t i = 0;
    while (i < text.size())
    {
        const uint8_t b = uint8_t(text[i]);
        size_t n = 1;
        uint32_t c = b;
        if (b >= 0x80)
            n = utf8Length(text, i, c);
        if (i + std::max<size_t>(n, 1) > maxBytes)
            break;
        if (b == '\n')
            out += "\\n";
        else if (b == '\r')
            out += "\\r";
        else if (b == '\t')
            out += "\\t";
        else if (b < 0x20 || b == 0x7F || n == 0)
            appendHex(out, b);
        else if (n > 1 && isFormatting(c))
            for (size_t k = 0; k < n; ++k)
                appendHex(out, uint8_t(text[i + k]));
        else
            out.append(text.substr(i, n));
        i += std::max<size_t>(n, 1);
    }
    if (i < text.size())
        out += "... (" + std::to_string(text.size() - i) + " more bytes)";
    return out;
}

} // namespace vox
