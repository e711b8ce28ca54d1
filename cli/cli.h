#pragma once
// The whole command line as a function, so tests can call it in-process.

namespace vox::cli
{

// Parses argv, runs the command and returns the process exit code (see vox::ExitCode). Never throws.
int run(int argc, char** argv);

} // namespace vox::cli
