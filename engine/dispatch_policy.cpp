/// @file
/// @brief DispatchPolicy: the job builders (source, node, read-back, group, stored group, group
/// close), each of which reserves the job's memory and takes its input, or leaves everything as
/// it was.
#include "engine/dispatch_policy.h"

#include "engine/edge_buffer.h"
#include "engine/errors.h"
#include "engine/stream_checkpoint.h"

#include <algorithm>
#include <iterator>
#include <string>

namespace rf {

namespace {

/// What a Process job at `n` takes besides its working memory to append what it emits to its
/// checkpoint, one payload at a time: sized by its input or the largest payload the node has
/// sent, with room to grow (the exact figure exists only at emit; the writer asks the budget for
/// any more then).
std::uint64_t appendScratchBytes(const NodeRuntime& n, std::uint64_t inputBytes) {
    if (!n.spec->checkpoint) return 0;
    const std::uint64_t largest = n.largestEmittedBytes + n.largestEmittedBytes / 8;
    return CheckpointWriter::appendScratchBytes(std::max(inputBytes, largest));
}

/// A job whose `memory` reservation also holds its `scratchBytes`, moved to `scratch`.
Job withScratch(Job job, std::uint64_t scratchBytes) {
    if (scratchBytes > 0) job.scratch = job.memory.split(scratchBytes);
    return job;
}

} // namespace

std::optional<Job> DispatchPolicy::next(DispatchEffects& effects) {
    std::optional<Job> job = search(effects);
    if (job && job->kind != JobKind::Load) mServedAlone.reset();
    return job;
}

std::optional<Job> DispatchPolicy::search(DispatchEffects& effects) {
    std::size_t from = 0;
    if (mResumeAt) {
        // The same search as before the groups formed, from the node that formed them.
        from = *mResumeAt;
        mResumeAt.reset();
    } else if (mServedAlone) {
        NodeRuntime& n = mNodes[mServedAlone->node];
        const StreamState* st = n.streams->find(mServedAlone->stream);
        if (st && st->isActive && !st->isClosed) {
            mFoundNoRoom = false;
            mMustWaitStart = false;
            std::optional<Job> job = tryJob(n, mServedAlone->stream, *st, effects);
            if (job) return job;
            if (mFoundNoRoom) return std::nullopt;
        }
        mServedAlone.reset();  // it waits for something else, or has ended
    }
    for (std::size_t k = from; k < mServeOrder.size(); ++k) {
        NodeRuntime& n = mNodes[mServeOrder[k]];
        if (n.gather != Gather::PerStream && !n.isGatherFormed) {
            // Its input waits, queued, until the groups form: nothing to dispatch before.
            if (!isUpstreamFinished(n) || n.awaitedCheckpoints > 0) continue;
            effects.formGroupsAt = n.index;
            mResumeAt = k;
            return std::nullopt;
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
            std::optional<Job> job = tryJob(n, s, *st, effects);
            if (job) return job;
            if (mMustWaitStart) n.waitingStart.insert(s);
            it = mFoundNoRoom ? std::next(it) : n.ready.erase(it);
        }
    }
    return std::nullopt;
}

std::optional<Job> DispatchPolicy::tryJob(NodeRuntime& n, std::uint32_t s, const StreamState& st,
                                          DispatchEffects& effects) {
    return n.isSource || st.isReplay ? trySourceJob(n, s)
           : st.isGroup              ? tryGroupJob(n, s, effects)
                                     : tryNodeJob(n, s);
}

void DispatchPolicy::resync() {
    for (auto& n : mNodes) {
        for (std::uint32_t s : n.openStreams) n.ready.insert(s);
        n.waitingStart.clear();
    }
}

bool DispatchPolicy::isUpstreamFinished(const NodeRuntime& n) const {
    for (int up = n.upstream; up >= 0; up = mNodes[static_cast<std::size_t>(up)].upstream) {
        const NodeRuntime& above = mNodes[static_cast<std::size_t>(up)];
        if (!above.openStreams.empty()) return false;
        // A gathering node above whose members wait in checkpoints holds no stream until its
        // groups form, but they are still to come.
        if (above.shards && !above.isGatherFormed) return false;
    }
    return true;
}

bool DispatchPolicy::startGroup(NodeRuntime& n, StreamState& st) {
    if (st.op) return true;
    if (n.started >= mThreads) return false;
    ++n.started;
    st.op = n.entry->makeOperator(n.spec->params);
    if (st.op->haloRows() > 0)
        throw RuntimeError(nodeLabel(*n.spec) + ": internal error: a gathering operator cannot "
                           "ask for halo rows");
    return true;
}

std::optional<Job> DispatchPolicy::tryGroupClose(NodeRuntime& n, std::uint32_t s, StreamState& st) {
    if (st.isCloseDispatched) return std::nullopt;
    Reservation memory = tryReserve(st.op->closeWorkingBytes(), ReservePriority::Work, n.index);
    if (!memory.isValid()) return std::nullopt;
    st.isCloseDispatched = true;
    return Job{JobKind::Close, n.index, s, {}, std::move(memory), {}, {}, {}};
}

std::optional<Job> DispatchPolicy::tryStoredGroupJob(NodeRuntime& n, std::uint32_t s) {
    StreamState& st = n.streams->at(s);
    if (st.inflight > 0) return std::nullopt;  // gathering operators are serial
    if (!startGroup(n, st)) return std::nullopt;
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
            const std::uint64_t scratch = CheckpointReader::readScratchBytes(bound);
            Reservation memory = tryReserve(bound + scratch, ReservePriority::Work, n.index);
            if (!memory.isValid()) return std::nullopt;
            return withScratch(
                Job{JobKind::LoadShard, n.index, s, {}, std::move(memory), {}, {}, {}}, scratch);
        }
    } else {
        Chunk probe{s, st.nextGroupSeq, st.storedHead.payload};
        const std::uint64_t scratch = appendScratchBytes(n, st.storedHead.bytes);
        Reservation memory =
            tryReserve(st.op->workingBytes(probe) + scratch, ReservePriority::Work, n.index);
        if (!memory.isValid()) return std::nullopt;
        QueuedChunk entry = std::move(st.storedHead);
        st.storedHead = QueuedChunk{};
        entry.seq = st.nextGroupSeq++;
        entry.stream = s;
        return withScratch(
            Job{JobKind::Process, n.index, s, std::move(entry), std::move(memory), {}, {}, {}},
            scratch);
    }
    return tryGroupClose(n, s, st);
}

