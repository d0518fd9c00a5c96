/// @file
/// @brief Journal keys and the run / replay / skip decision per unit of work.
#include "engine/rerun_plan.h"

#include "engine/file_identity.h"
#include "engine/spill.h"

#include <algorithm>
#include <cstdio>
#include <functional>
#include <set>

namespace rf {

std::string unitKeyOf(const std::string& text) {
    std::uint64_t fnv = 1469598103934665603ull;
    for (unsigned char c : text) fnv = (fnv ^ c) * 1099511628211ull;
    char hex[32];
    std::snprintf(hex, sizeof hex, "%016llx%08x", static_cast<unsigned long long>(fnv),
                  crc32c(text.data(), text.size()));
    return hex;
}

namespace {

constexpr std::string_view kInputFileUnit = "input file";

std::vector<std::string> inputFilesOf(const NodeSpec& node, const OperatorSpec& spec) {
    std::vector<std::string> files;
    for (const ParamSpec& p : spec.params) {
        if (p.unit != kInputFileUnit || !node.params.has(p.name)) continue;
        const ParamValue& value = node.params.values().at(std::string(p.name));
        if (const auto* one = std::get_if<std::string>(&value); one && !one->empty())
            files.push_back(*one);
        if (const auto* many = std::get_if<std::vector<std::string>>(&value))
            for (const auto& f : *many)
                if (!f.empty()) files.push_back(f);
    }
    return files;
}

} // namespace

RerunPlan::RerunPlan(const GraphSpec& graph, const Registry& registry, std::string version,
                     const std::vector<std::string>& records)
    : mGraph(graph), mRegistry(registry), mVersion(std::move(version)) {
    const std::size_t count = graph.nodes.size();
    mConsumers.resize(count);
    mUpstream.assign(count, -1);
    std::map<std::string, std::size_t> indexOf;
    for (std::size_t i = 0; i < count; ++i) indexOf[graph.nodes[i].id] = i;
    for (std::size_t i = 0; i < count; ++i) {
        const NodeSpec& n = graph.nodes[i];
        if (!n.inputs.empty()) {
            const std::size_t up = indexOf.at(n.inputs[0]);
            mUpstream[i] = static_cast<int>(up);
            mConsumers[up].push_back(i);
        }
    }
    for (std::size_t i = 0; i < count; ++i) {
        const NodeSpec& n = graph.nodes[i];
        std::string text = n.id + " " + n.op;
        // Which port a node takes is part of what it computes; and an operator with several
        // ports sends on those that have consumers only (Context::isOutputConnected).
        if (mUpstream[i] >= 0)
            if (const OperatorEntry* up = registry.find(graph.nodes[std::size_t(mUpstream[i])].op))
                if (const std::size_t port = outputPortIndex(up->spec, inputPortOf(n, 0)); port > 0)
                    text += " from=" + std::string(up->spec.outputs.at(port).name);
        const OperatorEntry* self = registry.find(n.op);
        if (self && self->spec.outputs.size() > 1) {
            std::set<std::size_t> connected;
            for (std::size_t c : mConsumers[i])
                connected.insert(outputPortIndex(self->spec, inputPortOf(graph.nodes[c], 0)));
            text += " sends=";
            for (std::size_t port : connected) text += std::to_string(port) + ",";
        }
        for (const auto& [name, value] : n.params.values())
            text += " " + name + "=" + formatParamValue(value);
        if (self)
            for (const auto& file : inputFilesOf(n, self->spec)) text += " <" + fileIdentity(file);
        mNodeText.push_back(std::move(text));
    }
    for (const auto& text : records) {
        auto record = nlohmann::json::parse(text, nullptr, false);
        if (!record.is_object() || !record.contains("key") || !record["key"].is_string() ||
            !record.contains("node") || !record["node"].is_string() || !record.contains("unit") ||
            !record["unit"].is_string())
            continue;
        const std::string key = record["key"].get<std::string>();
        mKeysByUnit[{record["node"].get<std::string>(), record["unit"].get<std::string>()}]
            .push_back(key);
        mByKey[key] = std::move(record);
    }
}

std::string RerunPlan::nodeText(std::size_t node) const { return mNodeText[node]; }

std::string RerunPlan::sourceKey(std::size_t node, const std::string& streamName,
                                 const std::string& sourceIdentity) const {
    if (sourceIdentity.empty()) return "";
    return unitKeyOf("rangeflow " + mVersion + "\n" + nodeText(node) + '\0' + streamName + '\0' +
                     sourceIdentity);
}

std::string RerunPlan::chainKey(const std::string& upstreamKey, std::size_t node) const {
    if (upstreamKey.empty()) return "";
    return unitKeyOf(upstreamKey + "\n" + nodeText(node));
}

std::string RerunPlan::groupKey(std::size_t node, const std::string& groupName,
                                const std::vector<std::pair<std::string, std::string>>& members) const {
    std::string text = "rangeflow " + mVersion + "\n" + nodeText(node) + "\ngroup " + groupName;
    for (const auto& [name, key] : members) {
        if (key.empty()) return "";
        text += '\0' + name + '=' + key;
    }
    return unitKeyOf(text);
}

bool RerunPlan::isGathering(std::size_t node) const {
    const OperatorEntry* entry = mRegistry.find(mGraph.nodes[node].op);
    return entry && entry->spec.gather != Gather::PerStream;
}

bool RerunPlan::isSink(std::size_t node) const { return mConsumers[node].empty(); }

std::vector<std::size_t> RerunPlan::region(std::size_t top) const {
    std::set<std::size_t> inside{top};
    std::vector<std::size_t> frontier{top};
    while (!frontier.empty()) {
        const std::size_t n = frontier.back();
        frontier.pop_back();
        if (n != top && isGathering(n)) continue;
        for (std::size_t c : mConsumers[n])
            if (inside.insert(c).second) frontier.push_back(c);
    }
    std::vector<std::size_t> ordered;
    for (std::size_t i : mGraph.topologicalOrder())
        if (inside.count(i)) ordered.push_back(i);
    return ordered;
}

namespace {

/// "" when the record's checkpoint and outputs are what it says, else why not.
std::string damageOf(const UnitRecord& record) {
    if (record.contains("checkpoint")) {
        const auto& c = record["checkpoint"];
        const std::string path = c.value("path", std::string());
        std::error_code ec;
        const auto size = std::filesystem::file_size(path, ec);
        if (ec || size != c.value("size", std::uint64_t{0}))
            return "checkpoint " + path + (ec ? " is missing" : " changed");
    }
    if (!record.contains("outputs") || !record["outputs"].is_array())
        return "the journal record lists no outputs";
    for (const auto& o : record["outputs"]) {
        FileContent expected;
        expected.exists = true;
        expected.size = o.value("size", std::uint64_t{0});
        expected.crc32c = o.value("crc32c", std::uint32_t{0});
        const std::string path = o.value("path", std::string());
        const FileContent found = fileContent(path);
        if (!(found == expected)) return path + (found.exists ? " changed" : " is missing");
    }
    return "";
}

} // namespace

const UnitRecord* RerunPlan::intactRecord(const std::string& key, std::string* why) const {
    const auto it = mByKey.find(key);
    if (key.empty() || it == mByKey.end()) {
        if (why) *why = "not journaled";
        return nullptr;
    }
    auto cached = mIntact.find(key);
    if (cached == mIntact.end()) cached = mIntact.emplace(key, damageOf(it->second)).first;
    if (cached->second.empty()) return &it->second;
    if (why) *why = cached->second;
    return nullptr;
}

std::size_t RerunPlan::recordCount(std::size_t node) const {
    std::size_t count = 0;
    for (const auto& [unit, keys] : mKeysByUnit)
        if (unit.first == mGraph.nodes[node].id) count += keys.size();
    return count;
}

const UnitRecord* RerunPlan::earlierRecord(std::size_t node, const std::string& unitName,
                                           const std::string& key) const {
    const auto it = mKeysByUnit.find({mGraph.nodes[node].id, unitName});
    if (it == mKeysByUnit.end()) return nullptr;
    for (const auto& k : it->second)
        if (k != key) return &mByKey.at(k);
    return nullptr;
}

bool RerunPlan::isDone(std::size_t node, const std::string& key) const {
    const UnitRecord* record = intactRecord(key);
    if (!record || record->value("node", std::string()) != mGraph.nodes[node].id) return false;
    return !mGraph.nodes[node].checkpoint || record->contains("checkpoint");
}

UnitDecision RerunPlan::decide(std::size_t top, const std::string& topKey,
                               const std::vector<std::pair<std::string, std::string>>& siblings) const {
    UnitDecision d;
    const auto nodes = region(top);
    auto isBoundary = [&](std::size_t n) { return n != top && isGathering(n); };
    d.keys[top] = topKey;
    for (std::size_t n : nodes)
        if (n != top && !isBoundary(n))
            d.keys[n] = chainKey(d.keys.at(static_cast<std::size_t>(mUpstream[n])), n);

    // A gathering node below a gathering top sees, per stream formed at the top, that stream
    // unchanged (when nothing between makes sub-streams), so its own streams can be predicted.
    auto takes = [&](std::size_t gather) {
        if (siblings.empty()) return UnitRole::Run;
        // On every edge from the top down: no node that makes sub-streams, and no later output
        // port (which carries sub-streams only), since their names are unknown at the top.
        std::vector<std::size_t> between;
        for (std::size_t n = gather; n != top; n = static_cast<std::size_t>(mUpstream[n])) {
            const std::size_t up = static_cast<std::size_t>(mUpstream[n]);
            const OperatorEntry* entry = mRegistry.find(mGraph.nodes[up].op);
            if (entry && (entry->spec.makesSubstreams ||
                          outputPortIndex(entry->spec, inputPortOf(mGraph.nodes[n], 0)) > 0))
                return UnitRole::Run;
            if (up != top) between.insert(between.begin(), up);
        }
        std::string ownName;
        std::map<std::string, std::vector<std::pair<std::string, std::string>>> groups;
        const Gather mode = mRegistry.find(mGraph.nodes[gather].op)->spec.gather;
        for (const auto& [name, key] : siblings) {
            std::string memberKey = key;
            for (std::size_t n : between) memberKey = chainKey(memberKey, n);
            const std::string group =
                mode == Gather::All ? std::string("all") : name.substr(name.rfind('/') + 1);
            if (key == topKey) ownName = group;
            groups[group].emplace_back(name, memberKey);
        }
        if (ownName.empty()) return UnitRole::Run;
        for (auto& [group, members] : groups) {
            std::sort(members.begin(), members.end());
            d.predictedKeys[gather][group] = groupKey(gather, group, members);
        }
        const UnitDecision below = decide(gather, d.predictedKeys[gather][ownName]);
        return below.roles.at(gather) == UnitRole::None ? UnitRole::None : UnitRole::Run;
    };

    for (auto it = nodes.rbegin(); it != nodes.rend(); ++it) {
        const std::size_t n = *it;
        if (isBoundary(n)) {
            d.roles[n] = takes(n);
            continue;
        }
        bool wanted = false;
        // A consumer that replays its checkpoint needs nothing from above.
        for (std::size_t c : mConsumers[n]) wanted = wanted || d.roles.at(c) == UnitRole::Run;
        const bool done = isDone(n, d.keys.at(n));
        UnitRole role = UnitRole::Run;
        if (isSink(n))
            role = done ? UnitRole::None : UnitRole::Run;
        else if (!wanted)
            role = UnitRole::None;
        else if (mGraph.nodes[n].checkpoint && done)
            role = UnitRole::Replay;
        d.roles[n] = role;
    }
    return d;
}

} // namespace rf
