/// @file
/// @brief Rerun activation: carries out what the rerun plan (rerun_plan.h) decides for each family
/// of streams as it appears — the scans at the start, a gathering node's groups once its
/// upstream has finished, each sub-stream when it is made. It records the roles of the family's
/// units, makes the stream active at every node that runs or replays it (a replaying node sends
/// it from its checkpoint, like a source), registers the shards that gathering nodes below read
/// from checkpoints, and counts what is reused.
///
/// It changes stream states, units and pairs (through StreamLifecycle) but never runs or
/// dispatches anything: a stream it activates is only marked ready. Not thread-safe: the
/// scheduler's lock guards it.
#pragma once

#include "engine/checkpoint_shards.h"
#include "engine/group_formation.h"
#include "engine/node_runtime.h"
#include "engine/registry.h"
#include "engine/rerun_plan.h"
#include "engine/stream_checkpoint.h"
#include "engine/stream_lifecycle.h"

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace rf {

class RerunActivation {
public:
    /// Every argument outlives it.
    RerunActivation(std::vector<NodeRuntime>& nodes, StreamLifecycle& lifecycle, RerunPlan& plan,
                    const PayloadCodecs& codecs)
        : mNodes(nodes), mLifecycle(lifecycle), mPlan(plan), mCodecs(codecs) {}

    /// Decides every discovered scan (sources in `topologicalOrder`) at once: a scan that runs is
    /// active and ready at its source, one that does not is forgotten there (nothing of it is
    /// read); below, each node that runs or replays it. Call once, after discovery.
    /// @throw SpillCorruption for a checkpoint whose index cannot be read (it is deleted).
    void planScans(const std::vector<std::size_t>& topologicalOrder);

    /// Makes `stream` (made at or passing through `node`) active at every consumer that runs or
    /// replays its family, recursively below the ones that run it.
    void activateBelow(std::size_t node, std::uint32_t stream);

    /// Forms the groups of gathering node n (GroupFormation), makes their streams and decides
    /// their units; groups whose units are done close at once. @throw as planScans.
    void formGroups(NodeRuntime& n);

    /// Adds a unit's checkpoint to the shards of every gathering node below `node` that keeps
    /// them; `wasAwaited`: the unit ran in this run (NodeRuntime::awaitedCheckpoints).
    void registerShards(std::size_t node, const ShardSegment& segment, const CheckpointIndex& index,
                        bool wasAwaited);

    std::uint32_t reusedStreams() const { return mReused; }
    std::uint64_t replayedUnits() const { return mReplayedUnits; }
    std::uint64_t skippedUnits() const { return mSkippedUnits; }

private:
    /// Records the roles of a family's units and makes its stream `family` active where they say,
    /// below `top` (which the caller has set up).
    void applyDecision(std::size_t top, std::uint32_t family, const std::string& name,
                       const UnitDecision& decision);
    /// Node n sends family's streams from the checkpoint its unit's journal record names.
    void replayFromCheckpoint(NodeRuntime& n, std::uint32_t family);

    std::vector<NodeRuntime>& mNodes;
    StreamLifecycle& mLifecycle;
    RerunPlan& mPlan;
    const PayloadCodecs& mCodecs;
    GroupFormation mFormation;
    std::uint32_t mReused = 0;  ///< source streams not read at all
    std::uint64_t mReplayedUnits = 0, mSkippedUnits = 0;
};

} // namespace rf
