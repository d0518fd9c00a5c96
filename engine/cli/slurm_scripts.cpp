/// @file
/// @brief sbatch script text for the phases of a split run.
#include "engine/cli/slurm_scripts.h"

#include <algorithm>

namespace rf::cli {

std::uint64_t slurmMemoryMiB(std::uint64_t memoryBytes) {
    constexpr std::uint64_t kMiB = 1ull << 20;
    const std::uint64_t margin = std::max<std::uint64_t>(memoryBytes / 4, 64 * kMiB);
    return (memoryBytes + margin + kMiB - 1) / kMiB;
}

std::string arrayList(const std::vector<int>& tasks) {
    std::string list;
    for (int t : tasks) list += (list.empty() ? "" : ",") + std::to_string(t);
    return list;
}

std::string shellQuoted(const std::string& text) {
    std::string quoted = "'";
    for (char c : text) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return quoted + "'";
}

std::string slurmScript(const SlurmTaskSpec& spec, const PhaseTasks& phase) {
    const std::string word(phaseWord(phase.phase));
    const bool isArray = phase.phase != PartPhase::Final;
    const std::filesystem::path logs = spec.workDir / "slurm";
    std::string s = "#!/bin/bash\n";
    s += "# rangeflow submit: the " + word + " phase of a split run (README, \"Running as "
         "parts\").\n";
    s += "#SBATCH --job-name=rangeflow-" + word + "\n";
    if (isArray) s += "#SBATCH --array=" + arrayList(phase.tasks) + "\n";
    s += "#SBATCH --ntasks=1\n";
    s += "#SBATCH --cpus-per-task=" + std::to_string(spec.cpus) + "\n";
    s += "#SBATCH --mem=" + std::to_string(slurmMemoryMiB(spec.memoryBytes)) + "M\n";
    s += "#SBATCH --chdir=" + spec.submitDir.string() + "\n";
    s += "#SBATCH --output=" + (logs / (word + (isArray ? "-%a" : "") + ".out")).string() + "\n";
    for (const auto& option : spec.sbatchOptions) s += "#SBATCH " + option + "\n";
    s += "set -eu\n";
    std::string part = isArray ? word + ":${SLURM_ARRAY_TASK_ID}/" + std::to_string(phase.count)
                               : word;
    s += "exec " + shellQuoted(spec.rangeflow);
    for (const auto& a : spec.runArgs) s += " " + shellQuoted(a);
    s += " --threads " + std::to_string(spec.cpus);
    s += " --progress lines --part \"" + part + "\"\n";
    return s;
}

} // namespace rf::cli
