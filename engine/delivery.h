/// @file
/// @brief Delivery: a chunk a node sends joins the queue of every consumer that sees its stream
/// on that port, in sequence. It stays in memory when there is room (the sender's pool first,
/// then the buffer share of the budget, and for a gathering node still waiting only up to its
/// share: MemoryBudget::kGatherWaitFraction); otherwise it goes to disk, written by the caller
/// outside the lock (PendingSpill). Not thread-safe: the scheduler calls it under its lock.
#pragma once

#include "engine/edge_buffer.h"
#include "engine/memory_budget.h"
#include "engine/node_runtime.h"

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace rf {

/// A queued chunk that found no room in memory: its payload is to be written to disk.
struct PendingSpill {
    std::size_t node;
    EdgeBuffer* queue;
    std::uint32_t stream;
    std::uint64_t seq;
    PayloadPtr payload;
};

class Delivery {
public:
    /// @param nodes and @param budget outlive it; @param start the clock QueuedChunk::enqueuedAt
    /// counts from.
    Delivery(std::vector<NodeRuntime>& nodes, MemoryBudget& budget,
             std::chrono::steady_clock::time_point start)
        : mNodes(nodes), mBudget(budget), mStart(start) {}

    /// Numbers `payload` as the next chunk `node` sends on `stream` and queues it at the
    /// consumers, marking each ready. @param pool the sending job's reservation, which queued
    /// chunks take their room from first. @return the chunks that must go to disk.
    std::vector<PendingSpill> deliver(std::size_t node, std::uint32_t stream, PayloadPtr payload,
                                      Reservation& pool);

private:
    std::vector<NodeRuntime>& mNodes;
    MemoryBudget& mBudget;
    std::chrono::steady_clock::time_point mStart;
};

} // namespace rf
