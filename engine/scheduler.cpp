/// @file
/// @brief The scheduler: one lock guards the bookkeeping (queues, stream states, reorder
/// buffers); operators, compression and disk I/O run outside it, as TBB tasks.
#include "engine/scheduler.h"

#include "engine/atomic_file.h"
#include "engine/checkpoint_replay.h"
#include "engine/edge_buffer.h"
#include "engine/errors.h"
#include "engine/file_identity.h"
#include "engine/journal.h"
#include "engine/memory_budget.h"
#include "engine/progress_display.h"
#include "engine/rerun_plan.h"
#include "engine/stream_checkpoint.h"
#include "engine/stream_table.h"
#include "engine/unit_ledger.h"

#include <nlohmann/json.hpp>

#include <oneapi/tbb/info.h>
#include <oneapi/tbb/task_arena.h>
#include <oneapi/tbb/task_group.h>

#include <malloc.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <mutex>
#include <optional>
#include <set>

namespace rf {


void configureAllocatorForStreaming() {
    // Tiles are a few MiB, allocated and freed at a high rate. Served by mmap, every one costs a
    // page fault per 4 KiB page (measured: 3/4 of read_pfm's time on this VM); served from the
    // heap, freed tiles are reused without faults. The heap then stays near the accounted peak,
    // which the budget bounds anyway. One arena: memory a thread frees is reusable by every
    // thread (with one arena per thread, RSS was seen 50 % above the accounted peak).
    mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
    mallopt(M_TRIM_THRESHOLD, 64 * 1024 * 1024);
    mallopt(M_ARENA_MAX, 1);
}

std::vector<const NodeMetrics*> RunReport::view() const {
    std::vector<const NodeMetrics*> out;
    for (const auto& n : nodes) out.push_back(n.get());
    return out;
}

const NodeMetrics* RunReport::find(std::string_view id) const {
    for (const auto& n : nodes)
        if (n->id == id) return n.get();
    return nullptr;
}

namespace {

using Clock = std::chrono::steady_clock;

struct PendingSpill {
    std::size_t node;
    EdgeBuffer* queue;
    std::uint32_t stream;
    std::uint64_t seq;
    PayloadPtr payload;
};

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
};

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
};

std::string nodeLabel(const NodeSpec& spec) { return "node '" + spec.id + "' (" + spec.op + ")"; }

constexpr std::uint32_t kNoFamily = 0xffffffffu;


} // namespace

class Scheduler::Impl {
public:
    Impl(const GraphSpec& graph, const Registry& registry, RunOptions options);
    RunReport run();
    std::vector<StreamStatus> status();

    // Called by emitters and contexts.
    void recordOutput(std::size_t node, std::uint32_t stream, const std::filesystem::path& path);
    void emitDirect(std::size_t node, std::uint32_t stream, PayloadPtr payload, Reservation& pool);
    void deliverAndDispatch(std::size_t node, std::uint32_t stream, PayloadPtr payload,
                            Reservation& pool);
    void emitToSubstreamDirect(std::size_t node, std::uint32_t parent, std::size_t port,
                               const std::string& name, PayloadPtr header, PayloadPtr payload,
                               Reservation& pool);
    bool isOutputConnected(std::size_t node, std::size_t port) const {
        const auto& ports = mNodes[node].connectedPorts;
        return port < ports.size() && ports[port];
    }
    std::unique_ptr<HoldBuffer> makeHoldBuffer(std::size_t node);
    void atRunEnd(std::size_t node, const std::string& key, std::function<void()> finish);
    const RunOptions& options() const { return mOptions; }
    double now() const { return std::chrono::duration<double>(Clock::now() - mStart).count(); }

private:
    void setUp();
    void discoverSources();
    void dispatchLocked();
    void spawnWhileRoomLocked();
    /// The dispatch policy: the next job to run, with its memory reserved and its input taken
    /// from the queues; the caller spawns it. nullopt when nothing can run now.
    std::optional<Job> nextJobLocked();
    /// An event may have made `stream` runnable at `node` (NodeRuntime::ready).
    void markReadyLocked(std::size_t node, std::uint32_t stream);
    /// Every open stream back into `ready`: when nothing runs, before concluding nothing can.
    void resyncReadyLocked();
    bool mFoundNoRoom = false;    ///< the last try*Locked failed for lack of memory
    /// Reservation::tryMake for a job being dispatched; notes a failure in mFoundNoRoom.
    Reservation tryReserveLocked(std::uint64_t bytes, ReservePriority priority, std::size_t node) {
        Reservation r = Reservation::tryMake(*mBudget, bytes, priority, node);
        if (!r.isValid()) mFoundNoRoom = true;
        return r;
    }
    bool mMustWaitStart = false;  ///< the last trySourceJobLocked found every slot taken
    /// Relief spilled others' chunks for this stream: only it is dispatched until a job of it
    /// (other than a read-back) starts (reliefSpillLocked).
    bool mIsExclusive = false;
    std::size_t mExclusiveNode = 0;
    std::uint32_t mExclusiveStream = 0;
    std::optional<Job> trySourceJobLocked(NodeRuntime& n, std::uint32_t s);
    std::optional<Job> tryNodeJobLocked(NodeRuntime& n, std::uint32_t s);
    std::optional<Job> tryLoadLocked(NodeRuntime& n, std::uint32_t s, QueuedChunk& entry);
    bool reliefSpillLocked();
    std::size_t neededFrontLocked(const StreamState& st) const;
    void spawn(Job job);
    void execute(Job& job);
    void runProduce(Job& job);
    void runLoad(Job& job);
    /// Parallel and ordered operators' outputs leave in input order (their reorder buffer).
    void runProcess(Job& job, std::vector<PendingSpill>& pending);
    void runClose(Job& job);
    void ensureOpened(NodeRuntime& n, StreamState& st);
    std::vector<PendingSpill> deliverLocked(std::size_t node, std::uint32_t stream,
                                            PayloadPtr payload, Reservation& pool);
    void writePendingSpills(std::vector<PendingSpill>& pending);
    void closeStreamLocked(std::size_t node, std::uint32_t stream);
    std::uint32_t substreamLocked(std::size_t node, std::uint32_t parent, std::size_t port,
                                  const std::string& name, PayloadPtr header);
    std::uint32_t newStreamLocked(std::size_t node, StreamInfo info, std::uint32_t family);
    void pairOpenedLocked(std::size_t node, std::uint32_t stream);
    void pairClosedLocked(std::size_t node, std::uint32_t stream);
    /// Removes `stream` from n.openStreams (ascending): O(log n) to find.
    static void forgetOpenStream(NodeRuntime& n, std::uint32_t stream);
    /// "X for N live stream states", for messages about the budget.
    std::string bookkeepingTextLocked() const;
    Unit* unitOf(std::size_t node, std::uint32_t stream);
    UnitRole roleOf(std::size_t node, std::uint32_t family) const;
    void openJournal();
    void planScansLocked();
    /// Records the roles of a family's units and makes its stream `stream` active where they
    /// say, below `top` (which the caller has set up).
    void applyDecisionLocked(std::size_t top, std::uint32_t family, const std::string& name,
                             const UnitDecision& decision);
    /// Makes `stream` (made at or passing through `node`) active at every consumer that runs or
    /// replays its family, recursively below the ones that run it.
    void activateBelowLocked(std::size_t node, std::uint32_t stream);
    /// Node n sends family's streams from the checkpoint its unit's journal record names.
    void replayFromCheckpointLocked(NodeRuntime& n, std::uint32_t family);
    /// The unit's checkpoint writer, with the family's own stream declared first.
    void checkpointEmission(std::size_t node, std::uint32_t stream, std::size_t port,
                            const std::string& relative, const PayloadPtr& header,
                            const Payload& payload);
    void finishUnits(const std::vector<std::pair<std::size_t, std::uint32_t>>& units);
    std::unique_ptr<StreamProducer> openReplay(StreamState& st, std::size_t outputPorts);
    /// The stream ends at n: no node below it sees the stream.
    void endBelowLocked(NodeRuntime& n, std::uint32_t stream);
    /// The same at one node: it and the nodes below it never see the stream.
    void endAtLocked(std::size_t node, std::uint32_t stream);
    bool isUpstreamFinishedLocked(const NodeRuntime& n) const;
    void formGroupsLocked(NodeRuntime& n);
    /// Adds a unit's checkpoint to the shards of every gathering node below `node` that keeps
    /// them; `wasAwaited`: the unit ran in this run (NodeRuntime::awaitedCheckpoints).
    void registerShardsLocked(std::size_t node, ShardSegment segment, const CheckpointIndex& index,
                              bool wasAwaited);
    std::optional<Job> tryStoredGroupJobLocked(NodeRuntime& n, std::uint32_t s);
    /// A group's operator, made when one of the `threads` group slots is free.
    bool startGroupLocked(NodeRuntime& n, StreamState& st);
    std::optional<Job> tryGroupCloseLocked(NodeRuntime& n, std::uint32_t s, StreamState& st);
    void runLoadShard(Job& job);
    /// Stored groups: their members' headers, read from the checkpoints before the operator
    /// opens (they are not kept while the group waits).
    void readMemberHeaders(NodeRuntime& n, StreamState& st);
    std::optional<Job> tryGroupJobLocked(NodeRuntime& n, std::uint32_t s);
    void retireMemberLocked(NodeRuntime& n, std::uint32_t member);
    void failLocked(std::size_t node, const std::string& message);
    void failLocked(const std::string& message);
    std::string deadlockMessageLocked() const;
    /// Runs the atRunEnd finishers once (no job is running any more).
    void runFinishers();
    RunReport makeReport(double wallSeconds);

    const GraphSpec& mGraph;
    const Registry& mRegistry;
    RunOptions mOptions;
    int mThreads = 1;
    std::filesystem::path mSpillDir;
    std::unique_ptr<MemoryBudget> mBudget;
    std::vector<NodeRuntime> mNodes;
    std::vector<std::size_t> mServeOrder;  ///< deepest nodes first
    std::uint32_t mStreamCount = 0;
    std::vector<SpillingHoldBuffer*> mHolds;  ///< live hold buffers, for relief spilling

