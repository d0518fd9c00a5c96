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
use a work directory (a second one is refused). Ctrl-C or SIGTERM stops the run within about a
job's time: the jobs in flight finish, nothing is published half-written, exit status 130 or
143 (a second Ctrl-C ends it at once). Rerunning starts over; resuming is not implemented yet.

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
    Scheduler scheduler(graph, registry(), run);
    try {
        RunReport report = scheduler.run();
        if (!options.isQuiet) out << metricsTable(report.summary, report.view());
    } catch (const Interrupted& e) {
        err << "rangeflow run: " << e.what() << ". Run the same command again to start over.\n";
        return 128 + e.signal();
    }
    return kExitOk;
}

} // namespace rf::cli
