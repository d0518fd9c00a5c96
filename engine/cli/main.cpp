/// @file
/// @brief Entry point: hands the arguments to the CLI.
#include "engine/cli/cli.h"

#include <cstdlib>
#include <cstring>
#include <iostream>
#include <string>
#include <unistd.h>

namespace {

/// glibc reads its malloc tunables only at start-up, so the process re-executes itself once with
/// transparent huge pages enabled for the heap: tile buffers then fault in 2 MiB at a time
/// instead of 4 KiB (measured: the barrier graph on an 18000x3200 scan, 6.9 s -> 4.7 s).
/// RANGEFLOW_NO_REEXEC=1 turns this off.
void reexecWithHugePages(char** argv) {
    if (const char* off = std::getenv("RANGEFLOW_NO_REEXEC"); off && *off) return;
    const char* tunables = std::getenv("GLIBC_TUNABLES");
    if (tunables && std::strstr(tunables, "glibc.malloc.hugetlb")) return;
    const std::string original = tunables ? tunables : "";
    std::string value = "glibc.malloc.hugetlb=1";
    if (!original.empty()) value = original + ":" + value;
    if (setenv("GLIBC_TUNABLES", value.c_str(), 1) != 0) return;
    execv("/proc/self/exe", argv);
    // exec failed: carry on without huge pages, environment as it was
    if (original.empty()) unsetenv("GLIBC_TUNABLES");
    else setenv("GLIBC_TUNABLES", original.c_str(), 1);
}

} // namespace

int main(int argc, char** argv) {
    reexecWithHugePages(argv);
    std::vector<std::string> args(argv + 1, argv + argc);
    return rf::cli::runCli(args, std::cout, std::cerr, ::isatty(2) != 0);
}
