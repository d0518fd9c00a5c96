/// @file
/// @brief NodeClock's integration.
#include "engine/node_clock.h"

namespace rf {

static std::size_t slot(NodeState state) { return static_cast<std::size_t>(state) - 1; }

void NodeClock::enter(NodeState state, double seconds) {
    if (state == mState) return;
    if (!mHasStarted) {
        if (state == NodeState::Idle) return;
        mHasStarted = true;
        mFirstActive = mLastActiveEnd = seconds;
        mState = state;
        mSince = seconds;
        return;
    }
    if (mState != NodeState::Idle) {
        mSeconds[slot(mState)] += seconds - mSince;
        if (mState != NodeState::Starved) mLastActiveEnd = seconds;
    }
    // A node does not go back to Idle once active: with nothing to do it is starved.
    mState = state == NodeState::Idle ? NodeState::Starved : state;
    mSince = seconds;
}

void NodeClock::finish(double seconds) {
    if (!mHasStarted) return;
    if (mState != NodeState::Starved && mState != NodeState::Idle) {
        mSeconds[slot(mState)] += seconds - mSince;
        mLastActiveEnd = seconds;
    }
    // The starved stretches were committed when the node left them; a trailing one is dropped.
    mState = NodeState::Starved;
    mSince = seconds;
}

double NodeClock::secondsIn(NodeState state) const {
    return state == NodeState::Idle ? 0.0 : mSeconds[slot(state)];
}

} // namespace rf
