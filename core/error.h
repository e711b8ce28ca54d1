#pragma once
// Errors carry the process exit code; cli::run is the one place that catches them.
#include <stdexcept>
#include <string>

namespace vox
{

// Fixed exit codes, listed in --help and the README.
enum class ExitCode : int
{
    Ok = 0,
    Usage = 1,        // bad command line or absurd option values
    Io = 2,           // a file could not be read or written
    InvalidInput = 3, // a mesh file is malformed or holds no usable triangle
    Runtime = 4,      // Vulkan or other run-time failure
    Unsupported = 5,  // the mode or grid is not supported on this device
    BatchFailed = 6,  // 'voxelize batch': some assets failed (each with its own code in the report)
    Differ = 7,       // 'voxelize compare': the two outputs differ
    // A bake stopped by SIGINT/SIGTERM/SIGHUP (core/cancel.h): the process then dies of that signal, so a
    // shell sees 128 + the signal's number; cli::run, called in-process, returns 128 + signal.
    Cancelled = 128,
};

class Error : public std::runtime_error
{
public:
    Error(ExitCode code, const std::string& message) : std::runtime_error(message), mCode(code) {}
    ExitCode code() const { return mCode; }

private:
    ExitCode mCode;
};

struct UsageError : Error
{
    explicit UsageError(const std::string& m) : Error(ExitCode::Usage, m) {}
};
struct IoError : Error
{
    explicit IoError(const std::string& m) : Error(ExitCode::Io, m) {}
};
struct InputError : Error
{
    explicit InputError(const std::string& m) : Error(ExitCode::InvalidInput, m) {}
};
struct RuntimeError : Error
{
    explicit RuntimeError(const std::string& m) : Error(ExitCode::Runtime, m) {}
};
struct UnsupportedError : Error
{
    explicit UnsupportedError(const std::string& m) : Error(ExitCode::Unsupported, m) {}
};

} // namespace vox
