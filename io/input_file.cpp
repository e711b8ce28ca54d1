#include "io/input_file.h"

#include "core/error.h"
#include "core/printable.h"

#include <cerrno>
#include <climits>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

namespace vox::io::detail
{

InFile::InFile(const std::string& path) : mPath(path)
{
    // O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer forever. It changes nothing for a
    // regular file, the only kind read past the fstat below. O_NOCTTY: a terminal device never becomes ours.
    const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
    if (fd < 0)
    {
        const int err = errno;
        throw IoError(printable(path) + ": cannot open: " + std::strerror(err));
    }
    struct stat st
    {
    };
    if (::fstat(fd, &st) != 0)
    {
        const int err = errno;
        ::close(fd);
        throw IoError(printable(path) + ": cannot stat: " + std::strerror(err));
    }
    if (S_ISDIR(st.st_mode))
    {
        ::close(fd);
        throw IoError(printable(path) + ": is a directory, not a file");
    }
    if (!S_ISREG(st.st_mode))
    {
        ::close(fd);
        throw IoError(printable(path) + ": not a regular file (a device, FIFO or socket); only regular files are read");
    }
    mFile = ::fdopen(fd, "rb");
    if (!mFile)
    {
        const int err = errno;
        ::close(fd);
        throw IoError(printable(path) + ": cannot open: " + std::strerror(err));
    }
    mSize = uint64_t(st.st_size);
}

InFile::~InFile()
{
    if (mFile)
        std::fclose(mFile);
}

size_t InFile::readSome(void* data, size_t size)
{
    const size_t n = std::fread(data, 1, size, mFile);
    if (n < size && std::ferror(mFile))
    {
        const int err = errno;
        throw IoError(printable(mPath) + ": read failed: " + std::strerror(err));
    }
    return n;
}

void InFile::read(void* data, size_t size)
{
    if (readSome(data, size) != size)
        throw InputError(printable(mPath) + ": unexpected end of file (truncated?)");
}

void adviseHugePages(const void* data, size_t bytes)
{
    constexpr uintptr_t kHuge = uintptr_t(2) << 20;
    if (bytes < 4 * kHuge)
        return;
    const uintptr_t begin = (reinterpret_cast<uintptr_t>(data) + kHuge - 1) & ~(kHuge - 1);
    const uintptr_t end = (reinterpret_cast<uintptr_t>(data) + bytes) & ~(kHuge - 1);
    if (end > begin)
        madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
}

std::string readWholeFile(const std::string& path, uint64_t maxBytes, std::string_view limitOption)
{
    InFile in(path);
    if (in.size() > maxBytes)
        throw UnsupportedError(printable(path) + ": " + std::to_string(in.size()) + " bytes, over the limit of " +
                               std::to_string(maxBytes) + " bytes" +
                               (limitOption.empty() ? std::string() : "; raise it with " + std::string(limitOption)));
    // Sized from fstat, so the read allocates once; a file that shrank meanwhile is just shorter.
    std::string bytes;
    bytes.reserve(size_t(in.size()));
    adviseHugePages(bytes.data(), bytes.capacity());
    bytes.resize(size_t(in.size()));
    const size_t n = in.readSome(bytes.data(), bytes.size());
    bytes.resize(n);
    return bytes;
}

namespace
{

// realpath(3): every symbolic link, "." and ".." resolved; empty (errno set) when the path does not exist.
std::string canonical(const std::string& path)
{
    std::unique_ptr<char, decltype(&std::free)> real(::realpath(path.c_str(), nullptr), &std::free);
    return real ? std::string(real.get()) : std::string();
}

bool inside(const std::string& path, const std::string& root)
{
    if (root.empty())
        return false;
    if (path == root)
        return true;
    const size_t n = root.back() == '/' ? root.size() : root.size() + 1;
    return path.size() > n && path.compare(0, root.size(), root) == 0 && path[n - 1] == '/';
}

} // namespace

Reference resolveReference(const std::string& folder, const std::string& name,
                           const std::vector<std::string>& allowedDirs)
{
    Reference ref;
    const std::string base = folder.empty() ? std::string(".") : folder;
    const std::filesystem::path candidate =
        std::filesystem::path(name).is_absolute() ? std::filesystem::path(name) : std::filesystem::path(base) / name;
    ref.resolved = canonical(candidate.string());
    if (ref.resolved.empty())
    {
        const int err = errno;
        ref.problem =
            err == ENOENT || err == ENOTDIR ? "not found" : std::string("cannot resolve: ") + std::strerror(err);
        return ref;
    }
    ref.found = true;
    const std::string home = canonical(base);
    bool allowed = inside(ref.resolved, home);
    for (const std::string& dir : allowedDirs)
        allowed = allowed || inside(ref.resolved, canonical(dir));
    if (!allowed)
    {
        ref.problem = "it resolves to '" + ref.resolved + "', outside the folder '" + (home.empty() ? base : home) +
                      "' of the file that names it (allow another folder with --allow-dir)";
        return ref;
    }
    struct stat st
    {
    };
    if (::stat(ref.resolved.c_str(), &st) != 0)
    {
        const int err = errno;
        ref.problem = std::string("cannot stat: ") + std::strerror(err);
        return ref;
    }
    if (!S_ISREG(st.st_mode))
    {
        ref.problem = S_ISDIR(st.st_mode)
                          ? "it is a folder, not a file"
                          : "not a regular file (a device, FIFO or socket); only regular files are read";
        return ref;
    }
    ref.size = uint64_t(st.st_size);
    return ref;
}

} // namespace vox::io::detail