std::optional<Job> DispatchPolicy::tryGroupJob(NodeRuntime& n, std::uint32_t s,
                                               DispatchEffects& effects) {
    StreamState& st = n.streams->at(s);
    if (st.isStoredGroup) return tryStoredGroupJob(n, s);
    if (st.inflight > 0) return std::nullopt;  // gathering operators are serial
    while (st.memberCursor < st.members.size()) {
        StreamState& ms = n.streams->at(st.members[st.memberCursor]);
        if (ms.inflight > 0) return std::nullopt;  // its head is being read back
        if (!ms.queue->isEmpty()) break;
        // Drained, and its upstream has finished (groups form only then): the loop closes it.
        effects.retiredMembers.push_back({n.index, st.members[st.memberCursor]});
        ++st.memberCursor;
    }
    if (!startGroup(n, st)) return std::nullopt;
    if (st.memberCursor < st.members.size()) {
        const std::uint32_t member = st.members[st.memberCursor];
        StreamState& ms = n.streams->at(member);
        QueuedChunk& head = ms.queue->front();
        if (!head.isReady()) return std::nullopt;
        if (head.isSpilled()) return tryLoad(n, member, head);
        Chunk probe{s, st.nextGroupSeq, head.payload};
        const std::uint64_t scratch = appendScratchBytes(n, head.bytes);
        Reservation memory =
            tryReserve(st.op->workingBytes(probe) + scratch, ReservePriority::Work, n.index);
        if (!memory.isValid()) return std::nullopt;
        QueuedChunk entry = ms.queue->popFront();
        n.metrics->queuedChunks -= 1;
        entry.seq = st.nextGroupSeq++;
        entry.stream = s;
        return withScratch(
            Job{JobKind::Process, n.index, s, std::move(entry), std::move(memory), {}, {}, {}},
            scratch);
    }
    return tryGroupClose(n, s, st);
}

