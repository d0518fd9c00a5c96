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
#include <string_view>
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
    /// Per input, which output port of the upstream node it takes ("" = the first; YAML
    /// `inputs: [bin.outside]`). May be shorter than `inputs` (code-built graphs): missing = "".
    std::vector<std::string> inputPorts;
    Params params;                    ///< validated: every declared param present, typed
    /// `checkpoint: true`: what the node sends is kept in the work directory per unit of work
    /// (a scan, or a gathered stream), so that reruns replay it instead of redoing everything
    /// above it. Serial operators only. Not part of any journal key (it changes no output).
    bool checkpoint = false;
    Location checkpointWhere;         ///< of the `checkpoint:` value
    Location where;                   ///< of the node's id value (for runtime messages)
    Location opWhere;                 ///< of the `op:` value
    std::vector<Location> inputWhere; ///< of each entry in `inputs:` (may be empty in code-built
                                      ///< graphs; messages then fall back to `where`)
    std::map<std::string, Location> paramWhere;  ///< of each given parameter's value (defaults
                                                 ///< have none; messages fall back to `where`)
};

struct GraphSpec {
    std::string file;  ///< path it was loaded from (for messages)
    RunSettings settings;
    std::vector<NodeSpec> nodes;  ///< in file order

    /// The first node with this id, or null.
    const NodeSpec* findNode(std::string_view id) const;
    /// Node indices in an order where every node comes after its inputs; among nodes that are
    /// ready at the same time, the one earlier in the file comes first, so the order is stable.
    /// Meant for validated graphs: inputs naming no node are ignored, and nodes on a cycle (or
    /// downstream of one) are left out, so the result is shorter than `nodes` exactly when the
    /// graph has a cycle.
    std::vector<std::size_t> topologicalOrder() const;
};

/// Checks everything that needs no data, in this order: ids well-formed and unique, ops exist,
/// parameters exactly the declared ones with their declared types, numbers within [min, max] and
/// strings among `choices`; then every input names a node and one of its output ports, input
/// counts equal the op's input ports (sources take none), port kinds match; then no cycles; finally each node's factory is
/// invoked once so the operator can reject values (its ParamError is reported at the parameter).
/// A graph without sinks is valid. @throw GraphError at the offending place (file:line:col when
/// the graph came from YAML), the message starting with "node 'id': " where a node is at fault.
void validateGraph(const GraphSpec& graph, const Registry& registry);

/// "bin.outside" → {"bin", "outside"}; "bin" → {"bin", ""}. Ids hold no '.', so the first one
/// splits.
std::pair<std::string, std::string> splitInputRef(std::string_view ref);

/// The output port input `k` of `node` takes: its name, "" for the upstream's first port.
std::string_view inputPortOf(const NodeSpec& node, std::size_t k);

/// Index of output port `name` in `spec` ("" = 0), or spec.outputs.size() if there is none.
std::size_t outputPortIndex(const OperatorSpec& spec, std::string_view name);

/// How input `k` of `node` is written: "bin" or "bin.outside".
std::string inputRefOf(const NodeSpec& node, std::size_t k);

/// True for ids of the form [A-Za-z_][A-Za-z0-9_-]*.
bool isValidNodeId(std::string_view id);

/// Message tail for a name that is not among `known`: "(did you mean 'step'? known: step, k)".
/// The suggestion is the nearest name within edit distance 2, and shorter than `given` so that
/// one-letter names do not match everything (ties: earliest in `known`); it is left out when there
/// is none; `label` names the list ("known", "valid keys", ...), and an empty
/// `known` gives "(<label>: none)".
std::string suggestName(std::string_view given, const std::vector<std::string>& known,
                        std::string_view label = "known");

} // namespace rf
