/// @file
/// @brief The progress lines a run redraws on a terminal while it works: elapsed time, memory in
/// use, how much of the input has been read and an ETA, then one line per node. For logs and
/// other non-terminals (`--progress lines`) the same figures are printed as plain lines, one
/// per stage every few seconds, each stamped with the elapsed time. It reads only the
/// nodes' metrics and the budget's totals, which are atomics, so it never takes the scheduler's
/// lock and cannot slow dispatch.
#pragma once

#include "engine/memory_budget.h"
#include "engine/metrics.h"

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <ostream>
#include <string>
#include <thread>
#include <vector>

namespace rf {

/// One node as the display shows it. `metrics` outlives the display.
struct ProgressNode {
    const NodeMetrics* metrics = nullptr;
    bool isSource = false;  ///< its expected and produced chunks give the fraction read
};

enum class ProgressStyle {
    Redraw,  ///< redrawn in place (a terminal)
    Lines,   ///< appended lines every few seconds (a log)
};

/// The text of one report in ProgressStyle::Lines: a run line, then one line per node, each
/// starting with the elapsed time, no escape sequences.
std::string progressLines(double seconds, const MemoryBudget& budget,
                          const std::vector<ProgressNode>& nodes);

/// The text of one redraw (lines end in "\x1b[K\n", so shorter lines erase longer old ones).
/// @param seconds since the run started.
std::string progressText(double seconds, const MemoryBudget& budget,
                         const std::vector<ProgressNode>& nodes);

/// Redraws progressText() every 0.5 s on its own thread, from start() until stop(), and once
/// more at stop(), moving the cursor back over the previous redraw; or, in ProgressStyle::Lines,
/// prints progressLines() every `lineSeconds` and once more at stop().
class ProgressDisplay {
public:
    ProgressDisplay() = default;
    ~ProgressDisplay() { stop(); }
    ProgressDisplay(const ProgressDisplay&) = delete;
    ProgressDisplay& operator=(const ProgressDisplay&) = delete;

    /// Sources' expected chunks must be final before this (the thread reads them unlocked).
    void start(std::ostream& out, const MemoryBudget& budget, std::vector<ProgressNode> nodes,
               std::chrono::steady_clock::time_point runStart,
               ProgressStyle style = ProgressStyle::Redraw, double lineSeconds = 10);
    /// Draws the last state and joins the thread. Idempotent.
    void stop();

private:
    void loop();

    std::ostream* mOut = nullptr;
    const MemoryBudget* mBudget = nullptr;
    std::vector<ProgressNode> mNodes;
    std::chrono::steady_clock::time_point mStart;
    ProgressStyle mStyle = ProgressStyle::Redraw;
    double mLineSeconds = 10;
    std::mutex mMutex;
    std::condition_variable mWake;
    bool mIsStopping = false;
    std::thread mThread;
};

} // namespace rf
