#pragma once
// Writes a file under a temporary name in its destination folder and renames it into place only once it is
// complete, so a reader never sees a partial file and a failed write leaves an existing file untouched.
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace vox::io
{

class AtomicFile
{
public:
    // Creates ".<name>.tmp.XXXXXX" beside `path`, with the permissions the destination has (if it exists) or
    // 0666 less the umask. Throws IoError naming `path`, the folder and strerror.
    explicit AtomicFile(std::string path);
    // Removes the temporary unless commit() succeeded.
    ~AtomicFile();
    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;

    // Buffered; throws IoError (ENOSPC, EIO, ...).
    void write(const void* data, size_t size);
    void write(std::string_view text) { write(text.data(), text.size()); }

    // Flushes, fsyncs and closes the temporary, checking every step; afterwards the temporary is complete.
    // Throws IoError.
    void finish();
    // Renames the finished temporary onto the destination (finishing it first if needed). Throws IoError.
    void commit();

    const std::string& path() const { return mPath; }
    const std::string& tempPath() const { return mTempPath; }

private:
    void flushBuffer();
    void closeQuietly();

    std::string mPath;   // as given (messages)
    std::string mTarget; // mPath with symbolic links followed: the file the rename replaces
    std::string mTempPath;
    int mSlot = -1; // signal-cleanup slot
    int mFd = -1;
    std::vector<char> mBuffer;
    size_t mUsed = 0;
    bool mFinished = false;
    bool mCommitted = false;
};

} // namespace vox::io
