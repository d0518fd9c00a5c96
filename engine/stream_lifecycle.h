/// @file
/// @brief The life of streams across the nodes of a run: streams made (source streams, sub-streams,
/// gathered streams) and the family each belongs to, the (node, stream) pairs still open and
/// per unit of work, and how a stream closes at a node: its sub-streams with it, its consumers
/// told that their input is complete, or, for a stream that only fed sub-streams, its ending at
/// every node below. A unit whose pairs have all closed is queued for the journal
/// (takeFinishedUnits). The run is over when no pair is open.
///
/// It only keeps books: it never starts, dispatches or activates anything (rerun_activation.h
/// says where a new stream is active). Not thread-safe: the scheduler's lock guards it.
#pragma once

#include "engine/node_runtime.h"
#include "engine/operator.h"
#include "engine/rerun_plan.h"
#include "engine/run_failure.h"
#include "engine/unit_ledger.h"

#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace rf {

/// A (node, family) pair: a unit of work.
using UnitAt = std::pair<std::size_t, std::uint32_t>;

/// Whose units enter the journal: sinks and checkpoint nodes (a rerun skips or replays them) and
/// sub-stream makers (their records name what they made, so that a rerun predicts the gathering
/// nodes below them).
inline bool isJournaledNode(const NodeRuntime& n) {
    return n.consumers.empty() || n.spec->checkpoint || n.entry->spec.makesSubstreams;
}

class StreamLifecycle {
public:
    /// StreamLifecycle::makeStream's `family` for a stream that starts a family of its own.
    static constexpr std::uint32_t kOwnFamily = 0xffffffffu;

    /// @param nodes and @param failure outlive it; once `failure` aborts, no unit is queued.
    StreamLifecycle(std::vector<NodeRuntime>& nodes, const RunFailure& failure)
        : mNodes(nodes), mFailure(failure) {}

    /// Ids 0 .. count-1 are the sources' discovered streams, each its own family. Call once,
    /// before any other stream is made.
    void addSourceStreams(std::uint32_t count);
    /// A new stream made at `node` (active and opened there, as its origin), in `family` or in
    /// one of its own. @return its id, larger than every id before it.
    std::uint32_t makeStream(std::size_t node, StreamInfo info, std::uint32_t family);
    /// The sub-stream (port, name) of `parent` at `node`, made on first use with `header`: its
    /// pair opens, and a journaled maker's unit notes its name (UnitLedger::noteSubstream).
    struct Substream {
        std::uint32_t id = 0;
        bool isNew = false;  ///< made now: the caller activates it below `node`
    };
    Substream openSubstream(std::size_t node, std::uint32_t parent, std::size_t port,
                            const std::string& name, PayloadPtr header);

    std::uint32_t familyOf(std::uint32_t stream) const { return mFamilyOf[stream]; }
    const std::vector<std::uint32_t>& families() const { return mFamilyOf; }
    std::uint32_t streamCount() const { return static_cast<std::uint32_t>(mFamilyOf.size()); }

    UnitMap& units() { return mUnits; }
    const UnitMap& units() const { return mUnits; }
    /// The unit `stream`'s family has at `node`, or null.
    Unit* unitOf(std::size_t node, std::uint32_t stream);
    /// The role of `family`'s unit at `node`; None when it has none.
    UnitRole roleOf(std::size_t node, std::uint32_t family) const;

    void pairOpened(std::size_t node, std::uint32_t stream);
    /// Queues the unit when this was its last open pair and it is journaled or keeps shards.
    void pairClosed(std::size_t node, std::uint32_t stream);
    /// Keeps the run from ending while no pair is open (e.g. while groups form, or while a node
    /// whose members are shards in checkpoints waits for its groups): one pair that is no stream.
    void holdOpen() { ++mOpenPairs; }
    void releaseHold() { --mOpenPairs; }
    /// No pair is open: nothing is left to do.
    bool isFinished() const { return mOpenPairs == 0; }

    /// `stream` has ended at `node`: its sub-streams close, its consumers' input is complete (or,
    /// if it only fed sub-streams, it ends at every node below), its pair closes.
    void close(std::size_t node, std::uint32_t stream);
    /// A member its group has read to the end, or does not need: it closes at its node.
    void retireMember(std::size_t node, std::uint32_t member);

    /// The units whose pairs have all closed since the last call, in that order.
    std::vector<UnitAt> takeFinishedUnits() { return std::exchange(mFinishedUnits, {}); }

private:
    /// The stream ends at n: no node below it sees the stream.
    void endBelow(const NodeRuntime& n, std::uint32_t stream);
    /// The same at one node: it and the nodes below it never see the stream.
    void endAt(std::size_t node, std::uint32_t stream);

    std::vector<NodeRuntime>& mNodes;
    const RunFailure& mFailure;
    std::vector<std::uint32_t> mFamilyOf;  ///< by stream id
    UnitMap mUnits;
    std::size_t mOpenPairs = 0;  ///< (node, stream) pairs not yet closed, and holds
    std::vector<UnitAt> mFinishedUnits;
};

} // namespace rf
