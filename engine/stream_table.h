/// @file
/// @brief What one node knows of each stream it sees (StreamState), and the table that holds
/// them: a state exists only while the stream is live at the node, so bookkeeping follows the
/// streams in flight, not every stream the run ever made (a 120-scan job on a fine grid makes
/// tens of thousands of sub-streams, each passing through several nodes).
///
/// Every state holds a bookkeeping reservation of kStreamStateBytes in the memory budget for as
/// long as it lives, so many live streams (e.g. a voxel's shards of every scan, waiting for a
/// gathering node) shrink the room left for data instead of going unaccounted.
#pragma once

#include "engine/checkpoint_shards.h"
#include "engine/edge_buffer.h"
#include "engine/memory_budget.h"
#include "engine/operator.h"

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

namespace rf {

/// StreamState::group of a stream that is no group's member.
inline constexpr std::uint32_t kNoGroup = 0xffffffffu;

/// A parallel operator's outputs for one input chunk, kept until the chunks before it are out.
struct ReleasedOutputs {
    std::vector<PayloadPtr> payloads;
    Reservation memory;
};

/// One (node, stream) pair's state. Guarded by the scheduler's lock.
struct StreamState {
    bool isActive = false;       ///< this node sees the stream
    StreamInfo inInfo;           ///< what upstream sends (set before its first chunk arrives)
    bool hasInInfo = false;
    StreamInfo outInfo;          ///< what this node sends (set by open / discover)
    bool isOpened = false;
    std::unique_ptr<Operator> op;
    std::unique_ptr<StreamProducer> producer;
    std::shared_ptr<HeldBytes> replayHeld;  ///< replays: what the checkpoint reader's buffers hold
    std::uint64_t chunkBound = 0;  ///< sources: bytes one produce() may emit
    bool isExhausted = false;      ///< sources
    bool isStarted = false;        ///< sources and replays: counted in NodeRuntime::started
    /// This node sends the stream from its checkpoint instead of processing it (like a source).
    bool isReplay = false;
    std::string replayPath;
    bool isUpstreamClosed = false;
    bool isCloseDispatched = false;
    bool isClosed = false;
    bool isLoading = false;        ///< a read-back of a queued chunk is running
    int haloRows = -1;             ///< the operator's haloRows(), once it exists
    /// Row bands already dispatched, kept as the context above the next ones (halo operators);
    /// a few entries at most, oldest first.
    std::vector<QueuedChunk> above;
    int inflight = 0;
    std::unique_ptr<EdgeBuffer> queue;
    std::uint64_t nextReleaseSeq = 0;
    std::map<std::uint64_t, ReleasedOutputs> reorder;
    bool isReleasing = false;      ///< ParallelOrdered: a job is calling release() for it
    std::uint64_t nextOutSeq = 0;
    bool isSubstreamOrigin = false;       ///< made by this node's operator: nothing to process
    std::size_t port = 0;                 ///< the output port it leaves this node on
    std::vector<std::uint32_t> children;  ///< sub-streams this node made from this stream
    /// The same sub-streams by (port, name), to find one again on its next emission.
    std::map<std::pair<std::size_t, std::string>, std::uint32_t> childByName;
    /// Gathered streams: the member streams whose queues (at this node) feed it, in order, and
    /// the first member not yet drained.
    bool isGroup = false;
    std::vector<std::uint32_t> members;
    std::size_t memberCursor = 0;
    std::uint64_t nextGroupSeq = 0;  ///< the operator sees one sequence across all members
    std::uint32_t group = kNoGroup;  ///< members: the gathered stream they feed
    /// Gathered streams whose members wait in the checkpoints above (CheckpointShards): read one
    /// chunk at a time, member after member (memberCursor), into storedHead.
    bool isStoredGroup = false;
    StoredGroup storedMembers;
    std::size_t chunkCursor = 0;  ///< the next chunk of storedMembers[memberCursor] to read
    QueuedChunk storedHead;       ///< the chunk read and not yet processed (null payload: none)
    bool isReadingShard = false;  ///< a job reads the next chunk
    bool areMemberHeadersRead = false;
    std::unique_ptr<CheckpointReader> shardReader;  ///< of storedMembers[memberCursor]'s file
    std::shared_ptr<HeldBytes> shardReaderHeld;  ///< what shardReader's buffers hold
    std::uint32_t shardReaderSegment = 0;
    Reservation bookkeeping;         ///< kStreamStateBytes for as long as the state lives
};

/// What a live stream state costs, as accounted: the struct, the small heap blocks it owns when
/// idle (names, headers, maps) and its queue's. Chunks are accounted on their own.
inline constexpr std::uint64_t kStreamStateBytes = sizeof(StreamState) + sizeof(EdgeBuffer) + 512;

/// One node's live stream states by stream id. Not thread-safe (the scheduler's lock guards it).
/// A state's address stays fixed while it lives, so jobs may hold a pointer to it.
class StreamTable {
public:
    /// @param budget where each state's bookkeeping is reserved, under `tag` (the node).
    StreamTable(MemoryBudget& budget, std::size_t tag) : mBudget(&budget), mTag(tag) {}

    /// The state of `stream`, or null when the node does not hold one (never seen, or ended).
    StreamState* find(std::uint32_t stream) {
        const auto it = mStates.find(stream);
        return it == mStates.end() ? nullptr : it->second.get();
    }
    const StreamState* find(std::uint32_t stream) const {
        const auto it = mStates.find(stream);
        return it == mStates.end() ? nullptr : it->second.get();
    }
    /// The state of `stream`; @throw std::logic_error if there is none.
    StreamState& at(std::uint32_t stream);
    /// The state of `stream`, made (inactive) if there is none yet.
    StreamState& make(std::uint32_t stream);
    /// Forgets the state (its operator, queue and reservations go with it).
    void erase(std::uint32_t stream) { mStates.erase(stream); }
    /// Erases the state if it has ended at this node and no job uses it.
    void eraseIfDone(std::uint32_t stream);
    void clear() { mStates.clear(); }
    /// The budget its bookkeeping is reserved in, and the node's tag there.
    MemoryBudget& budget() const { return *mBudget; }
    std::size_t tag() const { return mTag; }

    std::size_t size() const { return mStates.size(); }
    /// Every live state, in no particular order (for diagnostics and relief, never for output).
    template <typename F> void forEach(F&& f) const {
        for (const auto& [id, state] : mStates) f(id, *state);
    }

private:
    MemoryBudget* mBudget;
    std::size_t mTag;
    std::unordered_map<std::uint32_t, std::unique_ptr<StreamState>> mStates;
};

} // namespace rf
