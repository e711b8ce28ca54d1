#include "io/atomic_file.h"

#include "core/cancel.h"
#include "core/error.h"
#include "io/voxel_io.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>

#include <csignal>

#include <fcntl.h>
#include <sched.h>
#include <stdlib.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

namespace vox::io
{

namespace
{

constexpr size_t kBufferSize = size_t(1) << 20;

std::string errnoText(int err)
{
    return std::strerror(err);
}

// The process umask, read from /proc so that no other thread ever sees a temporarily changed umask (the
// umask(0)/umask(old) dance would); falls back to that dance only where /proc is missing.
mode_t processUmask()
{
    static mode_t mask = 022;
    static std::once_flag once;
    std::call_once(once,
                   []
                   {
                       std::ifstream status("/proc/self/status");
                       std::string line;
                       while (std::getline(status, line))
                           if (line.rfind("Umask:", 0) == 0)
                           {
                               mask = mode_t(std::strtoul(line.c_str() + 6, nullptr, 8)) & 0777;
                               return;
                           }
                       const mode_t old = ::umask(022);
                       ::umask(old);
                       mask = old & 0777;
                   });
    return mask;
}

std::string folderOf(const std::string& path)
{
    std::string dir = std::filesystem::path(path).parent_path().string();
    return dir.empty() ? std::string(".") : dir;
}

// Temporaries that a signal handler removes: fixed slots, since a handler may not allocate or lock. A slot is
// free (0), being filled (2) or holds a path (1); atomics (lock-free, so a handler may read them) let writers on
// several threads claim slots without taking each other's, and a handler, on any thread, never reads a half-copied
// path.
constexpr int kSlots = 32;
char gTempSlots[kSlots][4096];
std::atomic<int> gTempUsed[kSlots];

int registerTemp(const std::string& path)
{
    if (path.size() >= sizeof gTempSlots[0])
        return -1;
    for (int i = 0; i < kSlots; ++i)
    {
        int expected = 0;
        if (gTempUsed[i].compare_exchange_strong(expected, 2, std::memory_order_acquire))
        {
            std::memcpy(gTempSlots[i], path.c_str(), path.size() + 1);
            gTempUsed[i].store(1, std::memory_order_release);
            return i;
        }
    }
    return -1;
}

void unregisterTemp(int slot)
{
    if (slot >= 0)
        gTempUsed[slot].store(0, std::memory_order_release);
}

// Six characters from [A-Za-z0-9], as mkstemp uses; from getentropy, falling back to the clock and a counter.
std::string randomSuffix()
{
    static const char kChars[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789";
    static std::atomic<uint64_t> counter{0};
    unsigned char bytes[6];
    if (::getentropy(bytes, sizeof bytes) != 0)
    {
        uint64_t x = uint64_t(std::chrono::steady_clock::now().time_since_epoch().count()) ^
                     (counter.fetch_add(1) * 0x9E3779B97F4A7C15ull) ^ uint64_t(::getpid());
        for (unsigned char& b : bytes)
        {
            b = uint8_t(x);
            x = x >> 8 | x << 56;
        }
    }
    std::string out;
    for (unsigned char b : bytes)
        out += kChars[b % 62];
    return out;
}

// A commitPair() is between its two renames: a signal then is only recorded, and commitPair raises it again once
// the pair is whole. Lock-free atomics, so the handler may touch them. gHandling closes the race with a handler
// already running in another thread when the commit starts (each side writes its flag, then reads the other's).
static_assert(std::atomic<int>::is_always_lock_free);
std::atomic<int> gInPairCommit{0};
std::atomic<int> gDeferredSignal{0};
std::atomic<int> gHandling{0};

// During a bake that polls for cancellation (core/cancel.h), the first SIGINT/SIGTERM/SIGHUP only asks it to
// stop between units of work: it unwinds, and the temporaries go with their owners (no pair commit runs inside
// such a bake: the write comes after it). Otherwise, or at a second signal, the temporaries are removed here and
// the process dies of the signal.
void removeTempsAndReraise(int sig)
{
    if (sig != SIGPIPE && requestCancel(sig))
        return;
    gHandling.store(1);
    if (gInPairCommit.load())
    {
        gDeferredSignal.store(sig);
        return;
    }
    for (int i = 0; i < kSlots; ++i)
        if (gTempUsed[i].load(std::memory_order_acquire) == 1)
            ::unlink(gTempSlots[i]);
    ::signal(sig, SIG_DFL);
    ::raise(sig);
}

// Once any handler has run (gHandling), the process is ending: that handler either removes the temporaries and dies
// of the signal, or it found a pair commit under way and deferred. This waits for the second case and acts for it.
[[noreturn]] void dieOfDeferredSignal()
{
    gInPairCommit.store(0);
    int sig;
    while ((sig = gDeferredSignal.exchange(0)) == 0)
        ::sched_yield();
    removeTempsAndReraise(sig);
    std::abort(); // not reached: the default action of these signals ends the process
}

// Defers SIGINT/SIGTERM/SIGHUP/SIGPIPE while alive (see gInPairCommit); a deferred one ends the process once the
// scope is left. Each side stores its flag before it loads the other's, so a handler racing with either end is
// seen by one of them.
class SignalDeferral
{
public:
    SignalDeferral()
    {
        gInPairCommit.store(1);
        if (gHandling.load())
            dieOfDeferredSignal();
    }
    ~SignalDeferral()
    {
        gInPairCommit.store(0);
        if (gHandling.load())
            dieOfDeferredSignal();
    }
    SignalDeferral(const SignalDeferral&) = delete;
    SignalDeferral& operator=(const SignalDeferral&) = delete;
};

void syncFolder(const std::string& folder)
{
    // Makes renames durable; a failure here cannot undo them, so it is not an error.
    const int dirFd = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dirFd >= 0)
    {
        ::fsync(dirFd);
        ::close(dirFd);
    }
}

// The file a write to `path` must replace: symbolic links followed, so writing through a link updates its
// target instead of replacing the link with a file.
std::string resolveLinks(const std::string& path)
{
    std::filesystem::path p(path);
    std::error_code ec;
    for (int hops = 0; hops < 40 && std::filesystem::is_symlink(std::filesystem::symlink_status(p, ec)); ++hops)
    {
        const std::filesystem::path t = std::filesystem::read_symlink(p, ec);
        if (ec)
            break;
        p = t.is_absolute() ? t : p.parent_path() / t;
    }
    return p.string();
}

} // namespace

void removeTemporariesOnSignal()
{
    for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGPIPE})
        ::signal(sig, removeTempsAndReraise);
}

