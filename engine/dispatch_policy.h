/// @file
/// @brief The dispatch policy: which job runs next. Nodes nearest the sinks are served first (so
/// data drains before more is read), each from its ready streams in id order; the first job that
/// can run now comes back with its memory reserved and its input taken from the queues, and the
/// scheduler's loop spawns it. The policy never spawns, closes or forms anything itself: what a
/// search leaves for the loop to do comes back as data (DispatchEffects). Not thread-safe: the
/// scheduler calls it under its lock.
#pragma once

#include "engine/memory_budget.h"
#include "engine/node_runtime.h"

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

namespace rf {

/// What a search for the next job leaves for the scheduler's loop to apply, in this order. The
/// loop owns one and reuses it, so a search allocates nothing.
struct DispatchEffects {
    /// Members whose group has read them to the end: each is closed at its node (a pair closes).
    std::vector<StreamAt> retiredMembers;
    /// A gathering node whose upstream has finished: its groups form before the search goes on.
    std::optional<std::size_t> formGroupsAt;
};

class DispatchPolicy {
public:
    /// @param nodes, @param serveOrder (node indexes, deepest first) and @param budget outlive the
    /// policy; @param threads how many jobs run at once, and how many streams (or groups) a node
    /// may have started at once; @param start the clock QueuedChunk::enqueuedAt counts from.
    DispatchPolicy(std::vector<NodeRuntime>& nodes, const std::vector<std::size_t>& serveOrder,
                   MemoryBudget& budget, int threads, std::chrono::steady_clock::time_point start)
        : mNodes(nodes), mServeOrder(serveOrder), mBudget(budget), mThreads(threads),
          mStart(start) {}

    /// The next job to run, with its memory reserved and its input taken from the queues; nullopt
    /// when nothing can run now, or when the search stopped at `effects.formGroupsAt`: then the
    /// next call goes on where it stopped, once the loop has formed that node's groups.
    std::optional<Job> next(DispatchEffects& effects);

    /// Relief spilled others' chunks for `stream` (or null: for none): only it is dispatched until
    /// a job of it (other than a read-back) starts.
    void serveAlone(std::optional<StreamAt> stream) { mServedAlone = stream; }

    /// Every open stream back into `ready`: when nothing runs, before concluding nothing can.
    void resync();

private:
    std::optional<Job> search(DispatchEffects& effects);
    /// The job stream `s` of `n` can run now, if any.
    std::optional<Job> tryJob(NodeRuntime& n, std::uint32_t s, const StreamState& st,
                              DispatchEffects& effects);
    std::optional<Job> trySourceJob(NodeRuntime& n, std::uint32_t s);
    std::optional<Job> tryNodeJob(NodeRuntime& n, std::uint32_t s);
    std::optional<Job> tryLoad(NodeRuntime& n, std::uint32_t s, QueuedChunk& entry);
    std::optional<Job> tryGroupJob(NodeRuntime& n, std::uint32_t s, DispatchEffects& effects);
    std::optional<Job> tryStoredGroupJob(NodeRuntime& n, std::uint32_t s);
    std::optional<Job> tryGroupClose(NodeRuntime& n, std::uint32_t s, StreamState& st);
    /// A group's operator, made when one of the `threads` group slots is free.
    bool startGroup(NodeRuntime& n, StreamState& st);
    bool isUpstreamFinished(const NodeRuntime& n) const;
    /// Reservation::tryMake for a job being dispatched; notes a failure in mFoundNoRoom.
    Reservation tryReserve(std::uint64_t bytes, ReservePriority priority, std::size_t node) {
        Reservation r = Reservation::tryMake(mBudget, bytes, priority, node);
        if (!r.isValid()) {
            mFoundNoRoom = true;
            (priority == ReservePriority::Source ? mNodes[node].isBackpressured
                                                 : mNodes[node].isShortOfMemory) = true;
        }
        return r;
    }
    double now() const {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - mStart).count();
    }

    std::vector<NodeRuntime>& mNodes;
    const std::vector<std::size_t>& mServeOrder;
    MemoryBudget& mBudget;
    int mThreads;
    std::chrono::steady_clock::time_point mStart;
    bool mFoundNoRoom = false;    ///< the last try* failed for lack of memory
    bool mMustWaitStart = false;  ///< the last trySourceJob found every slot taken
    std::optional<StreamAt> mServedAlone;  ///< serveAlone()
    /// The position in mServeOrder where the last search stopped for formGroupsAt.
    std::optional<std::size_t> mResumeAt;
};

} // namespace rf
