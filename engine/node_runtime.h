/// @file
/// @brief What the scheduler keeps per node while a graph runs (NodeRuntime), and the unit of work
/// its dispatch hands out (Job). Internal to the engine: the scheduler's loop and its parts
/// (engine/README.md) share these, all under the scheduler's lock.
#pragma once

#include "engine/checkpoint_shards.h"
#include "engine/edge_buffer.h"
#include "engine/graph.h"
#include "engine/memory_budget.h"
#include "engine/metrics.h"
#include "engine/node_clock.h"
#include "engine/operator.h"
#include "engine/registry.h"
#include "engine/spill.h"
#include "engine/stream_table.h"

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

namespace rf {

/// "node 'id' (op)", the prefix of every message about a node.
inline std::string nodeLabel(const NodeSpec& spec) {
    return "node '" + spec.id + "' (" + spec.op + ")";
}

struct NodeRuntime {
    const NodeSpec* spec = nullptr;
    const OperatorEntry* entry = nullptr;
    std::size_t index = 0;
    bool isSource = false;
    Concurrency concurrency = Concurrency::Serial;
    Gather gather = Gather::PerStream;
    bool isGatherFormed = false;  ///< gather nodes: groups made, upstream has finished
    /// Gathering nodes below a checkpointing node that makes sub-streams: their members are
    /// shards in its checkpoints, never streams delivered here.
    std::unique_ptr<CheckpointShards> shards;
    /// Units above that run and whose checkpoints (shards) are not yet registered in `shards`:
    /// groups form only after the last one.
    std::size_t awaitedCheckpoints = 0;
    bool feedsShards = false;  ///< a consumer keeps `shards` of this node's checkpoints
    int upstream = -1;
    std::size_t upstreamPort = 0;  ///< which output port of `upstream` this node takes
    std::vector<bool> connectedPorts;  ///< by output port: some node takes it
    std::vector<std::size_t> consumers;
    std::vector<std::size_t> descendants;  ///< every node downstream
    std::unique_ptr<Source> source;
    std::vector<std::uint32_t> discovered;  ///< sources: their streams' ids
    std::unique_ptr<StreamTable> streams;  ///< live states by stream id
    /// Where this node's queues and hold buffers spill: one file set per node, however many.
    std::shared_ptr<SpillFile> spill;
    /// Ids of streams this node still has work for (active, not closed, not made here), in
    /// ascending order: what dispatch scans, so closed streams cost nothing.
    std::vector<std::uint32_t> openStreams;
    /// Streams this node started producing (sources, replays) or groups it started (gathering
    /// nodes) and has not finished: at most `threads` at once.
    int started = 0;
    /// Streams that may have a job to run now, ascending: what dispatch looks at. A stream
    /// enters on an event that can make it runnable (a chunk queued, read back or written to
    /// disk, a job of it ended, its upstream closed, it became active) and leaves when trying it
    /// finds nothing to do; one that found no room stays, to be tried again. So dispatch costs
    /// O(log n) per event, not a scan of every open stream.
    std::set<std::uint32_t> ready;
    /// Sources and replays that wait for one of the `threads` slots (NodeRuntime::started).
    std::set<std::uint32_t> waitingStart;
    std::unique_ptr<NodeMetrics> metrics;
    std::unique_ptr<Context> context;
    int depth = 0;  ///< distance from a source, for serving the deepest nodes first
    int running = 0;  ///< jobs of this node in flight
    /// In the current dispatch pass (cleared when a pass with a free thread begins, and when one
    /// of its jobs is spawned), a try to dispatch a job of it found no room in the budget: a
    /// job's working or read-back bytes (short of memory), or a source's or replay's chunk above
    /// the source share (backpressure). A node the pass did not reach before the threads filled
    /// keeps neither: it waits for a thread. node_clock.h names the states.
    bool isShortOfMemory = false;
    bool isBackpressured = false;
    NodeClock clock;
    bool isPhaseDone = false;  ///< its "finished" phase was noted on the timeline
    /// The largest payload it has sent so far (under the lock): what a checkpoint node's next
    /// job reserves for appending, since an output may be larger than the input it came from.
    std::uint64_t largestEmittedBytes = 0;

    /// An event may have made `stream` runnable here (`ready`).
    void markReady(std::uint32_t stream) {
        const StreamState* st = streams->find(stream);
        if (!st || st->isClosed) return;
        // A member of a group is dispatched through its group.
        ready.insert(st->group != kNoGroup ? st->group : stream);
    }
};

/// One (node, stream) pair, as dispatch and relief name a stream to each other.
struct StreamAt {
    std::size_t node = 0;
    std::uint32_t stream = 0;
};

/// The graph's nodes as the scheduler runs them, by graph index: operators found, upstreams,
/// ports and consumers linked, depths and descendants known. What the scheduler provides itself
/// (contexts, stream tables, spill files, shards) is left unset. @param order the graph's
/// topological order. @throw RuntimeError for an unknown op, a gathering operator that is not
/// serial, or a node with several inputs.
std::vector<NodeRuntime> makeNodeRuntimes(const GraphSpec& graph, const Registry& registry,
                                          const std::vector<std::size_t>& order);

/// `order` (topological) with the deepest nodes first, ties kept in order: dispatch serves the
/// nodes nearest the sinks first, so data drains before more is read.
std::vector<std::size_t> deepestFirst(const std::vector<NodeRuntime>& nodes,
                                      std::vector<std::size_t> order);

enum class JobKind { Produce, Load, LoadShard, Process, Close };

struct Job {
    JobKind kind;
    std::size_t node;
    std::uint32_t stream;
    QueuedChunk entry;   ///< Process: the input; Load: only its seq
    Reservation memory;  ///< Produce/Process: room for what it emits; Load: room for the chunk
    std::vector<PayloadPtr> above, below;  ///< Process with halo: neighbouring row bands
    std::vector<std::uint64_t> pinned;     ///< seqs of queued entries read as `below`
    StreamState* state = nullptr;          ///< set by spawn(), under the lock
    double startedAt = 0;                  ///< run clock, set by spawn()
    std::uint64_t pointsIn = 0;            ///< Process: its input's points, set by spawn()
    int lane = 0;                          ///< the timeline lane it runs on (run_timeline.h)
    std::map<std::string, std::uint64_t> counted{};  ///< what it counted (Emitter::count)
    /// Reserved beside `memory` for what reading or writing a file takes while the job runs: a
    /// checkpoint node's appends (CheckpointWriter::appendScratchBytes), a replayed or loaded
    /// chunk's record (CheckpointReader::readScratchBytes), a spilled block read back.
    Reservation scratch{};
};

} // namespace rf
