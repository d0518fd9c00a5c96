/// @file
/// @brief What a run keeps of its units of work as they go: what a checkpoint node sends goes
/// into the unit's checkpoint, a sink's finished outputs are noted (those handed over written
/// but uncommitted go to the CommitQueue, which makes them durable off the workers), and when a
/// unit's last pair has closed (StreamLifecycle::takeFinishedUnits) its checkpoint is committed,
/// its shards handed to the gathering nodes below that read them
/// (RerunActivation::registerShards), and its journal record (UnitLedger builds both) queued
/// behind its files, appended by the CommitQueue's thread once they are durable.
///
/// Jobs call it outside the scheduler's lock; it takes the lock only to read and move the
/// bookkeeping, and does file I/O without it.
#pragma once

#include "engine/commit_queue.h"
#include "engine/journal.h"
#include "engine/node_runtime.h"
#include "engine/rerun_activation.h"
#include "engine/rerun_plan.h"
#include "engine/stream_lifecycle.h"
#include "engine/unit_ledger.h"

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace rf {

class UnitRecorder {
public:
    /// Every reference outlives it; `lock` is the scheduler's, which guards `nodes`, `lifecycle`
    /// and `activation`. The commit queue's bookkeeping is reserved in `budget`.
    UnitRecorder(std::vector<NodeRuntime>& nodes, StreamLifecycle& lifecycle,
                 RerunActivation& activation, const RerunPlan& plan, Journal& journal,
                 UnitLedger ledger, std::mutex& lock, MemoryBudget& budget)
        : mNodes(nodes), mLifecycle(lifecycle), mActivation(activation), mPlan(plan),
          mJournal(journal), mLedger(std::move(ledger)), mLock(lock), mCommits(budget) {}

    /// A checkpoint node sent `payload` on `stream` (port `port`, sub-stream `relative` of its
    /// family, "" for the family's own): it goes into the unit's checkpoint if the unit runs and
    /// is journaled, or keeps shards for a gathering node below. A family's emissions come one at
    /// a time (serial operators). `room` is lent to the checkpoint writer while it appends
    /// (UnitLedger::append). @throw RuntimeError on an I/O error.
    void recordEmission(std::size_t node, std::uint32_t stream, std::size_t port,
                        const std::string& relative, const PayloadPtr& header,
                        const Payload& payload, Reservation& room);
    /// A final output of `stream` at `node` is complete and durable (Emitter::recordOutput).
    void recordOutput(std::size_t node, std::uint32_t stream, const std::filesystem::path& path,
                      std::optional<FileContent> content);
    /// A final output of `stream` at `node` is written, not yet committed (Emitter::commitOutput):
    /// queued to be made durable, and recorded with the content summed as it was written. Waits
    /// while the queue is full. @throw RuntimeError if an earlier commit failed.
    void commitOutput(std::size_t node, std::uint32_t stream, std::unique_ptr<AtomicFile> file);
    /// Finishes every unit the lifecycle has queued since the last call, in order.
    /// @throw RuntimeError on an I/O error (the units after it stay unfinished).
    void finishQueuedUnits();
    /// When no job runs any more: waits until every queued file is durable and every queued
    /// record appended. A failure (of a commit or an append) becomes the run's error in
    /// `failure` (under the lock).
    void finishCommits(RunFailure& failure);

private:
    void finish(std::size_t node, std::uint32_t family);

    std::vector<NodeRuntime>& mNodes;
    StreamLifecycle& mLifecycle;
    RerunActivation& mActivation;
    const RerunPlan& mPlan;
    Journal& mJournal;
    const UnitLedger mLedger;
    std::mutex& mLock;
    /// Last: its thread stops, dropping what is left, before the references above may go.
    CommitQueue mCommits;
};

} // namespace rf
