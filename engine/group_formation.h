/// @file
/// @brief Group formation: once everything above a gathering node has finished, its input
/// streams (or the shards that wait for it in the checkpoints above) go into groups by name, one
/// gathered stream each, and every group gets its unit's key. Member order is by name, never by
/// stream id: ids of sub-streams depend on timing. RerunActivation then makes the gathered
/// streams and decides their units (through StreamLifecycle, which owns streams, units and
/// pairs); this part says what the groups are.
#pragma once

#include "engine/checkpoint_shards.h"
#include "engine/node_runtime.h"
#include "engine/operator.h"
#include "engine/rerun_plan.h"
#include "engine/unit_ledger.h"

#include <cstdint>
#include <string>
#include <vector>

namespace rf {

/// One gathered stream a node forms, before it exists.
struct FormedGroup {
    std::string name;
    std::string key;  ///< its unit's journal key
    /// Its members' names (in order) and expected sizes; live members' headers too (stored
    /// members' are read when the group opens: not kept while it waits).
    StreamInfo info;
    std::vector<std::uint32_t> liveMembers;  ///< member streams at the node, in order
    StoredGroup storedMembers;               ///< or: shards in the checkpoints above, in order
};

/// A gathering node's groups, by name.
struct FormedGroups {
    std::vector<FormedGroup> groups;
    /// What the gathering nodes below will form from these streams, once for all of them
    /// (RerunPlan::decide's `below`).
    RerunPlan::Predicted below;
};

class GroupFormation {
public:
    /// Puts node n's open streams (or, if it keeps shards, its shards) into groups: n holds no
    /// open stream any more and is formed. Keys of members come from their units at the node
    /// above (`units`, by the members' `familyOf`), or are predicted when groups above formed.
    /// @throw std::logic_error if streams reached a node whose members are read from checkpoints.
    FormedGroups form(NodeRuntime& n, const RerunPlan& plan, const UnitMap& units,
                      const std::vector<std::uint32_t>& familyOf);

private:
    /// By gathering node, the keys of the streams it will form, by name: predicted when the
    /// groups above it formed (RerunPlan::predictBelow), used when its own groups form.
    RerunPlan::Predicted mPredictedKeys;
};

} // namespace rf
