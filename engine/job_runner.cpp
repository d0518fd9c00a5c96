/// @file
/// @brief JobRunner: the five kinds of job, and the emitters that hand what operators send to
/// the parts that keep it.
#include "engine/job_runner.h"

#include "engine/checkpoint_replay.h"
#include "engine/errors.h"
#include "engine/held_bytes.h"

#include <algorithm>
#include <map>
#include <stdexcept>
#include <system_error>

namespace rf {

namespace {

/// Sends each payload downstream as soon as it is emitted (serial operators, sources, close()).
class DirectEmitter final : public Emitter {
public:
    DirectEmitter(JobRunner& runner, Job& job, Reservation& pool, NodeMetrics& metrics)
        : mRunner(runner), mNode(job.node), mStream(job.stream), mPool(pool), mMetrics(metrics),
          mCounted(job.counted), mScratch(job.scratch) {}
    void emit(PayloadPtr payload) override {
        mRunner.emit(mNode, mStream, std::move(payload), mPool, mScratch);
    }
    void emitToSubstreamOn(std::size_t port, const std::string& name, PayloadPtr header,
                           PayloadPtr payload) override {
        mRunner.emitToSubstream(mNode, mStream, port, name, std::move(header), std::move(payload),
                                mPool, mScratch);
    }
    void count(std::string_view counter, std::uint64_t n) override {
        mMetrics.addCounter(counter, n);
        mCounted[std::string(counter)] += n;
    }
    void countMax(std::string_view counter, std::uint64_t n) override {
        mMetrics.raiseCounter(counter, n);
    }
    void recordOutput(const std::filesystem::path& path,
                      std::optional<FileContent> content) override {
        mRunner.recordOutput(mNode, mStream, path, content);
    }
    void commitOutput(std::unique_ptr<AtomicFile> file) override {
        mRunner.commitOutput(mNode, mStream, std::move(file));
    }

private:
    JobRunner& mRunner;
    std::size_t mNode;
    std::uint32_t mStream;
    Reservation& mPool;
    NodeMetrics& mMetrics;
    std::map<std::string, std::uint64_t>& mCounted;
    Reservation& mScratch;
};

/// Keeps a parallel operator's outputs until the chunks before its input have been released.
class CollectingEmitter final : public Emitter {
public:
    CollectingEmitter(NodeMetrics& metrics, Job& job) : mMetrics(metrics), mCounted(job.counted) {}
    void emit(PayloadPtr payload) override { mPayloads.push_back(std::move(payload)); }
    void count(std::string_view counter, std::uint64_t n) override {
        mMetrics.addCounter(counter, n);
        mCounted[std::string(counter)] += n;
    }
    void countMax(std::string_view counter, std::uint64_t n) override {
        mMetrics.raiseCounter(counter, n);
    }
    void recordOutput(const std::filesystem::path& path,
                      std::optional<FileContent> content) override {
        (void)content;
        throw std::logic_error("a parallel operator wrote '" + path.string() +
                               "': final outputs come from serial operators");
    }
    void commitOutput(std::unique_ptr<AtomicFile> file) override {
        recordOutput(file->finalPath(), std::nullopt);
    }
    std::vector<PayloadPtr> take() { return std::move(mPayloads); }

private:
    NodeMetrics& mMetrics;
    std::map<std::string, std::uint64_t>& mCounted;
    std::vector<PayloadPtr> mPayloads;
};


} // namespace

void JobRunner::run(Job& job) {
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
        std::lock_guard lock(mParts.lock);
        mParts.failure.failCorrupt(nodeLabel(*mParts.nodes[job.node].spec) + ": " + e.what());
    } catch (const std::exception& e) {
        std::lock_guard lock(mParts.lock);
        mParts.failure.fail(nodeLabel(*mParts.nodes[job.node].spec) + ": " + e.what());
    }
    job.memory.reset();
    job.scratch.reset();
    job.entry = QueuedChunk{};
    job.above.clear();
    job.below.clear();
    try {
        mParts.recorder.finishQueuedUnits();
    } catch (const std::exception& e) {
        std::lock_guard lock(mParts.lock);
        mParts.failure.fail(e.what());
    }
}