    // Reruns (rerun_plan.h). A family is a source stream or a gathered stream with every stream
    // made from it; its id is that stream's.
    std::unique_ptr<Journal> mJournal;
    std::unique_ptr<UnitLedger> mLedger;  ///< checkpoint files and journal records
    std::unique_ptr<RerunPlan> mPlan;
    std::vector<std::uint32_t> mFamilyOf;  ///< by stream id
    std::map<std::pair<std::size_t, std::uint32_t>, Unit> mUnits;  ///< by (node, family)
    std::vector<std::pair<std::size_t, std::uint32_t>> mFinishedUnits;  ///< to journal, unlocked
    std::map<std::size_t, std::map<std::string, std::string>> mPredictedKeys;
    std::uint32_t mReused = 0;  ///< source streams not read at all
    std::uint64_t mReplayedUnits = 0, mSkippedUnits = 0;
    std::string mJournalNote;
    /// Context::atRunEnd: key → (node, finisher), run in key order when the run ends.
    std::map<std::string, std::pair<std::size_t, std::function<void()>>> mRunEndFinishers;

    mutable std::mutex mMutex;
    int mInflight = 0;
    std::size_t mOpenPairs = 0;  ///< (node, stream) pairs not yet closed
    bool mIsAborting = false;
    bool mIsDone = false;
    int mStopSignal = 0;  ///< the signal that stopped the run, 0 = none
    bool mIsSpillCorrupt = false;  ///< the first failure was a corrupt spill block or checkpoint
    std::string mError;
    Clock::time_point mStart;
    tbb::task_arena mArena;
    tbb::task_group mGroup;
};

namespace {

class NodeContext final : public Context {
public:
    NodeContext(Scheduler::Impl& impl, std::size_t node, const std::string& id)
        : mImpl(impl), mNode(node), mId(id) {}
    const std::string& nodeId() const override { return mId; }
    int tileRows() const override { return mImpl.options().tileRows; }
    std::size_t tileBytesTarget() const override { return mImpl.options().tileBytes; }
    const std::filesystem::path& workDir() const override { return mImpl.options().workDir; }
    std::unique_ptr<HoldBuffer> makeHoldBuffer() override { return mImpl.makeHoldBuffer(mNode); }
    std::uint64_t budgetBytes() const override {
        return MemoryBudget::accountedFor(mImpl.options().memoryBytes);
    }
    bool isOutputConnected(std::size_t port) const override {
        return mImpl.isOutputConnected(mNode, port);
    }
    void atRunEnd(const std::string& key, std::function<void()> finish) override {
        mImpl.atRunEnd(mNode, key, std::move(finish));
    }

private:
    Scheduler::Impl& mImpl;
    std::size_t mNode;
    std::string mId;
};

/// Sends each payload downstream as soon as it is emitted (serial operators, sources, close()).
class DirectEmitter final : public Emitter {
public:
    DirectEmitter(Scheduler::Impl& impl, std::size_t node, std::uint32_t stream, Reservation& pool,
                  NodeMetrics& metrics)
        : mImpl(impl), mNode(node), mStream(stream), mPool(pool), mMetrics(metrics) {}
    void emit(PayloadPtr payload) override {
        mImpl.emitDirect(mNode, mStream, std::move(payload), mPool);
    }
    void emitToSubstreamOn(std::size_t port, const std::string& name, PayloadPtr header,
                           PayloadPtr payload) override {
        mImpl.emitToSubstreamDirect(mNode, mStream, port, name, std::move(header),
                                    std::move(payload), mPool);
    }
    void count(std::string_view counter, std::uint64_t n) override {
        mMetrics.addCounter(counter, n);
    }
    void recordOutput(const std::filesystem::path& path) override {
        mImpl.recordOutput(mNode, mStream, path);
    }

private:
    Scheduler::Impl& mImpl;
    std::size_t mNode;
    std::uint32_t mStream;
    Reservation& mPool;
    NodeMetrics& mMetrics;
};

/// Keeps a parallel operator's outputs until the chunks before its input have been released.
class CollectingEmitter final : public Emitter {
public:
    explicit CollectingEmitter(NodeMetrics& metrics) : mMetrics(metrics) {}
    void emit(PayloadPtr payload) override { mPayloads.push_back(std::move(payload)); }
    void count(std::string_view counter, std::uint64_t n) override {
        mMetrics.addCounter(counter, n);
    }
    void recordOutput(const std::filesystem::path& path) override {
        throw std::logic_error("a parallel operator wrote '" + path.string() +
                               "': final outputs come from serial operators");
    }
    std::vector<PayloadPtr> take() { return std::move(mPayloads); }

private:
    NodeMetrics& mMetrics;
    std::vector<PayloadPtr> mPayloads;
};

class BusyTimer {
public:
    explicit BusyTimer(NodeMetrics& m) : mMetrics(m), mStart(Clock::now()) {}
    ~BusyTimer() {
        mMetrics.busyNanos += static_cast<std::uint64_t>(
            std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - mStart).count());
    }

private:
    NodeMetrics& mMetrics;
    Clock::time_point mStart;
};

} // namespace

Scheduler::Impl::Impl(const GraphSpec& graph, const Registry& registry, RunOptions options)
    : mGraph(graph), mRegistry(registry), mOptions(std::move(options)) {
    mThreads = mOptions.threads > 0 ? mOptions.threads : tbb::info::default_concurrency();
    mArena.initialize(mThreads);
}

void Scheduler::Impl::setUp() {
    const auto order = mGraph.topologicalOrder();
    mNodes.resize(mGraph.nodes.size());
    std::map<std::string, std::size_t> indexOf;
    for (std::size_t i = 0; i < mGraph.nodes.size(); ++i) indexOf[mGraph.nodes[i].id] = i;
    for (std::size_t i = 0; i < mGraph.nodes.size(); ++i) {
        NodeRuntime& n = mNodes[i];
        n.spec = &mGraph.nodes[i];
        n.entry = mRegistry.find(n.spec->op);
        if (!n.entry) throw RuntimeError(nodeLabel(*n.spec) + ": unknown op");
        n.index = i;
        n.isSource = static_cast<bool>(n.entry->makeSource);
        n.concurrency = n.entry->spec.concurrency;
        n.gather = n.entry->spec.gather;
        if (n.gather != Gather::PerStream && n.concurrency != Concurrency::Serial)
            throw RuntimeError(nodeLabel(*n.spec) + ": internal error: a gathering operator must be "
                               "serial");
        if (n.spec->inputs.size() > 1)
            throw RuntimeError(nodeLabel(*n.spec) + ": nodes with several inputs are not supported "
                               "by this version of the scheduler");
        if (!n.spec->inputs.empty()) {
            n.upstream = static_cast<int>(indexOf.at(n.spec->inputs[0]));
            const OperatorEntry* up = mRegistry.find(mGraph.nodes[std::size_t(n.upstream)].op);
            n.upstreamPort = outputPortIndex(up->spec, inputPortOf(*n.spec, 0));
        }
        n.connectedPorts.assign(n.entry->spec.outputs.size(), false);
        n.metrics = std::make_unique<NodeMetrics>();
        n.metrics->id = n.spec->id;
        n.metrics->op = n.spec->op;
        n.context = std::make_unique<NodeContext>(*this, i, n.spec->id);
        if (const auto& finish = n.entry->spec.atEveryRunEnd)
            mRunEndFinishers.try_emplace(std::string(n.entry->spec.op) + ": every run", i,
                                         [finish, work = mOptions.workDir] { finish(work); });
    }
    for (std::size_t i : order) {
        NodeRuntime& n = mNodes[i];
        if (n.upstream >= 0) {
            mNodes[static_cast<std::size_t>(n.upstream)].consumers.push_back(i);
            mNodes[static_cast<std::size_t>(n.upstream)].connectedPorts.at(n.upstreamPort) = true;
            n.depth = mNodes[static_cast<std::size_t>(n.upstream)].depth + 1;
        }
    }
    for (auto it = order.rbegin(); it != order.rend(); ++it) {
        NodeRuntime& n = mNodes[*it];
        for (std::size_t c : n.consumers) {
            n.descendants.push_back(c);
            for (std::size_t d : mNodes[c].descendants) n.descendants.push_back(d);
        }
        std::sort(n.descendants.begin(), n.descendants.end());
        n.descendants.erase(std::unique(n.descendants.begin(), n.descendants.end()),
                            n.descendants.end());
    }
    mServeOrder = order;
    std::stable_sort(mServeOrder.begin(), mServeOrder.end(),
                     [&](std::size_t a, std::size_t b) { return mNodes[a].depth > mNodes[b].depth; });
    mBudget = std::make_unique<MemoryBudget>(MemoryBudget::accountedFor(mOptions.memoryBytes),
                                             mNodes.size());
    for (auto& n : mNodes) {
        n.streams = std::make_unique<StreamTable>(*mBudget, n.index);
        n.spill = std::make_shared<SpillFile>(mSpillDir, "node-" + n.spec->id);
    }
    for (auto& n : mNodes) {
        if (n.gather != Gather::BySubstreamName || n.upstream < 0) continue;
        NodeRuntime& up = mNodes[static_cast<std::size_t>(n.upstream)];
        if (!up.spec->checkpoint || !up.entry->spec.makesSubstreams) continue;
        n.shards = std::make_unique<CheckpointShards>(*mBudget, n.index, n.upstreamPort);
        up.feedsShards = true;
    }
}

void Scheduler::Impl::discoverSources() {
    std::vector<std::vector<StreamInfo>> found(mNodes.size());
    for (std::size_t i : mGraph.topologicalOrder()) {
        NodeRuntime& n = mNodes[i];
        if (!n.isSource) continue;
        try {
            n.source = n.entry->makeSource(n.spec->params);
            found[i] = n.source->discover(*n.context);
        } catch (const std::exception& e) {
            throw RuntimeError(nodeLabel(*n.spec) + ": " + e.what());
        }
        for (auto& info : found[i]) {
            info.id = mStreamCount++;
            n.discovered.push_back(info.id);
        }
    }
    mFamilyOf.resize(mStreamCount);
    for (std::uint32_t f = 0; f < mStreamCount; ++f) mFamilyOf[f] = f;
    for (std::size_t i = 0; i < mNodes.size(); ++i) {
        NodeRuntime& n = mNodes[i];
        for (auto& info : found[i]) {
            StreamState& st = n.streams->make(info.id);
            try {
                st.chunkBound = n.source->chunkBytesBound(info, *n.context);
            } catch (const std::exception& e) {
                throw RuntimeError(nodeLabel(*n.spec) + ": " + e.what());
            }
            st.outInfo = std::move(info);
        }
    }
}

