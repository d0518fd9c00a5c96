/// @file
/// @brief The sbatch scripts of a graph run as parts (`rangeflow submit --slurm`): one job
/// array per split phase, one job for the final part. Text only: submitting is the caller's.
#pragma once

#include "engine/run_part.h"

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace rf::cli {

/// What every task of a split run runs, and asks of Slurm.
struct SlurmTaskSpec {
    std::string rangeflow;                 ///< absolute path of the binary (shared file system)
    std::vector<std::string> runArgs;      ///< "run", GRAPH, flags; without --part
    std::filesystem::path workDir;         ///< absolute, shared by every task
    std::filesystem::path submitDir;       ///< where the tasks start (relative paths in --var)
    int cpus = 1;                          ///< --cpus-per-task, and the run's --threads
    std::uint64_t memoryBytes = 0;         ///< the run's --memory
    std::vector<std::string> sbatchOptions;  ///< the user's, one #SBATCH line each, after ours
};

/// One phase's tasks: K of `count` for K in `tasks` (ascending), or the final part.
struct PhaseTasks {
    PartPhase phase = PartPhase::Inputs;
    int count = 1;
    std::vector<int> tasks;
};

/// What Slurm should give a task of --memory `memoryBytes`: the budget bounds the whole
/// process's RSS, and the cgroup also charges the page cache of the files the task writes, so
/// a quarter more (at least 64 MiB), in MiB.
std::uint64_t slurmMemoryMiB(std::uint64_t memoryBytes);

/// `--array=1,3,4` style list of the tasks.
std::string arrayList(const std::vector<int>& tasks);

/// The script of one phase: #SBATCH lines (job name, array, CPUs, memory, output per task,
/// working directory, the user's options), then exec of `rangeflow run ... --part`.
std::string slurmScript(const SlurmTaskSpec& spec, const PhaseTasks& phase);

/// `text` quoted for /bin/sh.
std::string shellQuoted(const std::string& text);

} // namespace rf::cli
