/// @file
/// @brief GraphSpec queries and validateGraph: the checks that make a loaded graph runnable.
#include "engine/graph.h"

#include <algorithm>
#include <set>
#include <variant>

namespace rf {

namespace {

std::size_t editDistance(std::string_view a, std::string_view b) {
    std::vector<std::size_t> row(b.size() + 1);
    for (std::size_t j = 0; j < row.size(); ++j) row[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
        std::size_t diagonal = row[0];
        row[0] = i;
        for (std::size_t j = 1; j <= b.size(); ++j) {
            std::size_t above = row[j];
            std::size_t substitution = diagonal + (a[i - 1] == b[j - 1] ? 0 : 1);
            row[j] = std::min({row[j] + 1, row[j - 1] + 1, substitution});
            diagonal = above;
        }
    }
    return row[b.size()];
}

std::string joined(const std::vector<std::string>& names) {
    std::string s;
    for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
    return s;
}

// "an integer", "a number": for messages about declared types.
std::string withArticle(ParamType type) {
    std::string name(paramTypeName(type));
    return (std::string_view("aeiou").find(name[0]) != std::string_view::npos ? "an " : "a ") +
           name;
}

std::string nodeLabel(const NodeSpec& node) { return "node '" + node.id + "'"; }

// Code-built graphs carry no locations; pointing at the node is then the best we can do.
const Location& placeOr(const Location& where, const NodeSpec& node) {
    return where.line > 0 ? where : node.where;
}

const Location& inputPlace(const NodeSpec& node, std::size_t i) {
    return i < node.inputWhere.size() ? placeOr(node.inputWhere[i], node) : node.where;
}

const Location& paramPlace(const NodeSpec& node, const std::string& param) {
    auto it = node.paramWhere.find(param);
    return it != node.paramWhere.end() ? placeOr(it->second, node) : node.where;
}

std::vector<std::string> paramNames(const OperatorSpec& spec) {
    std::vector<std::string> names;
    for (const auto& p : spec.params) names.emplace_back(p.name);
    return names;
}

std::vector<std::string> opNames(const Registry& registry) {
    std::vector<std::string> names;
    for (const auto* e : registry.entries()) names.emplace_back(e->spec.op);
    return names;
}

// The variant alternatives, in ParamValue order, named the way ParamType names them.
ParamType heldType(const ParamValue& value) {
    static constexpr ParamType kByIndex[] = {ParamType::Int,        ParamType::Double,
                                             ParamType::Bool,       ParamType::String,
                                             ParamType::DoubleList, ParamType::StringList};
    return kByIndex[value.index()];
}

bool holdsDeclaredType(const ParamValue& value, ParamType type) {
    switch (type) {
    case ParamType::Int:
    case ParamType::Size: return std::holds_alternative<std::int64_t>(value);
    case ParamType::Double:
        return std::holds_alternative<double>(value) || std::holds_alternative<std::int64_t>(value);
    case ParamType::Bool: return std::holds_alternative<bool>(value);
    case ParamType::String: return std::holds_alternative<std::string>(value);
    case ParamType::DoubleList: return std::holds_alternative<std::vector<double>>(value);
    case ParamType::StringList: return std::holds_alternative<std::vector<std::string>>(value);
    }
    return false;
}

std::string formatBound(const ParamSpec& spec, double bound) {
    if (spec.type == ParamType::Size && bound >= 0)
        return formatBytes(static_cast<std::uint64_t>(bound));
    return formatParamValue(bound);
}

std::string describeRange(const ParamSpec& spec) {
    if (spec.min && spec.max)
        return "between " + formatBound(spec, *spec.min) + " and " + formatBound(spec, *spec.max);
    if (spec.min) return "at least " + formatBound(spec, *spec.min);
    return "at most " + formatBound(spec, *spec.max);
}

std::string formatGiven(const ParamSpec& spec, const ParamValue& value) {
    if (spec.type == ParamType::Size)
        return formatBytes(static_cast<std::uint64_t>(std::get<std::int64_t>(value)));
    return formatParamValue(value);
}

void checkChoice(const NodeSpec& node, const ParamSpec& spec, const std::string& given) {
    if (spec.choices.empty()) return;
    std::vector<std::string> choices(spec.choices.begin(), spec.choices.end());
    if (std::find(choices.begin(), choices.end(), given) != choices.end()) return;
    throw GraphError(paramPlace(node, std::string(spec.name)),
                     nodeLabel(node) + ": parameter '" + std::string(spec.name) + "' of op '" +
                         node.op + "' must be one of its choices, got '" + given + "' " +
                         suggestName(given, choices, "choices"));
}

void checkRange(const NodeSpec& node, const ParamSpec& spec, const ParamValue& value) {
    if (!spec.min && !spec.max) return;
    double number = std::holds_alternative<std::int64_t>(value)
                        ? static_cast<double>(std::get<std::int64_t>(value))
                        : std::get<double>(value);
    if ((spec.min && number < *spec.min) || (spec.max && number > *spec.max))
        throw GraphError(paramPlace(node, std::string(spec.name)),
                         nodeLabel(node) + ": parameter '" + std::string(spec.name) + "' of op '" +
                             node.op + "' must be " + describeRange(spec) + ", got " +
                             formatGiven(spec, value));
}

void checkParams(const NodeSpec& node, const OperatorSpec& spec) {
    for (const auto& entry : node.params.values()) {
        // Not a structured binding: clang 14 (the fuzz build) cannot capture one in a lambda.
        const std::string& name = entry.first;
        const ParamValue& value = entry.second;
        auto declared = std::find_if(spec.params.begin(), spec.params.end(),
                                     [&](const ParamSpec& p) { return p.name == name; });
        if (declared == spec.params.end())
            throw GraphError(paramPlace(node, name), nodeLabel(node) + ": unknown parameter '" +
                                                         name + "' for op '" + node.op + "' " +
                                                         suggestName(name, paramNames(spec)));
        if (!holdsDeclaredType(value, declared->type))
            throw GraphError(paramPlace(node, name), nodeLabel(node) + ": parameter '" + name +
                                                         "' of op '" + node.op + "' must be " +
                                                         withArticle(declared->type) + ", got " +
                                                         withArticle(heldType(value)));
    }
    for (const auto& p : spec.params) {
        std::string name(p.name);
        if (!node.params.has(name))
            throw GraphError(node.where, nodeLabel(node) + ": missing required parameter '" + name +
                                             "' (" + std::string(paramTypeName(p.type)) +
                                             (p.doc.empty() ? "" : ": ") + std::string(p.doc) +
                                             ") of op '" + node.op + "'");
        const ParamValue& value = node.params.values().at(name);
        switch (p.type) {
        case ParamType::Int:
        case ParamType::Double:
        case ParamType::Size: checkRange(node, p, value); break;
        case ParamType::String: checkChoice(node, p, std::get<std::string>(value)); break;
        // Choices on a list constrain each element; an op declaring them means exactly that.
        case ParamType::StringList:
            for (const auto& s : std::get<std::vector<std::string>>(value)) checkChoice(node, p, s);
            break;
        case ParamType::Bool:
        case ParamType::DoubleList: break;
        }
    }
}

std::string nodePlace(std::size_t index, const NodeSpec& node) {
    std::string s = "node #" + std::to_string(index + 1);
    if (node.where.line > 0) s += " at line " + std::to_string(node.where.line);
    return s;
}

void checkIdsAndOps(const GraphSpec& graph, const Registry& registry) {
    std::map<std::string_view, std::size_t> firstIndex;
    for (std::size_t i = 0; i < graph.nodes.size(); ++i) {
        const NodeSpec& node = graph.nodes[i];
        if (!isValidNodeId(node.id))
            throw GraphError(node.where, "node #" + std::to_string(i + 1) + ": bad id '" + node.id +
                                             "' (ids are letters, digits, '_' and '-', starting "
                                             "with a letter or '_')");
        auto [it, isNew] = firstIndex.emplace(node.id, i);
        if (!isNew)
            throw GraphError(node.where, nodeLabel(node) + ": duplicate id '" + node.id +
                                             "' (already used by " +
                                             nodePlace(it->second, graph.nodes[it->second]) + ")");
        const OperatorEntry* entry = registry.find(node.op);
        if (!entry)
            throw GraphError(placeOr(node.opWhere, node),
                             nodeLabel(node) + ": unknown op '" + node.op + "' " +
                                 suggestName(node.op, opNames(registry)));
        checkParams(node, entry->spec);
    }
}

std::string describePorts(const std::vector<PortSpec>& ports) {
    std::string s = std::to_string(ports.size()) + (ports.size() == 1 ? " input" : " inputs");
    if (ports.empty()) return s;
    s += " (";
    for (std::size_t i = 0; i < ports.size(); ++i)
        s += (i ? ", " : "") + std::string(ports[i].name) + ": " + std::string(ports[i].kind);
    return s + ")";
}

// A checkpoint keeps what a node sends for its unit's own stream (a scan, or a gathered stream).
// Below a node that splits that stream into sub-streams, or on a port other than the first, it
// would see sub-streams only, which it cannot keep: refuse it, naming the node that splits.
void checkCheckpointSeesWholeUnits(const GraphSpec& graph, const Registry& registry,
                                   const NodeSpec& node) {
    const NodeSpec* current = &node;
    while (!current->inputs.empty()) {
        if (registry.find(current->op)->spec.gather != Gather::PerStream) return;
        const NodeSpec* up = graph.findNode(current->inputs[0]);
        if (!up || !registry.find(up->op)) return;  // reported as a dangling input
        const OperatorSpec& upSpec = registry.find(up->op)->spec;
        const std::size_t port = outputPortIndex(upSpec, inputPortOf(*current, 0));
        if (upSpec.makesSubstreams || (port > 0 && port < upSpec.outputs.size()))
            throw GraphError(node.checkpointWhere.line > 0 ? node.checkpointWhere : node.where,
                             nodeLabel(node) + ": checkpoint: true keeps what a node sends for a "
                             "whole scan, but node '" + up->id + "' (" + up->op + ") above it "
                             "sends " + (port > 0 ? "sub-streams on port '" +
                                                        std::string(upSpec.outputs[port].name) + "'"
                                                  : std::string("the scan as sub-streams")) +
                             "; checkpoint '" + up->id + "' or a node above it (or a gathering "
                             "node below it) instead");
        current = up;
    }
}

void checkEdges(const GraphSpec& graph, const Registry& registry) {
    std::vector<std::string> ids;
    for (const auto& n : graph.nodes) ids.push_back(n.id);
    for (const NodeSpec& node : graph.nodes) {
        const OperatorEntry& entry = *registry.find(node.op);
        for (std::size_t i = 0; i < node.inputs.size(); ++i)
            if (!graph.findNode(node.inputs[i]))
                throw GraphError(inputPlace(node, i),
                                 nodeLabel(node) + ": dangling input '" + node.inputs[i] +
                                     "': no node has that id " +
                                     suggestName(node.inputs[i], ids, "nodes"));
        const auto& ports = entry.spec.inputs;
        if (node.checkpoint &&
            (entry.makeSource || entry.spec.concurrency == Concurrency::Parallel))
            throw GraphError(node.checkpointWhere.line > 0 ? node.checkpointWhere : node.where,
                             nodeLabel(node) + ": checkpoint: true needs a serial (or ordered) "
                             "operator that has inputs, and op '" + node.op + "' is " +
                             (entry.makeSource ? "a source" : "parallel") +
                             " (checkpoint the serial node below it instead, e.g. bin_to_voxel)");
        if (node.checkpoint) checkCheckpointSeesWholeUnits(graph, registry, node);
        if (entry.makeSource && !node.inputs.empty())
            throw GraphError(inputPlace(node, 0), nodeLabel(node) + ": op '" + node.op +
                                                      "' is a source and takes no inputs, got " +
                                                      std::to_string(node.inputs.size()));
        if (node.inputs.size() != ports.size()) {
            // Too many: point at the first one that has no port; too few: at the node.
            const Location& where =
                node.inputs.size() > ports.size() ? inputPlace(node, ports.size()) : node.where;
            throw GraphError(where, nodeLabel(node) + ": op '" + node.op + "' takes " +
                                        describePorts(ports) + ", got " +
                                        std::to_string(node.inputs.size()));
        }
        for (std::size_t i = 0; i < ports.size(); ++i) {
            const NodeSpec& upstream = *graph.findNode(node.inputs[i]);
            const OperatorSpec& upSpec = registry.find(upstream.op)->spec;
            std::string port = "input '" + std::string(ports[i].name) + "'";
            if (upSpec.outputs.empty())
                throw GraphError(inputPlace(node, i),
                                 nodeLabel(node) + ": " + port + " comes from node '" +
                                     upstream.id + "' (" + upstream.op + "), which has no outputs");
            const std::string_view wanted = inputPortOf(node, i);
            const std::size_t from = outputPortIndex(upSpec, wanted);
            if (from == upSpec.outputs.size()) {
                std::vector<std::string> names;
                for (const auto& o : upSpec.outputs) names.emplace_back(o.name);
                throw GraphError(inputPlace(node, i),
                                 nodeLabel(node) + ": " + port + " takes port '" +
                                     std::string(wanted) + "' of node '" + upstream.id + "' (" +
                                     upstream.op + "), which has no such output " +
                                     suggestName(wanted, names, "its outputs"));
            }
            const PortSpec& sent = upSpec.outputs[from];
            if (sent.kind != ports[i].kind)
                throw GraphError(inputPlace(node, i),
                                 nodeLabel(node) + ": " + port + " of op '" + node.op +
                                     "' takes '" + std::string(ports[i].kind) + "', but " +
                                     (upSpec.outputs.size() > 1
                                          ? "port '" + std::string(sent.name) + "' of "
                                          : std::string()) +
                                     "node '" + upstream.id + "' (" + upstream.op + ") sends '" +
                                     std::string(sent.kind) + "'");
        }
    }
}

std::size_t indexOf(const GraphSpec& graph, std::string_view id) {
    return static_cast<std::size_t>(graph.findNode(id) - graph.nodes.data());
}

// Every node left out of the topological order has an input that was left out too, so walking
// upstream from one of them must come back to a node already seen: that loop is a cycle.
void checkAcyclic(const GraphSpec& graph) {
    std::vector<std::size_t> order = graph.topologicalOrder();
    if (order.size() == graph.nodes.size()) return;
    std::vector<bool> isOrdered(graph.nodes.size(), false);
    for (std::size_t i : order) isOrdered[i] = true;
    std::size_t current = static_cast<std::size_t>(
        std::find(isOrdered.begin(), isOrdered.end(), false) - isOrdered.begin());
    std::vector<std::size_t> walk;
    while (std::find(walk.begin(), walk.end(), current) == walk.end()) {
        walk.push_back(current);
        for (const auto& input : graph.nodes[current].inputs) {
            std::size_t up = indexOf(graph, input);
            if (!isOrdered[up]) {
                current = up;
                break;
            }
        }
    }
    std::vector<std::size_t> cycle(std::find(walk.begin(), walk.end(), current), walk.end());
    // The walk went upstream; print it the way data flows, from the earliest node in the file.
    std::reverse(cycle.begin(), cycle.end());
    std::rotate(cycle.begin(), std::min_element(cycle.begin(), cycle.end()), cycle.end());
    std::string path;
    for (std::size_t i : cycle) path += graph.nodes[i].id + " -> ";
    path += graph.nodes[cycle.front()].id;
    const NodeSpec& first = graph.nodes[cycle.front()];
    throw GraphError(first.where, "cycle: " + path + " (a node cannot depend on its own output)");
}

void checkFactoriesAccept(const GraphSpec& graph, const Registry& registry) {
    for (const NodeSpec& node : graph.nodes) {
        const OperatorEntry& entry = *registry.find(node.op);
        try {
            if (entry.makeSource)
                entry.makeSource(node.params);
            else
                entry.makeOperator(node.params);
        } catch (const ParamError& e) {
            throw GraphError(paramPlace(node, e.param()),
                             nodeLabel(node) + ": op '" + node.op + "' rejects " + e.what());
        }
    }
}

} // namespace

const NodeSpec* GraphSpec::findNode(std::string_view id) const {
    for (const auto& n : nodes)
        if (n.id == id) return &n;
    return nullptr;
}

std::vector<std::size_t> GraphSpec::topologicalOrder() const {
    std::map<std::string_view, std::size_t> firstIndex;
    for (std::size_t i = 0; i < nodes.size(); ++i) firstIndex.emplace(nodes[i].id, i);
    std::vector<std::size_t> pendingInputs(nodes.size(), 0);
    std::vector<std::vector<std::size_t>> consumers(nodes.size());
    for (std::size_t i = 0; i < nodes.size(); ++i)
        for (const auto& input : nodes[i].inputs) {
            auto it = firstIndex.find(input);
            if (it == firstIndex.end()) continue;
            ++pendingInputs[i];
            consumers[it->second].push_back(i);
        }
    // An ordered set of ready nodes: taking the smallest index keeps ties in file order.
    std::set<std::size_t> ready;
    for (std::size_t i = 0; i < nodes.size(); ++i)
        if (pendingInputs[i] == 0) ready.insert(i);
    std::vector<std::size_t> order;
    while (!ready.empty()) {
        std::size_t i = *ready.begin();
        ready.erase(ready.begin());
        order.push_back(i);
        for (std::size_t c : consumers[i])
            if (--pendingInputs[c] == 0) ready.insert(c);
    }
    return order;
}

void validateGraph(const GraphSpec& graph, const Registry& registry) {
    checkIdsAndOps(graph, registry);
    checkEdges(graph, registry);
    checkAcyclic(graph);
    checkFactoriesAccept(graph, registry);
}

std::pair<std::string, std::string> splitInputRef(std::string_view ref) {
    const std::size_t dot = ref.find('.');
    if (dot == std::string_view::npos) return {std::string(ref), std::string()};
    return {std::string(ref.substr(0, dot)), std::string(ref.substr(dot + 1))};
}

std::string_view inputPortOf(const NodeSpec& node, std::size_t k) {
    return k < node.inputPorts.size() ? std::string_view(node.inputPorts[k]) : std::string_view();
}

std::size_t outputPortIndex(const OperatorSpec& spec, std::string_view name) {
    if (name.empty()) return 0;
    for (std::size_t p = 0; p < spec.outputs.size(); ++p)
        if (spec.outputs[p].name == name) return p;
    return spec.outputs.size();
}

std::string inputRefOf(const NodeSpec& node, std::size_t k) {
    const std::string_view port = inputPortOf(node, k);
    return node.inputs[k] + (port.empty() ? std::string() : "." + std::string(port));
}

bool isValidNodeId(std::string_view id) {
    auto isLetter = [](char c) {
        return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_';
    };
    auto isDigit = [](char c) { return c >= '0' && c <= '9'; };
    if (id.empty() || !isLetter(id[0])) return false;
    return std::all_of(id.begin() + 1, id.end(),
                       [&](char c) { return isLetter(c) || isDigit(c) || c == '-'; });
}

std::string suggestName(std::string_view given, const std::vector<std::string>& known,
                        std::string_view label) {
    std::string s = "(";
    const std::string* best = nullptr;
    std::size_t bestDistance = 3;
    for (const auto& k : known) {
        std::size_t d = editDistance(given, k);
        if (d < bestDistance && d < given.size()) {
            best = &k;
            bestDistance = d;
        }
    }
    if (best) s += "did you mean '" + *best + "'? ";
    s += std::string(label) + ": " + (known.empty() ? std::string("none") : joined(known));
    return s + ")";
}

} // namespace rf
