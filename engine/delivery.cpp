/// @file
/// @brief Delivery::deliver.
#include "engine/delivery.h"

#include <algorithm>

namespace rf {

std::vector<PendingSpill> Delivery::deliver(std::size_t node, std::uint32_t stream,
                                            PayloadPtr payload, Reservation& pool) {
    NodeRuntime& n = mNodes[node];
    StreamState& st = n.streams->at(stream);
    const std::uint64_t seq = st.nextOutSeq++;
    const std::uint64_t bytes = payload->bytes();
    const std::uint64_t points = payload->points();
    n.metrics->chunksOut += 1;
    n.metrics->pointsOut += points;
    n.metrics->bytesOut += bytes;
    n.largestEmittedBytes = std::max(n.largestEmittedBytes, bytes);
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
        entry.enqueuedAt =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - mStart).count();
        if (const auto* band = dynamic_cast<const RowBand*>(payload.get())) {
            entry.firstRow = band->firstRow();
            entry.rows = band->rowCount();
            entry.gridRows = band->gridRows();
        }
        const NodeRuntime& cn = mNodes[c];
        const bool mustWait = cn.gather != Gather::PerStream && !cn.isGatherFormed;
        if (!mustWait || mBudget.usedBy(c) + bytes <= mBudget.gatherWaitCeiling())
            entry.memory = pool.bytes() >= bytes
                               ? pool.split(bytes)
                               : Reservation::tryMake(mBudget, bytes, ReservePriority::Buffer, c);
        if (entry.memory.isValid()) {
            entry.memory.retag(c);
            entry.payload = payload;
        } else {
            pending.push_back(PendingSpill{c, cs.queue.get(), stream, seq, payload});
        }
        cs.queue->push(std::move(entry));
        mNodes[c].metrics->queuedChunks += 1;
        mNodes[c].markReady(stream);
    }
    return pending;
}

} // namespace rf