AtomicFile::AtomicFile(std::string path) : mPath(std::move(path)), mTarget(resolveLinks(mPath))
{
    // Renaming over a device, FIFO or socket would replace it (as root, /dev/stdout itself); refuse instead.
    struct stat existing
    {
    };
    if (::stat(mTarget.c_str(), &existing) == 0 && !S_ISREG(existing.st_mode))
        throw IoError(mPath + ": not a regular file (a directory, device, FIFO or socket); outputs are written "
                              "to regular files only");
    const std::filesystem::path p(mTarget);
    const std::string dir = folderOf(mTarget);
    const std::string name = p.filename().string();
    if (name.empty() || name == "." || name == "..")
        throw IoError(mPath + ": not a file name");

    // Like mkostemp, but the name is registered for the signal handler before the file exists: creating a file
    // takes tens of microseconds on a journaling file system, and a signal arriving meanwhile is handled when
    // open() returns, so registering after it (as before) leaked one temporary in ~50 SIGTERMs.
    for (int attempt = 0;; ++attempt)
    {
        const std::string candidate = (std::filesystem::path(dir) / ("." + name + ".tmp." + randomSuffix())).string();
        mSlot = registerTemp(candidate);
        mFd = ::open(candidate.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
        if (mFd >= 0)
        {
            mTempPath = candidate;
            break;
        }
        const int err = errno;
        unregisterTemp(mSlot);
        mSlot = -1;
        if (err != EEXIST || attempt == 99)
            throw IoError(mPath + ": cannot create a file in '" + dir + "': " + errnoText(err));
    }

    // mkstemp creates 0600; the result should look like any other file the user writes, and replacing a file
    // should not change who may read it.
    struct stat st
    {
    };
    const mode_t mode =
        (::stat(mTarget.c_str(), &st) == 0 && S_ISREG(st.st_mode)) ? (st.st_mode & 07777) : (0666 & ~processUmask());
    if (::fchmod(mFd, mode) != 0)
    {
        const int err = errno;
        closeQuietly();
        ::unlink(mTempPath.c_str());
        throw IoError(mPath + ": cannot set permissions of '" + mTempPath + "': " + errnoText(err));
    }
    mBuffer.resize(kBufferSize);
}

AtomicFile::~AtomicFile()
{
    closeQuietly();
    if (!mCommitted && !mTempPath.empty())
        ::unlink(mTempPath.c_str());
    unregisterTemp(mSlot);
}

void AtomicFile::closeQuietly()
{
    if (mFd >= 0)
    {
        ::close(mFd);
        mFd = -1;
    }
}

void AtomicFile::flushBuffer()
{
    const char* p = mBuffer.data();
    size_t left = mUsed;
    while (left > 0)
    {
        const ssize_t n = ::write(mFd, p, left);
        if (n < 0)
        {
            if (errno == EINTR)
                continue;
            const int err = errno;
            throw IoError(mPath + ": write failed: " + errnoText(err));
        }
        p += n;
        left -= size_t(n);
    }
    mUsed = 0;
}

void AtomicFile::write(const void* data, size_t size)
{
    if (mFd < 0 || mFinished)
        throw IoError(mPath + ": write after the file was closed");
    const char* p = static_cast<const char*>(data);
    while (size > 0)
    {
        const size_t n = std::min(size, mBuffer.size() - mUsed);
        std::memcpy(mBuffer.data() + mUsed, p, n);
        mUsed += n;
        p += n;
        size -= n;
        if (mUsed == mBuffer.size())
            flushBuffer();
    }
}

void AtomicFile::finish()
{
    if (mFinished)
        return;
    if (mFd < 0)
        throw IoError(mPath + ": file is not open");
    flushBuffer();
    // fsync before rename: otherwise a crash soon after the rename can leave an empty file under the final name
    // on file systems that delay allocation.
    if (::fsync(mFd) != 0 && errno != EINVAL)
    {
        const int err = errno;
        throw IoError(mPath + ": write failed: " + errnoText(err));
    }
    const int fd = mFd;
    mFd = -1;
    if (::close(fd) != 0)
    {
        const int err = errno;
        throw IoError(mPath + ": write failed: " + errnoText(err));
    }
    mFinished = true;
    mBuffer.clear();
    mBuffer.shrink_to_fit();
}

void AtomicFile::renameIntoPlace()
{
    if (::rename(mTempPath.c_str(), mTarget.c_str()) != 0)
    {
        const int err = errno;
        throw IoError(mPath + ": cannot rename '" + mTempPath + "' into place: " + errnoText(err));
    }
    mCommitted = true;
    unregisterTemp(mSlot);
    mSlot = -1;
}

void AtomicFile::commit()
{
    finish();
    renameIntoPlace();
    syncFolder(folder());
}

std::string AtomicFile::folder() const
{
    return folderOf(mTarget);
}

FolderLock::FolderLock(const std::string& folder, bool exclusive)
{
    mFd = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (mFd < 0)
        return;
    int rc;
    do
        rc = ::flock(mFd, exclusive ? LOCK_EX : LOCK_SH);
    while (rc != 0 && errno == EINTR);
    if (rc != 0)
        release(); // no flock here (ENOLCK, EOPNOTSUPP, EBADF on NFS): unlocked, as before
}

void FolderLock::release()
{
    if (mFd >= 0)
    {
        ::close(mFd); // closing the only descriptor of the description releases the flock
        mFd = -1;
    }
}

void commitAll(std::span<AtomicFile* const> files)
{
    if (files.empty())
        return;
    // The slow part, fsyncing every file, before the lock: the critical section is the renames.
    for (AtomicFile* f : files)
        f->finish();
    {
        const FolderLock lock(files.back()->folder(), true);
        const SignalDeferral deferral;
        for (AtomicFile* f : files)
            f->renameIntoPlace();
    }
    std::vector<std::string> synced;
    for (AtomicFile* f : files)
    {
        std::string folder = f->folder();
        if (std::find(synced.begin(), synced.end(), folder) != synced.end())
            continue;
        syncFolder(folder);
        synced.push_back(std::move(folder));
    }
}

void commitPair(AtomicFile& first, AtomicFile& second)
{
    AtomicFile* const files[] = {&first, &second};
    commitAll(files);
}

} // namespace vox::io
