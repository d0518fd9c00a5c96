/// @file
/// @brief GraphSpec: a pipeline as loaded from YAML, with every node's parameters validated and
/// every location kept for error messages; and the checks that make it runnable.
#pragma once

#include "engine/errors.h"
#include "engine/params.h"
#include "engine/registry.h"

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace rf {

/// Run settings from a graph's `settings:` (or config/defaults.yaml, or the CLI: CLI wins).
struct RunSettings {
    std::optional<std::uint64_t> memoryBytes;  ///< total budget of accounted memory
    std::optional<int> threads;                ///< worker threads; default: all cores
    std::optional<std::string> workDir;        ///< spill files, metrics.json, journal
    std::optional<int> tileRows;               ///< rows per tile; default: from tileBytes
    std::optional<std::uint64_t> tileBytes;    ///< target tile size when tileRows is unset
};

struct NodeSpec {
    std::string id;
    std::string op;
    std::vector<std::string> inputs;  ///< ids of upstream nodes, one per input port, in port order
    Params params;                    ///< validated: every declared param present, typed
    Location where;                   ///< of the node's `id:` (for runtime messages)
    Location opWhere;                 ///< of `op:`
    std::vector<Location> inputWhere; ///< of each entry in `inputs:`
    std::map<std::string, Location> paramWhere;  ///< of each given parameter's value
};

struct GraphSpec {
    std::string file;  ///< path it was loaded from (for messages)
    RunSettings settings;
    std::vector<NodeSpec> nodes;  ///< in file order

    const NodeSpec* findNode(std::string_view id) const;
    /// Node indices in an order where every node comes after its inputs (ties: file order).
    std::vector<std::size_t> topologicalOrder() const;
};

/// Checks everything that needs no data: ops exist, inputs exist and their count matches the op's
/// input ports, port kinds match, no cycles, ids unique, parameters valid (factories are invoked
/// once to let operators reject out-of-range values). @throw GraphError at the offending place.
void validateGraph(const GraphSpec& graph, const Registry& registry);

} // namespace rf