void Scheduler::Impl::openJournal() {
    const auto path = mOptions.workDir / "journal";
    if (mOptions.fresh && std::filesystem::exists(path)) {
        const std::size_t finished = readJournalRecords(path).size();
        std::filesystem::remove(path);
        std::error_code ec;
        std::filesystem::remove_all(mOptions.workDir / "checkpoints", ec);
        mJournalNote = "--fresh: discarded the journal of " + std::to_string(finished) +
                       " finished unit" + (finished == 1 ? "" : "s") + " and every checkpoint";
    }
    mJournal = std::make_unique<Journal>(path);
    if (mJournal->discardedBytes() > 0)
        mJournalNote = "the journal's last " + formatBytes(mJournal->discardedBytes()) +
                       " were torn or corrupt and were discarded (that work runs again)";
    mPlan = std::make_unique<RerunPlan>(mGraph, mRegistry, mOptions.version, mJournal->records());
}

void Scheduler::Impl::planScansLocked() {
    std::vector<RerunPlan::SourceUnit> scans;
    for (std::size_t i : mGraph.topologicalOrder())
        for (std::uint32_t s : mNodes[i].discovered) {
            const StreamInfo& info = mNodes[i].streams->at(s).outInfo;
            scans.push_back({i, info.name, mPlan->sourceKey(i, info.name, info.sourceIdentity)});
        }
    mPlan->predictFromJournal(scans);
    std::size_t next = 0;
    for (std::size_t i : mGraph.topologicalOrder()) {
        NodeRuntime& n = mNodes[i];
        if (!n.isSource) continue;
        for (std::uint32_t s : n.discovered) {
            StreamState& st = n.streams->at(s);
            const std::string& key = scans[next++].key;
            const UnitDecision decision = mPlan->decide(i, key, st.outInfo.name);
            if (decision.roles.at(i) == UnitRole::Run) {
                st.isActive = true;
                st.isOpened = true;
                n.metrics->expectedChunks += st.outInfo.expectedChunks;
                n.openStreams.push_back(s);
                markReadyLocked(i, s);
            } else {
                ++mReused;
                n.metrics->streamsDone += 1;
            }
            applyDecisionLocked(i, s, st.outInfo.name, decision);
            if (st.isActive)
                pairOpenedLocked(i, s);
            else
                n.streams->erase(s);  // not read at all: nothing of it is needed
        }
    }
}

void Scheduler::Impl::applyDecisionLocked(std::size_t top, std::uint32_t family,
                                          const std::string& name, const UnitDecision& decision) {
    // A unit replayed only for gathering nodes that read its shards from its checkpoint is not
    // replayed at all: they read what they need there, voxel by voxel.
    const auto isReplayNeeded = [&](std::size_t node) {
        for (std::size_t c : mNodes[node].consumers) {
            if (mNodes[c].shards) continue;
            const auto r = decision.roles.find(c);
            if (r != decision.roles.end() && r->second == UnitRole::Run) return true;
        }
        return false;
    };
    for (const auto& [node, decided] : decision.roles) {
        const bool hasShardsBelow = decided == UnitRole::Replay && mNodes[node].feedsShards;
        const UnitRole role =
            hasShardsBelow && !isReplayNeeded(node) ? UnitRole::None : decided;
        Unit& unit = mUnits[{node, family}];
        unit.name = name;
        unit.role = role;
        unit.isGatherInput = node != top && mNodes[node].gather != Gather::PerStream;
        if (const auto k = decision.keys.find(node); k != decision.keys.end()) unit.key = k->second;
        if (role == UnitRole::Replay) mReplayedUnits += 1;
        if (role == UnitRole::None && !unit.isGatherInput) mSkippedUnits += 1;
        if (!mNodes[node].feedsShards) continue;
        if (role == UnitRole::Run) {
            for (std::size_t c : mNodes[node].consumers)
                if (mNodes[c].shards) ++mNodes[c].awaitedCheckpoints;
        } else if (hasShardsBelow) {
            // Its shards are where the journal says: the gathering nodes below read them there.
            const UnitRecord& checkpoint = mPlan->intactRecord(unit.key)->at("checkpoint");
            const std::filesystem::path path = checkpoint.value("path", std::string());
            CheckpointIndex index;
            try {
                CheckpointReader reader(path, mRegistry.codecs());
                index = reader.readIndex();
            } catch (const RuntimeError& e) {
                std::error_code ec;
                std::filesystem::remove(path, ec);
                throw SpillCorruption(std::string(e.what()) + " (the checkpoint was deleted, so "
                                      "running again recomputes what it held)");
            }
            registerShardsLocked(node, {path, unit.name, unit.key,
                                        checkpoint.value("max_chunk_bytes", std::uint64_t{0})},
                                 index, false);
        }
    }
    // Even when the top does not run, the nodes below it that replay a checkpoint start there.
    activateBelowLocked(top, family);
}

void Scheduler::Impl::replayFromCheckpointLocked(NodeRuntime& n, std::uint32_t family) {
    const Unit& unit = mUnits.at({n.index, family});
    const UnitRecord& checkpoint = mPlan->intactRecord(unit.key)->at("checkpoint");
    StreamState& st = n.streams->at(family);
    st.isReplay = true;
    st.isOpened = true;
    st.isUpstreamClosed = true;
    st.replayPath = checkpoint.value("path", std::string());
    st.chunkBound = std::max<std::uint64_t>(1, checkpoint.value("max_chunk_bytes", std::uint64_t{0}));
    st.outInfo.id = family;
    st.outInfo.name = unit.name;
    n.metrics->addCounter("units_replayed", 1);
}

UnitRole Scheduler::Impl::roleOf(std::size_t node, std::uint32_t family) const {
    const auto it = mUnits.find({node, family});
    return it == mUnits.end() ? UnitRole::None : it->second.role;
}

Unit* Scheduler::Impl::unitOf(std::size_t node, std::uint32_t stream) {
    const auto it = mUnits.find({node, mFamilyOf[stream]});
    return it == mUnits.end() ? nullptr : &it->second;
}

void Scheduler::Impl::activateBelowLocked(std::size_t node, std::uint32_t stream) {
    const std::uint32_t family = mFamilyOf[stream];
    // A stream that only passes a node (its state there ended, or it was never made) is on the
    // first port: only sub-streams leave on later ones, and their origin keeps its state.
    const StreamState* here = mNodes[node].streams->find(stream);
    const std::size_t port = here ? here->port : 0;
    for (std::size_t c : mNodes[node].consumers) {
        // A sub-stream reaches its port's consumers only. The family's own stream reaches every
        // consumer, also those of other ports, without data (deliverLocked) and ending there when
        // it closes: so that their units close even when no sub-stream comes on their port, and
        // a checkpoint node below another port replays.
        if (mNodes[c].upstreamPort != port && stream != family) continue;
        // Its members are read from this node's checkpoints when its groups run.
        if (mNodes[c].shards) continue;
        const UnitRole role = roleOf(c, family);
        if (role == UnitRole::None) {
            // Nodes above a replaying one have nothing to do, but it sits below them.
            if (stream == family && mNodes[c].gather == Gather::PerStream)
                activateBelowLocked(c, stream);
            continue;
        }
        NodeRuntime& cn = mNodes[c];
        // A replaying node sends the family's streams itself: what is made above never reaches it.
        if (role == UnitRole::Replay && stream != family) continue;
        if (const StreamState* seen = cn.streams->find(stream); seen && seen->isActive) continue;
        StreamState& cs = cn.streams->make(stream);
        cs.isActive = true;
        if (role == UnitRole::Replay) {
            replayFromCheckpointLocked(cn, stream);
        } else {
            cs.queue = std::make_unique<EdgeBuffer>(cn.spill, cn.metrics->spill);
        }
        // Ascending without sorting: families are planned in id order, and a stream made later
        // has a larger id than every stream planned before it.
        cn.openStreams.push_back(stream);
        markReadyLocked(c, stream);
        pairOpenedLocked(c, stream);
        if (cn.gather == Gather::PerStream || role == UnitRole::Replay) activateBelowLocked(c, stream);
    }
}

RunReport Scheduler::Impl::run() {
    mStart = Clock::now();
    std::filesystem::create_directories(mOptions.workDir);
    mSpillDir = mOptions.workDir / "spill";
    mLedger = std::make_unique<UnitLedger>(mOptions.workDir, mSpillDir);
    std::filesystem::remove_all(mSpillDir);
    setUp();
    discoverSources();
    openJournal();
    {
        std::lock_guard lock(mMutex);
        // A node that reads its members from checkpoints holds no stream until its groups form:
        // the run is not over before that.
        for (const auto& n : mNodes)
            if (n.shards) ++mOpenPairs;
        planScansLocked();
    }

    ProgressDisplay progress;
    if (mOptions.progress) {
        std::vector<ProgressNode> nodes;
        for (const auto& n : mNodes) nodes.push_back({n.metrics.get(), n.isSource});
        progress.start(*mOptions.progress, *mBudget, std::move(nodes), mStart);
    }

    mArena.execute([this] {
        {
            std::lock_guard lock(mMutex);
            if (mOpenPairs == 0) mIsDone = true;
            dispatchLocked();
        }
        mGroup.wait();
    });
    {
        std::lock_guard lock(mMutex);
        mIsDone = true;
    }
    progress.stop();
    runFinishers();
    try {
        mJournal->sync();
    } catch (const std::exception& e) {
        if (mError.empty()) mError = e.what();
    }

    const double wall = now();
    RunReport report = makeReport(wall);
    try {
        writeFileAtomically(mOptions.workDir / "metrics.json",
                            metricsJson(report.summary, report.view()));
    } catch (const std::exception&) {
        if (mError.empty()) throw;
    }
    // Every node instance and queue is gone before the spill directory goes.
    for (auto& n : mNodes) {
        n.streams->clear();
        n.spill.reset();
    }
    std::error_code ec;
    std::filesystem::remove_all(mSpillDir, ec);
    if (mStopSignal != 0)
        throw Interrupted(mStopSignal, "interrupted by signal " + std::to_string(mStopSignal) +
                                           " after " + std::to_string(int(wall)) +
                                           " s: the jobs in flight finished and every file "
                                           "written is complete; nothing was published "
                                           "half-written");
    if (mIsSpillCorrupt) throw SpillCorruption(mError);
    if (!mError.empty()) throw RuntimeError(mError);
    if (mOpenPairs != 0) throw RuntimeError("internal error: run ended with unfinished streams");
    return report;
}

