#include "cli/cli.h"

int main(int argc, char** argv)
{
    return vox::cli::run(argc, argv);
}
