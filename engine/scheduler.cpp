/// @file
/// @brief The scheduler's event loop: one lock guards the bookkeeping (queues, stream states,
/// reorder buffers); operators, compression and disk I/O run outside it, as TBB tasks. On every
/// event the loop asks the dispatch policy (dispatch_policy.h) for jobs and spawns them, applies
/// what the search left (drained members closed, groups formed: group_formation.h), spills for
/// room when nothing fits (memory_relief.h), and keeps the streams, pairs and units as jobs end.
#include "engine/scheduler.h"

#include "engine/atomic_file.h"
#include "engine/checkpoint_replay.h"
#include "engine/delivery.h"
#include "engine/dispatch_policy.h"
#include "engine/edge_buffer.h"
#include "engine/errors.h"
#include "engine/file_identity.h"
#include "engine/group_formation.h"
#include "engine/journal.h"
#include "engine/journal_status.h"
#include "engine/memory_budget.h"
#include "engine/memory_relief.h"
#include "engine/node_runtime.h"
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
    /// The next job the dispatch policy returns (memory reserved, input taken from the queues),
    /// with what its search left applied: drained members closed, groups formed; the caller
    /// spawns it. nullopt when nothing can run now.
    std::optional<Job> nextJobLocked();
    /// An event may have made `stream` runnable at `node` (NodeRuntime::ready).
    void markReadyLocked(std::size_t node, std::uint32_t stream) { mNodes[node].markReady(stream); }
    void spawn(Job job);
    void execute(Job& job);
    void runProduce(Job& job);
    void runLoad(Job& job);
    /// Parallel and ordered operators' outputs leave in input order (their reorder buffer).
    void runProcess(Job& job, std::vector<PendingSpill>& pending);
    void runClose(Job& job);
    void ensureOpened(NodeRuntime& n, StreamState& st);
    void writePendingSpills(std::vector<PendingSpill>& pending);
    void closeStreamLocked(std::size_t node, std::uint32_t stream);
    std::uint32_t substreamLocked(std::size_t node, std::uint32_t parent, std::size_t port,
                                  const std::string& name, PayloadPtr header);
    std::uint32_t newStreamLocked(std::size_t node, StreamInfo info, std::uint32_t family);
    void pairOpenedLocked(std::size_t node, std::uint32_t stream);
    void pairClosedLocked(std::size_t node, std::uint32_t stream);
    /// Removes `stream` from n.openStreams (ascending): O(log n) to find.
    static void forgetOpenStream(NodeRuntime& n, std::uint32_t stream);
    Unit* unitOf(std::size_t node, std::uint32_t stream);
    /// Whose units enter the journal: sinks and checkpoint nodes (a rerun skips or replays
    /// them) and sub-stream makers (their records name what they made, so that a rerun predicts
    /// the gathering nodes below them).
    /// A maker that is neither sink nor checkpoint runs again whenever a node below needs its
    /// output; its record is not written again when the journal holds the same one (so each
    /// key is journaled once, and resumed runs do not grow the journal).
    bool isKnownMakerRecord(std::size_t node, const Unit& unit, const std::string& record) const {
        if (mNodes[node].consumers.empty() || mNodes[node].spec->checkpoint) return false;
        const UnitRecord* known = mPlan->recordOf(unit.key);
        if (!known) return false;
        const auto fresh = nlohmann::json::parse(record, nullptr, false);
        return fresh.is_object() && known->value("node", std::string()) == fresh.value("node", std::string()) &&
               known->value("substreams", nlohmann::json()) == fresh.value("substreams", nlohmann::json());
    }
    bool isJournaledNode(std::size_t node) const {
        return mNodes[node].consumers.empty() || mNodes[node].spec->checkpoint ||
               mNodes[node].entry->spec.makesSubstreams;
    }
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
    /// Makes the gathered streams GroupFormation forms at n and decides their units.
    void formGroupsLocked(NodeRuntime& n);
    /// Adds a unit's checkpoint to the shards of every gathering node below `node` that keeps
    /// them; `wasAwaited`: the unit ran in this run (NodeRuntime::awaitedCheckpoints).
    void registerShardsLocked(std::size_t node, ShardSegment segment, const CheckpointIndex& index,
                              bool wasAwaited);
    void runLoadShard(Job& job);
    /// Stored groups: their members' headers, read from the checkpoints before the operator
    /// opens (they are not kept while the group waits).
    void readMemberHeaders(NodeRuntime& n, StreamState& st);
    /// A member its group has read to the end, or does not need: it closes at n.
    void retireMemberLocked(NodeRuntime& n, std::uint32_t member);
    void failLocked(std::size_t node, const std::string& message);
    void failLocked(const std::string& message);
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
    std::unique_ptr<DispatchPolicy> mDispatch;  ///< made by run(), once the nodes are set up
    DispatchEffects mDispatchEffects;  ///< reused by every search (nextJobLocked)
    GroupFormation mFormation;
    std::unique_ptr<Delivery> mDelivery;  ///< made by run(), once the nodes are set up
    std::uint32_t mStreamCount = 0;
    std::vector<SpillingHoldBuffer*> mHolds;  ///< live hold buffers, for relief spilling

    // Reruns (rerun_plan.h). A family is a source stream or a gathered stream with every stream
    // made from it; its id is that stream's.
    std::unique_ptr<Journal> mJournal;
    std::unique_ptr<UnitLedger> mLedger;  ///< checkpoint files and journal records
    std::unique_ptr<RerunPlan> mPlan;
    std::vector<std::uint32_t> mFamilyOf;  ///< by stream id
    UnitMap mUnits;
    std::vector<std::pair<std::size_t, std::uint32_t>> mFinishedUnits;  ///< to journal, unlocked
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
    void countMax(std::string_view counter, std::uint64_t n) override {
        mMetrics.raiseCounter(counter, n);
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
    void countMax(std::string_view counter, std::uint64_t n) override {
        mMetrics.raiseCounter(counter, n);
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
    mNodes = makeNodeRuntimes(mGraph, mRegistry, order);
    for (auto& n : mNodes) {
        n.context = std::make_unique<NodeContext>(*this, n.index, n.spec->id);
        if (const auto& finish = n.entry->spec.atEveryRunEnd)
            mRunEndFinishers.try_emplace(std::string(n.entry->spec.op) + ": every run", n.index,
                                         [finish, work = mOptions.workDir] { finish(work); });
    }
    mServeOrder = deepestFirst(mNodes, order);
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
        // consumer, also those of other ports, without data (Delivery) and ending there when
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
    mDispatch = std::make_unique<DispatchPolicy>(mNodes, mServeOrder, *mBudget, mThreads, mStart);
    mDelivery = std::make_unique<Delivery>(mNodes, *mBudget, mStart);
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
                mDispatch->resync();
                isResynced = true;
            }
            if (std::optional<Job> job = nextJobLocked()) {
                spawn(std::move(*job));
                spawnWhileRoomLocked();
                break;
            }
            const ReliefSpill relief = reliefSpill(mNodes, mServeOrder, mHolds);
            if (relief.isForOneStream) mDispatch->serveAlone(relief.servedAlone);
            if (!relief.hasSpilled) {
                failLocked(deadlockMessage(mNodes, mServeOrder, *mBudget));
                break;
            }
        }
    } catch (const std::exception& e) {
        failLocked(e.what());
    }
}

