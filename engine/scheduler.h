/// @file
/// @brief Runs a validated GraphSpec: chunks flow from sources through operators to sinks as
/// tasks on oneTBB, every growing buffer reserved in a MemoryBudget and spilled to disk when the
/// budget is short, and every edge kept in sequence order so outputs are deterministic.
///
/// Reruns (rerun_plan.h): the work directory's `journal` records every unit of work that
/// finished (one node's work for one scan, or for one gathered stream), keyed Bazel-style by the
/// rangeflow version, the node and everything above it (ops, params, ports taken, input files)
/// and the source's identity (for files: path, size and modification time), with the outputs it
/// wrote (Emitter::recordOutput) and their size and CRC-32C, and for `checkpoint: true` nodes the
/// checkpoint of what they sent. A rerun skips a unit whose key is journaled with its outputs
/// intact, replays a checkpoint instead of recomputing what is above it, and runs the rest.
///
/// Ports: a node's first output port carries its streams; sub-streams made on a later port
/// reach only the nodes that take that port (`inputs: [node.port]`).
///
/// Scheduling policy, in one place:
/// - A job is one produce() of a source stream, one process() of one chunk, one close(), or the
///   read-back of a spilled chunk. At most `threads` jobs run at once.
/// - Nodes nearest the sinks are served first, so data drains before more is read.
/// - Parallel operators take several chunks of a stream at once; their outputs are released in
///   input order (a reorder buffer), then numbered. Serial operators get one chunk at a time.
/// - Memory: a source only produces while the budget is under half full; queued and held chunks
///   may fill 80%; a job's input and working bytes may use the rest. A chunk that finds no room
///   goes to disk instead. When nothing can run, queued chunks are spilled until something can;
///   if nothing is left to spill, the run fails with what it needed (the budget is too small).
///
/// Inside, scheduler.cpp is an event loop; streams, reruns, units, jobs and dispatch are parts of
/// their own that never call back into it (engine/README.md lists them).
#pragma once

#include "engine/graph.h"
#include "engine/metrics.h"
#include "engine/part_readiness.h"
#include "engine/progress_display.h"
#include "engine/registry.h"
#include "engine/run_part.h"

#include "engine/errors.h"

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <map>
#include <memory>
#include <vector>

namespace rf {

struct RunOptions {
    std::uint64_t memoryBytes = 1ull << 30;  ///< whole process budget (--memory)
    int threads = 0;                         ///< 0 = all cores this process may use
    std::filesystem::path workDir = "rangeflow-work";
    int tileRows = 0;                        ///< 0 = from tileBytes
    std::uint64_t tileBytes = 4ull << 20;
    std::ostream* progress = nullptr;        ///< live progress display, or null
    /// How `progress` shows: redrawn in place on a terminal, or lines every few seconds.
    ProgressStyle progressStyle = ProgressStyle::Redraw;
    double progressLineSeconds = 10;         ///< ProgressStyle::Lines: seconds between reports
    /// Where the HTML report goes; empty = `report.html` in the work directory.
    std::filesystem::path reportPath;
    /// Set (to the signal number) from a signal handler to stop the run at the next safe point:
    /// no new job starts, the jobs in flight finish, nothing half-written is published, and run()
    /// throws Interrupted. Null = not interruptible.
    const std::atomic<int>* stopSignal = nullptr;
    /// Discard the work directory's journal first, so nothing is reused (--fresh).
    bool fresh = false;
    /// Part of every journal key: a new rangeflow version reuses nothing.
    std::string version = "unknown";
    /// Run one part of the graph only (run_part.h): its journal segment, spill files, metrics
    /// and report go to its own files; it reads what the parts before it journaled. Refused
    /// with `fresh`.
    RunPart part;
};

/// run() was stopped through RunOptions::stopSignal.
class Interrupted : public RuntimeError {
public:
    Interrupted(int signal, const std::string& message) : RuntimeError(message), mSignal(signal) {}
    int signal() const { return mSignal; }

private:
    int mSignal;
};

/// Tunes malloc for tile-sized buffers: reused from the heap instead of mapped and faulted in
/// afresh each time. Call once per process before running.
void configureAllocatorForStreaming();

struct RunReport {
    RunSummary summary;
    std::vector<std::unique_ptr<NodeMetrics>> nodes;  ///< graph order
    std::vector<const NodeMetrics*> view() const;
    const NodeMetrics* find(std::string_view id) const;
};

/// What the journal says of one source stream (rangeflow status).
struct StreamStatus {
    enum class State { Done, Stale, Pending, NotJournaled, Later };
    std::string node, stream;  ///< stream: the unit's name (a scan), "*" for Later
    State state = State::Pending;
    std::string reason;               ///< for Stale and NotJournaled
    std::uint64_t outputs = 0, outputBytes = 0;
};

class Scheduler {
public:
    /// @param graph must have passed validateGraph.
    Scheduler(const GraphSpec& graph, const Registry& registry, RunOptions options);
    ~Scheduler();
    Scheduler(const Scheduler&) = delete;
    Scheduler& operator=(const Scheduler&) = delete;

    /// Runs to completion; writes `metrics.json` in the work directory.
    /// @throw RuntimeError "node 'id' (op): ..." (also wrapping input errors) on the first
    /// failure, after in-flight jobs have finished; nothing further is started.
    RunReport run();

    /// Discovers the sources and checks the work directory's journal, without running anything
    /// or changing the journal. Call instead of run().
    std::vector<StreamStatus> status();

    /// Discovers the sources and reports what every phase of a split run has done (the whole
    /// journal, segments included), without running or changing anything. Call instead of run().
    /// `counts`: the N to slice a phase by; a phase not in it takes the N of its segments.
    SplitStatus splitStatus(const std::map<PartPhase, int>& counts = {});

private:
    class Impl;
    std::unique_ptr<Impl> mImpl;
};

} // namespace rf
