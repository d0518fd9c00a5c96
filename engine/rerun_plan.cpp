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

/// Units of parameters that name files or folders: their values enter keys absolute and normal,
/// so `scans/a.pfm`, `./scans/a.pfm` and `/work/scans/a.pfm` are one unit of work.
bool isPathUnit(std::string_view unit) {
    return unit == kInputFileUnit || unit == "input files" || unit == "output file" ||
           unit == "output folder";
}

std::string normalPath(const std::string& path) {
    if (path.empty()) return path;
    std::error_code ec;
    auto normal = std::filesystem::absolute(path, ec).lexically_normal();
    if (ec) return path;
    if (!normal.has_filename() && normal.has_relative_path()) normal = normal.parent_path();
    return normal.string();
}

/// The value as it enters a key: paths made absolute and normal, the rest as written.
std::string keyText(const ParamSpec* spec, const ParamValue& value) {
    if (!spec || !isPathUnit(spec->unit)) return formatParamValue(value);
    if (const auto* one = std::get_if<std::string>(&value)) return formatParamValue(normalPath(*one));
    if (const auto* many = std::get_if<std::vector<std::string>>(&value)) {
        std::vector<std::string> normal;
        for (const auto& v : *many) normal.push_back(normalPath(v));
        return formatParamValue(normal);
    }
    return formatParamValue(value);
}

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
        for (const auto& [name, value] : n.params.values()) {
            const ParamSpec* spec = nullptr;
            if (self)
                for (const ParamSpec& candidate : self->spec.params)
                    if (candidate.name == name) spec = &candidate;
            text += " " + name + "=" + keyText(spec, value);
        }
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
        // Not written since it was journaled: no need to read it back.
        if (const std::string stamp = o.value("stamp", std::string());
            !stamp.empty() && stamp == fileStamp(path))
            continue;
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

