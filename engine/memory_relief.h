/// @file
/// @brief Relief: what the scheduler does when no job can run for lack of memory and none is
/// running to free some. A buffered chunk goes to disk to make room (reliefSpill); when nothing is
/// left to spill the run is stuck, and deadlockMessage() says what did not fit. Not thread-safe:
/// the scheduler calls these under its lock.
#pragma once

#include "engine/memory_budget.h"
#include "engine/node_runtime.h"
#include "engine/spill.h"

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace rf {

/// What a relief spill did.
struct ReliefSpill {
    bool hasSpilled = false;  ///< false: nothing could go to disk
    /// Others' chunks went to disk so that one stream's next job fits: dispatch is to serve only
    /// `servedAlone` (DispatchPolicy::serveAlone) until a job of it starts. Unset: dispatch stays
    /// as it was.
    bool isForOneStream = false;
    std::optional<StreamAt> servedAlone;
};

/// Spills the newest chunk of the buffer with the most spillable bytes (it is needed last),
/// keeping what each stream's next job needs; if every buffer holds only that, spills for the
/// first stream dispatch tries. @param holds the live hold buffers.
ReliefSpill reliefSpill(std::vector<NodeRuntime>& nodes, const std::vector<std::size_t>& serveOrder,
                        const std::vector<SpillingHoldBuffer*>& holds);

/// Why nothing can run: the first stream, deepest node first, whose next job does not fit.
std::string deadlockMessage(const std::vector<NodeRuntime>& nodes,
                            const std::vector<std::size_t>& serveOrder, const MemoryBudget& budget);

} // namespace rf
