/// @file
/// @brief `rangeflow status GRAPH`: what a rerun of GRAPH on its work directory would reuse.
#include "engine/cli/cli.h"

#include "engine/journal_segments.h"

#include <map>
#include <ostream>

namespace rf::cli {

static const char* const kStatusHelp = R"(Usage: rangeflow status GRAPH [--var NAME=VALUE]... [--work DIR]

Shows what the work directory's journal says a rerun of `rangeflow run GRAPH` with the same
variables would do, per unit of work (one node's work for one scan) and per node:
  done      finished and unchanged (outputs and checkpoints checked by size, outputs also by
            CRC-32C), or not needed because what is below it is done or replays a checkpoint
  stale     finished before, but the graph, a parameter, the rangeflow version or an input
            changed, or an output is missing or altered, or it feeds such a unit: redone
  pending   not finished yet: done by the rerun
  later     a gathering node (merge, stitch...) and what is below it: its units are formed
            from every scan, so they are decided during the run; the count journaled is shown
When parts of a split run (run --part) have journaled anything, a last section shows per part
the units a later phase reads, done / total (the scans at the per-scan phase's last node, the
voxels at the per-voxel phase's), and whether the final part is done.
Nothing is run and nothing is changed. Exit 0.

Options:
)";

namespace {

const char* stateName(StreamStatus::State state) {
    switch (state) {
    case StreamStatus::State::Done: return "done";
    case StreamStatus::State::Stale: return "stale";
    case StreamStatus::State::Pending: return "pending";
    case StreamStatus::State::NotJournaled: return "not journaled";
    case StreamStatus::State::Later: return "later";
    }
    return "?";
}

struct NodeCounts {
    std::size_t done = 0, stale = 0, pending = 0, other = 0, outputs = 0;
    std::uint64_t bytes = 0;
};

/// Per part: "  scans:2/3  2/2 scans done (bin)", then "  final  done".
void printSplitStatus(const SplitStatus& split, const GraphSpec& graph, std::ostream& out) {
    out << "parts (journal.d):\n";
    for (const PhaseProgress& phase : split.phases) {
        const std::string word(phaseWord(phase.phase));
        if (!phase.isKnown) {
            out << "  " << word << ": not known until every scans part is done\n";
            continue;
        }
        if (phase.count == 0) {
            out << "  " << word << ": " << phase.units.size() << " units, no part split found"
                << " (none journaled, or segments of several counts)\n";
            continue;
        }
        std::map<std::string, int> cutNodes;
        for (const PhaseUnit& u : phase.units) cutNodes[graph.nodes[u.node].id] = 1;
        std::string nodes;
        for (const auto& [id, one] : cutNodes) nodes += (nodes.empty() ? "" : ", ") + id;
        for (int k = 1; k <= phase.count; ++k) {
            std::size_t done = 0, total = 0;
            for (const PhaseUnit& u : phase.units)
                if (u.slice == k) {
                    total += 1;
                    done += u.isDone;
                }
            out << "  " << word << ":" << k << "/" << phase.count << "  " << done << "/" << total
                << " " << word << " done (" << nodes << ")"
                << (done == total ? "" : "  pending") << "\n";
        }
    }
    if (split.hasFinal) out << "  final  " << (split.isFinalDone ? "done" : "pending") << "\n";
}

} // namespace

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
    const auto units = scheduler.status();
    std::map<std::string, NodeCounts> byNode;
    NodeCounts total;
    out << "work directory " << run.workDir.string() << ":\n";
    for (const auto& u : units) {
        NodeCounts& c = byNode[u.node];
        for (NodeCounts* k : {&c, &total}) {
            k->done += u.state == StreamStatus::State::Done;
            k->stale += u.state == StreamStatus::State::Stale;
            k->pending += u.state == StreamStatus::State::Pending;
            k->other += u.state == StreamStatus::State::NotJournaled;
            k->outputs += u.outputs;
            k->bytes += u.outputBytes;
        }
        out << "  " << u.node << "/" << u.stream << "  " << stateName(u.state);
        if (u.state == StreamStatus::State::Done && u.outputBytes > 0)
            out << "  " << u.outputs << " outputs, " << formatBytes(u.outputBytes);
        if (!u.reason.empty()) out << "  (" << u.reason << ")";
        out << "\n";
    }
    out << "per node:\n";
    for (const auto& node : graph.nodes) {
        const auto it = byNode.find(node.id);
        if (it == byNode.end()) continue;
        const NodeCounts& c = it->second;
        out << "  " << node.id << " (" << node.op << "): ";
        if (c.done + c.stale + c.pending + c.other == 0) {
            out << "later\n";
            continue;
        }
        out << c.done << " done";
        if (c.bytes > 0) out << " (" << c.outputs << " outputs, " << formatBytes(c.bytes) << ")";
        out << ", " << c.stale << " stale, " << c.pending << " pending";
        if (c.other > 0) out << ", " << c.other << " not journaled";
        out << "\n";
    }
    out << total.done << " done (" << formatBytes(total.bytes) << " of outputs and checkpoints), "
        << total.stale << " stale, " << total.pending << " pending";
    if (total.other > 0) out << ", " << total.other << " not journaled";
    out << "\n";
    // Parts' progress needs the sources discovered again: only when parts have run.
    if (!journalSegments(run.workDir).empty()) {
        Scheduler splitScheduler(graph, registry(), run);
        printSplitStatus(splitScheduler.splitStatus(), graph, out);
    }
    return kExitOk;
}

} // namespace rf::cli
