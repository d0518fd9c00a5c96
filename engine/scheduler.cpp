/// @file
/// @brief The scheduler's event loop: one lock guards the bookkeeping (queues, stream states,
/// reorder buffers, units); operators, compression and disk I/O run outside it, as TBB tasks.
/// On every event (a job ended, or a running job delivered chunks) the loop asks the dispatch
/// policy (dispatch_policy.h) for jobs and spawns them, applies what the search left (drained
/// members retired, groups formed: rerun_activation.h), and spills for room when nothing fits
/// (memory_relief.h). What a job does goes to the named parts (job_runner.h), never back here.
#include "engine/scheduler.h"

#include "engine/atomic_file.h"
#include "engine/delivery.h"
#include "engine/dispatch_policy.h"
#include "engine/errors.h"
#include "engine/job_runner.h"
#include "engine/journal.h"
#include "engine/journal_segments.h"
#include "engine/journal_status.h"
#include "engine/memory_budget.h"
#include "engine/memory_relief.h"
#include "engine/node_runtime.h"
#include "engine/progress_display.h"
#include "engine/rerun_activation.h"
#include "engine/rerun_plan.h"
#include "engine/run_failure.h"
#include "engine/run_report_html.h"
#include "engine/run_services.h"
#include "engine/run_timeline.h"
#include "engine/stream_lifecycle.h"
#include "engine/unit_ledger.h"
#include "engine/unit_recorder.h"

#include <oneapi/tbb/info.h>
#include <oneapi/tbb/task_arena.h>
#include <oneapi/tbb/task_group.h>

#include <malloc.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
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

using Clock = std::chrono::steady_clock;

class Scheduler::Impl {
public:
    Impl(const GraphSpec& graph, const Registry& registry, RunOptions options)
        : mGraph(graph), mRegistry(registry), mOptions(std::move(options)) {
        mThreads = mOptions.threads > 0 ? mOptions.threads : tbb::info::default_concurrency();
        mArena.initialize(mThreads);
    }
    RunReport run();
    std::vector<StreamStatus> status();
    SplitStatus splitStatus(const std::map<PartPhase, int>& counts);

private:
    /// Every discovered source stream with its unit key, sources in topological order.
    std::vector<RerunPlan::SourceUnit> sourceUnits(const RerunPlan& plan) const;
    /// The nodes, the budget, the contexts, and the sources' streams.
    void setUp();
    void openJournal();
    /// Spawns jobs while there are free threads and jobs to run; when none runs and none fits,
    /// spills for room, or fails the run with what did not fit. Then updates the nodes' clocks.
    void dispatchLocked();
    void dispatchJobsLocked();
    /// Tells each node's clock what state the node is in now (node_clock.h), and the timeline
    /// when a node starts or finishes. O(nodes), one clock read, under the lock.
    void updateClocksLocked();
    NodeState stateOf(const NodeRuntime& n) const;
    void noteStateLocked(NodeRuntime& n, double t);
    bool isUpstreamDone(const NodeRuntime& n) const;
    void spawnWhileRoomLocked();
    std::uint64_t reliefBoundLocked() const;
    /// The next job the dispatch policy returns (memory reserved, input taken from the queues),
    /// with what its search left applied: drained members retired, groups formed. nullopt when
    /// nothing can run now.
    std::optional<Job> nextJobLocked();
    void spawn(Job job);
    /// The job's event: its stream may be runnable again, and a thread is free.
    void endJob(Job& job);
    RunReport makeReport(double wallSeconds);
    RunDescription describe() const;
    /// timeline.json and the HTML report, after metrics.json: also at a clean stop or a failure.
    void writeTimelineAndReport();
    double now() const { return std::chrono::duration<double>(Clock::now() - mStart).count(); }