RunReport Scheduler::Impl::makeReport(double wallSeconds) {
    RunReport report;
    report.summary.wallSeconds = wallSeconds;
    report.summary.peakRssBytes = currentPeakRssBytes();
    report.summary.peakAccountedBytes = mBudget->peak();
    report.summary.budgetBytes = mBudget->limit();
    report.summary.memoryBytes = mOptions.memoryBytes;
    report.summary.threads = mThreads;
    report.summary.streams = mStreamCount;
    report.summary.reusedStreams = mReused;
    report.summary.replayedUnits = mReplayedUnits;
    report.summary.skippedUnits = mSkippedUnits;
    report.summary.journalNote = mJournalNote;
    for (auto& n : mNodes) {
        n.metrics->peakAccountedBytes = mBudget->peakOf(n.index);
        report.nodes.push_back(std::move(n.metrics));
        n.metrics = std::make_unique<NodeMetrics>();
    }
    return report;
}

void Scheduler::Impl::failLocked(std::size_t node, const std::string& message) {
    failLocked(nodeLabel(*mNodes[node].spec) + ": " + message);
}

void Scheduler::Impl::failLocked(const std::string& message) {
    if (mError.empty()) mError = message;
    mIsAborting = true;
}

void Scheduler::Impl::spawnWhileRoomLocked() {
    while (mInflight < mThreads) {
        std::optional<Job> job = nextJobLocked();
        if (!job) return;
        spawn(std::move(*job));
    }
}

void Scheduler::Impl::dispatchLocked() {
    if (mIsAborting || mIsDone) return;
    if (mOptions.stopSignal && mOptions.stopSignal->load() != 0 && mStopSignal == 0) {
        mStopSignal = mOptions.stopSignal->load();
        failLocked("interrupted");
        return;
    }
    try {
        spawnWhileRoomLocked();
        bool isResynced = false;
        while (mInflight == 0 && !mIsAborting && mOpenPairs > 0) {
            if (!isResynced) {
                resyncReadyLocked();
                isResynced = true;
            }
            if (std::optional<Job> job = nextJobLocked()) {
                spawn(std::move(*job));
                spawnWhileRoomLocked();
                break;
            }
            if (!reliefSpillLocked()) {
                failLocked(deadlockMessageLocked());
                break;
            }
        }
    } catch (const std::exception& e) {
        failLocked(e.what());
    }
}

std::optional<Job> Scheduler::Impl::nextJobLocked() {
    if (mIsExclusive) {
        NodeRuntime& n = mNodes[mExclusiveNode];
        const StreamState* st = n.streams->find(mExclusiveStream);
        if (st && st->isActive && !st->isClosed) {
            mFoundNoRoom = false;
            mMustWaitStart = false;
            std::optional<Job> job = n.isSource || st->isReplay ? trySourceJobLocked(n, mExclusiveStream)
                                     : st->isGroup              ? tryGroupJobLocked(n, mExclusiveStream)
                                                                : tryNodeJobLocked(n, mExclusiveStream);
            if (job) return job;
            if (mFoundNoRoom) return std::nullopt;
        }
        mIsExclusive = false;  // it waits for something else, or has ended
    }
    for (std::size_t i : mServeOrder) {
        NodeRuntime& n = mNodes[i];
        if (n.gather != Gather::PerStream && !n.isGatherFormed) {
            // Its input waits, queued, until the groups form: nothing to dispatch before.
            if (!isUpstreamFinishedLocked(n) || n.awaitedCheckpoints > 0) continue;
            formGroupsLocked(n);
        }
        for (auto it = n.ready.begin(); it != n.ready.end();) {
            const std::uint32_t s = *it;
            const StreamState* st = n.streams->find(s);
            if (!st || !st->isActive || st->isClosed) {
                it = n.ready.erase(it);
                continue;
            }
            // Groups start in order, so once no more may start, none after this one can either.
            if (st->isGroup && !st->op && n.started >= mThreads) break;
            mFoundNoRoom = false;
            mMustWaitStart = false;
            std::optional<Job> job = n.isSource || st->isReplay ? trySourceJobLocked(n, s)
                                     : st->isGroup              ? tryGroupJobLocked(n, s)
                                                                : tryNodeJobLocked(n, s);
            if (job) return job;
            if (mMustWaitStart) n.waitingStart.insert(s);
            it = mFoundNoRoom ? std::next(it) : n.ready.erase(it);
        }
    }
    return std::nullopt;
}

void Scheduler::Impl::markReadyLocked(std::size_t node, std::uint32_t stream) {
    NodeRuntime& n = mNodes[node];
    const StreamState* st = n.streams->find(stream);
    if (!st || st->isClosed) return;
    // A member of a group is dispatched through its group.
    n.ready.insert(st->group != kNoGroup ? st->group : stream);
}

void Scheduler::Impl::resyncReadyLocked() {
    for (auto& n : mNodes) {
        for (std::uint32_t s : n.openStreams) n.ready.insert(s);
        n.waitingStart.clear();
    }
}

bool Scheduler::Impl::isUpstreamFinishedLocked(const NodeRuntime& n) const {
    for (int up = n.upstream; up >= 0; up = mNodes[static_cast<std::size_t>(up)].upstream) {
        const NodeRuntime& above = mNodes[static_cast<std::size_t>(up)];
        if (!above.openStreams.empty()) return false;
        // A gathering node above whose members wait in checkpoints holds no stream until its
        // groups form, but they are still to come.
        if (above.shards && !above.isGatherFormed) return false;
    }
    return true;
}

void Scheduler::Impl::registerShardsLocked(std::size_t node, ShardSegment segment,
                                           const CheckpointIndex& index, bool wasAwaited) {
    for (std::size_t c : mNodes[node].consumers) {
        NodeRuntime& cn = mNodes[c];
        if (!cn.shards) continue;
        cn.shards->add(segment, index, [](const std::string& member) {
            return member.substr(member.rfind('/') + 1);
        });
        if (wasAwaited && cn.awaitedCheckpoints > 0) --cn.awaitedCheckpoints;
        if (!wasAwaited) cn.metrics->addCounter("shard_indexes_read", 1);
    }
}

void Scheduler::Impl::formGroupsLocked(NodeRuntime& n) {
    // Held while the groups form: retiring the members of a group that is done or replayed
    // closes their pairs before the group's own pair opens, and the count must not reach 0 (which
    // ends the run) in between, e.g. when a checkpointed gathering node replays below a node
    // whose streams were all done.
    ++mOpenPairs;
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
            const Unit* unit = unitOf(up, s);
            memberKeys.emplace_back(memberName, unit ? unit->key : std::string());
        }
        for (const StoredShard& shard : forming.stored)
            memberKeys.emplace_back(n.shards->memberName(shard),
                                    n.shards->segment(shard.segment).unitKey);
        std::string key = mPlan->groupKey(n.index, name, memberKeys);
        if (const auto p = mPredictedKeys.find(n.index); p != mPredictedKeys.end())
            if (const auto k = p->second.find(name); k != p->second.end()) key = k->second;
        siblings.emplace_back(name, key);
    }
    mPredictedKeys.erase(n.index);
    // What the gathering nodes below will form from these streams, once for all of them.
    const RerunPlan::Predicted below = mPlan->predictBelow(n.index, siblings);
    for (const auto& [node, keys] : below) mPredictedKeys[node] = keys;
    std::size_t index = 0;
    for (auto& [name, forming] : groups) {
        const std::string key = siblings[index++].second;
        StreamInfo info;
        info.name = name;
        for (const auto& [memberName, s] : forming.live) {
            const StreamInfo& in = n.streams->at(s).inInfo;
            info.expectedChunks += in.expectedChunks;
            info.expectedPoints += in.expectedPoints;
            info.memberNames.push_back(memberName);
            info.memberHeaders.push_back(in.header);
        }
        for (const StoredShard& shard : forming.stored) {
            // Headers are read when the group opens (readMemberHeaders): not kept while it waits.
            info.expectedChunks += shard.chunkRecords.size();
            info.memberNames.push_back(n.shards->memberName(shard));
        }
        if (!info.memberHeaders.empty()) info.header = info.memberHeaders.front();
        const std::uint32_t id = newStreamLocked(n.index, info, kNoFamily);
        const UnitDecision decision = mPlan->decide(n.index, key, name, &below);
        const UnitRole role = decision.roles.at(n.index);
        StreamState& st = n.streams->at(id);
        st.isSubstreamOrigin = false;
        st.inInfo = std::move(info);
        st.inInfo.id = id;
        st.hasInInfo = true;
        st.isUpstreamClosed = true;
        for (const auto& member : forming.live) {
            st.members.push_back(member.second);
            n.streams->at(member.second).group = id;
        }
        if (role == UnitRole::Run) {
            st.isGroup = true;
            st.isOpened = false;
            st.isStoredGroup = static_cast<bool>(n.shards);
            st.storedMembers = std::move(forming.stored);
        } else {
            // Done before (or replayed from its checkpoint): its members are not needed.
            for (std::uint32_t member : st.members) retireMemberLocked(n, member);
            st.members.clear();
        }
        if (role == UnitRole::None) n.metrics->addCounter("units_skipped", 1);
        n.openStreams.push_back(id);
        markReadyLocked(n.index, id);
        applyDecisionLocked(n.index, id, name, decision);
        if (role == UnitRole::Replay) replayFromCheckpointLocked(n, id);
        pairOpenedLocked(n.index, id);
        if (role == UnitRole::None) closeStreamLocked(n.index, id);
    }
    if (n.shards) --mOpenPairs;  // the pair held since the run started
    if (--mOpenPairs == 0) mIsDone = true;
}

void Scheduler::Impl::retireMemberLocked(NodeRuntime& n, std::uint32_t member) {
    StreamState& ms = n.streams->at(member);
    ms.isClosed = true;
    pairClosedLocked(n.index, member);
    n.streams->eraseIfDone(member);
    if (mOpenPairs == 0) mIsDone = true;
}

bool Scheduler::Impl::startGroupLocked(NodeRuntime& n, StreamState& st) {
    if (st.op) return true;
    if (n.started >= mThreads) return false;
    ++n.started;
    st.op = n.entry->makeOperator(n.spec->params);
    if (st.op->haloRows() > 0)
        throw RuntimeError(nodeLabel(*n.spec) + ": internal error: a gathering operator cannot "
                           "ask for halo rows");
    return true;
}

