/// @file
/// @brief What a run did over time, for `timeline.json` and the HTML report: samples taken at a
/// fixed interval and at every phase change (accounted memory in total, per class and per node, RSS, bytes
/// spilled and read back, queued chunks and running jobs per node), the busy spans of each node
/// on each thread lane, and per unit of work (a node's work on one named stream: a scan, a voxel)
/// its jobs, seconds, points and counters.
///
/// Bounded: at most kMaxSamples samples (when full, every other one that marks no phase goes and
/// the interval doubles), at most kMaxSpans spans per node and lane (when full, neighbours merge
/// in pairs, keeping their busy seconds, and later spans are as long as the merged ones), and
/// per-unit entries, which grow with the data, are accounted against the memory budget beyond a node's first
/// 16 KiB (kept in the process's own eighth of --memory, like the bounded buffers).
#pragma once

#include "engine/memory_budget.h"
#include "engine/metrics.h"

#include <array>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

namespace rf {

/// One job of a unit, as the scheduler saw it end.
struct UnitJob {
    double start = 0, end = 0;  ///< run clock seconds
    std::uint64_t chunksIn = 0, pointsIn = 0;
    std::uint32_t shards = 0;   ///< gathered units: the member streams gathered
    bool isReplay = false;      ///< sent again from a checkpoint, not computed
    const std::map<std::string, std::uint64_t>* counted = nullptr;  ///< Emitter::count in the job
};

/// Resident set size of this process now, from /proc/self/statm (0 if unreadable).
std::uint64_t currentRssBytes();

class RunTimeline {
public:
    static constexpr std::size_t kMaxSamples = 2000;
    static constexpr std::size_t kMaxSpans = 400;
    static constexpr std::size_t kMaxUnitsPerNode = 50000;
    static constexpr double kFirstInterval = 0.1;

    /// @param nodes (graph order) and @param budget outlive the timeline; @param lanes how many
    /// jobs run at once.
    RunTimeline(MemoryBudget& budget, std::vector<const NodeMetrics*> nodes, int lanes,
                std::chrono::steady_clock::time_point start, double interval = kFirstInterval);
    ~RunTimeline() { stop(); }
    RunTimeline(const RunTimeline&) = delete;
    RunTimeline& operator=(const RunTimeline&) = delete;

    /// Starts the sampling thread; stop() takes a last sample and joins it. stop() is idempotent.
    void start();
    void stop();

    /// A sample now, marked `phase` ("merge started"): thread-safe, cheap (the sampling thread
    /// takes it).
    void notePhase(std::string phase);

    // The scheduler calls these under its lock, from one thread at a time.
    /// A free lane for a job starting now.
    int takeLane();
    /// A job of `node` that ran on `lane` from `start` to `end` (the run clock) ended.
    void noteJob(std::size_t node, int lane, double start, double end);
    /// The same job, for its unit `name`.
    void noteUnit(std::size_t node, const std::string& name, const UnitJob& job);

    /// `timeline.json`, after stop().
    std::string json() const;
    std::size_t sampleCount() const;
    double interval() const;

private:
    struct Sample {
        double t = 0;
        std::uint64_t accounted = 0, rss = 0, spilled = 0, readBack = 0;
        std::array<std::uint64_t, kMemoryClasses> byClass{};  ///< MemoryBudget::usedAs
        std::string phase;
        std::vector<std::uint64_t> nodeAccounted;
        std::vector<std::uint32_t> nodeRunning, nodeQueued;
    };
    struct Span {
        double start = 0, end = 0, busy = 0;
    };
    struct Lane {
        std::vector<Span> spans;
        double resolution = 0;  ///< a span shorter than this takes the next job in too
    };
    static constexpr double kTouchingGap = 0.001;  ///< spans closer than this are one
    struct UnitTally {
        std::string name;
        std::uint64_t jobs = 0, chunksIn = 0, pointsIn = 0;
        double busy = 0, first = 0, last = 0;
        std::uint32_t shards = 0;
        bool isReplay = false;
        std::map<std::string, std::uint64_t> counters;
    };
    struct NodeUnits {
        std::vector<UnitTally> units;
        std::unordered_map<std::string, std::size_t> index;
        Reservation memory;       ///< what `units` take, accounted to the node
        std::uint64_t bytes = 0;  ///< estimated
    };

    void loop();
    void takeSample(std::string phase);
    void decimate();
    static void addSpan(Lane& lane, double start, double end);

    MemoryBudget& mBudget;
    std::vector<const NodeMetrics*> mNodes;
    std::chrono::steady_clock::time_point mStart;
    std::vector<bool> mLaneBusy;
    std::vector<std::vector<Lane>> mLanes;  ///< by node, then lane
    std::vector<NodeUnits> mUnits;          ///< by node

    mutable std::mutex mMutex;  ///< samples, phases, the thread's state
    std::condition_variable mWake;
    std::vector<Sample> mSamples;
    std::vector<std::string> mPendingPhases;
    double mInterval = kFirstInterval;
    bool mIsStopping = false;
    std::thread mThread;
};

} // namespace rf
