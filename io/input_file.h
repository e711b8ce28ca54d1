#pragma once
// Internal to io/: the one way io opens a file to read it, for meshes and voxel files alike. Only regular files are
// read: a FIFO would block forever, a device such as /dev/zero never ends, and a folder reads as garbage.
#include <cstdint>
#include <cstdio>
#include <limits>
#include <string>
#include <string_view>

namespace vox::io::detail
{

// Read-only regular file with errno-based errors. The constructor opens without blocking (O_NONBLOCK, so a FIFO
// is refused instead of waiting for a writer) and throws IoError naming the path: missing, unreadable, a folder,
// or not a regular file (device, FIFO, socket).
class InFile
{
public:
    explicit InFile(const std::string& path);
    ~InFile();
    InFile(const InFile&) = delete;
    InFile& operator=(const InFile&) = delete;

    // The size when opened (fstat), in bytes.
    uint64_t size() const { return mSize; }
    // Reads exactly `size` bytes; throws InputError (truncated) or IoError (read error).
    void read(void* data, size_t size);
    // Reads up to `size` bytes, returns the count; throws IoError on a read error.
    size_t readSome(void* data, size_t size);
    std::FILE* handle() { return mFile; }

private:
    std::string mPath;
    std::FILE* mFile = nullptr;
    uint64_t mSize = 0;
};

// The whole file. Throws IoError as InFile does, and UnsupportedError before reading anything when the file is
// larger than maxBytes: "<path>: <size> bytes, over the limit of <maxBytes> bytes; raise it with <limitOption>".
// A file that grows while it is read is cut at the size it had when opened.
std::string readWholeFile(const std::string& path, uint64_t maxBytes = std::numeric_limits<uint64_t>::max(),
                          std::string_view limitOption = {});

} // namespace vox::io::detail
