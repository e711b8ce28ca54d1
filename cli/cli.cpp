#include "cli/cli.h"

namespace vox::cli
{
int run(int, char**)
{
    return 4; // replaced by the real command line
}
} // namespace vox::cli
