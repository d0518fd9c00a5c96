/// @file
/// @brief `rangeflow run GRAPH`: load, validate, run, report.
#include "engine/cli/cli.h"

#include "engine/metrics.h"

#include <ostream>

namespace rf::cli {

static const char* const kRunHelp = R"(Usage: rangeflow run GRAPH [--var NAME=VALUE]... [options]

Runs a pipeline graph. The graph is checked completely before any work starts. Every run writes
metrics.json in its work directory and prints a per-node table at the end.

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
    Scheduler scheduler(graph, registry(), run);
    RunReport report = scheduler.run();
    if (!options.isQuiet) out << metricsTable(report.summary, report.view());
    return kExitOk;
}

} // namespace rf::cli