    const GraphSpec& mGraph;
    const Registry& mRegistry;
    RunOptions mOptions;
    int mThreads = 1;
    std::filesystem::path mSpillDir;
    /// Where this run's own files go: the work directory, or a part's folder in it.
    std::filesystem::path mRunDir;
    std::unique_ptr<PartScope> mPartScope;
    // Declared before the nodes, so that hold buffers still held by operators when the run
    // throws find the lock, the budget and the services alive when they go.
    std::mutex mMutex;
    std::unique_ptr<MemoryBudget> mBudget;
    std::unique_ptr<RunServices> mServices;
    std::vector<NodeRuntime> mNodes;
    std::vector<std::size_t> mServeOrder;  ///< deepest nodes first
    RunFailure mFailure;
    StreamLifecycle mLifecycle{mNodes, mFailure};
    std::unique_ptr<DispatchPolicy> mDispatch;
    DispatchEffects mDispatchEffects;  ///< reused by every search (nextJobLocked)
    std::unique_ptr<Delivery> mDelivery;
    std::unique_ptr<Journal> mJournal;
    std::unique_ptr<RerunPlan> mPlan;
    std::string mJournalNote;
    std::unique_ptr<RerunActivation> mActivation;
    std::unique_ptr<UnitRecorder> mRecorder;
    std::unique_ptr<JobRunner> mJobs;
    std::unique_ptr<RunTimeline> mTimeline;
    std::vector<RunDescription::Input> mInputs;  ///< the sources' streams, as discovered

    int mInflight = 0;
    /// Relief spills since a job other than a read-back ended: a budget too small for a node's
    /// next job can make relief spill a chunk, read it back and spill the next one for ever.
    std::uint64_t mReliefSinceProgress = 0;
    bool mIsDone = false;
    int mStopSignal = 0;  ///< the signal that stopped the run, 0 = none
    Clock::time_point mStart;
    tbb::task_arena mArena;
    tbb::task_group mGroup;
};

void Scheduler::Impl::setUp() {
    const auto order = mGraph.topologicalOrder();
    mNodes = makeNodeRuntimes(mGraph, mRegistry, order);
    mServeOrder = deepestFirst(mNodes, order);
    mBudget = std::make_unique<MemoryBudget>(MemoryBudget::accountedFor(mOptions.memoryBytes),
                                             mNodes.size());
    mServices = std::make_unique<RunServices>(mNodes, mOptions, *mBudget, mRegistry.codecs(), mMutex);
    mServices->attachContexts();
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

    std::vector<std::vector<StreamInfo>> found(mNodes.size());
    std::uint32_t streams = 0;
    for (std::size_t i : order) {
        NodeRuntime& n = mNodes[i];
        if (!n.isSource) continue;
        try {
            n.source = n.entry->makeSource(n.spec->params);
            found[i] = n.source->discover(*n.context);
        } catch (const std::exception& e) {
            throw RuntimeError(nodeLabel(*n.spec) + ": " + e.what());
        }
        for (auto& info : found[i]) {
            info.id = streams++;
            n.discovered.push_back(info.id);
        }
    }
    mLifecycle.addSourceStreams(streams);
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
            mInputs.push_back({n.spec->id, st.outInfo.name, st.outInfo.sourceIdentity});
        }
    }
}

void Scheduler::Impl::openJournal() {
    const RunPart& part = mOptions.part;
    const auto path = journalPathOf(mOptions.workDir, part);
    const auto segments = mOptions.workDir / "journal.d";
    if (mOptions.fresh && (std::filesystem::exists(path) || std::filesystem::exists(segments))) {
        const std::size_t finished = readWholeJournal(mOptions.workDir).size();
        std::filesystem::remove(path);
        std::error_code ec;
        std::filesystem::remove_all(mOptions.workDir / "checkpoints", ec);
        // Parts' segments too: their records would name checkpoints that are gone.
        std::filesystem::remove_all(segments, ec);
        mJournalNote = "--fresh: discarded the journal of " + std::to_string(finished) +
                       " finished unit" + (finished == 1 ? "" : "s") + " and every checkpoint";
    }
    if (part.isWhole()) {
        mJournal = std::make_unique<Journal>(path);
        if (mJournal->discardedBytes() > 0)
            mJournalNote = "the journal's last " + formatBytes(mJournal->discardedBytes()) +
                           " were torn or corrupt and were discarded (that work runs again)";
        std::vector<std::string> records = mJournal->records();
        // What parts of a split run journaled counts as done here too.
        std::vector<std::string> parts = readWholeJournal(mOptions.workDir, path);
        records.insert(records.end(), std::make_move_iterator(parts.begin()),
                       std::make_move_iterator(parts.end()));
        mPlan = std::make_unique<RerunPlan>(mGraph, mRegistry, mOptions.version, records);
        return;
    }
    // A part that may not start leaves nothing behind: its segment is made only after the checks.
    PartPhases phases(mGraph, mRegistry);
    phases.requireSplittable(part);
    requireSameSplit(mOptions.workDir, part);
    std::vector<std::string> records = readWholeJournal(mOptions.workDir, path);
    std::vector<std::string> own = readJournalRecords(path);
    records.insert(records.end(), std::make_move_iterator(own.begin()),
                   std::make_move_iterator(own.end()));
    mPlan = std::make_unique<RerunPlan>(mGraph, mRegistry, mOptions.version, records);
    mPartScope = std::make_unique<PartScope>(part, std::move(phases));
    for (const NodeRuntime& n : mNodes) {
        if (!n.isSource) continue;
        std::vector<std::string> names;
        for (std::uint32_t s : n.discovered) names.push_back(n.streams->at(s).outInfo.name);
        mPartScope->assignInputs(n.index, std::move(names));
    }
    mPlan->setPart(mPartScope.get());
    requirePartReady(part, mPartScope->phases(), *mPlan, sourceUnits(*mPlan), mOptions.workDir);
    std::filesystem::create_directories(path.parent_path());
    mJournal = std::make_unique<Journal>(path);
    if (mJournal->discardedBytes() > 0)
        mJournalNote = "the journal segment's last " + formatBytes(mJournal->discardedBytes()) +
                       " were torn or corrupt and were discarded (that work runs again)";
}

