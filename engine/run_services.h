/// @file
/// @brief What the engine provides operators while a graph runs: each node's Context (tile
/// sizes, the work directory, the run budget's accounted bytes, hold buffers, whether a port is
/// taken, run-end finishers), the live hold buffers memory relief spills from, and the
/// finishers, run once when the run ends (Context::atRunEnd, OperatorSpec::atEveryRunEnd).
#pragma once

#include "engine/edge_buffer.h"
#include "engine/memory_budget.h"
#include "engine/node_runtime.h"
#include "engine/operator.h"
#include "engine/registry.h"
#include "engine/run_failure.h"
#include "engine/scheduler.h"

#include <cstddef>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace rf {

class RunServices {
public:
    /// Every reference outlives it; `lock` is the scheduler's (it guards the hold buffer list and
    /// the finishers, which operators reach from their jobs).
    RunServices(std::vector<NodeRuntime>& nodes, const RunOptions& options, MemoryBudget& budget,
                const PayloadCodecs& codecs, std::mutex& lock)
        : mNodes(nodes), mOptions(options), mBudget(budget), mCodecs(codecs), mLock(lock) {}

    /// Gives every node its Context and registers its op's atEveryRunEnd finisher, keyed
    /// "<op>: every run".
    void attachContexts();

    /// Live hold buffers, for relief spilling. Read under the lock.
    const std::vector<SpillingHoldBuffer*>& holds() const { return mHolds; }

    /// Runs the registered finishers once, in key order (no job runs any more); one that throws
    /// is noted in `failure` (under the lock) with its node's label, and the others still run.
    void runFinishers(RunFailure& failure);

private:
    class NodeContext;

    std::unique_ptr<HoldBuffer> makeHoldBuffer(std::size_t node);
    void atRunEnd(std::size_t node, const std::string& key, std::function<void()> finish);

    std::vector<NodeRuntime>& mNodes;
    const RunOptions& mOptions;
    MemoryBudget& mBudget;
    const PayloadCodecs& mCodecs;
    std::mutex& mLock;
    std::vector<SpillingHoldBuffer*> mHolds;
    /// key → (node, finisher), run in key order when the run ends.
    std::map<std::string, std::pair<std::size_t, std::function<void()>>> mFinishers;
};

} // namespace rf