std::optional<Job> DispatchPolicy::trySourceJob(NodeRuntime& n, std::uint32_t s) {
    StreamState& st = n.streams->at(s);
    if (st.isExhausted || st.inflight > 0) return std::nullopt;
    // Only as many scans are open at once as there are threads: more would only add buffers and
    // open files, not speed.
    if (!st.isStarted && n.started >= mThreads) {
        mMustWaitStart = true;
        return std::nullopt;
    }
    Reservation memory = tryReserve(st.chunkBound, ReservePriority::Source, n.index);
    if (!memory.isValid()) return std::nullopt;
    // A replay's reader holds a record's body and serialization while it reads a chunk.
    Reservation scratch;
    if (st.isReplay) {
        scratch = tryReserve(CheckpointReader::readScratchBytes(st.chunkBound),
                             ReservePriority::Work, n.index);
        if (!scratch.isValid()) return std::nullopt;
    }
    if (!st.isStarted) {
        st.isStarted = true;
        ++n.started;
    }
    Job job{JobKind::Produce, n.index, s, {}, std::move(memory), {}, {}, {}};
    job.scratch = std::move(scratch);
    return job;
}

std::optional<Job> DispatchPolicy::tryNodeJob(NodeRuntime& n, std::uint32_t s) {
    StreamState& st = n.streams->at(s);
    if (n.gather != Gather::PerStream) return std::nullopt;  // members wait for their group
    if (!st.queue->isEmpty()) {
        QueuedChunk& head = st.queue->front();
        if (!head.isReady()) return std::nullopt;
        if (head.isSpilled()) return tryLoad(n, s, head);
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
                if (next.isSpilled()) return tryLoad(n, s, next);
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
        const std::uint64_t scratch = appendScratchBytes(n, head.bytes);
        Reservation memory = tryReserve(st.op->workingBytes(probe) + haloBytes + scratch,
                                        ReservePriority::Work, n.index);
        if (!memory.isValid()) return std::nullopt;
        job.memory = std::move(memory);
        job = withScratch(std::move(job), scratch);
        QueuedChunk entry = st.queue->popFront();
        n.metrics->queuedChunks -= 1;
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
        Reservation memory =
            tryReserve(st.op->closeWorkingBytes(), ReservePriority::Work, n.index);
        if (!memory.isValid()) return std::nullopt;
        st.above.clear();
        st.isCloseDispatched = true;
        return Job{JobKind::Close, n.index, s, {}, std::move(memory), {}, {}, {}};
    }
    return std::nullopt;
}

std::optional<Job> DispatchPolicy::tryLoad(NodeRuntime& n, std::uint32_t s, QueuedChunk& entry) {
    StreamState& st = n.streams->at(s);
    if (st.isLoading) return std::nullopt;
    const std::uint64_t scratch = entry.block ? EdgeBuffer::readScratchBytes(*entry.block) : 0;
    Reservation memory = tryReserve(entry.bytes + scratch, ReservePriority::Work, n.index);
    if (!memory.isValid()) return std::nullopt;
    st.isLoading = true;
    QueuedChunk which;
    which.seq = entry.seq;
    return withScratch(
        Job{JobKind::Load, n.index, s, std::move(which), std::move(memory), {}, {}, {}}, scratch);
}

} // namespace rf
