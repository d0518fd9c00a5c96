/// @file
/// @brief What the CLI tests share: running rangeflow in the test process, or the real binary as a
/// child process (so it can be killed), and reading what a run left behind.
#pragma once

#include "engine/cli/cli.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace rf::test {

/// The exit code and standard error of one rangeflow command run in the test process.
struct CliResult {
    int code = 0;
    std::string err;
};

inline CliResult runCliInProcess(const std::vector<std::string>& args) {
    std::ostringstream out, err;
    const int code = rf::cli::runCli(args, out, err);
    return {code, err.str()};
}

/// runCliInProcess, failing the test with the command's stderr when it exits non-zero.
inline int runRangeflow(const std::vector<std::string>& args) {
    const CliResult result = runCliInProcess(args);
    if (result.code != 0) FAIL_CHECK(result.err);
    return result.code;
}

/// Starts RANGEFLOW_BINARY with `args`, its stderr (and stdout, if `outFile` is given) to files.
inline pid_t spawnRangeflow(const std::vector<std::string>& args,
                            const std::filesystem::path& errFile,
                            const std::filesystem::path& outFile = {}) {
    const pid_t pid = ::fork();
    if (pid == 0) {
        if (!std::freopen(errFile.c_str(), "w", stderr)) std::_Exit(126);
        if (!outFile.empty() && !std::freopen(outFile.c_str(), "w", stdout)) std::_Exit(126);
        std::vector<char*> argv;
        std::string binary = RANGEFLOW_BINARY;
        argv.push_back(binary.data());
        std::vector<std::string> copy = args;
        for (auto& a : copy) argv.push_back(a.data());
        argv.push_back(nullptr);
        ::execv(binary.c_str(), argv.data());
        std::_Exit(127);
    }
    REQUIRE(pid > 0);
    return pid;
}

/// Exit status, or 128 + the signal that ended it.
inline int waitExit(pid_t pid) {
    int status = 0;
    REQUIRE(::waitpid(pid, &status, 0) == pid);
    if (WIFEXITED(status)) return WEXITSTATUS(status);
    return 128 + WTERMSIG(status);
}

/// File name → bytes of every file in `dir` and its sub-directories (relative names).
inline std::map<std::string, std::string> outputFiles(const std::filesystem::path& dir) {
    std::map<std::string, std::string> files;
    if (!std::filesystem::exists(dir)) return files;
    for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
        if (e.is_regular_file())
            files[std::filesystem::relative(e.path(), dir).string()] = readFileBytes(e.path());
    return files;
}

inline std::string graphPath(const std::string& name) {
    return std::string(RANGEFLOW_SOURCE_DIR) + "/graphs/" + name;
}

/// One node's entry of the work directory's metrics.json (null if there is none).
inline nlohmann::json nodeMetrics(const std::filesystem::path& work, const std::string& id) {
    const auto metrics = nlohmann::json::parse(readFileBytes(work / "metrics.json"));
    for (const auto& n : metrics["nodes"])
        if (n["id"] == id) return n;
    return {};
}

} // namespace rf::test
