/// @file
/// @brief Entry point: hands the arguments to the CLI.
#include "engine/cli/cli.h"

#include <iostream>
#include <unistd.h>

int main(int argc, char** argv) {
    std::vector<std::string> args(argv + 1, argv + argc);
    return rf::cli::runCli(args, std::cout, std::cerr, ::isatty(2) != 0);
}
