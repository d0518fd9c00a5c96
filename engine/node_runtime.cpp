/// @file
/// @brief NodeRuntime: the nodes linked from the graph's specs.
#include "engine/node_runtime.h"

#include "engine/errors.h"

#include <algorithm>
#include <map>

namespace rf {

std::vector<NodeRuntime> makeNodeRuntimes(const GraphSpec& graph, const Registry& registry,
                                          const std::vector<std::size_t>& order) {
    std::vector<NodeRuntime> nodes(graph.nodes.size());
    std::map<std::string, std::size_t> indexOf;
    for (std::size_t i = 0; i < graph.nodes.size(); ++i) indexOf[graph.nodes[i].id] = i;
    for (std::size_t i = 0; i < graph.nodes.size(); ++i) {
        NodeRuntime& n = nodes[i];
        n.spec = &graph.nodes[i];
        n.entry = registry.find(n.spec->op);
        if (!n.entry) throw RuntimeError(nodeLabel(*n.spec) + ": unknown op");
        n.index = i;
        n.isSource = static_cast<bool>(n.entry->makeSource);
        n.concurrency = n.entry->spec.concurrency;
        n.gather = n.entry->spec.gather;
        if (n.gather != Gather::PerStream && n.concurrency != Concurrency::Serial)
            throw RuntimeError(nodeLabel(*n.spec) + ": internal error: a gathering operator must be "
                               "serial");
        if (n.spec->inputs.size() > 1)
            throw RuntimeError(nodeLabel(*n.spec) + ": nodes with several inputs are not supported "
                               "by this version of the scheduler");
        if (!n.spec->inputs.empty()) {
            n.upstream = static_cast<int>(indexOf.at(n.spec->inputs[0]));
            const OperatorEntry* up = registry.find(graph.nodes[std::size_t(n.upstream)].op);
            n.upstreamPort = outputPortIndex(up->spec, inputPortOf(*n.spec, 0));
        }
        n.connectedPorts.assign(n.entry->spec.outputs.size(), false);
        n.metrics = std::make_unique<NodeMetrics>();
        n.metrics->id = n.spec->id;
        n.metrics->op = n.spec->op;
    }
    for (std::size_t i : order) {
        NodeRuntime& n = nodes[i];
        if (n.upstream >= 0) {
            nodes[static_cast<std::size_t>(n.upstream)].consumers.push_back(i);
            nodes[static_cast<std::size_t>(n.upstream)].connectedPorts.at(n.upstreamPort) = true;
            n.depth = nodes[static_cast<std::size_t>(n.upstream)].depth + 1;
        }
    }
    for (auto it = order.rbegin(); it != order.rend(); ++it) {
        NodeRuntime& n = nodes[*it];
        for (std::size_t c : n.consumers) {
            n.descendants.push_back(c);
            for (std::size_t d : nodes[c].descendants) n.descendants.push_back(d);
        }
        std::sort(n.descendants.begin(), n.descendants.end());
        n.descendants.erase(std::unique(n.descendants.begin(), n.descendants.end()),
                            n.descendants.end());
    }
    return nodes;
}

std::vector<std::size_t> deepestFirst(const std::vector<NodeRuntime>& nodes,
                                      std::vector<std::size_t> order) {
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t a, std::size_t b) { return nodes[a].depth > nodes[b].depth; });
    return order;
}

} // namespace rf
