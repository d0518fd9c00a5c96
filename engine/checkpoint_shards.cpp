/// @file
/// @brief CheckpointShards: groups sorted by member name when they are taken.
#include "engine/checkpoint_shards.h"

#include <algorithm>

namespace rf {

std::map<std::string, StoredGroup> CheckpointShards::takeGroups() {
    std::map<std::string, StoredGroup> groups;
    groups.swap(mGroups);
    for (auto& [name, members] : groups)
        std::sort(members.begin(), members.end(), [&](const StoredShard& a, const StoredShard& b) {
            return memberName(a) < memberName(b);
        });
    return groups;
}

} // namespace rf