std::optional<Job> Scheduler::Impl::tryGroupCloseLocked(NodeRuntime& n, std::uint32_t s, StreamState& st) {
    if (st.isCloseDispatched) return std::nullopt;
    Reservation memory = tryReserveLocked(st.op->closeWorkingBytes(), ReservePriority::Work, n.index);
    if (!memory.isValid()) return std::nullopt;
    st.isCloseDispatched = true;
    return Job{JobKind::Close, n.index, s, {}, std::move(memory), {}, {}, {}};
}

std::optional<Job> Scheduler::Impl::tryStoredGroupJobLocked(NodeRuntime& n, std::uint32_t s) {
    StreamState& st = n.streams->at(s);
    if (st.inflight > 0) return std::nullopt;  // gathering operators are serial
    if (!startGroupLocked(n, st)) return std::nullopt;
    if (!st.storedHead.payload) {
        while (st.memberCursor < st.storedMembers.size() &&
               st.chunkCursor >= st.storedMembers[st.memberCursor].chunkRecords.size()) {
            // Its entry is done with: the chunk offsets go, the (small) rest stays until the end.
            std::vector<std::uint64_t>().swap(st.storedMembers[st.memberCursor].chunkRecords);
            ++st.memberCursor;
            st.chunkCursor = 0;
        }
        if (st.memberCursor < st.storedMembers.size()) {
            const StoredShard& shard = st.storedMembers[st.memberCursor];
            const std::uint64_t bound =
                std::max<std::uint64_t>(1, n.shards->segment(shard.segment).maxChunkBytes);
            Reservation memory = tryReserveLocked(bound, ReservePriority::Work, n.index);
            if (!memory.isValid()) return std::nullopt;
            return Job{JobKind::LoadShard, n.index, s, {}, std::move(memory), {}, {}, {}};
        }
    } else {
        Chunk probe{s, st.nextGroupSeq, st.storedHead.payload};
        Reservation memory =
            tryReserveLocked(st.op->workingBytes(probe), ReservePriority::Work, n.index);
        if (!memory.isValid()) return std::nullopt;
        QueuedChunk entry = std::move(st.storedHead);
        st.storedHead = QueuedChunk{};
        entry.seq = st.nextGroupSeq++;
        entry.stream = s;
        return Job{JobKind::Process, n.index, s, std::move(entry), std::move(memory), {}, {}, {}};
    }
    return tryGroupCloseLocked(n, s, st);
}

void Scheduler::Impl::readMemberHeaders(NodeRuntime& n, StreamState& st) {
    if (st.areMemberHeadersRead) return;
    std::vector<PayloadPtr> headers;
    headers.reserve(st.storedMembers.size());
    for (const StoredShard& shard : st.storedMembers) {
        const ShardSegment& segment = n.shards->segment(shard.segment);
        try {
            CheckpointReader reader(segment.path, mRegistry.codecs());
            headers.push_back(reader.readStreamAt(shard.streamRecord, shard.stream).info.header);
        } catch (const RuntimeError& e) {
            std::error_code ec;
            std::filesystem::remove(segment.path, ec);
            throw SpillCorruption(std::string(e.what()) + " (the checkpoint was deleted, so "
                                  "running again recomputes what it held)");
        }
    }
    st.inInfo.memberHeaders = std::move(headers);
    if (!st.inInfo.memberHeaders.empty()) st.inInfo.header = st.inInfo.memberHeaders.front();
    st.areMemberHeadersRead = true;
}

void Scheduler::Impl::runLoadShard(Job& job) {
    NodeRuntime& n = mNodes[job.node];
    StreamState& st = *job.state;
    // Only this group's jobs touch its reader and cursors, one at a time.
    readMemberHeaders(n, st);
    const StoredShard& shard = st.storedMembers[st.memberCursor];
    const ShardSegment& segment = n.shards->segment(shard.segment);
    PayloadPtr payload;
    try {
        if (!st.shardReader || st.shardReaderSegment != shard.segment) {
            st.shardReader.reset();
            st.shardReader = std::make_unique<CheckpointReader>(segment.path, mRegistry.codecs());
            st.shardReaderSegment = shard.segment;
        }
        payload = st.shardReader->readChunkAt(shard.chunkRecords[st.chunkCursor], shard.stream);
    } catch (const RuntimeError& e) {
        st.shardReader.reset();
        std::error_code ec;
        std::filesystem::remove(segment.path, ec);
        throw SpillCorruption(std::string(e.what()) + " (the checkpoint was deleted, so running "
                              "again recomputes what it held)");
    }
    const bool isLastOfMember = st.chunkCursor + 1 == shard.chunkRecords.size();
    if (isLastOfMember) st.shardReader.reset();  // no descriptor stays open per waiting group
    n.metrics->addCounter("shard_chunks_read", 1);
    std::lock_guard lock(mMutex);
    QueuedChunk head;
    head.bytes = payload->bytes();
    head.points = payload->points();
    head.enqueuedAt = now();
    head.payload = std::move(payload);
    job.memory.shrinkTo(std::min(job.memory.bytes(), head.bytes));
    head.memory = std::move(job.memory);
    st.storedHead = std::move(head);
    ++st.chunkCursor;
}

std::optional<Job> Scheduler::Impl::tryGroupJobLocked(NodeRuntime& n, std::uint32_t s) {
    StreamState& st = n.streams->at(s);
    if (st.isStoredGroup) return tryStoredGroupJobLocked(n, s);
    if (st.inflight > 0) return std::nullopt;  // gathering operators are serial
    while (st.memberCursor < st.members.size()) {
        StreamState& ms = n.streams->at(st.members[st.memberCursor]);
        if (ms.inflight > 0) return std::nullopt;  // its head is being read back
        if (!ms.queue->isEmpty()) break;
        retireMemberLocked(n, st.members[st.memberCursor]);
        ++st.memberCursor;
    }
    if (!startGroupLocked(n, st)) return std::nullopt;
    if (st.memberCursor < st.members.size()) {
        const std::uint32_t member = st.members[st.memberCursor];
        StreamState& ms = n.streams->at(member);
        QueuedChunk& head = ms.queue->front();
        if (!head.isReady()) return std::nullopt;
        if (head.isSpilled()) return tryLoadLocked(n, member, head);
        Chunk probe{s, st.nextGroupSeq, head.payload};
        Reservation memory = tryReserveLocked(st.op->workingBytes(probe),
                                                  ReservePriority::Work, n.index);
        if (!memory.isValid()) return std::nullopt;
        QueuedChunk entry = ms.queue->popFront();
        n.metrics->waitNanos += static_cast<std::uint64_t>((now() - entry.enqueuedAt) * 1e9);
        entry.seq = st.nextGroupSeq++;
        entry.stream = s;
        Job job{JobKind::Process, n.index, s, std::move(entry), std::move(memory), {}, {}, {}};
        return job;
    }
    return tryGroupCloseLocked(n, s, st);
}

std::optional<Job> Scheduler::Impl::trySourceJobLocked(NodeRuntime& n, std::uint32_t s) {
    StreamState& st = n.streams->at(s);
    if (st.isExhausted || st.inflight > 0) return std::nullopt;
    // Only as many scans are open at once as there are threads: more would only add buffers and
    // open files, not speed.
    if (!st.isStarted && n.started >= mThreads) {
        mMustWaitStart = true;
        return std::nullopt;
    }
    Reservation memory =
        tryReserveLocked(st.chunkBound, ReservePriority::Source, n.index);
    if (!memory.isValid()) return std::nullopt;
    if (!st.isStarted) {
        st.isStarted = true;
        ++n.started;
    }
    return Job{JobKind::Produce, n.index, s, {}, std::move(memory), {}, {}, {}};
}

std::optional<Job> Scheduler::Impl::tryNodeJobLocked(NodeRuntime& n, std::uint32_t s) {
    StreamState& st = n.streams->at(s);
    if (n.gather != Gather::PerStream) return std::nullopt;  // members wait for their group
    if (!st.queue->isEmpty()) {
        QueuedChunk& head = st.queue->front();
        if (!head.isReady()) return std::nullopt;
        if (head.isSpilled()) return tryLoadLocked(n, s, head);
        const bool mayRun = n.concurrency == Concurrency::Serial ? st.inflight == 0
                                                                 : (st.isOpened || st.inflight == 0);
        if (!mayRun) return std::nullopt;
        if (!st.op) {
            st.op = n.entry->makeOperator(n.spec->params);
            st.haloRows = st.op->haloRows();
        }
        Job job{JobKind::Process, n.index, s, {}, {}, {}, {}, {}};
        std::uint64_t haloBytes = 0;
        if (st.haloRows > 0) {
            if (head.rows == 0)
                throw RuntimeError(nodeLabel(*n.spec) + ": needs " + std::to_string(st.haloRows) +
                                   " halo rows but its input chunks are not row bands");
            // Below: enough following bands to cover the halo, or the grid's last row, or the
            // end of the stream.
            int rowsBelow = 0;
            bool hasEnough = head.firstRow + head.rows >= head.gridRows;
            for (std::size_t i = 1; i < st.queue->size() && !hasEnough; ++i) {
                QueuedChunk& next = st.queue->at(i);
                if (!next.isReady()) return std::nullopt;
                if (next.isSpilled()) return tryLoadLocked(n, s, next);
                job.below.push_back(next.payload);
                job.pinned.push_back(next.seq);
                rowsBelow += next.rows;
                hasEnough = rowsBelow >= st.haloRows || next.firstRow + next.rows >= next.gridRows;
            }
            if (!hasEnough && !st.isUpstreamClosed) return std::nullopt;
            for (const auto& a : st.above) job.above.push_back(a.payload);
            // withHalo copies the band and up to haloRows rows on each side.
            haloBytes = head.bytes + head.bytes / static_cast<std::uint64_t>(head.rows) * 2 *
                                         static_cast<std::uint64_t>(st.haloRows);
        }
        Chunk probe{head.stream, head.seq, head.payload};
        Reservation memory = tryReserveLocked(st.op->workingBytes(probe) + haloBytes,
                                                  ReservePriority::Work, n.index);
        if (!memory.isValid()) return std::nullopt;
        job.memory = std::move(memory);
        QueuedChunk entry = st.queue->popFront();
        n.metrics->waitNanos += static_cast<std::uint64_t>((now() - entry.enqueuedAt) * 1e9);
        for (std::uint64_t seq : job.pinned) st.queue->find(seq)->pins += 1;
        if (st.haloRows > 0) {
            // The band stays, accounted, as context for the bands after it.
            QueuedChunk kept;
            kept.payload = entry.payload;
            kept.bytes = entry.bytes;
            kept.rows = entry.rows;
            kept.memory = std::move(entry.memory);
            st.above.push_back(std::move(kept));
            int rowsKept = 0;
            for (const auto& a : st.above) rowsKept += a.rows;
            while (st.above.size() > 1 && rowsKept - st.above.front().rows >= st.haloRows) {
                rowsKept -= st.above.front().rows;
                st.above.erase(st.above.begin());
            }
        }
        job.entry = std::move(entry);
        return job;
    }
    if (st.isUpstreamClosed && st.inflight == 0 && st.reorder.empty() && !st.isCloseDispatched) {
        if (!st.op) st.op = n.entry->makeOperator(n.spec->params);
        Reservation memory = tryReserveLocked(st.op->closeWorkingBytes(),
                                                  ReservePriority::Work, n.index);
        if (!memory.isValid()) return std::nullopt;
        st.above.clear();
        st.isCloseDispatched = true;
        return Job{JobKind::Close, n.index, s, {}, std::move(memory), {}, {}, {}};
    }
    return std::nullopt;
}

