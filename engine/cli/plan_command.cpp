/// @file
/// @brief `rangeflow plan GRAPH`: the resolved graph, every parameter, and the memory bounds the
/// run will work within.
#include "engine/cli/cli.h"

#include "engine/params.h"

#include <ostream>

namespace rf::cli {

static const char* const kPlanHelp = R"(Usage: rangeflow plan GRAPH [--var NAME=VALUE]... [options]

Shows the graph as it will run: settings after defaults, config, graph and flags; each node in
execution order with its op, inputs, concurrency and every parameter (defaults marked); and
memory: the accounted budget and its shares, each source's chunk bound, and each node's held
bytes per stream. Sources open their inputs to read headers; nothing is written.

Options:
)";

int planCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream&) {
    for (const auto& a : args)
        if (a == "-h" || a == "--help") {
            out << kPlanHelp << kGraphFlagsHelp;
            return kExitOk;
        }
    GraphOptions options = parseGraphOptions(args, "plan");
    GraphSpec graph = loadGraphFile(options.graphPath, options.vars, registry());
    RunOptions run = resolveRunOptions(options, graph);
    const ProcessMemory memory = MemoryBudget::forProcess(run.memoryBytes);

    out << "graph: " << graph.file << "\n";
    out << "settings:\n";
    out << "  memory:     " << formatBytes(run.memoryBytes) << " (accounted budget "
        << formatBytes(memory.accountedBytes) << "; sources pause above "
        << formatBytes(memory.sourcePauseBytes) << ", queued data spills above "
        << formatBytes(memory.bufferSpillBytes) << ")\n";
    out << "  threads:    " << (run.threads > 0 ? std::to_string(run.threads) : "all cores") << "\n";
    out << "  work:       " << run.workDir.string() << "\n";
    out << "  tile rows:  "
        << (run.tileRows > 0 ? std::to_string(run.tileRows)
                             : "about " + formatBytes(run.tileBytes) + " per tile")
        << "\n";

    // Held bytes are estimated from the streams the sources discover, passed on unchanged: an
    // upper bound for operators that only shrink or keep a stream's size.
    std::vector<StreamInfo> streams;
    struct PlanContext final : Context {
        const RunOptions& run;
        std::uint64_t accountedBytes;
        std::string id;
        PlanContext(const RunOptions& r, std::uint64_t accounted) : run(r), accountedBytes(accounted) {}
        const std::string& nodeId() const override { return id; }
        int tileRows() const override { return run.tileRows; }
        std::size_t tileBytesTarget() const override { return run.tileBytes; }
        const std::filesystem::path& workDir() const override { return run.workDir; }
        std::unique_ptr<HoldBuffer> makeHoldBuffer() override { return nullptr; }
        std::uint64_t budgetBytes() const override { return accountedBytes; }
        void atRunEnd(const std::string&, std::function<void()>) override {}  // plan runs nothing
    } ctx(run, memory.accountedBytes);

    out << "nodes (execution order):\n";
    for (std::size_t i : graph.topologicalOrder()) {
        const NodeSpec& n = graph.nodes[i];
        const OperatorEntry& e = *registry().find(n.op);
        out << "  " << n.id << ": " << n.op << " ("
            << concurrencyName(e.spec.concurrency) << ")";
        if (!n.inputs.empty()) {
            out << " <- ";
            for (std::size_t k = 0; k < n.inputs.size(); ++k) out << (k ? ", " : "") << inputRefOf(n, k);
        }
        out << "\n";
        for (const auto& p : e.spec.params) {
            const bool given = n.paramWhere.count(std::string(p.name)) > 0;
            out << "      " << p.name << " = " << formatParamValue(n.params.values().at(std::string(p.name)))
                << (p.unit.empty() ? "" : " " + std::string(p.unit)) << (given ? "" : "  (default)")
                << "\n";
        }
        ctx.id = n.id;
        if (e.makeSource) {
            auto source = e.makeSource(n.params);
            auto found = source->discover(ctx);
            for (const auto& s : found)
                out << "      stream '" << s.name << "': " << s.expectedChunks << " chunks of at most "
                    << formatBytes(source->chunkBytesBound(s, ctx)) << "\n";
            streams.insert(streams.end(), found.begin(), found.end());
        } else {
            auto op = e.makeOperator(n.params);
            std::uint64_t held = 0;
            for (const auto& s : streams) held = std::max<std::uint64_t>(held, op->heldBytesBound(s));
            if (held > 0)
                out << "      holds up to " << formatBytes(held)
                    << " per stream (spills beyond the budget)\n";
        }
    }
    return kExitOk;
}

} // namespace rf::cli
