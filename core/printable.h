#pragma once
// Text from a file, made safe for a one-line message on a terminal. Anything a mesh or voxel file holds (names,
// URIs, a parser's echo of a bad line) may reach stderr; raw, it could move the cursor, retitle or reprogram the
// user's terminal (ESC, BEL, 8-bit CSI), reorder what is shown (bidirectional controls), break the message into
// lines, or fill the screen (a corrupt 1 MB data: URI echoed whole).
#include <cstddef>
#include <string>
#include <string_view>

namespace vox
{

// The longest text that printable() keeps by default, in bytes of its input: long enough for any path or name,
// short enough that an error stays one readable line.
constexpr size_t kPrintableBytes = 1024;

// `text` with every byte that a terminal could act on escaped, cut after `maxBytes` input bytes:
// - \n, \r and \t become "\n", "\r", "\t"; other C0 controls and DEL become "\xNN";
// - bytes that are not well-formed UTF-8 become "\xNN" each;
// - well-formed UTF-8 passes through, except C1 controls (U+0080..U+009F, which some terminals take for ESC
//   sequences), line and paragraph separators and bidirectional formatting characters, whose bytes are escaped;
// - past `maxBytes` input bytes (never inside a character), "... (N more bytes)" ends the text, N counting the
//   input bytes left out.
// Backslashes are kept as they are (Windows paths use them): the result is for people to read, not to parse back.
std::string printable(std::string_view text, size_t maxBytes = kPrintableBytes);

} // namespace vox