std::optional<Job> Scheduler::Impl::nextJobLocked() {
    for (;;) {
        std::optional<Job> job = mDispatch->next(mDispatchEffects);
        for (const StreamAt& member : mDispatchEffects.retiredMembers)
            retireMemberLocked(mNodes[member.node], member.stream);
        mDispatchEffects.retiredMembers.clear();
        if (!mDispatchEffects.formGroupsAt) return job;
        // The search stopped at a gathering node whose upstream has finished; it goes on there.
        const std::size_t node = *mDispatchEffects.formGroupsAt;
        mDispatchEffects.formGroupsAt.reset();
        formGroupsLocked(mNodes[node]);
    }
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
    FormedGroups formed = mFormation.form(n, *mPlan, mUnits, mFamilyOf);
    for (FormedGroup& group : formed.groups) {
        const std::uint32_t id = newStreamLocked(n.index, group.info, kNoFamily);
        const UnitDecision decision = mPlan->decide(n.index, group.key, group.name, &formed.below);
        const UnitRole role = decision.roles.at(n.index);
        StreamState& st = n.streams->at(id);
        st.isSubstreamOrigin = false;
        st.inInfo = std::move(group.info);
        st.inInfo.id = id;
        st.hasInInfo = true;
        st.isUpstreamClosed = true;
        st.members = std::move(group.liveMembers);
        for (std::uint32_t member : st.members) n.streams->at(member).group = id;
        if (role == UnitRole::Run) {
            st.isGroup = true;
            st.isOpened = false;
            st.isStoredGroup = static_cast<bool>(n.shards);
            st.storedMembers = std::move(group.storedMembers);
        } else {
            // Done before (or replayed from its checkpoint): its members are not needed.
            for (std::uint32_t member : st.members) retireMemberLocked(n, member);
            st.members.clear();
        }
        if (role == UnitRole::None) n.metrics->addCounter("units_skipped", 1);
        n.openStreams.push_back(id);
        markReadyLocked(n.index, id);
        applyDecisionLocked(n.index, id, group.name, decision);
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

void Scheduler::Impl::readMemberHeaders(NodeRuntime& n, StreamState& st) {
    if (st.areMemberHeadersRead) return;
    st.inInfo.memberHeaders = n.shards->readHeaders(st.storedMembers, mRegistry.codecs());
    if (!st.inInfo.memberHeaders.empty()) st.inInfo.header = st.inInfo.memberHeaders.front();
    st.areMemberHeadersRead = true;
}

void Scheduler::Impl::runLoadShard(Job& job) {
    NodeRuntime& n = mNodes[job.node];
    StreamState& st = *job.state;
    // Only this group's jobs touch its reader and cursors, one at a time.
    readMemberHeaders(n, st);
    const StoredShard& shard = st.storedMembers[st.memberCursor];
    PayloadPtr payload = n.shards->readChunk(shard, st.chunkCursor, st.shardReader,
                                             st.shardReaderSegment, mRegistry.codecs());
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

void Scheduler::Impl::spawn(Job job) {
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
            auto spills = mDelivery->deliver(job.node, job.stream, std::move(payload), out.memory);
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

void Scheduler::Impl::pairOpenedLocked(std::size_t node, std::uint32_t stream) {
    ++mOpenPairs;
    if (Unit* unit = unitOf(node, stream)) ++unit->openPairs;
}

void Scheduler::Impl::pairClosedLocked(std::size_t node, std::uint32_t stream) {
    --mOpenPairs;
    Unit* unit = unitOf(node, stream);
    if (!unit || --unit->openPairs != 0) return;
    const bool isRun = unit->role == UnitRole::Run && !unit->isGatherInput;
    const bool isJournaled = isRun && !unit->key.empty() && isJournaledNode(node);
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
    return journalStatus(mGraph, mNodes, plan);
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
            // A maker's record names its sub-streams on every port, none made included, so that
            // a rerun predicts the gathering nodes below it (RerunPlan::membersAt).
            if (mNodes[node].entry->spec.makesSubstreams)
                substreams.resize(std::max(substreams.size(), mNodes[node].entry->spec.outputs.size()));
            if (!unit->areSubstreamsNamed) substreams.clear();
            own = std::move(unit->own);
            // The journal names them: listing the folder per unit would cost O(units) each.
            if (!unit->key.empty() && mNodes[node].spec->checkpoint)
                older = mPlan->checkpointsUnderOtherKeys(node, unit->name, unit->key);
        }
        FinishedUnit finished =
            mLedger->finish(mNodes[node].spec->id, *unit, std::move(outputs), std::move(substreams),
                            own, mNodes[node].spec->checkpoint, mNodes[node].feedsShards, older);
        if (!finished.record.empty() && !isKnownMakerRecord(node, *unit, finished.record))
            mJournal->append(finished.record);
        if (finished.shards) {
            std::lock_guard lock(mMutex);
            registerShardsLocked(node, std::move(*finished.shards), finished.index, true);
        }
    }
}

std::unique_ptr<StreamProducer> Scheduler::Impl::openReplay(StreamState& st, std::size_t outputPorts) {
    return makeCheckpointReplay(st.replayPath, mRegistry.codecs(), st.outInfo, outputPorts);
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
        pending = mDelivery->deliver(node, stream, std::move(payload), pool);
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
    const std::string fullName = info.name;
    const std::uint32_t id = newStreamLocked(node, std::move(info), mFamilyOf[parent]);
    mNodes[node].streams->at(id).port = port;
    origin.childByName.emplace(std::move(key), id);
    origin.children.push_back(id);
    if (isJournaledNode(node))
        if (Unit* unit = unitOf(node, parent)) {
            // Named from the family's stream, so a maker below another maker lists full names.
            const std::string prefix = unit->name + "/";
            if (fullName.compare(0, prefix.size(), prefix) != 0)
                unit->areSubstreamsNamed = false;
            if (unit->substreams.size() <= port) unit->substreams.resize(port + 1);
            unit->substreams[port].push_back(fullName.substr(prefix.size()));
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