void JobRunner::ensureOpened(NodeRuntime& n, StreamState& st) {
    if (st.isOpened) return;
    if (st.isStoredGroup) readMemberHeaders(n, st);
    st.outInfo = st.op->open(st.inInfo, *n.context);
    st.outInfo.id = st.inInfo.id;
    std::lock_guard lock(mParts.lock);
    st.isOpened = true;
}

void JobRunner::readMemberHeaders(NodeRuntime& n, StreamState& st) {
    if (st.areMemberHeadersRead) return;
    st.inInfo.memberHeaders = n.shards->readHeaders(st.storedMembers, mParts.codecs);
    if (!st.inInfo.memberHeaders.empty()) st.inInfo.header = st.inInfo.memberHeaders.front();
    st.areMemberHeadersRead = true;
}

void JobRunner::runProduce(Job& job) {
    NodeRuntime& n = mParts.nodes[job.node];
    StreamState& st = *job.state;
    bool more = false;
    {
        DirectEmitter emitter(*this, job, job.memory, *n.metrics);
        if (st.isReplay) {
            try {
                if (!st.producer) {
                    st.replayHeld = std::make_shared<HeldBytes>(mParts.budget, job.node);
                    st.producer = makeCheckpointReplay(st.replayPath, mParts.codecs, st.outInfo,
                                                       n.entry->spec.outputs.size(),
                                                       mParts.budget.limit(),
                                                       HeldBytes::sinkOf(st.replayHeld));
                }
                const HeldBytesLoan loan(*st.replayHeld, job.scratch);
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
        if (!more) {
            st.producer.reset();
            st.replayHeld.reset();
        }
        if (!more && n.isSource) {
            const std::string nowIdentity = n.source->currentIdentity(st.outInfo);
            if (nowIdentity != st.outInfo.sourceIdentity)
                throw RuntimeError("the input of '" + st.outInfo.name + "' changed while it was "
                                   "read (was: " + st.outInfo.sourceIdentity + "; now: " +
                                   nowIdentity + "); nothing made from it is journaled: run "
                                   "again to process the new content");
        }
    }
    std::lock_guard lock(mParts.lock);
    if (!more) {
        st.isExhausted = true;
        --n.started;
        if (!n.waitingStart.empty()) {
            n.ready.insert(*n.waitingStart.begin());
            n.waitingStart.erase(n.waitingStart.begin());
        }
        mParts.lifecycle.close(job.node, job.stream);
    }
}

void JobRunner::runLoad(Job& job) {
    StreamState& st = *job.state;
    SpillBlockRef ref;
    {
        std::lock_guard lock(mParts.lock);
        ref = *st.queue->find(job.entry.seq)->block;
    }
    PayloadPtr payload;
    try {
        payload = st.queue->readBlock(ref, mParts.codecs, &job.scratch);
    } catch (...) {
        std::lock_guard lock(mParts.lock);
        st.isLoading = false;
        throw;
    }
    std::lock_guard lock(mParts.lock);
    QueuedChunk& entry = *st.queue->find(job.entry.seq);
    entry.payload = std::move(payload);
    entry.block.reset();
    entry.memory = std::move(job.memory);
    entry.memory.retag(job.node);
    st.isLoading = false;
}

void JobRunner::runLoadShard(Job& job) {
    NodeRuntime& n = mParts.nodes[job.node];
    StreamState& st = *job.state;
    // Only this group's jobs touch its reader and cursors, one at a time.
    readMemberHeaders(n, st);
    const StoredShard& shard = st.storedMembers[st.memberCursor];
    PayloadPtr payload =
        n.shards->readChunk(shard, st.chunkCursor, st.shardReader, st.shardReaderHeld,
                            st.shardReaderSegment, mParts.codecs, job.scratch);
    const bool isLastOfMember = st.chunkCursor + 1 == shard.chunkRecords.size();
    if (isLastOfMember) {
        st.shardReader.reset();  // no descriptor stays open per waiting group
        st.shardReaderHeld.reset();
    }
    n.metrics->addCounter("shard_chunks_read", 1);
    std::lock_guard lock(mParts.lock);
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

void JobRunner::runProcess(Job& job, std::vector<PendingSpill>& pending) {
    NodeRuntime& n = mParts.nodes[job.node];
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
        ensureOpened(n, st);
        DirectEmitter emitter(*this, job, job.memory, *n.metrics);
        st.op->process(chunk, emitter);
        return;
    }
    CollectingEmitter emitter(*n.metrics, job);
    {
        ensureOpened(n, st);
        st.op->process(chunk, emitter);
    }
    chunk.payload.reset();
    job.entry.memory.reset();
    std::unique_lock lock(mParts.lock);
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
                        DirectEmitter direct(*this, job, out.memory, *n.metrics);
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
            auto spills = mParts.delivery.deliver(job.node, job.stream, std::move(payload), out.memory);
            pending.insert(pending.end(), spills.begin(), spills.end());
        }
        ++st.nextReleaseSeq;
    }
}

