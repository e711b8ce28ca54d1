#include "cli/cli.h"
#include "core/cancel.h"

#include <csignal>

int main(int argc, char** argv)
{
    const int code = vox::cli::run(argc, argv);
    // A bake stopped by a signal has unwound and removed its temporaries; now die of that signal, so the parent
    // (a shell, make, a scheduler) sees it as usual (128 + N in a shell).
    if (const int sig = vox::cancelRequested())
    {
        std::signal(sig, SIG_DFL);
        std::raise(sig);
    }
    return code;
}