std::vector<RerunPlan::SourceUnit> Scheduler::Impl::sourceUnits(const RerunPlan& plan) const {
    std::vector<RerunPlan::SourceUnit> scans;
    for (std::size_t i : mGraph.topologicalOrder())
        for (std::uint32_t s : mNodes[i].discovered) {
            const StreamInfo& info = mNodes[i].streams->at(s).outInfo;
            scans.push_back({i, info.name, plan.sourceKey(i, info.name, info.sourceIdentity)});
        }
    return scans;
}

RunReport Scheduler::Impl::run() {
    mStart = Clock::now();
    std::filesystem::create_directories(mOptions.workDir);
    mRunDir = partRunDir(mOptions.workDir, mOptions.part);
    std::filesystem::create_directories(mRunDir);
    mSpillDir = mRunDir / "spill";
    std::filesystem::remove_all(mSpillDir);
    setUp();
    mDispatch = std::make_unique<DispatchPolicy>(mNodes, mServeOrder, *mBudget, mThreads, mStart);
    {
        std::vector<const NodeMetrics*> metrics;
        for (const auto& n : mNodes) metrics.push_back(n.metrics.get());
        mTimeline = std::make_unique<RunTimeline>(*mBudget, std::move(metrics), mThreads, mStart);
    }
    mDelivery = std::make_unique<Delivery>(mNodes, *mBudget, mStart);
    openJournal();
    mActivation = std::make_unique<RerunActivation>(mNodes, mLifecycle, *mPlan, mRegistry.codecs());
    mRecorder = std::make_unique<UnitRecorder>(mNodes, mLifecycle, *mActivation, *mPlan, *mJournal,
                                               UnitLedger(mOptions.workDir, mSpillDir, *mBudget), mMutex,
                                               *mBudget);
    mJobs = std::make_unique<JobRunner>(
        JobParts{mNodes, mLifecycle, *mActivation, *mRecorder, *mDelivery, mRegistry.codecs(),
                 *mBudget, mFailure, mMutex, mStart},
        [this] {
            std::lock_guard lock(mMutex);
            dispatchLocked();
        });
    {
        std::lock_guard lock(mMutex);
        mActivation->planScans(mGraph.topologicalOrder());
    }

    ProgressDisplay progress;
    if (mOptions.progress) {
        std::vector<ProgressNode> nodes;
        for (const auto& n : mNodes) nodes.push_back({n.metrics.get(), n.isSource});
        progress.start(*mOptions.progress, *mBudget, std::move(nodes), mStart,
                       mOptions.progressStyle, mOptions.progressLineSeconds);
    }

    mTimeline->start();
    mArena.execute([this] {
        {
            std::lock_guard lock(mMutex);
            dispatchLocked();
        }
        mGroup.wait();
    });
    {
        std::lock_guard lock(mMutex);
        mIsDone = true;
        const double end = now();
        for (auto& n : mNodes) n.clock.finish(end);
    }
    progress.stop();
    // Before the finishers: they may list the outputs (write_ply's manifests).
    mRecorder->finishCommits(mFailure);
    mServices->runFinishers(mFailure);
    try {
        mJournal->sync();
    } catch (const std::exception& e) {
        mFailure.note(e.what());
    }

    mTimeline->stop();
    const double wall = now();
    RunReport report = makeReport(wall);
    try {
        const RunDescription described = describe();
        writeFileAtomically(mRunDir / "metrics.json",
                            metricsJson(report.summary, report.view(), &described));
        writeTimelineAndReport();
    } catch (const std::exception&) {
        if (!mFailure.hasError()) throw;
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
    if (mFailure.isSpillCorrupt()) throw SpillCorruption(mFailure.error());
    if (mFailure.hasError()) throw RuntimeError(mFailure.error());
    if (!mLifecycle.isFinished())
        throw RuntimeError("internal error: run ended with unfinished streams");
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
    report.summary.streams = mLifecycle.streamCount();
    report.summary.reusedStreams = mActivation->reusedStreams();
    report.summary.replayedUnits = mActivation->replayedUnits();
    report.summary.skippedUnits = mActivation->skippedUnits();
    report.summary.journalNote = mJournalNote;
    report.summary.isInterrupted = mStopSignal != 0;
    report.summary.hasFailed = mFailure.hasError() && mStopSignal == 0;
    if (report.summary.hasFailed) report.summary.error = mFailure.error();
    for (auto& n : mNodes) {
        n.metrics->peakAccountedBytes = mBudget->peakOf(n.index);
        n.metrics->busySeconds = n.clock.secondsIn(NodeState::Busy);
        n.metrics->waitingForThreadSeconds = n.clock.secondsIn(NodeState::WaitingForThread);
        n.metrics->shortOfMemorySeconds = n.clock.secondsIn(NodeState::ShortOfMemory);
        n.metrics->blockedSeconds = n.clock.secondsIn(NodeState::Blocked);
        n.metrics->starvedSeconds = n.clock.secondsIn(NodeState::Starved);
        n.metrics->activeSeconds = n.clock.activeSeconds();
        n.metrics->firstActiveSeconds = n.clock.firstActive();
        report.nodes.push_back(std::move(n.metrics));
        n.metrics = std::make_unique<NodeMetrics>();
    }
    return report;
}

RunDescription Scheduler::Impl::describe() const {
    RunDescription d;
    d.graphFile = mGraph.file;
    d.version = mOptions.version;
    d.workDir = mOptions.workDir.string();
    d.tileBytes = mOptions.tileBytes;
    d.tileRows = mOptions.tileRows;
    const ProcessMemory memory = MemoryBudget::forProcess(mOptions.memoryBytes);
    d.sourcePauseBytes = memory.sourcePauseBytes;
    d.bufferSpillBytes = memory.bufferSpillBytes;
    for (const NodeSpec& spec : mGraph.nodes) {
        RunDescription::Node node{spec.id, spec.op, {}, {}, spec.checkpoint};
        for (std::size_t k = 0; k < spec.inputs.size(); ++k) node.inputs.push_back(inputRefOf(spec, k));
        for (const auto& [name, value] : spec.params.values())
            node.params.emplace_back(name, formatParamValue(value));
        d.nodes.push_back(std::move(node));
    }
    d.inputs = mInputs;
    const ReadBandwidth bandwidth = readBandwidthSetting(std::getenv("RANGEFLOW_READ_BANDWIDTH"));
    d.readBandwidthMBps = bandwidth.mbytesPerSecond;
    d.readBandwidthFrom = bandwidth.from;
    return d;
}

void Scheduler::Impl::writeTimelineAndReport() {
    writeFileAtomically(mRunDir / "timeline.json", mTimeline->json());
    const std::filesystem::path report =
        mOptions.reportPath.empty() ? mRunDir / "report.html" : mOptions.reportPath;
    writeRunReport(mRunDir, report);
}

void Scheduler::Impl::dispatchLocked() {
    dispatchJobsLocked();
    updateClocksLocked();
}

bool Scheduler::Impl::isUpstreamDone(const NodeRuntime& n) const {
    for (int up = n.upstream; up >= 0; up = mNodes[static_cast<std::size_t>(up)].upstream) {
        const NodeRuntime& above = mNodes[static_cast<std::size_t>(up)];
        if (!above.openStreams.empty() || above.running > 0) return false;
        if (above.shards && !above.isGatherFormed) return false;
    }
    return true;
}

NodeState Scheduler::Impl::stateOf(const NodeRuntime& n) const {
    if (n.running > 0) return NodeState::Busy;
    // Gathered input waits, queued or as shards in checkpoints above, until the groups form:
    // from its first member on, the node waits for its upstream, whatever its queues hold.
    const bool mayRun = n.gather == Gather::PerStream || n.isGatherFormed;
    if (mayRun && (!n.ready.empty() || !n.waitingStart.empty())) {
        if (n.isBackpressured) return NodeState::Blocked;
        if (n.isShortOfMemory) return NodeState::ShortOfMemory;
        return NodeState::WaitingForThread;
    }
    const bool hasInput = !n.ready.empty() || (n.shards && n.shards->segmentCount() > 0);
    if (!n.clock.hasStarted() && !hasInput) return NodeState::Idle;
    return NodeState::Starved;
}

void Scheduler::Impl::noteStateLocked(NodeRuntime& n, double t) {
    const bool wasStarted = n.clock.hasStarted();
    n.clock.enter(stateOf(n), t);
    if (!wasStarted && n.clock.hasStarted()) mTimeline->notePhase(n.spec->id + " started");
    if (wasStarted && !n.isPhaseDone && n.running == 0 && n.openStreams.empty() &&
        isUpstreamDone(n)) {
        n.isPhaseDone = true;
        mTimeline->notePhase(n.spec->id + " finished");
    }
}

void Scheduler::Impl::updateClocksLocked() {
    const double t = now();
    for (NodeRuntime& n : mNodes) noteStateLocked(n, t);
}

void Scheduler::Impl::dispatchJobsLocked() {
    if (mFailure.isAborting() || mIsDone || mLifecycle.isFinished()) return;
    if (mOptions.stopSignal && mOptions.stopSignal->load() != 0 && mStopSignal == 0) {
        mStopSignal = mOptions.stopSignal->load();
        mFailure.fail("interrupted");
        return;
    }
    // What this pass finds short is what the clocks see next (NodeRuntime::isShortOfMemory).
    if (mInflight < mThreads)
        for (NodeRuntime& n : mNodes) n.isShortOfMemory = n.isBackpressured = false;
    try {
        spawnWhileRoomLocked();
        bool isResynced = false;
        while (mInflight == 0 && !mFailure.isAborting() && !mLifecycle.isFinished()) {
            if (!isResynced) {
                mDispatch->resync();
                isResynced = true;
            }
            if (std::optional<Job> job = nextJobLocked()) {
                spawn(std::move(*job));
                spawnWhileRoomLocked();
                break;
            }
            const ReliefSpill relief = reliefSpill(mNodes, mServeOrder, mServices->holds());
            if (relief.isForOneStream) mDispatch->serveAlone(relief.servedAlone);
            if (!relief.hasSpilled) {
                mFailure.fail(deadlockMessage(mNodes, mServeOrder, *mBudget));
                break;
            }
            if (++mReliefSinceProgress > reliefBoundLocked()) {
                mFailure.fail(deadlockMessage(mNodes, mServeOrder, *mBudget) + " (" +
                              std::to_string(mReliefSinceProgress) +
                              " chunks were spilled to make room and read back, and no job "
                              "could run with them)");
                break;
            }
        }
    } catch (const std::exception& e) {
        mFailure.fail(e.what());
    }
}

std::uint64_t Scheduler::Impl::reliefBoundLocked() const {
    // Room for a job is made by spilling each waiting chunk at most once or twice; many more
    // spills than that without a job completing is the churn of a job that never fits.
    std::uint64_t queued = 0;
    for (const NodeRuntime& n : mNodes)
        queued += static_cast<std::uint64_t>(std::max<std::int64_t>(0, n.metrics->queuedChunks.load()));
    for (const SpillingHoldBuffer* h : mServices->holds()) queued += h->size();
    return 4 * queued + 1024;
}

void Scheduler::Impl::spawnWhileRoomLocked() {
    while (mInflight < mThreads) {
        std::optional<Job> job = nextJobLocked();
        if (!job) return;
        spawn(std::move(*job));
    }
}

std::optional<Job> Scheduler::Impl::nextJobLocked() {
    for (;;) {
        std::optional<Job> job = mDispatch->next(mDispatchEffects);
        for (const StreamAt& member : mDispatchEffects.retiredMembers)
            mLifecycle.retireMember(member.node, member.stream);
        mDispatchEffects.retiredMembers.clear();
        if (!mDispatchEffects.formGroupsAt) return job;
        // The search stopped at a gathering node whose upstream has finished; it goes on there.
        const std::size_t node = *mDispatchEffects.formGroupsAt;
        mDispatchEffects.formGroupsAt.reset();
        mActivation->formGroups(mNodes[node]);
    }
}

void Scheduler::Impl::spawn(Job job) {
    ++mInflight;
    NodeRuntime& n = mNodes[job.node];
    job.state = &n.streams->at(job.stream);
    ++job.state->inflight;
    ++n.running;
    n.metrics->runningJobs += 1;
    n.isShortOfMemory = n.isBackpressured = false;
    job.startedAt = now();
    job.pointsIn = job.kind == JobKind::Process ? job.entry.points : 0;
    job.lane = mTimeline->takeLane();
    // At the instant it starts: what else dispatch does before its clocks are updated (more
    // spawns, spills for room) can take milliseconds.
    noteStateLocked(n, job.startedAt);
    auto shared = std::make_shared<Job>(std::move(job));
    mGroup.run([this, shared] {
        mJobs->run(*shared);
        endJob(*shared);
    });
}

void Scheduler::Impl::endJob(Job& job) {
    std::lock_guard lock(mMutex);
    for (std::uint64_t seq : job.pinned)
        if (QueuedChunk* e = job.state->queue->find(seq)) e->pins -= 1;
    --mInflight;
    --job.state->inflight;
    if (job.kind != JobKind::Load) mReliefSinceProgress = 0;
    NodeRuntime& n = mNodes[job.node];
    --n.running;
    n.metrics->runningJobs -= 1;
    const double end = now();
    n.metrics->busyThreadSeconds += end - job.startedAt;
    mTimeline->noteJob(job.node, job.lane, job.startedAt, end);
    const StreamState& st = *job.state;
    UnitJob unit;
    unit.start = job.startedAt;
    unit.end = end;
    unit.chunksIn = job.kind == JobKind::Process ? 1 : 0;
    unit.pointsIn = job.pointsIn;
    unit.shards = static_cast<std::uint32_t>(std::max(st.members.size(), st.storedMembers.size()));
    unit.isReplay = st.isReplay;
    unit.counted = &job.counted;
    mTimeline->noteUnit(job.node, st.inInfo.name.empty() ? st.outInfo.name : st.inInfo.name, unit);
    mNodes[job.node].markReady(job.stream);
    noteStateLocked(n, end);
    mNodes[job.node].streams->eraseIfDone(job.stream);
    dispatchLocked();
}

std::vector<StreamStatus> Scheduler::Impl::status() {
    setUp();
    // Read-only: status changes nothing in the work directory, not even a torn tail.
    const std::vector<std::string> records = readWholeJournal(mOptions.workDir);
    RerunPlan plan(mGraph, mRegistry, mOptions.version, records);
    return journalStatus(mGraph, mNodes, plan);
}

SplitStatus Scheduler::Impl::splitStatus(const std::map<PartPhase, int>& wanted) {
    setUp();
    SplitStatus split;
    split.segments = journalSegments(mOptions.workDir);
    RerunPlan plan(mGraph, mRegistry, mOptions.version, readWholeJournal(mOptions.workDir));
    const PartPhases phases(mGraph, mRegistry);
    const auto scans = sourceUnits(plan);
    for (PartPhase phase : {PartPhase::Inputs, PartPhase::Groups}) {
        if (!phases.has(phase)) continue;
        const std::set<int> counts = partCountsOf(split.segments, phase);
        int count = counts.size() == 1 ? *counts.begin() : 0;
        if (const auto it = wanted.find(phase); it != wanted.end()) count = it->second;
        split.phases.push_back(phaseProgress(phase, count, phases, plan, scans));
    }
    split.hasFinal = phases.has(PartPhase::Final);
    plan.predictFromJournal(scans);
    split.isFinalDone = true;
    for (const auto& scan : scans)
        for (std::size_t n : plan.region(scan.node))
            if (n != scan.node && plan.isGathering(n) && !plan.isGatherDone(n))
                split.isFinalDone = false;
    return split;
}

Scheduler::Scheduler(const GraphSpec& graph, const Registry& registry, RunOptions options)
    : mImpl(std::make_unique<Impl>(graph, registry, std::move(options))) {}
Scheduler::~Scheduler() = default;
RunReport Scheduler::run() { return mImpl->run(); }
std::vector<StreamStatus> Scheduler::status() { return mImpl->status(); }
SplitStatus Scheduler::splitStatus(const std::map<PartPhase, int>& counts) {
    return mImpl->splitStatus(counts);
}

} // namespace rf