void JobRunner::runClose(Job& job) {
    NodeRuntime& n = mParts.nodes[job.node];
    StreamState& st = *job.state;
    {
        ensureOpened(n, st);
        // job.memory is the operator's working state (closeWorkingBytes); what it emits gets
        // reservations of its own, so the state stays accounted while close() runs.
        Reservation emitted;
        DirectEmitter emitter(*this, job, emitted, *n.metrics);
        st.op->close(emitter);
        st.op.reset();
    }
    std::lock_guard lock(mParts.lock);
    mParts.lifecycle.close(job.node, job.stream);
}

void JobRunner::writePendingSpills(std::vector<PendingSpill>& pending) {
    for (auto& p : pending) {
        EdgeBuffer& queue = *p.queue;
        SpillBlockRef ref = queue.writeBlock(*p.payload, p.stream, p.seq);
        p.payload.reset();
        std::lock_guard lock(mParts.lock);
        if (QueuedChunk* entry = queue.find(p.seq)) entry->block = ref;
        mParts.nodes[p.node].markReady(p.stream);
    }
    pending.clear();
}

void JobRunner::emit(std::size_t node, std::uint32_t stream, PayloadPtr payload, Reservation& pool,
                     Reservation& scratch) {
    const NodeRuntime& n = mParts.nodes[node];
    if (n.spec->checkpoint) {
        if (stream != mParts.lifecycle.familyOf(stream))
            throw std::logic_error("checkpoint node '" + n.spec->id + "' got a sub-stream, which "
                                   "its checkpoint cannot keep (validateGraph refuses checkpoints "
                                   "below nodes that declare makesSubstreams)");
        mParts.recorder.recordEmission(node, stream, 0, "", nullptr, *payload, scratch);
    }
    deliverNow(node, stream, std::move(payload), pool);
}

void JobRunner::emitToSubstream(std::size_t node, std::uint32_t parent, std::size_t port,
                                const std::string& name, PayloadPtr header, PayloadPtr payload,
                                Reservation& pool, Reservation& scratch) {
    const NodeRuntime& n = mParts.nodes[node];
    if (port >= n.entry->spec.outputs.size())
        throw std::logic_error("op '" + n.spec->op + "' emitted on output port " +
                               std::to_string(port) + ", but declares " +
                               std::to_string(n.entry->spec.outputs.size()));
    std::uint32_t id = 0;
    {
        std::lock_guard lock(mParts.lock);
        const StreamLifecycle::Substream made =
            mParts.lifecycle.openSubstream(node, parent, port, name, header);
        if (made.isNew) mParts.activation.activateBelow(node, made.id);
        id = made.id;
    }
    if (n.spec->checkpoint)
        mParts.recorder.recordEmission(node, parent, port, name, header, *payload, scratch);
    deliverNow(node, id, std::move(payload), pool);
}

void JobRunner::deliverNow(std::size_t node, std::uint32_t stream, PayloadPtr payload,
                           Reservation& pool) {
    std::vector<PendingSpill> pending;
    {
        std::lock_guard lock(mParts.lock);
        pending = mParts.delivery.deliver(node, stream, std::move(payload), pool);
    }
    writePendingSpills(pending);
    mOnDelivered();
}

} // namespace rf