std::optional<Job> Scheduler::Impl::tryLoadLocked(NodeRuntime& n, std::uint32_t s, QueuedChunk& entry) {
    StreamState& st = n.streams->at(s);
    if (st.isLoading) return std::nullopt;
    Reservation memory = tryReserveLocked(entry.bytes, ReservePriority::Work, n.index);
    if (!memory.isValid()) return std::nullopt;
    st.isLoading = true;
    QueuedChunk which;
    which.seq = entry.seq;
    return Job{JobKind::Load, n.index, s, std::move(which), std::move(memory), {}, {}, {}};
}

std::size_t Scheduler::Impl::neededFrontLocked(const StreamState& st) const {
    // The head, and for halo operators the bands below it that its halo reads.
    if (st.queue->isEmpty()) return 0;
    std::size_t needed = 1;
    if (st.haloRows > 0) {
        int rows = 0;
        for (std::size_t i = 1; i < st.queue->size() && rows < st.haloRows; ++i, ++needed)
            rows += st.queue->at(i).rows;
    }
    return needed;
}

bool Scheduler::Impl::reliefSpillLocked() {
    // The buffer with the most spillable bytes gives up its newest chunk: it is needed last.
    EdgeBuffer* queue = nullptr;
    std::size_t keepFront = 0;
    SpillingHoldBuffer* hold = nullptr;
    std::uint64_t most = 0;
    auto consider = [&](StreamState& st, std::size_t keep) {
        const std::uint64_t bytes = st.queue->spillableBytes(keep);
        if (bytes > most) {
            most = bytes;
            queue = st.queue.get();
            keepFront = keep;
        }
    };
    for (auto& n : mNodes)
        for (std::uint32_t s : n.openStreams) {
            StreamState& st = n.streams->at(s);
            if (st.isGroup) {
                // Members past the current one are read later, whole: nothing of theirs is needed.
                for (std::size_t k = st.memberCursor; k < st.members.size(); ++k)
                    consider(n.streams->at(st.members[k]), k == st.memberCursor ? 1 : 0);
            } else if (st.queue) {
                const bool waitsForGroups = n.gather != Gather::PerStream;
                consider(st, waitsForGroups ? 0 : neededFrontLocked(st));
            }
        }
    for (SpillingHoldBuffer* h : mHolds) {
        std::uint64_t bytes = h->inMemoryBytes();
        if (bytes > most) {
            most = bytes;
            hold = h;
            queue = nullptr;
        }
    }
    if (hold) return hold->spillNewest() > 0;
    if (queue) return queue->spillNewest(keepFront) > 0;
    // Every queue holds only what its next job needs, and none of those jobs fits. The first
    // stream dispatch tries keeps its share; the others give up theirs, to be read back later,
    // so that one job at a time still runs in a budget too small for all of them at once.
    const StreamState* preferred = nullptr;
    std::size_t preferredNode = 0;
    std::uint32_t preferredStream = 0;
    for (std::size_t i : mServeOrder) {
        NodeRuntime& n = mNodes[i];
        for (std::uint32_t s : n.openStreams) {
            StreamState& st = n.streams->at(s);
            if (st.isGroup && st.memberCursor < st.members.size())
                preferred = &n.streams->at(st.members[st.memberCursor]);
            else if (st.queue && !st.queue->isEmpty() && n.gather == Gather::PerStream)
                preferred = &st;
            if (preferred) {
                preferredNode = i;
                preferredStream = s;
                break;
            }
        }
        if (preferred) break;
    }
    for (auto& n : mNodes)
        for (std::uint32_t s : n.openStreams) {
            StreamState& st = n.streams->at(s);
            if (!st.isGroup && st.queue && &st != preferred) consider(st, 0);
        }
    if (!queue || queue->spillNewest(0) == 0) return false;
    // Until the preferred stream's job starts, nothing else may read its chunks back: that
    // would undo what was just spilled for it, again and again.
    mIsExclusive = preferred != nullptr;
    mExclusiveNode = preferredNode;
    mExclusiveStream = preferredStream;
    return true;
}

std::string Scheduler::Impl::deadlockMessageLocked() const {
    for (std::size_t i : mServeOrder) {
        const NodeRuntime& n = mNodes[i];
        std::string message;
        n.streams->forEach([&](std::uint32_t, const StreamState& st) {
            if (!message.empty() || !st.isActive || st.isClosed) return;
            if (n.isSource && !st.isExhausted)
                message = nodeLabel(*n.spec) + ": memory budget too small: one chunk needs " +
                          formatBytes(st.chunkBound) + " but sources may only fill " +
                          formatBytes(mBudget->ceiling(ReservePriority::Source)) + " of the " +
                          formatBytes(mBudget->limit()) + " accounted budget (" +
                          formatBytes(mBudget->used()) + " in use, of which " +
                          bookkeepingTextLocked() +
                          "); raise --memory or lower tile_rows / tile_bytes";
            else if (!n.isSource && st.queue && !st.queue->isEmpty())
                message = nodeLabel(*n.spec) + ": memory budget too small: a " +
                          formatBytes(st.queue->front().bytes) +
                          " chunk and its working memory do not fit in the " +
                          formatBytes(mBudget->limit()) + " accounted budget (" +
                          formatBytes(mBudget->used()) + " in use, of which " +
                          bookkeepingTextLocked() +
                          "); raise --memory or lower tile_rows / tile_bytes";
        });
        if (!message.empty()) return message;
    }
    return "internal error: no job can run but the graph has not finished";
}

void Scheduler::Impl::spawn(Job job) {
    if (job.kind != JobKind::Load) mIsExclusive = false;
    ++mInflight;
    job.state = &mNodes[job.node].streams->at(job.stream);
    ++job.state->inflight;
    auto shared = std::make_shared<Job>(std::move(job));
    mGroup.run([this, shared] { execute(*shared); });
}

void Scheduler::Impl::execute(Job& job) {
    std::vector<PendingSpill> pending;
    try {
        switch (job.kind) {
        case JobKind::Produce: runProduce(job); break;
        case JobKind::Load: runLoad(job); break;
        case JobKind::LoadShard: runLoadShard(job); break;
        case JobKind::Process: runProcess(job, pending); break;
        case JobKind::Close: runClose(job); break;
        }
        writePendingSpills(pending);
    } catch (const SpillCorruption& e) {
        std::lock_guard lock(mMutex);
        if (mError.empty()) mIsSpillCorrupt = true;
        failLocked(job.node, e.what());
    } catch (const std::exception& e) {
        std::lock_guard lock(mMutex);
        failLocked(job.node, e.what());
    }
    job.memory.reset();
    job.entry = QueuedChunk{};
    job.above.clear();
    job.below.clear();
    std::vector<std::pair<std::size_t, std::uint32_t>> finished;
    {
        std::lock_guard lock(mMutex);
        finished.swap(mFinishedUnits);
    }
    if (!finished.empty()) {
        try {
            finishUnits(finished);
        } catch (const std::exception& e) {
            std::lock_guard lock(mMutex);
            failLocked(e.what());
        }
    }
    std::lock_guard lock(mMutex);
    for (std::uint64_t seq : job.pinned)
        if (QueuedChunk* e = job.state->queue->find(seq)) e->pins -= 1;
    --mInflight;
    --job.state->inflight;
    markReadyLocked(job.node, job.stream);
    mNodes[job.node].streams->eraseIfDone(job.stream);
    dispatchLocked();
}

void Scheduler::Impl::ensureOpened(NodeRuntime& n, StreamState& st) {
    if (st.isOpened) return;
    if (st.isStoredGroup) readMemberHeaders(n, st);
    st.outInfo = st.op->open(st.inInfo, *n.context);
    st.outInfo.id = st.inInfo.id;
    std::lock_guard lock(mMutex);
    st.isOpened = true;
}

void Scheduler::Impl::runProduce(Job& job) {
    NodeRuntime& n = mNodes[job.node];
    StreamState& st = *job.state;
    bool more = false;
    {
        BusyTimer timer(*n.metrics);
        DirectEmitter emitter(*this, job.node, job.stream, job.memory, *n.metrics);
        if (st.isReplay) {
            try {
                if (!st.producer) st.producer = openReplay(st, n.entry->spec.outputs.size());
                more = st.producer->produce(emitter);
            } catch (const RuntimeError& e) {
                // Never trusted again: without the file the rerun recomputes the unit.
                std::error_code ec;
                std::filesystem::remove(st.replayPath, ec);
                throw SpillCorruption(std::string(e.what()) + " (the checkpoint was deleted, so "
                                      "running again recomputes what it held)");
            }
        } else {
            if (!st.producer) st.producer = n.source->openStream(st.outInfo, *n.context);
            more = st.producer->produce(emitter);
        }
        if (!more) st.producer.reset();
        if (!more && n.isSource) {
            const std::string nowIdentity = n.source->currentIdentity(st.outInfo);
            if (nowIdentity != st.outInfo.sourceIdentity)
                throw RuntimeError("the input of '" + st.outInfo.name + "' changed while it was "
                                   "read (was: " + st.outInfo.sourceIdentity + "; now: " +
                                   nowIdentity + "); nothing made from it is journaled: run "
                                   "again to process the new content");
        }
    }
    std::lock_guard lock(mMutex);
    if (!more) {
        st.isExhausted = true;
        --n.started;
        if (!n.waitingStart.empty()) {
            n.ready.insert(*n.waitingStart.begin());
            n.waitingStart.erase(n.waitingStart.begin());
        }
        closeStreamLocked(job.node, job.stream);
    }
}

