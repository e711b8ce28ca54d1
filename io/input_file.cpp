#include "io/input_file.h"

#include "core/error.h"
#include "core/printable.h"

#include <cerrno>
#include <cstring>

#include <fcntl.h>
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

std::string readWholeFile(const std::string& path, uint64_t maxBytes, std::string_view limitOption)
{
    InFile in(path);
    if (in.size() > maxBytes)
        throw UnsupportedError(printable(path) + ": " + std::to_string(in.size()) + " bytes, over the limit of " +
                               std::to_string(maxBytes) + " bytes" +
                               (limitOption.empty() ? std::string() : "; raise it with " + std::string(limitOption)));
    // Sized from fstat, so the read allocates once; a file that shrank meanwhile is just shorter.
    std::string bytes(size_t(in.size()), '\0');
    const size_t n = in.readSome(bytes.data(), bytes.size());
    bytes.resize(n);
    return bytes;
}

} // namespace vox::io::detail
