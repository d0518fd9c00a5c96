/// @file
/// @brief Per-node and per-run measurements: collected while a graph runs, written to
/// `metrics.json` in the work directory and printed as a table at the end of a run.
#pragma once

#include "engine/edge_buffer.h"

#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace rf {

/// Live counters of one node; updated from worker threads.
struct NodeMetrics {
    std::string id, op;
    std::atomic<std::uint64_t> chunksIn{0}, chunksOut{0};
    std::atomic<std::uint64_t> pointsIn{0}, pointsOut{0};
    std::atomic<std::uint64_t> bytesIn{0}, bytesOut{0};
    std::atomic<std::uint64_t> streamsDone{0};
    std::atomic<std::uint32_t> runningJobs{0};  ///< jobs of the node running now
    std::atomic<std::int64_t> queuedChunks{0};  ///< input chunks waiting in its queues now
    /// Seconds its jobs ran, summed over threads (set under the scheduler's lock).
    double busyThreadSeconds = 0;
    /// Wall-clock seconds of its active span by state (node_clock.h), filled in at the end.
    double busySeconds = 0, waitingForThreadSeconds = 0, shortOfMemorySeconds = 0;
    double blockedSeconds = 0, starvedSeconds = 0;
    double activeSeconds = 0, firstActiveSeconds = 0;
    SpillCounters spill;                       ///< its input queues and hold buffers
    std::uint64_t expectedChunks = 0;          ///< sources: for progress and ETA (0 = unknown)
    /// One long job's own steps (Context::reportSteps), for the progress display: how many are
    /// done of how many planned, and what a step is (a string literal; null: none reported).
    std::atomic<std::uint64_t> stepsDone{0}, stepsPlanned{0};
    std::atomic<const char*> stepsName{nullptr};
    std::uint64_t peakAccountedBytes = 0;      ///< filled in from the budget at the end

    void addCounter(std::string_view name, std::uint64_t n);
    /// Sets the counter to n if n is larger (a maximum, Emitter::countMax).
    void raiseCounter(std::string_view name, std::uint64_t n);
    std::map<std::string, std::uint64_t> counters() const;

private:
    mutable std::mutex mCounterMutex;
    std::map<std::string, std::uint64_t> mCounters;
};

/// Whole-run figures.
struct RunSummary {
    double wallSeconds = 0;
    std::uint64_t peakRssBytes = 0;
    std::uint64_t peakAccountedBytes = 0;
    std::uint64_t budgetBytes = 0;      ///< accounted limit
    std::uint64_t memoryBytes = 0;      ///< what the user asked for (--memory)
    int threads = 0;
    std::uint32_t streams = 0;
    /// Source streams the journal showed finished, with their outputs intact: not run again.
    std::uint32_t reusedStreams = 0;   ///< source streams a rerun did not read at all
    std::uint64_t replayedUnits = 0;   ///< units sent again from their checkpoints
    std::uint64_t skippedUnits = 0;    ///< units a rerun found done and did not need
    std::string journalNote;  ///< why the journal is not used, or what it discarded; "" = none
    bool isInterrupted = false;  ///< stopped by a signal at a safe point
    bool hasFailed = false;      ///< ended with an error (`error`)
    std::string error;
};

/// What was run, for the report: the settings, the graph and the inputs found.
struct RunDescription {
    std::string graphFile, version, workDir;
    std::uint64_t tileBytes = 0;
    int tileRows = 0;
    struct Node {
        std::string id, op;
        std::vector<std::string> inputs;
        std::vector<std::pair<std::string, std::string>> params;  ///< name, value as text
        bool checkpoint = false;
    };
    std::vector<Node> nodes;
    struct Input {
        std::string node, name, identity;
    };
    std::vector<Input> inputs;
    /// The read bandwidth of the work directory's device in MB/s (10^6 bytes), 0 = unknown, and
    /// where the figure came from, or why it is unknown (readBandwidthSetting).
    double readBandwidthMBps = 0;
    std::string readBandwidthFrom;
    /// The thresholds over the accounted budget (memory_budget.h).
    std::uint64_t sourcePauseBytes = 0, bufferSpillBytes = 0;
};

/// The read bandwidth a user measured once for the work directory's device
/// (bench/read-bandwidth.sh) and gave in RANGEFLOW_READ_BANDWIDTH, in MB/s: "480" or "480MB/s".
/// Never probed per run: a honest figure takes seconds of reading past the page cache.
struct ReadBandwidth {
    double mbytesPerSecond = 0;  ///< 0 = unknown
    std::string from;            ///< where it came from, or why it is unknown
};
/// @param value the variable's text, or null when it is not set.
ReadBandwidth readBandwidthSetting(const char* value);

/// Peak resident set of this process so far (bytes), from getrusage.
std::uint64_t currentPeakRssBytes();

/// metrics.json text: { "run": {...}, "nodes": [ {...}, ... ] } in graph order, deterministic
/// key order, then (when given) "described": the settings, graph and inputs. Figures (seconds,
/// rates) vary between runs; counts do not. Per node, busy_seconds, waiting_for_thread_seconds,
/// short_of_memory_seconds, blocked_seconds and starved_seconds are wall-clock seconds (never
/// summed over streams or threads) that add up to active_seconds; busy_thread_seconds sums its jobs over threads.
/// Mpoints/s and MB/s are per busy (wall) second.
std::string metricsJson(const RunSummary& run, const std::vector<const NodeMetrics*>& nodes,
                        const RunDescription* described = nullptr);

/// The end-of-run table: one row per node, then the run line.
std::string metricsTable(const RunSummary& run, const std::vector<const NodeMetrics*>& nodes);

} // namespace rf
