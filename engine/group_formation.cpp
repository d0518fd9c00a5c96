/// @file
/// @brief GroupFormation: groups by name, members sorted by name, keys from the plan.
#include "engine/group_formation.h"

#include <algorithm>
#include <map>
#include <stdexcept>
#include <utility>

namespace rf {

FormedGroups GroupFormation::form(NodeRuntime& n, const RerunPlan& plan, const UnitMap& units,
                                  const std::vector<std::uint32_t>& familyOf) {
    // Member order is by name, never by stream id: ids of sub-streams depend on timing.
    struct Forming {
        std::vector<std::pair<std::string, std::uint32_t>> live;  ///< (member name, stream)
        StoredGroup stored;                                        ///< or: shards, sorted
    };
    std::map<std::string, Forming> groups;
    for (std::uint32_t s : n.openStreams) {
        const std::string& name = n.streams->at(s).inInfo.name;
        std::string key = "all";
        if (n.gather == Gather::BySubstreamName) key = name.substr(name.rfind('/') + 1);
        groups[key].live.emplace_back(name, s);
    }
    if (n.shards) {
        if (!groups.empty())
            throw std::logic_error(nodeLabel(*n.spec) + ": streams reached a node whose members "
                                   "are read from checkpoints");
        for (auto& [name, stored] : n.shards->takeGroups()) groups[name].stored = std::move(stored);
    }
    n.openStreams.clear();
    n.isGatherFormed = true;
    const std::size_t up = static_cast<std::size_t>(n.upstream);
    std::vector<std::pair<std::string, std::string>> siblings;
    for (auto& [name, forming] : groups) {
        std::sort(forming.live.begin(), forming.live.end());
        std::vector<std::pair<std::string, std::string>> memberKeys;
        for (const auto& [memberName, s] : forming.live) {
            const auto unit = units.find({up, familyOf[s]});
            memberKeys.emplace_back(memberName,
                                    unit != units.end() ? unit->second.key : std::string());
        }
        for (const StoredShard& shard : forming.stored)
            memberKeys.emplace_back(n.shards->memberName(shard),
                                    n.shards->segment(shard.segment).unitKey);
        std::string key = plan.groupKey(n.index, name, memberKeys);
        if (const auto p = mPredictedKeys.find(n.index); p != mPredictedKeys.end())
            if (const auto k = p->second.keys.find(name); k != p->second.keys.end()) key = k->second;
        siblings.emplace_back(name, key);
    }
    mPredictedKeys.erase(n.index);
    FormedGroups formed;
    // What the gathering nodes below will form from these streams, once for all of them.
    formed.below = plan.predictBelow(n.index, siblings);
    for (const auto& [node, prediction] : formed.below) mPredictedKeys[node] = prediction;
    formed.groups.reserve(groups.size());
    std::size_t index = 0;
    for (auto& [name, forming] : groups) {
        FormedGroup& group = formed.groups.emplace_back();
        group.name = name;
        group.key = siblings[index++].second;
        StreamInfo& info = group.info;
        info.name = name;
        for (const auto& [memberName, s] : forming.live) {
            const StreamInfo& in = n.streams->at(s).inInfo;
            info.expectedChunks += in.expectedChunks;
            info.expectedPoints += in.expectedPoints;
            info.memberNames.push_back(memberName);
            info.memberHeaders.push_back(in.header);
            group.liveMembers.push_back(s);
        }
        for (const StoredShard& shard : forming.stored) {
            // Headers are read when the group opens (readMemberHeaders): not kept while it waits.
            info.expectedChunks += shard.chunkRecords.size();
            info.memberNames.push_back(n.shards->memberName(shard));
        }
        if (!info.memberHeaders.empty()) info.header = info.memberHeaders.front();
        group.storedMembers = std::move(forming.stored);
    }
    return formed;
}

} // namespace rf
