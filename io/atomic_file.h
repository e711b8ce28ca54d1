#pragma once
// Writes a file under a temporary name in its destination folder and renames it into place only once it is
// complete, so a reader never sees a partial file and a failed write leaves an existing file untouched.
#include <cstddef>
#include <span>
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

    // The folder of the destination (symbolic links followed), which commit(), commitPair() and commitAll() change.
    std::string folder() const;

    const std::string& path() const { return mPath; }
    const std::string& tempPath() const { return mTempPath; }

private:
    friend void commitAll(std::span<AtomicFile* const> files);
    void flushBuffer();
    void closeQuietly();
    // The rename alone: no fsync of the folder.
    void renameIntoPlace();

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

// An advisory lock (flock) on a folder, held from construction to release() or destruction: exclusive while
// commitPair() replaces a pair of files in it, shared while a reader opens both files of a pair. flock locks belong to
// an open file description, so threads of one process exclude each other as processes do. Where the file system
// has no flock for folders (some network file systems), the lock holds nothing and says so through held().
class FolderLock
{
public:
    FolderLock(const std::string& folder, bool exclusive);
    ~FolderLock() { release(); }
    FolderLock(const FolderLock&) = delete;
    FolderLock& operator=(const FolderLock&) = delete;

    bool held() const { return mFd >= 0; }
    void release();

private:
    int mFd = -1;
};

// Renames `first`, then `second`, into place (both finished first) as one step for readers that hold a shared
// FolderLock on the folder of `second` while they open the two files: an exclusive FolderLock on that folder is
// held over the two renames, and SIGINT/SIGTERM/SIGHUP/SIGPIPE arriving meanwhile, in any thread, take effect only
// once both are done (the temporaries are then gone, the pair whole). A SIGKILL or a crash between the two renames
// still leaves `first` new and `second` old: readers must check that the two agree (the .nhdr records the size and a
// hash of its .raw). Throws IoError.
void commitPair(AtomicFile& first, AtomicFile& second);
// The same for any number of files, renamed in the order given, the lock on the folder of the last one: a .raw output
// with attribute volumes is up to three data files and three headers, the main header last. Throws IoError.
void commitAll(std::span<AtomicFile* const> files);

} // namespace vox::io
