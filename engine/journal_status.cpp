/// @file
/// @brief journalStatus: the plan's decisions for every scan, read as states.
#include "engine/journal_status.h"

#include <nlohmann/json.hpp>

#include <set>
#include <string>

namespace rf {

std::vector<StreamStatus> journalStatus(const GraphSpec& graph,
                                        const std::vector<NodeRuntime>& nodes, RerunPlan& plan) {
    std::vector<RerunPlan::SourceUnit> scans;
    for (std::size_t i : graph.topologicalOrder())
        for (std::uint32_t s : nodes[i].discovered) {
            const StreamInfo& info = nodes[i].streams->at(s).outInfo;
            scans.push_back({i, info.name, plan.sourceKey(i, info.name, info.sourceIdentity)});
        }
    plan.predictFromJournal(scans);
    std::vector<StreamStatus> out;
    std::set<std::size_t> later;
    for (std::size_t i : graph.topologicalOrder()) {
        const NodeRuntime& n = nodes[i];
        for (std::uint32_t s : n.discovered) {
            const StreamInfo& info = n.streams->at(s).outInfo;
            const std::string key = plan.sourceKey(i, info.name, info.sourceIdentity);
            const UnitDecision decision = plan.decide(i, key, info.name);
            std::vector<StreamStatus> units;
            bool isAnyStale = false;
            for (std::size_t node : plan.region(i)) {
                if (node != i && plan.isGathering(node)) {
                    for (std::size_t d : nodes[node].descendants) later.insert(d);
                    later.insert(node);
                    continue;
                }
                StreamStatus status;
                status.node = nodes[node].spec->id;
                status.stream = info.name;
                const std::string& unitKey = decision.keys.at(node);
                const UnitRole role = decision.roles.at(node);
                const bool isJournaled = plan.isSink(node) || nodes[node].spec->checkpoint;
                std::string why;
                const UnitRecord* record = plan.intactRecord(unitKey, &why);
                if (key.empty()) {
                    status.state = StreamStatus::State::NotJournaled;
                    status.reason = "its source gives no input identity";
                } else if (role != UnitRole::Run) {
                    status.state = StreamStatus::State::Done;
                    if (role == UnitRole::Replay) status.reason = "replayed from its checkpoint";
                } else if (isJournaled && record == nullptr && why != "not journaled") {
                    status.state = StreamStatus::State::Stale;
                    status.reason = why;
                } else if (isJournaled && plan.earlierRecord(node, info.name, unitKey)) {
                    status.state = StreamStatus::State::Stale;
                    status.reason = "the graph, a parameter, the rangeflow version or an input "
                                    "file changed since it was done";
                }
                if (status.state == StreamStatus::State::Done && record && isJournaled) {
                    for (const auto& o : record->value("outputs", nlohmann::json::array())) {
                        status.outputs += 1;
                        status.outputBytes += o.value("size", std::uint64_t{0});
                    }
                    if (record->contains("checkpoint"))
                        status.outputBytes += record->at("checkpoint").value("size", std::uint64_t{0});
                }
                isAnyStale = isAnyStale || status.state == StreamStatus::State::Stale;
                units.push_back(std::move(status));
            }
            for (auto& u : units)
                if (isAnyStale && u.state == StreamStatus::State::Pending) {
                    u.state = StreamStatus::State::Stale;
                    u.reason = "feeds a stale unit below";
                }
            out.insert(out.end(), units.begin(), units.end());
        }
    }
    for (std::size_t node : later) {
        StreamStatus status;
        status.node = nodes[node].spec->id;
        status.stream = "*";
        status.state = StreamStatus::State::Later;
        status.reason = "its units are gathered streams, decided when they form after the scans; " +
                        std::to_string(plan.recordCount(node)) + " journaled";
        out.push_back(std::move(status));
    }
    return out;
}

} // namespace rf
