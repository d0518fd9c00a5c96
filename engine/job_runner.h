/// @file
/// @brief Runs the jobs the dispatch policy hands out — produce() of a source stream or replay,
/// the read-back of a spilled chunk or of a stored shard, process() of one chunk, close() —
/// outside the scheduler's lock, on a TBB worker. The operator's emissions go straight to the
/// parts that keep them: Delivery queues each payload at the consumers (so a job that emits a
/// thousand tiles never holds them, and backpressure applies per payload), StreamLifecycle makes
/// sub-streams and closes what ended, RerunActivation activates new sub-streams below,
/// UnitRecorder keeps checkpoints and outputs. A failure is written to RunFailure.
///
/// It never spawns or dispatches: after each delivery it posts one event, `onDelivered`, so the
/// loop can start consumers while the job still emits (consumers drain as it goes).
#pragma once

#include "engine/delivery.h"
#include "engine/memory_budget.h"
#include "engine/node_runtime.h"
#include "engine/registry.h"
#include "engine/rerun_activation.h"
#include "engine/run_failure.h"
#include "engine/stream_lifecycle.h"
#include "engine/unit_recorder.h"

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace rf {

/// The parts a job's effects go to, and the lock that guards them. All outlive the runner.
struct JobParts {
    std::vector<NodeRuntime>& nodes;
    StreamLifecycle& lifecycle;
    RerunActivation& activation;
    UnitRecorder& recorder;
    Delivery& delivery;
    const PayloadCodecs& codecs;
    /// The run's budget: a replayed checkpoint may not declare a chunk larger than its limit, and
    /// its reader's buffers are accounted there.
    MemoryBudget& budget;
    RunFailure& failure;
    std::mutex& lock;
    std::chrono::steady_clock::time_point start;  ///< the clock QueuedChunk::enqueuedAt counts from
};

class JobRunner {
public:
    /// @param onDelivered called without the lock after payloads were queued at consumers (or
    /// written to disk for them) while the job runs: the loop's "streams may be ready" event.
    JobRunner(JobParts parts, std::function<void()> onDelivered)
        : mParts(parts), mOnDelivered(std::move(onDelivered)) {}

    /// Runs `job` (whose state the loop has set and counted in flight): its failure, if any, is
    /// written to RunFailure; its memory and input are released; then the units that closed are
    /// finished (UnitRecorder). The loop ends the job afterwards.
    void run(Job& job);

    /// Called by the emitters a job hands its operator. `pool` pays for what is delivered;
    /// `scratch` is lent to a checkpoint node's writer while it appends.
    void emit(std::size_t node, std::uint32_t stream, PayloadPtr payload, Reservation& pool,
              Reservation& scratch);
    void emitToSubstream(std::size_t node, std::uint32_t parent, std::size_t port,
                         const std::string& name, PayloadPtr header, PayloadPtr payload,
                         Reservation& pool, Reservation& scratch);
    void recordOutput(std::size_t node, std::uint32_t stream, const std::filesystem::path& path,
                      std::optional<FileContent> content) {
        mParts.recorder.recordOutput(node, stream, path, content);
    }
    void commitOutput(std::size_t node, std::uint32_t stream, std::unique_ptr<AtomicFile> file) {
        mParts.recorder.commitOutput(node, stream, std::move(file));
    }

private:
    void runProduce(Job& job);
    void runLoad(Job& job);
    void runLoadShard(Job& job);
    /// Parallel and ordered operators' outputs leave in input order (their reorder buffer).
    void runProcess(Job& job, std::vector<PendingSpill>& pending);
    void runClose(Job& job);
    void ensureOpened(NodeRuntime& n, StreamState& st);
    /// Stored groups: their members' headers, read from the checkpoints before the operator
    /// opens (they are not kept while the group waits).
    void readMemberHeaders(NodeRuntime& n, StreamState& st);
    void deliverNow(std::size_t node, std::uint32_t stream, PayloadPtr payload, Reservation& pool);
    void writePendingSpills(std::vector<PendingSpill>& pending);
    double now() const {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - mParts.start).count();
    }

    JobParts mParts;
    std::function<void()> mOnDelivered;
};

} // namespace rf
