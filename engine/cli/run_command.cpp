/// @file
/// @brief `rangeflow run GRAPH`: load, validate, run, report.
#include "engine/cli/cli.h"

#include "engine/memory_budget.h"
#include "engine/metrics.h"
#include "engine/work_lock.h"

#include <csignal>
#include <ostream>

namespace rf::cli {

namespace {

std::atomic<int> gStopSignal{0};

extern "C" void requestStop(int signal) { gStopSignal.store(signal); }

/// SIGINT and SIGTERM ask the scheduler to stop at its next safe point while this is alive; a
/// second signal of either kind then ends the process at once (the default action).
class StopOnSignals {
public:
    StopOnSignals() {
        gStopSignal.store(0);
        struct sigaction action {};
        action.sa_handler = requestStop;
        sigemptyset(&action.sa_mask);
        action.sa_flags = SA_RESETHAND;
        sigaction(SIGINT, &action, &mOldInt);
        sigaction(SIGTERM, &action, &mOldTerm);
    }
    ~StopOnSignals() {
        sigaction(SIGINT, &mOldInt, nullptr);
        sigaction(SIGTERM, &mOldTerm, nullptr);
    }
    StopOnSignals(const StopOnSignals&) = delete;
    StopOnSignals& operator=(const StopOnSignals&) = delete;

private:
    struct sigaction mOldInt {}, mOldTerm {};
};

/// A corrupt spill block is a temporary gone bad, not bad input: what it held can be recomputed, so
/// it costs one more run that reuses what the journal says is finished. A second one means the
/// disk keeps failing, so it fails the run.
RunReport runRecomputingCorruptSpill(const GraphSpec& graph, RunOptions run, std::ostream& out) {
    try {
        Scheduler scheduler(graph, registry(), run);
        return scheduler.run();
    } catch (const SpillCorruption& e) {
        out << "rangeflow run: " << e.what()
            << "; nothing made from that spill block was used: running again, reusing the "
               "journal (retry 1 of 1)\n";
    }
    run.fresh = false;
    Scheduler scheduler(graph, registry(), run);
    return scheduler.run();
}

} // namespace

static const char* const kRunHelp = R"(Usage: rangeflow run GRAPH [--var NAME=VALUE]... [options]

Runs a pipeline graph. The graph is checked completely before any work starts. Every run writes
metrics.json, timeline.json and report.html (a self-contained page: timeline, memory, spill,
per-stage table, unit map, settings; open it in a browser) in its work directory and prints a
per-node table at the end. One run at a time may
use a work directory (a second one is refused).

Reruns: the work directory's journal lists every finished unit of work (one node's work for one
scan, or for one merged voxel), keyed by the node's parameters, everything above it and the
input files' path, size and mtime. Running again on the same work directory redoes only what
changed: a changed parameter redoes that node and what is below it, a touched scan its own units
and the voxels it feeds, a missing or altered output (checked by size and CRC-32C) the unit that
wrote it. Nodes marked `checkpoint: true` keep what they sent in the work directory, so the
nodes below them can be rerun without redoing anything above. --fresh discards the journal and
the checkpoints. `rangeflow status` shows what a rerun would do.

Ctrl-C or SIGTERM stops the run within about a job's time: the jobs in flight finish, nothing is
published half-written, finished scans stay journaled, exit status 130 or 143 (a second Ctrl-C
ends it at once). Rerun the same command to go on. A run killed outright (SIGKILL, power loss)
goes on the same way.

A spill block or checkpoint found corrupt when read back is never used: the run starts once
more, reusing the journal (a corrupt checkpoint is deleted, so its unit is recomputed), and fails
(exit 1) only if a block is corrupt again.

Options:
)";

int runCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream& err,
               bool errIsTty) {
    for (const auto& a : args)
        if (a == "-h" || a == "--help") {
            out << kRunHelp << kGraphFlagsHelp;
            return kExitOk;
        }
    GraphOptions options = parseGraphOptions(args, "run");
    GraphSpec graph = loadGraphFile(options.graphPath, options.vars, registry());
    RunOptions run = resolveRunOptions(options, graph);
    const bool showProgress = options.progress == "always" || options.progress == "lines" ||
                              (options.progress == "auto" && errIsTty && !options.isQuiet);
    if (showProgress) run.progress = &err;
    if (options.progress == "lines") run.progressStyle = ProgressStyle::Lines;
    run.progressLineSeconds = options.progressEverySeconds;
    if (options.reportPath) run.reportPath = *options.reportPath;
    if (run.memoryBytes < MemoryBudget::kSmallestHonestMemory && !options.isQuiet) {
        const std::uint64_t kept = MemoryBudget::forProcess(run.memoryBytes).keptBytes;
        err << "rangeflow run: warning: --memory " << formatBytes(run.memoryBytes)
            << " keeps " << formatBytes(kept) << " (1/8) for the process itself, which takes about "
            << formatBytes(MemoryBudget::kProcessFootprintBytes)
            << ": if the data fills its budget, peak RSS may exceed --memory by up to "
            << formatBytes(MemoryBudget::kProcessFootprintBytes - kept) << " (give at least "
            << formatBytes(MemoryBudget::kSmallestHonestMemory) << " under a hard cap)\n";
    }
    if (options.part) {
        if (options.isFresh)
            throw UsageError("--fresh discards every part's work: it cannot go with --part (run "
                             "--fresh once without --part, or give the parts a new --work)");
        run.part = *options.part;
    }
    configureAllocatorForStreaming();
    // Handlers first: once the lock file names this process, a signal is a clean stop.
    StopOnSignals stopOnSignals;
    // A part locks its own folder only: parts of one run never wait for each other.
    WorkDirLock lock(partRunDir(run.workDir, run.part));
    run.stopSignal = &gStopSignal;
    run.fresh = options.isFresh;
    run.version = RANGEFLOW_VERSION;
    try {
        RunReport report = runRecomputingCorruptSpill(graph, run, out);
        // On stdout, even with -q: what a rerun skipped is part of the result, not a warning.
        if (!report.summary.journalNote.empty())
            out << "rangeflow run: " << report.summary.journalNote << "\n";
        const RunSummary& summary = report.summary;
        if (summary.reusedStreams + summary.replayedUnits + summary.skippedUnits > 0)
            out << "rangeflow run: reused from the journal in " << run.workDir.string() << ": "
                << summary.skippedUnits << " finished unit(s) skipped, " << summary.replayedUnits
                << " replayed from checkpoints, " << summary.reusedStreams
                << " scan(s) not read at all (--fresh to redo everything)\n";
        if (!options.isQuiet) out << metricsTable(report.summary, report.view());
    } catch (const Interrupted& e) {
        err << "rangeflow run: " << e.what() << ". Run the same command again to go on from "
               "the finished scans.\n";
        return 128 + e.signal();
    } catch (const SpillCorruption& e) {
        err << "rangeflow run: " << e.what()
            << "; a spill block was corrupt again after one retry, so the disk under the work "
               "directory " << run.workDir.string() << " is suspect (check it or use another "
               "--work)\n";
        return kExitFailure;
    }
    return kExitOk;
}

} // namespace rf::cli
