/// @file
/// @brief StreamTable: states on the heap (stable addresses for running jobs), keyed by id.
#include "engine/stream_table.h"

#include <stdexcept>

namespace rf {

StreamState& StreamTable::at(std::uint32_t stream) {
    StreamState* state = find(stream);
    if (!state)
        throw std::logic_error("internal error: no state for stream " + std::to_string(stream) +
                               " at node tag " + std::to_string(mTag));
    return *state;
}

StreamState& StreamTable::make(std::uint32_t stream) {
    auto& slot = mStates[stream];
    if (!slot) {
        slot = std::make_unique<StreamState>();
        slot->bookkeeping = Reservation::overdraft(*mBudget, kStreamStateBytes, mTag);
    }
    return *slot;
}

void StreamTable::eraseIfDone(std::uint32_t stream) {
    const auto it = mStates.find(stream);
    if (it == mStates.end()) return;
    const StreamState& st = *it->second;
    if (st.isClosed && st.inflight == 0 && !st.isLoading) mStates.erase(it);
}

} // namespace rf
