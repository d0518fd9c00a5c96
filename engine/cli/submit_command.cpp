/// @file
/// @brief `rangeflow submit GRAPH --slurm`: the graph's parts as Slurm job arrays, one per split
/// phase, chained by afterok; only the parts whose units are not all journaled.
#include "engine/cli/cli.h"
#include "engine/cli/slurm_scripts.h"

#include "engine/atomic_file.h"
#include "engine/errors.h"
#include "engine/journal_segments.h"
#include "engine/shard_bucket.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <ostream>
#include <sys/wait.h>

namespace rf::cli {

static const char* const kSubmitHelp = R"(Usage: rangeflow submit GRAPH --slurm [options] [--var NAME=VALUE]... [flags]

Runs GRAPH as parts on a Slurm cluster (README, "Running as parts"): writes one sbatch script
per phase into WORK/slurm/ — a job array of `run --part scans:K/N` tasks, one of `run --part
voxels:K/N` tasks after it (--dependency=afterok), and the `run --part final` job after that —
submits them with sbatch and prints the job ids. Every task uses the same work directory (it
must be on a file system every node sees), --memory and --threads from the graph's settings
and the flags: Slurm gets --cpus-per-task = threads (1 when unset) and --mem = memory plus a
quarter (at least 64 MiB). Tasks start in the current directory, so relative paths in --var
work as they do here.

Run it again after a failure (once the jobs have ended): it submits only the parts whose units
are not all journaled, and keeps the split (N) the phases' journal segments already have.

Options:
  --slurm              submit to Slurm (the only scheduler submit writes for; the part
                       interface itself is scheduler-neutral: README)
  --sbatch OPTION      one more sbatch option for every job, e.g. --sbatch --partition=long
                       (repeatable; written as an #SBATCH line)
  --scans-per-task N   scans per task of the scans phase (default 1): N tasks = scans / N,
                       rounded up; sorted-name ranges, so each task gets that many or one less
  --voxels-per-task M  voxels per task of the voxels phase (default 64), once the voxels are
                       known (the scans phase is journaled); voxels are spread by a hash of
                       their name, so M is an average
  --voxel-tasks N      voxel tasks when the voxels are not known yet (default: as many as the
                       scans phase has); the voxels phase has at most 4096 tasks (voxels are
                       dealt to tasks in 4096 hash buckets)
  --rangeflow PATH     the rangeflow binary the tasks run (default: this one; every node must
                       see it at that path)
  --dry-run            write the scripts and print what would be submitted; submit nothing
)";

namespace {

struct SubmitOptions {
    bool isSlurm = false;
    bool isDryRun = false;
    std::vector<std::string> sbatchOptions;
    int scansPerTask = 1;
    int voxelsPerTask = 64;
    int voxelTasks = 0;  ///< 0: as many as the scans phase
    std::string rangeflow;  ///< "" = this binary
    std::vector<std::string> graphArgs;  ///< for parseGraphOptions
};

int positive(const std::string& flag, const std::string& text) {
    try {
        std::size_t used = 0;
        const long v = std::stol(text, &used);
        if (used == text.size() && v >= 1 && v <= 100000) return static_cast<int>(v);
    } catch (const std::exception&) {
    }
    throw UsageError(flag + " must be an integer 1..100000, got '" + text + "'");
}

SubmitOptions parseSubmitOptions(const std::vector<std::string>& args) {
    SubmitOptions o;
    for (std::size_t i = 0; i < args.size(); ++i) {
        const std::string& a = args[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= args.size()) throw UsageError(a + " needs a value");
            return args[++i];
        };
        if (a == "--slurm") o.isSlurm = true;
        else if (a == "--dry-run") o.isDryRun = true;
        else if (a == "--sbatch") o.sbatchOptions.push_back(value());
        else if (a == "--scans-per-task") o.scansPerTask = positive(a, value());
        else if (a == "--voxels-per-task") o.voxelsPerTask = positive(a, value());
        else if (a == "--voxel-tasks") o.voxelTasks = positive(a, value());
        else if (a == "--rangeflow") o.rangeflow = value();
        else if (a == "--part" || a == "--fresh" || a == "--report")
            throw UsageError(a + " is not for submit: it chooses the parts itself (see rangeflow "
                             "submit --help)");
        else o.graphArgs.push_back(a);
    }
    if (!o.isSlurm)
        throw UsageError("submit needs a scheduler: --slurm (see rangeflow submit --help; other "
                         "schedulers drive `rangeflow run --part` directly, README)");
    return o;
}

int ceilDiv(std::size_t n, int per) {
    return static_cast<int>((n + static_cast<std::size_t>(per) - 1) / static_cast<std::size_t>(per));
}

/// The N a phase is split by: the one its segments already have, else `fresh`.
int splitOf(const std::vector<RunPart>& segments, PartPhase phase, int fresh, std::ostream& out) {
    const std::set<int> counts = partCountsOf(segments, phase);
    if (counts.empty()) return fresh;
    const int kept = *counts.begin();
    if (counts.size() == 1 && kept != fresh)
        out << "rangeflow submit: the " << phaseWord(phase) << " phase is already split into "
            << kept << " parts in the work directory: keeping " << kept << " (not " << fresh << ")\n";
    return kept;
}

/// The tasks of `progress` with a unit not done (every task when its units are not known).
std::vector<int> pendingTasks(const PhaseProgress& progress) {
    std::vector<int> tasks;
    for (int k = 1; k <= progress.count; ++k) {
        bool isPending = !progress.isKnown;
        for (const PhaseUnit& u : progress.units) isPending = isPending || (u.slice == k && !u.isDone);
        if (isPending) tasks.push_back(k);
    }
    return tasks;
}

/// Runs sbatch on `script`: the job id it prints. @throw RuntimeError with sbatch's output.
std::string sbatch(const std::filesystem::path& script, const std::string& afterJob) {
    std::string command = "sbatch --parsable";
    if (!afterJob.empty()) command += " --dependency=afterok:" + afterJob;
    command += " " + shellQuoted(script.string()) + " 2>&1";
    FILE* pipe = ::popen(command.c_str(), "r");
    if (!pipe) throw RuntimeError("cannot run sbatch (" + command + ")");
    std::string output;
    char buffer[4096];
    while (const std::size_t n = std::fread(buffer, 1, sizeof buffer, pipe)) output.append(buffer, n);
    const int status = ::pclose(pipe);
    const std::string id = output.substr(0, output.find_first_of(";\n"));
    const bool isId = !id.empty() && id.find_first_not_of("0123456789") == std::string::npos;
    if (status != 0 || !isId)
        throw RuntimeError("sbatch " + script.string() + " failed (" +
                           (WIFEXITED(status) ? "exit " + std::to_string(WEXITSTATUS(status))
                                              : std::string("no exit status")) +
                           "): " + output + "(is Slurm's sbatch on PATH, and the cluster up?)");
    return id;
}

std::string memoryFlag(std::uint64_t bytes) {
    return bytes % (1ull << 20) == 0 ? std::to_string(bytes >> 20) + "MiB" : std::to_string(bytes);
}

} // namespace

int submitCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
    (void)err;
    for (const auto& a : args)
        if (a == "-h" || a == "--help") {
            out << kSubmitHelp << kGraphFlagsHelp;
            return kExitOk;
        }
    const SubmitOptions submit = parseSubmitOptions(args);
    const GraphOptions options = parseGraphOptions(submit.graphArgs, "submit");
    const GraphSpec graph = loadGraphFile(options.graphPath, options.vars, registry());
    RunOptions run = resolveRunOptions(options, graph);
    run.version = RANGEFLOW_VERSION;
    run.workDir = std::filesystem::absolute(run.workDir).lexically_normal();
    const PartPhases phases(graph, registry());
    for (PartPhase phase : {PartPhase::Inputs, PartPhase::Groups, PartPhase::Final}) {
        RunPart part;
        part.phase = phase;
        if (phases.has(phase)) phases.requireSplittable(part);
    }

    const std::vector<RunPart> segments = journalSegments(run.workDir);
    std::map<PartPhase, int> counts;
    {
        Scheduler counting(graph, registry(), run);
        const SplitStatus first = counting.splitStatus();
        for (const PhaseProgress& p : first.phases) {
            const bool isInputs = p.phase == PartPhase::Inputs;
            std::size_t units = 0;
            std::set<std::string> names;
            for (const PhaseUnit& u : p.units) names.insert(u.name);
            units = names.size();
            int fresh = 1;
            if (isInputs) fresh = std::max(1, ceilDiv(units, submit.scansPerTask));
            else if (p.isKnown && units > 0) fresh = ceilDiv(units, submit.voxelsPerTask);
            else fresh = submit.voxelTasks > 0 ? submit.voxelTasks
                                               : counts.count(PartPhase::Inputs)
                                                     ? counts.at(PartPhase::Inputs)
                                                     : 1;
            if (!isInputs) fresh = std::min(fresh, static_cast<int>(kShardBuckets));
            counts[p.phase] = splitOf(segments, p.phase, fresh, out);
        }
    }
    Scheduler status(graph, registry(), run);
    const SplitStatus split = status.splitStatus(counts);

    SlurmTaskSpec spec;
    spec.rangeflow = submit.rangeflow.empty()
                         ? std::filesystem::read_symlink("/proc/self/exe").string()
                         : std::filesystem::absolute(submit.rangeflow).lexically_normal().string();
    spec.workDir = run.workDir;
    spec.submitDir = std::filesystem::current_path();
    spec.cpus = run.threads > 0 ? run.threads : 1;
    spec.memoryBytes = run.memoryBytes;
    spec.sbatchOptions = submit.sbatchOptions;
    spec.runArgs = {"run", std::filesystem::absolute(options.graphPath).lexically_normal().string()};
    for (const auto& [name, value] : options.vars)
        spec.runArgs.insert(spec.runArgs.end(), {"--var", name + "=" + value});
    spec.runArgs.insert(spec.runArgs.end(), {"--work", run.workDir.string(), "--memory",
                                             memoryFlag(run.memoryBytes)});
    if (options.configPath)
        spec.runArgs.insert(spec.runArgs.end(),
                            {"--config", std::filesystem::absolute(*options.configPath).string()});
    if (options.tileRows)
        spec.runArgs.insert(spec.runArgs.end(), {"--tile-rows", std::to_string(*options.tileRows)});

    std::vector<PhaseTasks> jobs;
    for (const PhaseProgress& p : split.phases) {
        PhaseTasks tasks{p.phase, p.count, pendingTasks(p)};
        if (!tasks.tasks.empty()) jobs.push_back(std::move(tasks));
    }
    if (split.hasFinal && !split.isFinalDone) jobs.push_back({PartPhase::Final, 1, {1}});
    if (jobs.empty()) {
        out << "rangeflow submit: nothing to submit: every part of " << options.graphPath
            << " is journaled as done in " << run.workDir.string() << "\n";
        return kExitOk;
    }

    const std::filesystem::path dir = run.workDir / "slurm";
    std::filesystem::create_directories(dir);
    std::string after;
    for (const PhaseTasks& job : jobs) {
        const std::string word(phaseWord(job.phase));
        const std::filesystem::path script = dir / (word + ".sbatch");
        writeFileAtomically(script, slurmScript(spec, job));
        std::filesystem::permissions(script, std::filesystem::perms::owner_exec,
                                     std::filesystem::perm_options::add);
        const std::string what = job.phase == PartPhase::Final
                                     ? std::string("1 task")
                                     : std::to_string(job.tasks.size()) + " of " +
                                           std::to_string(job.count) + " tasks (" +
                                           arrayList(job.tasks) + ")";
        if (submit.isDryRun) {
            out << word << ": " << script.string() << ", " << what
                << (after.empty() ? "" : ", after the " + after + " job") << "\n";
            after = word;
            continue;
        }
        const std::string id = sbatch(script, after);
        out << word << ": job " << id << ", " << what
            << (after.empty() ? "" : ", after job " + after) << "\n";
        after = id;
    }
    if (submit.isDryRun) out << "rangeflow submit: --dry-run: wrote the scripts, submitted nothing\n";
    return kExitOk;
}

} // namespace rf::cli
