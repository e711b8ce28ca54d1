#pragma once
// The command line in-process, for the cli_* suites.
#include "cli/cli.h"

#include <string>
#include <vector>

namespace vox::test
{

// cli::run on "voxelize" + args; returns its exit code.
inline int runCli(std::vector<std::string> args)
{
    args.insert(args.begin(), "voxelize");
    std::vector<char*> argv;
    for (auto& a : args)
        argv.push_back(a.data());
    return vox::cli::run(int(argv.size()), argv.data());
}

} // namespace vox::test