void Scheduler::Impl::runLoad(Job& job) {
    StreamState& st = *job.state;
    SpillBlockRef ref;
    {
        std::lock_guard lock(mMutex);
        ref = *st.queue->find(job.entry.seq)->block;
    }
    PayloadPtr payload;
    try {
        payload = st.queue->readBlock(ref, mRegistry.codecs());
    } catch (...) {
        std::lock_guard lock(mMutex);
        st.isLoading = false;
        throw;
    }
    std::lock_guard lock(mMutex);
    QueuedChunk& entry = *st.queue->find(job.entry.seq);
    entry.payload = std::move(payload);
    entry.block.reset();
    entry.memory = std::move(job.memory);
    entry.memory.retag(job.node);
    st.isLoading = false;
}

void Scheduler::Impl::runProcess(Job& job, std::vector<PendingSpill>& pending) {
    NodeRuntime& n = mNodes[job.node];
    StreamState& st = *job.state;
    Chunk chunk{job.stream, job.entry.seq, std::move(job.entry.payload)};
    if (st.haloRows > 0) {
        std::vector<const Payload*> above, below;
        for (const auto& p : job.above) above.push_back(p.get());
        for (const auto& p : job.below) below.push_back(p.get());
        chunk.payload = dynamic_cast<const RowBand&>(*chunk.payload).withHalo(above, below, st.haloRows);
        job.above.clear();
        job.below.clear();
    }
    n.metrics->chunksIn += 1;
    n.metrics->pointsIn += job.entry.points;
    n.metrics->bytesIn += job.entry.bytes;
    if (n.concurrency == Concurrency::Serial) {
        BusyTimer timer(*n.metrics);
        ensureOpened(n, st);
        DirectEmitter emitter(*this, job.node, job.stream, job.memory, *n.metrics);
        st.op->process(chunk, emitter);
        return;
    }
    CollectingEmitter emitter(*n.metrics);
    {
        BusyTimer timer(*n.metrics);
        ensureOpened(n, st);
        st.op->process(chunk, emitter);
    }
    chunk.payload.reset();
    job.entry.memory.reset();
    std::unique_lock lock(mMutex);
    st.reorder.emplace(job.entry.seq, ReleasedOutputs{emitter.take(), std::move(job.memory)});
    if (n.concurrency == Concurrency::ParallelOrdered) {
        // One job at a time releases, in order; one that finds another releasing leaves its
        // outputs to it. The releasing job is in flight, so close() waits for it.
        if (st.isReleasing) return;
        st.isReleasing = true;
        while (!st.reorder.empty() && st.reorder.begin()->first == st.nextReleaseSeq) {
            ReleasedOutputs out = std::move(st.reorder.begin()->second);
            st.reorder.erase(st.reorder.begin());
            ++st.nextReleaseSeq;
            lock.unlock();
            {
                BusyTimer timer(*n.metrics);
                DirectEmitter direct(*this, job.node, job.stream, out.memory, *n.metrics);
                for (auto& payload : out.payloads) st.op->release(std::move(payload), direct);
            }
            out = ReleasedOutputs{};
            lock.lock();
        }
        st.isReleasing = false;
        return;
    }
    while (!st.reorder.empty() && st.reorder.begin()->first == st.nextReleaseSeq) {
        ReleasedOutputs out = std::move(st.reorder.begin()->second);
        st.reorder.erase(st.reorder.begin());
        for (auto& payload : out.payloads) {
            auto spills = deliverLocked(job.node, job.stream, std::move(payload), out.memory);
            pending.insert(pending.end(), spills.begin(), spills.end());
        }
        ++st.nextReleaseSeq;
    }
}

void Scheduler::Impl::runClose(Job& job) {
    NodeRuntime& n = mNodes[job.node];
    StreamState& st = *job.state;
    {
        BusyTimer timer(*n.metrics);
        ensureOpened(n, st);
        // job.memory is the operator's working state (closeWorkingBytes); what it emits gets
        // reservations of its own, so the state stays accounted while close() runs.
        Reservation emitted;
        DirectEmitter emitter(*this, job.node, job.stream, emitted, *n.metrics);
        st.op->close(emitter);
        st.op.reset();
    }
    std::lock_guard lock(mMutex);
    closeStreamLocked(job.node, job.stream);
}

void Scheduler::Impl::closeStreamLocked(std::size_t node, std::uint32_t stream) {
    NodeRuntime& n = mNodes[node];
    StreamState& st = n.streams->at(stream);
    st.isClosed = true;
    if (st.isGroup) --n.started;
    n.metrics->streamsDone += 1;
    forgetOpenStream(n, stream);
    for (std::uint32_t child : st.children) closeStreamLocked(node, child);
    if ((!st.children.empty() || (n.entry && n.entry->spec.makesSubstreams)) && st.nextOutSeq == 0) {
        // The stream only fed sub-streams: it ends here, and downstream never sees it (their
        // operators would be opened on a header meant for the splitter).
        endBelowLocked(n, stream);
    } else {
        for (std::size_t c : n.consumers) {
            if (mNodes[c].upstreamPort != st.port) {
                endAtLocked(c, stream);  // it takes another port, which this stream is not on
                continue;
            }
            StreamState* consumer = mNodes[c].streams->find(stream);
            if (!consumer || !consumer->isActive || consumer->isReplay) continue;
            StreamState& cs = *consumer;
            if (!cs.hasInInfo) {
                cs.inInfo = st.outInfo;
                cs.hasInInfo = true;
            }
            cs.isUpstreamClosed = true;
            markReadyLocked(c, stream);
        }
    }
    pairClosedLocked(node, stream);
    if (mOpenPairs == 0) mIsDone = true;
    n.streams->eraseIfDone(stream);
}

void Scheduler::Impl::forgetOpenStream(NodeRuntime& n, std::uint32_t stream) {
    const auto it = std::lower_bound(n.openStreams.begin(), n.openStreams.end(), stream);
    if (it != n.openStreams.end() && *it == stream) n.openStreams.erase(it);
}

std::string Scheduler::Impl::bookkeepingTextLocked() const {
    std::uint64_t states = 0;
    for (const auto& n : mNodes) states += n.streams->size();
    return formatBytes(states * kStreamStateBytes) + " for " + std::to_string(states) +
           " live stream states";
}

void Scheduler::Impl::pairOpenedLocked(std::size_t node, std::uint32_t stream) {
    ++mOpenPairs;
    if (Unit* unit = unitOf(node, stream)) ++unit->openPairs;
}

void Scheduler::Impl::pairClosedLocked(std::size_t node, std::uint32_t stream) {
    --mOpenPairs;
    Unit* unit = unitOf(node, stream);
    if (!unit || --unit->openPairs != 0) return;
    const bool isRun = unit->role == UnitRole::Run && !unit->isGatherInput;
    const bool isJournaled =
        isRun && !unit->key.empty() &&
        (mNodes[node].consumers.empty() || mNodes[node].spec->checkpoint);
    const bool storesShards = isRun && mNodes[node].feedsShards;
    if (!(isJournaled || storesShards) || mIsAborting) return;
    // The family's state may end before the unit is journaled (outside the lock).
    if (const StreamState* own = mNodes[node].streams->find(mFamilyOf[stream])) unit->own = own->outInfo;
    mFinishedUnits.emplace_back(node, mFamilyOf[stream]);
}

void Scheduler::Impl::recordOutput(std::size_t node, std::uint32_t stream,
                                   const std::filesystem::path& path) {
    std::error_code ec;
    auto absolute = std::filesystem::absolute(path, ec).lexically_normal();
    std::lock_guard lock(mMutex);
    if (Unit* unit = unitOf(node, stream)) unit->outputs.push_back(std::move(absolute));
}

