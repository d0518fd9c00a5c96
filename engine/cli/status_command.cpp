/// @file
/// @brief `rangeflow status GRAPH`: what a rerun of GRAPH on its work directory would reuse.
#include "engine/cli/cli.h"

#include <ostream>

namespace rf::cli {

static const char* const kStatusHelp = R"(Usage: rangeflow status GRAPH [--var NAME=VALUE]... [--work DIR]

Shows, per scan (source stream) of GRAPH, what the work directory's journal says a rerun of
`rangeflow run GRAPH` with the same variables would do:
  done      finished, outputs unchanged (size and CRC-32C): reused
  stale     finished before, but the graph, a parameter, the rangeflow version or the input
            changed, or an output is missing or altered: redone
  pending   not finished yet: done by the rerun
  whole     not journaled (graphs with merge rerun whole for now)
Nothing is run and nothing is changed. Exit 0.

Options:
)";

int statusCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
    (void)err;
    for (const auto& a : args)
        if (a == "-h" || a == "--help") {
            out << kStatusHelp << kGraphFlagsHelp;
            return kExitOk;
        }
    GraphOptions options = parseGraphOptions(args, "status");
    GraphSpec graph = loadGraphFile(options.graphPath, options.vars, registry());
    RunOptions run = resolveRunOptions(options, graph);
    run.version = RANGEFLOW_VERSION;
    Scheduler scheduler(graph, registry(), run);
    const auto streams = scheduler.status();
    std::size_t counts[4] = {};
    std::uint64_t bytes = 0;
    out << "work directory " << run.workDir.string() << ":\n";
    for (const auto& s : streams) {
        const char* state = s.state == StreamStatus::State::Done      ? "done"
                            : s.state == StreamStatus::State::Stale   ? "stale"
                            : s.state == StreamStatus::State::Pending ? "pending"
                                                                      : "whole";
        counts[static_cast<int>(s.state)] += 1;
        bytes += s.outputBytes;
        out << "  " << s.node << "/" << s.stream << "  " << state;
        if (s.state == StreamStatus::State::Done)
            out << "  " << s.outputs << " outputs, " << formatBytes(s.outputBytes);
        if (!s.reason.empty()) out << "  (" << s.reason << ")";
        out << "\n";
    }
    out << counts[0] << " done (" << formatBytes(bytes) << " of outputs), " << counts[1]
        << " stale, " << counts[2] << " pending";
    if (counts[3] > 0) out << ", " << counts[3] << " not journaled";
    out << "\n";
    return kExitOk;
}

} // namespace rf::cli
