/// @file
/// @brief What a run keeps of its units of work as they go: what a checkpoint node sends goes
/// into the unit's checkpoint, a sink's finished outputs are noted, and when a unit's last pair
/// has closed (StreamLifecycle::takeFinishedUnits) its checkpoint is committed, its journal
/// record appended (UnitLedger builds both) and its shards handed to the gathering nodes below
/// that read them (RerunActivation::registerShards).
///
/// Jobs call it outside the scheduler's lock; it takes the lock only to read and move the
/// bookkeeping, and does file I/O without it.
#pragma once

#include "engine/journal.h"
#include "engine/node_runtime.h"
#include "engine/rerun_activation.h"
#include "engine/rerun_plan.h"
#include "engine/stream_lifecycle.h"
#include "engine/unit_ledger.h"

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <mutex>
#include <string>
#include <vector>

namespace rf {

class UnitRecorder {
public:
    /// Every reference outlives it; `lock` is the scheduler's, which guards `nodes`, `lifecycle`
    /// and `activation`.
    UnitRecorder(std::vector<NodeRuntime>& nodes, StreamLifecycle& lifecycle,
                 RerunActivation& activation, const RerunPlan& plan, Journal& journal,
                 UnitLedger ledger, std::mutex& lock)
        : mNodes(nodes), mLifecycle(lifecycle), mActivation(activation), mPlan(plan),
          mJournal(journal), mLedger(std::move(ledger)), mLock(lock) {}

    /// A checkpoint node sent `payload` on `stream` (port `port`, sub-stream `relative` of its
    /// family, "" for the family's own): it goes into the unit's checkpoint if the unit runs and
    /// is journaled, or keeps shards for a gathering node below. A family's emissions come one at
    /// a time (serial operators). @throw RuntimeError on an I/O error.
    void recordEmission(std::size_t node, std::uint32_t stream, std::size_t port,
                        const std::string& relative, const PayloadPtr& header,
                        const Payload& payload);
    /// A final output of `stream` at `node` is complete and durable (Emitter::recordOutput).
    void recordOutput(std::size_t node, std::uint32_t stream, const std::filesystem::path& path);
    /// Finishes every unit the lifecycle has queued since the last call, in order.
    /// @throw RuntimeError on an I/O error (the units after it stay unfinished).
    void finishQueuedUnits();

private:
    void finish(std::size_t node, std::uint32_t family);

    std::vector<NodeRuntime>& mNodes;
    StreamLifecycle& mLifecycle;
    RerunActivation& mActivation;
    const RerunPlan& mPlan;
    Journal& mJournal;
    const UnitLedger mLedger;
    std::mutex& mLock;
};

} // namespace rf
