/// @file
/// @brief Where one node's wall-clock time went while it was active: running on at least one
/// thread (busy), holding runnable work while every thread was taken (waiting for a thread),
/// holding work whose job's memory did not fit the budget with a thread free (short of memory),
/// a source or replay held back because the graph already holds its share of the budget
/// (blocked by backpressure), or having nothing to do until its upstream sends more (starved).
/// The scheduler tells the clock the node's state at each of its events; the clock integrates,
/// so the five figures add up to the node's active span by construction and none of them is
/// ever summed over streams or threads.
#pragma once

#include <array>
#include <cstddef>

namespace rf {

enum class NodeState {
    Idle,              ///< never active yet: no work arrived, nothing ran
    Busy,              ///< at least one job of the node runs
    WaitingForThread,  ///< runnable work, every thread taken by other jobs
    ShortOfMemory,     ///< a thread free, but the job's working or read-back bytes did not fit
    Blocked,           ///< a source or replay paused: the graph holds its share (backpressure)
    Starved,           ///< nothing to do until upstream sends more
};

inline constexpr std::size_t kTimedNodeStates = 5;  ///< Busy .. Starved

/// Seconds per state over a node's active span. Not thread-safe: the scheduler updates it under
/// its lock.
class NodeClock {
public:
    /// The node is in `state` from `seconds` (the run clock) on. Idle before the node was first
    /// active is ignored; the span starts at the first other state.
    void enter(NodeState state, double seconds);
    /// The run ended at `seconds`. A starved stretch at the end (the node waiting for work that
    /// never came, because its upstream had finished) is not part of the span.
    void finish(double seconds);

    double secondsIn(NodeState state) const;
    /// From the first active moment to the end of the last stretch that was not starved.
    double activeSeconds() const { return mHasStarted ? mLastActiveEnd - mFirstActive : 0.0; }
    double firstActive() const { return mFirstActive; }
    bool hasStarted() const { return mHasStarted; }
    NodeState state() const { return mState; }

private:
    NodeState mState = NodeState::Idle;
    bool mHasStarted = false;
    double mSince = 0, mFirstActive = 0, mLastActiveEnd = 0;
    std::array<double, kTimedNodeStates> mSeconds{};
};

} // namespace rf
