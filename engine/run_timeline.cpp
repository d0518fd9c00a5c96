/// @file
/// @brief RunTimeline: the sampling thread, decimation, span merging, unit tallies and the JSON.
#include "engine/run_timeline.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <unistd.h>

namespace rf {

namespace {

/// What one unit entry costs in memory besides its name and counters (the struct, the index
/// node, allocator overhead), for its reservation.
constexpr std::uint64_t kUnitEntryBytes = 256;
constexpr std::uint64_t kCounterEntryBytes = 96;
/// A node's first unit entries live in the eighth of --memory the budget keeps for the process
/// (a fixed cost, like the samples' and spans' bounded buffers); only what grows beyond is
/// accounted, so a small run's few units take no room from its data.
constexpr std::uint64_t kUnaccountedUnitBytesPerNode = 16 * 1024;

double rounded(double seconds) { return std::round(seconds * 1e4) / 1e4; }

} // namespace

std::uint64_t currentRssBytes() {
    std::FILE* f = std::fopen("/proc/self/statm", "r");
    if (!f) return 0;
    unsigned long long size = 0, resident = 0;
    const int got = std::fscanf(f, "%llu %llu", &size, &resident);
    std::fclose(f);
    if (got != 2) return 0;
    return static_cast<std::uint64_t>(resident) * static_cast<std::uint64_t>(sysconf(_SC_PAGESIZE));
}

RunTimeline::RunTimeline(MemoryBudget& budget, std::vector<const NodeMetrics*> nodes, int lanes,
                         std::chrono::steady_clock::time_point start, double interval)
    : mBudget(budget), mNodes(std::move(nodes)), mStart(start),
      mLaneBusy(static_cast<std::size_t>(std::max(1, lanes)), false),
      mLanes(mNodes.size(), std::vector<Lane>(mLaneBusy.size())), mUnits(mNodes.size()),
      mInterval(interval) {
    mSamples.reserve(kMaxSamples);
}

std::size_t RunTimeline::sampleCount() const {
    std::lock_guard lock(mMutex);
    return mSamples.size();
}

double RunTimeline::interval() const {
    std::lock_guard lock(mMutex);
    return mInterval;
}

void RunTimeline::start() {
    stop();
    {
        std::lock_guard lock(mMutex);
        mIsStopping = false;
    }
    takeSample("start");
    mThread = std::thread([this] { loop(); });
}

void RunTimeline::stop() {
    if (!mThread.joinable()) return;
    {
        std::lock_guard lock(mMutex);
        mIsStopping = true;
    }
    mWake.notify_all();
    mThread.join();
    takeSample("end");
}

void RunTimeline::notePhase(std::string phase) {
    {
        std::lock_guard lock(mMutex);
        mPendingPhases.push_back(std::move(phase));
    }
    mWake.notify_all();
}

void RunTimeline::loop() {
    std::unique_lock lock(mMutex);
    auto next = std::chrono::steady_clock::now();
    while (!mIsStopping) {
        next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(
            std::chrono::duration<double>(mInterval));
        mWake.wait_until(lock, next, [this] { return mIsStopping || !mPendingPhases.empty(); });
        if (mIsStopping) break;
        std::vector<std::string> phases = std::move(mPendingPhases);
        mPendingPhases.clear();
        lock.unlock();
        if (phases.empty()) {
            takeSample("");
        } else {
            std::string joined;
            for (const auto& p : phases) joined += (joined.empty() ? "" : "; ") + p;
            takeSample(joined);
        }
        lock.lock();
        // A phase sample does not move the fixed interval's next tick back.
        if (!phases.empty()) next -= std::chrono::duration_cast<std::chrono::steady_clock::duration>(
            std::chrono::duration<double>(mInterval));
        const auto now = std::chrono::steady_clock::now();
        if (next < now) next = now;
    }
}

void RunTimeline::takeSample(std::string phase) {
    Sample s;
    s.t = std::chrono::duration<double>(std::chrono::steady_clock::now() - mStart).count();
    s.accounted = mBudget.used();
    for (std::size_t c = 0; c < kMemoryClasses; ++c) s.byClass[c] = mBudget.usedAs(MemoryClass(c));
    s.rss = currentRssBytes();
    s.phase = std::move(phase);
    s.nodeAccounted.reserve(mNodes.size());
    s.nodeRunning.reserve(mNodes.size());
    s.nodeQueued.reserve(mNodes.size());
    for (std::size_t i = 0; i < mNodes.size(); ++i) {
        const NodeMetrics& m = *mNodes[i];
        s.spilled += m.spill.spilledBytes.load();
        s.readBack += m.spill.readBackBytes.load();
        s.nodeAccounted.push_back(mBudget.usedBy(i));
        s.nodeRunning.push_back(m.runningJobs.load());
        s.nodeQueued.push_back(static_cast<std::uint32_t>(std::max<std::int64_t>(0, m.queuedChunks.load())));
    }
    std::lock_guard lock(mMutex);
    if (mSamples.size() >= kMaxSamples) decimate();
    mSamples.push_back(std::move(s));
}

void RunTimeline::decimate() {
    // Keeps the first sample, every phase sample, and every other plain one.
    std::vector<Sample> kept;
    kept.reserve(kMaxSamples);
    bool keepNext = true;
    for (std::size_t i = 0; i < mSamples.size(); ++i) {
        Sample& s = mSamples[i];
        if (i == 0 || !s.phase.empty()) {
            kept.push_back(std::move(s));
            continue;
        }
        if (keepNext) kept.push_back(std::move(s));
        keepNext = !keepNext;
    }
    // Phase samples alone could fill it: then the oldest plain half goes regardless.
    if (kept.size() >= kMaxSamples) kept.erase(kept.begin() + 1, kept.begin() + 1 + long(kMaxSamples / 2));
    mSamples = std::move(kept);
    mInterval *= 2;
}

int RunTimeline::takeLane() {
    for (std::size_t i = 0; i < mLaneBusy.size(); ++i)
        if (!mLaneBusy[i]) {
            mLaneBusy[i] = true;
            return static_cast<int>(i);
        }
    // More jobs than lanes cannot run at once; a late end may overlap a start: share the last.
    return static_cast<int>(mLaneBusy.size()) - 1;
}

void RunTimeline::addSpan(Lane& lane, double start, double end) {
    if (!lane.spans.empty()) {
        Span& last = lane.spans.back();
        // Back to back, or the last span is still shorter than the lane's resolution: one bar.
        if (start - last.end <= kTouchingGap || last.end - last.start < lane.resolution) {
            last.end = std::max(last.end, end);
            last.busy += end - start;
            return;
        }
    }
    if (lane.spans.size() >= kMaxSpans) {
        // Full: neighbours merge in pairs, and from now on a bar is as long as the merged ones
        // are on average, so the whole run keeps one resolution.
        std::vector<Span> merged;
        merged.reserve(kMaxSpans);
        double covered = 0;
        for (std::size_t i = 0; i < lane.spans.size(); i += 2) {
            Span s = lane.spans[i];
            if (i + 1 < lane.spans.size()) {
                s.end = lane.spans[i + 1].end;
                s.busy += lane.spans[i + 1].busy;
            }
            covered += s.end - s.start;
            merged.push_back(s);
        }
        lane.spans = std::move(merged);
        lane.resolution = std::max(lane.resolution, covered / double(lane.spans.size()));
    }
    lane.spans.push_back(Span{start, end, end - start});
}

void RunTimeline::noteJob(std::size_t node, int lane, double start, double end) {
    const std::size_t l = static_cast<std::size_t>(lane);
    if (l < mLaneBusy.size()) mLaneBusy[l] = false;
    addSpan(mLanes[node][std::min(l, mLaneBusy.size() - 1)], start, end);
}

void RunTimeline::noteUnit(std::size_t node, const std::string& name, const UnitJob& job) {
    NodeUnits& units = mUnits[node];
    auto it = units.index.find(name);
    std::size_t at = 0;
    if (it != units.index.end()) {
        at = it->second;
    } else {
        // Beyond the cap, every further unit is summed into one entry, so memory stays bounded.
        const bool isOverCap = units.units.size() >= kMaxUnitsPerNode;
        const std::string key = isOverCap ? std::string("(other units)") : name;
        auto found = units.index.find(key);
        if (found != units.index.end()) {
            at = found->second;
        } else {
            at = units.units.size();
            units.index.emplace(key, at);
            UnitTally t;
            t.name = key;
            t.first = job.start;
            units.units.push_back(std::move(t));
            units.bytes += kUnitEntryBytes + 2 * key.size();
        }
    }
    UnitTally& t = units.units[at];
    t.jobs += 1;
    t.chunksIn += job.chunksIn;
    t.pointsIn += job.pointsIn;
    t.busy += job.end - job.start;
    t.first = std::min(t.first, job.start);
    t.last = std::max(t.last, job.end);
    t.shards = std::max(t.shards, job.shards);
    t.isReplay = t.isReplay || job.isReplay;
    if (job.counted)
        for (const auto& [k, v] : *job.counted) {
            auto [c, isNew] = t.counters.emplace(k, 0);
            c->second += v;
            if (isNew) units.bytes += kCounterEntryBytes + k.size();
        }
    // Grows only with a new unit or counter, so most jobs do not touch the budget.
    if (units.bytes > kUnaccountedUnitBytesPerNode + units.memory.bytes()) {
        units.memory.reset();
        units.memory =
            Reservation::overdraft(mBudget, units.bytes - kUnaccountedUnitBytesPerNode, node);
    }
}

std::string RunTimeline::json() const {
    std::lock_guard lock(mMutex);
    nlohmann::ordered_json root;
    root["format"] = "rangeflow timeline 1";
    root["interval_seconds"] = mInterval;
    nlohmann::ordered_json ids = nlohmann::ordered_json::array();
    for (const NodeMetrics* n : mNodes) ids.push_back(n->id);
    root["nodes"] = ids;
    auto column = [&](auto get) {
        nlohmann::ordered_json a = nlohmann::ordered_json::array();
        for (const Sample& s : mSamples) a.push_back(get(s));
        return a;
    };
    nlohmann::ordered_json samples;
    samples["t"] = column([](const Sample& s) { return rounded(s.t); });
    samples["accounted_bytes"] = column([](const Sample& s) { return s.accounted; });
    nlohmann::ordered_json byClass;
    for (std::size_t c = 0; c < kMemoryClasses; ++c)
        byClass[memoryClassName(MemoryClass(c))] = column([c](const Sample& s) { return s.byClass[c]; });
    samples["class_bytes"] = byClass;
    samples["rss_bytes"] = column([](const Sample& s) { return s.rss; });
    samples["spilled_bytes"] = column([](const Sample& s) { return s.spilled; });
    samples["read_back_bytes"] = column([](const Sample& s) { return s.readBack; });
    nlohmann::ordered_json phases = nlohmann::ordered_json::array();
    for (std::size_t i = 0; i < mSamples.size(); ++i)
        if (!mSamples[i].phase.empty()) phases.push_back({{"sample", i}, {"phase", mSamples[i].phase}});
    samples["phases"] = phases;
    auto perNode = [&](auto get) {
        nlohmann::ordered_json a = nlohmann::ordered_json::array();
        for (std::size_t n = 0; n < mNodes.size(); ++n) {
            nlohmann::ordered_json col = nlohmann::ordered_json::array();
            for (const Sample& s : mSamples) col.push_back(get(s, n));
            a.push_back(col);
        }
        return a;
    };
    samples["node_accounted_bytes"] =
        perNode([](const Sample& s, std::size_t n) { return s.nodeAccounted[n]; });
    samples["node_running_jobs"] =
        perNode([](const Sample& s, std::size_t n) { return s.nodeRunning[n]; });
    samples["node_queued_chunks"] =
        perNode([](const Sample& s, std::size_t n) { return s.nodeQueued[n]; });
    root["samples"] = samples;

    nlohmann::ordered_json spans = nlohmann::ordered_json::array();
    for (std::size_t n = 0; n < mNodes.size(); ++n) {
        nlohmann::ordered_json lanes = nlohmann::ordered_json::array();
        for (const Lane& lane : mLanes[n]) {
            nlohmann::ordered_json l = nlohmann::ordered_json::array();
            for (const Span& s : lane.spans)
                l.push_back({rounded(s.start), rounded(s.end), rounded(s.busy)});
            lanes.push_back(l);
        }
        spans.push_back({{"node", mNodes[n]->id}, {"lanes", lanes}});
    }
    root["busy_spans"] = spans;

    nlohmann::ordered_json units = nlohmann::ordered_json::array();
    for (std::size_t n = 0; n < mNodes.size(); ++n) {
        nlohmann::ordered_json list = nlohmann::ordered_json::array();
        for (const UnitTally& t : mUnits[n].units) {
            nlohmann::ordered_json u = {{"name", t.name},
                                        {"jobs", t.jobs},
                                        {"chunks_in", t.chunksIn},
                                        {"points_in", t.pointsIn},
                                        {"busy_thread_seconds", rounded(t.busy)},
                                        {"first", rounded(t.first)},
                                        {"last", rounded(t.last)},
                                        {"shards", t.shards},
                                        {"replayed", t.isReplay}};
            nlohmann::ordered_json counters = nlohmann::ordered_json::object();
            for (const auto& [k, v] : t.counters) counters[k] = v;
            u["counters"] = counters;
            list.push_back(u);
        }
        units.push_back({{"node", mNodes[n]->id}, {"units", list}});
    }
    root["units"] = units;
    // Unit names come from file names: a byte that is not UTF-8 is replaced, not fatal.
    return root.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n";
}

} // namespace rf
