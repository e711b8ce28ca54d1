#pragma once
// Internal to io/: the one way io opens a file to read it, for meshes and voxel files alike. Only regular files are
// read: a FIFO would block forever, a device such as /dev/zero never ends, and a folder reads as garbage.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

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

// Asks for transparent huge pages under a large array about to be written (Linux's default THP mode is "madvise"):
// first touches of 4 KiB pages took 40% of the OBJ parse time of a 1M-triangle sphere in a VM, where each fault is
// costly. Only the 2 MiB-aligned interior of `bytes` from `data` is advised; a failure changes nothing but speed.
void adviseHugePages(const void* data, size_t bytes);

// A file that a mesh names (an OBJ material library, a glTF buffer), checked before anything opens it. The rule
// (README, "Inputs"): with every symbolic link resolved, it lies inside `folder`, the folder of the file that names
// it, or inside one of `allowedDirs`; and it is a regular file. So "../secret", "/etc/hostname", a link out of the
// folder, "." (the folder itself) or a FIFO are refused, however the name was spelled or percent-encoded.
struct Reference
{
    bool found = false;   // the name resolves to something that exists
    std::string resolved; // the canonical path, when found
    uint64_t size = 0;    // bytes, when a regular file
    std::string problem;  // empty when the file may be read; else why not, one phrase for a message
};
// `name` is relative to `folder` unless absolute. Never throws.
Reference resolveReference(const std::string& folder, const std::string& name,
                           const std::vector<std::string>& allowedDirs);

} // namespace vox::io::detail