const UnitRecord* RerunPlan::recordOf(const std::string& key) const {
    const auto it = mByKey.find(key);
    return it == mByKey.end() ? nullptr : &it->second;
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

std::vector<std::filesystem::path> RerunPlan::checkpointsUnderOtherKeys(
    std::size_t node, const std::string& unitName, const std::string& key) const {
    std::vector<std::filesystem::path> paths;
    const auto it = mKeysByUnit.find({mGraph.nodes[node].id, unitName});
    if (it == mKeysByUnit.end()) return paths;
    for (const auto& other : it->second) {
        if (other == key) continue;
        const UnitRecord& record = mByKey.at(other);
        if (record.contains("checkpoint") && record["checkpoint"].contains("path") &&
            record["checkpoint"]["path"].is_string())
            paths.emplace_back(record["checkpoint"]["path"].get<std::string>());
    }
    return paths;
}

bool RerunPlan::isDone(std::size_t node, const std::string& key) const {
    const UnitRecord* record = intactRecord(key);
    if (!record || record->value("node", std::string()) != mGraph.nodes[node].id) return false;
    return !mGraph.nodes[node].checkpoint || record->contains("checkpoint");
}

std::optional<RerunPlan::Members> RerunPlan::membersAt(std::size_t top, std::size_t gather,
                                                      const std::string& name,
                                                      const std::string& topKey) const {
    std::vector<std::size_t> path;  // top .. the node above gather
    for (std::size_t n = gather; n != top;) {
        n = static_cast<std::size_t>(mUpstream[n]);
        path.insert(path.begin(), n);
    }
    std::map<std::size_t, std::string> keys{{top, topKey}};
    for (std::size_t i = 1; i < path.size(); ++i)
        keys[path[i]] = chainKey(keys.at(path[i - 1]), path[i]);
    const std::string& upKey = keys.at(path.back());
    if (upKey.empty()) return std::nullopt;
    // The lowest node on the way that makes sub-streams names what reaches the gather.
    std::optional<std::size_t> maker;
    std::size_t port = 0;
    for (std::size_t i = 0; i < path.size(); ++i) {
        const std::size_t below = i + 1 < path.size() ? path[i + 1] : gather;
        const OperatorEntry* entry = mRegistry.find(mGraph.nodes[path[i]].op);
        const std::size_t edgePort = outputPortIndex(entry->spec, inputPortOf(mGraph.nodes[below], 0));
        if (entry->spec.makesSubstreams || edgePort > 0) {
            maker = path[i];
            port = edgePort;
        }
    }
    if (!maker) return Members{{name, upKey}};
    // Its journal record lists the sub-streams it made by port, named from the family's stream;
    // only a node that makes nothing but sub-streams is certain not to send that stream too.
    const OperatorEntry* entry = mRegistry.find(mGraph.nodes[*maker].op);
    const auto record = mByKey.find(keys.at(*maker));
    if (!entry->spec.makesSubstreams || record == mByKey.end() ||
        record->second.value("node", std::string()) != mGraph.nodes[*maker].id ||
        !record->second.contains("substreams") || !record->second["substreams"].is_array() ||
        record->second["substreams"].size() <= port ||
        !record->second["substreams"][port].is_array())
        return std::nullopt;
    Members members;
    for (const auto& sub : record->second["substreams"][port]) {
        if (!sub.is_string()) return std::nullopt;
        members.emplace_back(name + "/" + sub.get<std::string>(), upKey);
    }
    return members;
}

RerunPlan::Predicted RerunPlan::predictBelow(std::size_t top, const Siblings& siblings) const {
    Predicted predicted;
    if (siblings.empty()) return predicted;
    for (std::size_t gather : region(top)) {
        if (gather == top || !isGathering(gather)) continue;
        const Gather mode = mRegistry.find(mGraph.nodes[gather].op)->spec.gather;
        std::map<std::string, Members> groups;
        bool isPredictable = true;
        for (const auto& [name, key] : siblings) {
            const auto members = membersAt(top, gather, name, key);
            if (!members) {
                isPredictable = false;
                break;
            }
            for (const auto& member : *members) groups[groupOf(mode, member.first)].push_back(member);
        }
        if (!isPredictable) continue;
        Prediction& prediction = predicted[gather];
        Siblings formed;
        for (auto& [group, members] : groups) {
            std::sort(members.begin(), members.end());
            const std::string key = groupKey(gather, group, members);
            prediction.keys[group] = key;
            formed.emplace_back(group, key);
        }
        prediction.below = std::make_shared<const Predicted>(predictBelow(gather, formed));
    }
    return predicted;
}

std::string RerunPlan::groupOf(Gather mode, const std::string& memberName) {
    return mode == Gather::All ? std::string("all") : memberName.substr(memberName.rfind('/') + 1);
}

UnitDecision RerunPlan::decide(std::size_t top, const std::string& topKey,
                               const std::string& topName, const Predicted* below) const {
    UnitDecision d;
    const auto nodes = region(top);
    auto isBoundary = [&](std::size_t n) { return n != top && isGathering(n); };
    d.keys[top] = topKey;
    for (std::size_t n : nodes)
        if (n != top && !isBoundary(n))
            d.keys[n] = chainKey(d.keys.at(static_cast<std::size_t>(mUpstream[n])), n);
    const PartPhase ownPhase = mPart ? mPart->part().phase : PartPhase::Whole;
    const auto isLaterPhase = [&](std::size_t n) {
        return mPart && ownPhase != PartPhase::Whole && mPart->phases().phaseOf(n) > ownPhase;
    };
    if (mPart && (isLaterPhase(top) ||
                  (mPart->phases().phaseOf(top) == ownPhase && !mPart->holds(top, topName)))) {
        for (std::size_t n : nodes) d.roles[n] = UnitRole::None;
        return d;
    }

    // A gathering node at the bottom of the region takes the family unless its streams were
    // predicted: from the streams formed with this one (`below`), or, for scans, from the
    // journal (predictFromJournal) when every stream it would form is done.
    auto takes = [&](std::size_t gather) {
        if (below == nullptr) return mDoneGathers.count(gather) ? UnitRole::None : UnitRole::Run;
        const auto predicted = below->find(gather);
        if (predicted == below->end()) return UnitRole::Run;
        const Gather mode = mRegistry.find(mGraph.nodes[gather].op)->spec.gather;
        const auto own = predicted->second.keys.find(groupOf(mode, topName));
        if (own == predicted->second.keys.end()) return UnitRole::Run;
        const UnitDecision next = decide(gather, own->second, own->first, predicted->second.below.get());
        return next.roles.at(gather) == UnitRole::None ? UnitRole::None : UnitRole::Run;
    };

    for (auto it = nodes.rbegin(); it != nodes.rend(); ++it) {
        const std::size_t n = *it;
        if (isBoundary(n)) {
            d.roles[n] = isLaterPhase(n) ? UnitRole::None : takes(n);
            continue;
        }
        bool wanted = false;
        // A consumer that replays its checkpoint needs nothing from above.
        for (std::size_t c : mConsumers[n]) wanted = wanted || d.roles.at(c) == UnitRole::Run;
        const bool done = isDone(n, d.keys.at(n));
        // A later part reads what this part's cut node leaves: it is this part's result.
        const bool isPartResult = mPart && mPart->phases().isCut(n) &&
                                  mPart->phases().phaseOf(n) == ownPhase;
        UnitRole role = UnitRole::Run;
        if (isSink(n))
            role = done ? UnitRole::None : UnitRole::Run;
        else if (!wanted)
            role = isPartResult && !done ? UnitRole::Run : UnitRole::None;
        else if (mGraph.nodes[n].checkpoint && done)
            role = UnitRole::Replay;
        d.roles[n] = role;
    }
    return d;
}

std::map<std::size_t, RerunPlan::Siblings> RerunPlan::predictGathers(
    const std::vector<SourceUnit>& scans) const {
    // Gathering node → its streams' members (name, upstream unit key), by stream name.
    std::map<std::size_t, std::map<std::string, Members>> formed;
    std::set<std::size_t> unknown;
    for (const SourceUnit& scan : scans) {
        for (std::size_t gather : region(scan.node)) {
            if (gather == scan.node || !isGathering(gather) || unknown.count(gather)) continue;
            const auto members = membersAt(scan.node, gather, scan.name, scan.key);
            if (!members) {
                unknown.insert(gather);
                continue;
            }
            const Gather mode = mRegistry.find(mGraph.nodes[gather].op)->spec.gather;
            auto& streams = formed[gather];
            for (const auto& member : *members) streams[groupOf(mode, member.first)].push_back(member);
        }
    }
    std::map<std::size_t, Siblings> predicted;
    for (auto& [gather, streams] : formed) {
        if (unknown.count(gather)) continue;
        Siblings& siblings = predicted[gather];
        for (auto& [name, members] : streams) {
            std::sort(members.begin(), members.end());
            siblings.emplace_back(name, groupKey(gather, name, members));
        }
    }
    return predicted;
}

void RerunPlan::predictFromJournal(const std::vector<SourceUnit>& scans) {
    for (const auto& [gather, siblings] : predictGathers(scans)) {
        const Predicted below = predictBelow(gather, siblings);
        bool isDoneAll = true;
        for (const auto& [name, key] : siblings) {
            const UnitDecision d = decide(gather, key, name, &below);
            for (const auto& [node, role] : d.roles) isDoneAll = isDoneAll && role == UnitRole::None;
            if (!isDoneAll) break;
        }
        if (isDoneAll) mDoneGathers.insert(gather);
    }
}

} // namespace rf
