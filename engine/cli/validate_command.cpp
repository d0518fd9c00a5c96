/// @file
/// @brief `rangeflow validate GRAPH`: every check that needs no data.
#include "engine/cli/cli.h"

#include <ostream>

namespace rf::cli {

static const char* const kValidateHelp = R"(Usage: rangeflow validate GRAPH [--var NAME=VALUE]...

Checks a graph without reading any data: YAML syntax, operators, parameters (names, types,
ranges), inputs, port types, cycles and variables. Prints "ok" or the first error as
file:line:column: message. Exit code 0 when valid, 2 otherwise.

Options:
)";

int validateCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream&) {
    for (const auto& a : args)
        if (a == "-h" || a == "--help") {
            out << kValidateHelp << kGraphFlagsHelp;
            return kExitOk;
        }
    GraphOptions options = parseGraphOptions(args, "validate");
    GraphSpec graph = loadGraphFile(options.graphPath, options.vars, registry());
    resolveRunOptions(options, graph);
    out << options.graphPath << ": ok (" << graph.nodes.size() << " nodes)\n";
    return kExitOk;
}

} // namespace rf::cli
