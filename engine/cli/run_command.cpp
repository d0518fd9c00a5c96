/// @file
/// @brief `rangeflow run GRAPH`: load, validate, run, report.
#include "engine/cli/cli.h"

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

} // namespace

static const char* const kRunHelp = R"(Usage: rangeflow run GRAPH [--var NAME=VALUE]... [options]

Runs a pipeline graph. The graph is checked completely before any work starts. Every run writes
metrics.json in its work directory and prints a per-node table at the end. One run at a time may
use a work directory (a second one is refused).

Reruns: the work directory's journal lists every scan whose outputs are finished. Running the
same graph again on the same work directory skips those scans (their outputs are checked by size
and CRC-32C) and does the rest; a changed parameter or graph, a touched input file or a missing
or altered output redoes the scans concerned. --fresh discards the journal. Graphs with merge
(which needs every scan at once) run whole each time, for now.

Ctrl-C or SIGTERM stops the run within about a job's time: the jobs in flight finish, nothing is
published half-written, finished scans stay journaled, exit status 130 or 143 (a second Ctrl-C
ends it at once). Rerun the same command to go on. A run killed outright (SIGKILL, power loss)
goes on the same way.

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
    const bool showProgress =
        options.progress == "always" || (options.progress == "auto" && errIsTty && !options.isQuiet);
    if (showProgress) run.progress = &err;
    configureAllocatorForStreaming();
    // Handlers first: once the lock file names this process, a signal is a clean stop.
    StopOnSignals stopOnSignals;
    WorkDirLock lock(run.workDir);
    run.stopSignal = &gStopSignal;
    run.fresh = options.isFresh;
    run.version = RANGEFLOW_VERSION;
    Scheduler scheduler(graph, registry(), run);
    try {
        RunReport report = scheduler.run();
        // On stdout, even with -q: what a rerun skipped is part of the result, not a warning.
        if (!report.summary.journalNote.empty())
            out << "rangeflow run: " << report.summary.journalNote << "\n";
        if (report.summary.reusedStreams > 0)
            out << "rangeflow run: " << report.summary.reusedStreams
                << " finished stream(s) reused from the journal in " << run.workDir.string()
                << " (--fresh to redo them)\n";
        if (!options.isQuiet) out << metricsTable(report.summary, report.view());
    } catch (const Interrupted& e) {
        err << "rangeflow run: " << e.what() << ". Run the same command again to go on from "
               "the finished scans.\n";
        return 128 + e.signal();
    }
    return kExitOk;
}

} // namespace rf::cli