std::vector<StreamStatus> Scheduler::Impl::status() {
    setUp();
    discoverSources();
    // Read-only: status changes nothing in the work directory, not even a torn tail.
    const std::vector<std::string> records = readJournalRecords(mOptions.workDir / "journal");
    RerunPlan plan(mGraph, mRegistry, mOptions.version, records);
    std::vector<RerunPlan::SourceUnit> scans;
    for (std::size_t i : mGraph.topologicalOrder())
        for (std::uint32_t s : mNodes[i].discovered) {
            const StreamInfo& info = mNodes[i].streams->at(s).outInfo;
            scans.push_back({i, info.name, plan.sourceKey(i, info.name, info.sourceIdentity)});
        }
    plan.predictFromJournal(scans);
    std::vector<StreamStatus> out;
    std::set<std::size_t> later;
    for (std::size_t i : mGraph.topologicalOrder()) {
        const NodeRuntime& n = mNodes[i];
        for (std::uint32_t s : n.discovered) {
            const StreamInfo& info = n.streams->at(s).outInfo;
            const std::string key = plan.sourceKey(i, info.name, info.sourceIdentity);
            const UnitDecision decision = plan.decide(i, key, info.name);
            std::vector<StreamStatus> units;
            bool isAnyStale = false;
            for (std::size_t node : plan.region(i)) {
                if (node != i && plan.isGathering(node)) {
                    for (std::size_t d : mNodes[node].descendants) later.insert(d);
                    later.insert(node);
                    continue;
                }
                StreamStatus status;
                status.node = mNodes[node].spec->id;
                status.stream = info.name;
                const std::string& unitKey = decision.keys.at(node);
                const UnitRole role = decision.roles.at(node);
                const bool isJournaled = plan.isSink(node) || mNodes[node].spec->checkpoint;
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
        status.node = mNodes[node].spec->id;
        status.stream = "*";
        status.state = StreamStatus::State::Later;
        status.reason = "its units are gathered streams, decided when they form after the scans; " +
                        std::to_string(plan.recordCount(node)) + " journaled";
        out.push_back(std::move(status));
    }
    return out;
}

void Scheduler::Impl::endBelowLocked(NodeRuntime& n, std::uint32_t stream) {
    for (std::size_t c : n.consumers) endAtLocked(c, stream);
}

void Scheduler::Impl::endAtLocked(std::size_t node, std::uint32_t stream) {
    NodeRuntime& cn = mNodes[node];
    StreamState* state = cn.streams->find(stream);
    if (!state || !state->isActive || state->isClosed || state->isReplay) return;
    state->isClosed = true;
    forgetOpenStream(cn, stream);
    pairClosedLocked(node, stream);
    cn.streams->eraseIfDone(stream);
    if (cn.gather == Gather::PerStream) endBelowLocked(cn, stream);
}

void Scheduler::Impl::checkpointEmission(std::size_t node, std::uint32_t stream,
                                         std::size_t port, const std::string& relative,
                                         const PayloadPtr& header, const Payload& payload) {
    Unit* unit = nullptr;
    StreamInfo own;
    {
        std::lock_guard lock(mMutex);
        unit = unitOf(node, stream);
        // A unit that is never journaled still keeps its shards in a checkpoint when a gathering
        // node below reads them there.
        if (!unit || unit->role != UnitRole::Run || (unit->key.empty() && !mNodes[node].feedsShards))
            return;
        own = mNodes[node].streams->at(mFamilyOf[stream]).outInfo;
    }
    // Serial operators emit one call at a time per family, so the writer needs no lock.
    mLedger->append(mNodes[node].spec->id, *unit, own, port, relative, header, payload);
}

void Scheduler::Impl::finishUnits(const std::vector<std::pair<std::size_t, std::uint32_t>>& units) {
    for (const auto& [node, family] : units) {
        std::vector<std::filesystem::path> outputs;
        std::vector<std::vector<std::string>> substreams;
        std::vector<std::filesystem::path> older;
        Unit* unit = nullptr;
        StreamInfo own;
        {
            std::lock_guard lock(mMutex);
            unit = &mUnits.at({node, family});
            outputs = std::move(unit->outputs);
            unit->outputs.clear();
            substreams = std::move(unit->substreams);
            unit->substreams.clear();
            own = std::move(unit->own);
            // The journal names them: listing the folder per unit would cost O(units) each.
            if (!unit->key.empty() && mNodes[node].spec->checkpoint)
                older = mPlan->checkpointsUnderOtherKeys(node, unit->name, unit->key);
        }
        FinishedUnit finished =
            mLedger->finish(mNodes[node].spec->id, *unit, std::move(outputs), std::move(substreams),
                            own, mNodes[node].spec->checkpoint, mNodes[node].feedsShards, older);
        if (!finished.record.empty()) mJournal->append(finished.record);
        if (finished.shards) {
            std::lock_guard lock(mMutex);
            registerShardsLocked(node, std::move(*finished.shards), finished.index, true);
        }
    }
}

std::unique_ptr<StreamProducer> Scheduler::Impl::openReplay(StreamState& st, std::size_t outputPorts) {
    return makeCheckpointReplay(st.replayPath, mRegistry.codecs(), st.outInfo, outputPorts);
}

std::vector<PendingSpill> Scheduler::Impl::deliverLocked(std::size_t node, std::uint32_t stream,
                                                         PayloadPtr payload, Reservation& pool) {
    NodeRuntime& n = mNodes[node];
    StreamState& st = n.streams->at(stream);
    const std::uint64_t seq = st.nextOutSeq++;
    const std::uint64_t bytes = payload->bytes();
    const std::uint64_t points = payload->points();
    n.metrics->chunksOut += 1;
    n.metrics->pointsOut += points;
    n.metrics->bytesOut += bytes;
    std::vector<PendingSpill> pending;
    for (std::size_t c : n.consumers) {
        StreamState* consumer = mNodes[c].streams->find(stream);
        if (!consumer || !consumer->isActive || consumer->isReplay || consumer->isClosed) continue;
        StreamState& cs = *consumer;
        if (mNodes[c].upstreamPort != st.port) continue;  // it takes another port
        if (!cs.hasInInfo) {
            cs.inInfo = st.outInfo;
            cs.hasInInfo = true;
        }
        QueuedChunk entry;
        entry.stream = stream;
        entry.seq = seq;
        entry.bytes = bytes;
        entry.points = points;
        entry.enqueuedAt = now();
        if (const auto* band = dynamic_cast<const RowBand*>(payload.get())) {
            entry.firstRow = band->firstRow();
            entry.rows = band->rowCount();
            entry.gridRows = band->gridRows();
        }
        const NodeRuntime& cn = mNodes[c];
        const bool mustWait = cn.gather != Gather::PerStream && !cn.isGatherFormed;
        if (!mustWait || mBudget->usedBy(c) + bytes <= mBudget->gatherWaitCeiling())
            entry.memory = pool.bytes() >= bytes
                               ? pool.split(bytes)
                               : Reservation::tryMake(*mBudget, bytes, ReservePriority::Buffer, c);
        if (entry.memory.isValid()) {
            entry.memory.retag(c);
            entry.payload = payload;
        } else {
            pending.push_back(PendingSpill{c, cs.queue.get(), stream, seq, payload});
        }
        cs.queue->push(std::move(entry));
        markReadyLocked(c, stream);
    }
    return pending;
}

void Scheduler::Impl::writePendingSpills(std::vector<PendingSpill>& pending) {
    for (auto& p : pending) {
        EdgeBuffer& queue = *p.queue;
        SpillBlockRef ref = queue.writeBlock(*p.payload, p.stream, p.seq);
        p.payload.reset();
        std::lock_guard lock(mMutex);
        if (QueuedChunk* entry = queue.find(p.seq)) entry->block = ref;
        markReadyLocked(p.node, p.stream);
    }
    pending.clear();
}

void Scheduler::Impl::emitDirect(std::size_t node, std::uint32_t stream, PayloadPtr payload,
                                 Reservation& pool) {
    if (mNodes[node].spec->checkpoint) {
        if (stream != mFamilyOf[stream])
            throw std::logic_error("checkpoint node '" + mNodes[node].spec->id + "' got a "
                                   "sub-stream, which its checkpoint cannot keep (validateGraph "
                                   "refuses checkpoints below nodes that declare makesSubstreams)");
        checkpointEmission(node, stream, 0, "", nullptr, *payload);
    }
    deliverAndDispatch(node, stream, std::move(payload), pool);
}

void Scheduler::Impl::deliverAndDispatch(std::size_t node, std::uint32_t stream,
                                         PayloadPtr payload, Reservation& pool) {
    std::vector<PendingSpill> pending;
    {
        std::lock_guard lock(mMutex);
        pending = deliverLocked(node, stream, std::move(payload), pool);
    }
    writePendingSpills(pending);
    std::lock_guard lock(mMutex);
    dispatchLocked();
}

std::uint32_t Scheduler::Impl::substreamLocked(std::size_t node, std::uint32_t parent,
                                               std::size_t port, const std::string& name,
                                               PayloadPtr header) {
    StreamState& origin = mNodes[node].streams->at(parent);
    auto key = std::make_pair(port, name);
    if (auto it = origin.childByName.find(key); it != origin.childByName.end()) return it->second;
    StreamInfo info;
    info.name = origin.outInfo.name + "/" + name;
    info.header = std::move(header);
    const std::uint32_t id = newStreamLocked(node, std::move(info), mFamilyOf[parent]);
    mNodes[node].streams->at(id).port = port;
    origin.childByName.emplace(std::move(key), id);
    origin.children.push_back(id);
    if (mNodes[node].spec->checkpoint || mNodes[node].consumers.empty())
        if (Unit* unit = unitOf(node, parent)) {
            if (unit->substreams.size() <= port) unit->substreams.resize(port + 1);
            unit->substreams[port].push_back(name);
        }
    pairOpenedLocked(node, id);
    activateBelowLocked(node, id);
    return id;
}

std::uint32_t Scheduler::Impl::newStreamLocked(std::size_t node, StreamInfo info,
                                               std::uint32_t family) {
    const std::uint32_t id = mStreamCount++;
    mFamilyOf.push_back(family == kNoFamily ? id : family);
    StreamState& st = mNodes[node].streams->make(id);
    st.isActive = true;
    st.isOpened = true;
    st.isSubstreamOrigin = true;
    st.outInfo = std::move(info);
    st.outInfo.id = id;
    return id;
}

void Scheduler::Impl::emitToSubstreamDirect(std::size_t node, std::uint32_t parent,
                                            std::size_t port, const std::string& name,
                                            PayloadPtr header, PayloadPtr payload,
                                            Reservation& pool) {
    if (port >= mNodes[node].entry->spec.outputs.size())
        throw std::logic_error("op '" + mNodes[node].spec->op + "' emitted on output port " +
                               std::to_string(port) + ", but declares " +
                               std::to_string(mNodes[node].entry->spec.outputs.size()));
    std::uint32_t id = 0;
    {
        std::lock_guard lock(mMutex);
        id = substreamLocked(node, parent, port, name, header);
    }
    if (mNodes[node].spec->checkpoint)
        checkpointEmission(node, parent, port, name, header, *payload);
    deliverAndDispatch(node, id, std::move(payload), pool);
}

void Scheduler::Impl::atRunEnd(std::size_t node, const std::string& key,
                               std::function<void()> finish) {
    std::lock_guard lock(mMutex);
    mRunEndFinishers.try_emplace(key, node, std::move(finish));
}

void Scheduler::Impl::runFinishers() {
    std::map<std::string, std::pair<std::size_t, std::function<void()>>> finishers;
    {
        std::lock_guard lock(mMutex);
        finishers.swap(mRunEndFinishers);
    }
    for (auto& [key, finisher] : finishers) {
        try {
            finisher.second();
        } catch (const std::exception& e) {
            std::lock_guard lock(mMutex);
            if (mError.empty()) mError = nodeLabel(*mNodes[finisher.first].spec) + ": " + e.what();
        }
    }
}

std::unique_ptr<HoldBuffer> Scheduler::Impl::makeHoldBuffer(std::size_t node) {
    NodeRuntime& n = mNodes[node];
    auto hold = std::make_unique<SpillingHoldBuffer>(
        *mBudget, node, mRegistry.codecs(), n.spill, n.metrics->spill,
        [this](SpillingHoldBuffer* gone) {
            std::lock_guard lock(mMutex);
            std::erase(mHolds, gone);
        });
    std::lock_guard lock(mMutex);
    mHolds.push_back(hold.get());
    return hold;
}

Scheduler::Scheduler(const GraphSpec& graph, const Registry& registry, RunOptions options)
    : mImpl(std::make_unique<Impl>(graph, registry, std::move(options))) {}
Scheduler::~Scheduler() = default;
RunReport Scheduler::run() { return mImpl->run(); }
std::vector<StreamStatus> Scheduler::status() { return mImpl->status(); }

} // namespace rf
