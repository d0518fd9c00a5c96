/// @file
/// @brief progressText and the redraw thread.
#include "engine/progress_display.h"

#include "engine/params.h"

#include <algorithm>
#include <cstdio>
#include <string_view>

namespace rf {

namespace {

struct ReadFraction {
    double fraction = -1;  ///< < 0: unknown
    std::string eta = "?";
};

ReadFraction readFraction(double seconds, const std::vector<ProgressNode>& nodes) {
    ReadFraction r;
    std::uint64_t expected = 0, produced = 0;
    for (const ProgressNode& n : nodes)
        if (n.isSource && n.metrics->expectedChunks > 0) {
            expected += n.metrics->expectedChunks;
            produced += n.metrics->chunksOut;
        }
    if (expected > 0) r.fraction = std::min(1.0, double(produced) / double(expected));
    if (r.fraction > 0.01) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.0f s", seconds / r.fraction - seconds);
        r.eta = buf;
    }
    return r;
}

// "<separator>pairs 12/480" while a node's job reports its steps, else nothing.
std::string stepsText(const NodeMetrics& m, const char* separator) {
    const char* name = m.stepsName.load();
    if (name == nullptr) return {};
    return separator + std::string(name) + " " + std::to_string(m.stepsDone.load()) + "/" +
           std::to_string(m.stepsPlanned.load());
}

} // namespace

std::string progressLines(double seconds, const MemoryBudget& budget,
                          const std::vector<ProgressNode>& nodes) {
    const ReadFraction read = readFraction(seconds, nodes);
    std::string text;
    char line[320];
    std::snprintf(line, sizeof line, "[%8.1f s] rangeflow: memory %s / %s, read %s, ETA %s\n",
                  seconds, formatBytes(budget.used()).c_str(), formatBytes(budget.limit()).c_str(),
                  read.fraction >= 0 ? (std::to_string(int(read.fraction * 100)) + "%").c_str()
                                     : "?",
                  read.eta.c_str());
    text += line;
    for (const ProgressNode& n : nodes) {
        const NodeMetrics& m = *n.metrics;
        const double points = double(std::max(m.pointsIn.load(), m.pointsOut.load()));
        std::snprintf(line, sizeof line,
                      "[%8.1f s]   %s (%s): %llu in, %llu out, %.1f Mpts, %.1f Mpt/s, %u running, "
                      "%lld queued, spilled %s\n",
                      seconds, m.id.c_str(), m.op.c_str(),
                      static_cast<unsigned long long>(m.chunksIn.load()),
                      static_cast<unsigned long long>(m.chunksOut.load()), points / 1e6,
                      seconds > 0 ? points / seconds / 1e6 : 0.0, m.runningJobs.load(),
                      static_cast<long long>(std::max<std::int64_t>(0, m.queuedChunks.load())),
                      formatBytes(m.spill.spilledBytes).c_str());
        text += line;
        text.insert(text.size() - 1, stepsText(m, ", "));
    }
    return text;
}

std::string progressText(double seconds, const MemoryBudget& budget,
                         const std::vector<ProgressNode>& nodes) {
    std::string text;
    char line[256];
    double fraction = -1;
    std::uint64_t expected = 0, produced = 0;
    for (const ProgressNode& n : nodes)
        if (n.isSource && n.metrics->expectedChunks > 0) {
            expected += n.metrics->expectedChunks;
            produced += n.metrics->chunksOut;
        }
    if (expected > 0) fraction = std::min(1.0, double(produced) / double(expected));
    std::string eta = "?";
    if (fraction > 0.01) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.0f s", seconds / fraction - seconds);
        eta = buf;
    }
    std::snprintf(line, sizeof line, "rangeflow: %.1f s  memory %s / %s  read %s  ETA %s\x1b[K\n",
                  seconds, formatBytes(budget.used()).c_str(), formatBytes(budget.limit()).c_str(),
                  fraction >= 0 ? (std::to_string(int(fraction * 100)) + "%").c_str() : "?",
                  eta.c_str());
    text += line;
    for (const ProgressNode& n : nodes) {
        const NodeMetrics& m = *n.metrics;
        const double points = double(std::max(m.pointsIn.load(), m.pointsOut.load()));
        std::snprintf(line, sizeof line,
                      "  %-14.14s %-12.12s %7llu in %7llu out %9.1f Mpts %7.1f Mpt/s spilled %s\x1b[K\n",
                      m.id.c_str(), m.op.c_str(), static_cast<unsigned long long>(m.chunksIn.load()),
                      static_cast<unsigned long long>(m.chunksOut.load()), points / 1e6,
                      seconds > 0 ? points / seconds / 1e6 : 0.0,
                      formatBytes(m.spill.spilledBytes).c_str());
        text += line;
        text.insert(text.size() - std::string_view("\x1b[K\n").size(), stepsText(m, "  "));
    }
    return text;
}

void ProgressDisplay::start(std::ostream& out, const MemoryBudget& budget,
                            std::vector<ProgressNode> nodes,
                            std::chrono::steady_clock::time_point runStart, ProgressStyle style,
                            double lineSeconds) {
    stop();
    mStyle = style;
    mLineSeconds = std::max(0.1, lineSeconds);
    mOut = &out;
    mBudget = &budget;
    mNodes = std::move(nodes);
    mStart = runStart;
    mIsStopping = false;
    mThread = std::thread([this] { loop(); });
}

void ProgressDisplay::stop() {
    if (!mThread.joinable()) return;
    {
        std::lock_guard lock(mMutex);
        mIsStopping = true;
    }
    mWake.notify_all();
    mThread.join();
}

void ProgressDisplay::loop() {
    std::size_t lines = 0;
    std::unique_lock lock(mMutex);
    while (true) {
        const bool isLast = mIsStopping;
        lock.unlock();
        const double seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - mStart).count();
        if (mStyle == ProgressStyle::Lines) {
            *mOut << progressLines(seconds, *mBudget, mNodes) << std::flush;
        } else {
            const std::string text = progressText(seconds, *mBudget, mNodes);
            if (lines > 0) *mOut << "\x1b[" << lines << "A";
            *mOut << text << std::flush;
            lines = static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
        }
        lock.lock();
        if (isLast) break;
        const auto pause = mStyle == ProgressStyle::Lines
                               ? std::chrono::duration<double>(mLineSeconds)
                               : std::chrono::duration<double>(0.5);
        mWake.wait_for(lock, pause, [this] { return mIsStopping; });
    }
}

} // namespace rf
