/// @file
/// @brief Metrics formatting.
#include "engine/metrics.h"

#include "engine/params.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <sys/resource.h>
#include <utility>

namespace rf {

void NodeMetrics::addCounter(std::string_view name, std::uint64_t n) {
    std::lock_guard lock(mCounterMutex);
    mCounters[std::string(name)] += n;
}

void NodeMetrics::raiseCounter(std::string_view name, std::uint64_t n) {
    std::lock_guard lock(mCounterMutex);
    std::uint64_t& counter = mCounters[std::string(name)];
    counter = std::max(counter, n);
}

std::map<std::string, std::uint64_t> NodeMetrics::counters() const {
    std::lock_guard lock(mCounterMutex);
    return mCounters;
}

ReadBandwidth readBandwidthSetting(const char* value) {
    ReadBandwidth out;
    if (!value || !*value) {
        out.from = "unknown: RANGEFLOW_READ_BANDWIDTH is not set (bench/read-bandwidth.sh "
                   "measures the work directory's device once and prints the setting)";
        return out;
    }
    std::string text(value);
    if (text.size() > 4 && text.ends_with("MB/s")) text.resize(text.size() - 4);
    double mbps = 0;
    std::size_t used = 0;
    try {
        mbps = std::stod(text, &used);
    } catch (const std::exception&) {
        used = 0;
    }
    if (used == 0 || used != text.size() || !(mbps > 0) || mbps > 1e7) {
        out.from = "unknown: RANGEFLOW_READ_BANDWIDTH='" + std::string(value) +
                   "' is not a read bandwidth in MB/s (give e.g. 480 or 480MB/s)";
        return out;
    }
    out.mbytesPerSecond = mbps;
    out.from = "RANGEFLOW_READ_BANDWIDTH";
    return out;
}

std::uint64_t currentPeakRssBytes() {
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    return static_cast<std::uint64_t>(usage.ru_maxrss) * 1024;  // Linux reports KiB
}

static double perSecond(double amount, double secs) { return secs > 0 ? amount / secs : 0.0; }

std::string metricsJson(const RunSummary& run, const std::vector<const NodeMetrics*>& nodes,
                        const RunDescription* described) {
    nlohmann::ordered_json root;
    root["run"] = {
        {"wall_seconds", run.wallSeconds},
        {"peak_rss_bytes", run.peakRssBytes},
        {"peak_accounted_bytes", run.peakAccountedBytes},
        {"budget_bytes", run.budgetBytes},
        {"memory_bytes", run.memoryBytes},
        {"threads", run.threads},
        {"streams", run.streams},
        {"reused_streams", run.reusedStreams},
        {"replayed_units", run.replayedUnits},
        {"skipped_units", run.skippedUnits},
        {"interrupted", run.isInterrupted},
        {"failed", run.hasFailed},
        {"error", run.error},
        {"journal_note", run.journalNote},
    };
    auto list = nlohmann::ordered_json::array();
    for (const NodeMetrics* n : nodes) {
        const double busy = n->busySeconds;
        nlohmann::ordered_json j = {
            {"id", n->id},
            {"op", n->op},
            {"chunks_in", n->chunksIn.load()},
            {"chunks_out", n->chunksOut.load()},
            {"points_in", n->pointsIn.load()},
            {"points_out", n->pointsOut.load()},
            {"bytes_in", n->bytesIn.load()},
            {"bytes_out", n->bytesOut.load()},
            {"busy_seconds", busy},
            {"busy_thread_seconds", n->busyThreadSeconds},
            {"waiting_for_thread_seconds", n->waitingForThreadSeconds},
            {"short_of_memory_seconds", n->shortOfMemorySeconds},
            {"blocked_seconds", n->blockedSeconds},
            {"starved_seconds", n->starvedSeconds},
            {"active_seconds", n->activeSeconds},
            {"first_active_seconds", n->firstActiveSeconds},
            {"mpoints_per_second",
             perSecond(double(std::max(n->pointsIn.load(), n->pointsOut.load())), busy) / 1e6},
            {"mbytes_per_second",
             perSecond(double(std::max(n->bytesIn.load(), n->bytesOut.load())), busy) / 1e6},
            {"spilled_bytes", n->spill.spilledBytes.load()},
            {"spilled_raw_bytes", n->spill.spilledRawBytes.load()},
            {"spilled_chunks", n->spill.spilledChunks.load()},
            {"read_back_bytes", n->spill.readBackBytes.load()},
            {"peak_accounted_bytes", n->peakAccountedBytes},
            {"streams_done", n->streamsDone.load()},
        };
        nlohmann::ordered_json counters = nlohmann::ordered_json::object();
        for (const auto& [k, v] : n->counters()) counters[k] = v;
        j["counters"] = counters;
        list.push_back(j);
    }
    root["nodes"] = list;
    if (described) {
        const RunDescription& d = *described;
        nlohmann::ordered_json graph = nlohmann::ordered_json::array();
        for (const RunDescription::Node& node : d.nodes) {
            nlohmann::ordered_json params = nlohmann::ordered_json::object();
            for (const auto& [k, v] : node.params) params[k] = v;
            graph.push_back({{"id", node.id},
                             {"op", node.op},
                             {"inputs", node.inputs},
                             {"checkpoint", node.checkpoint},
                             {"params", params}});
        }
        nlohmann::ordered_json inputs = nlohmann::ordered_json::array();
        for (const RunDescription::Input& in : d.inputs)
            inputs.push_back({{"node", in.node}, {"name", in.name}, {"identity", in.identity}});
        root["described"] = {
            {"graph_file", d.graphFile},
            {"version", d.version},
            {"work_dir", d.workDir},
            {"tile_bytes", d.tileBytes},
            {"tile_rows", d.tileRows},
            {"source_pause_bytes", d.sourcePauseBytes},
            {"buffer_spill_bytes", d.bufferSpillBytes},
            {"read_bandwidth_mbytes_per_second",
             d.readBandwidthMBps > 0 ? nlohmann::ordered_json(d.readBandwidthMBps)
                                     : nlohmann::ordered_json(nullptr)},
            {"read_bandwidth_from", d.readBandwidthFrom},
            {"graph", graph},
            {"inputs", inputs},
        };
    }
    // Names and messages come from files and the user (a scan's name, a path): a byte that is not
    // UTF-8 is replaced rather than failing the run at its end.
    return root.dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n";
}

std::string metricsTable(const RunSummary& run, const std::vector<const NodeMetrics*>& nodes) {
    std::string out;
    char line[512];
    std::snprintf(line, sizeof line,
                  "%-14s %-12s %8s %8s %10s %8s %8s %8s %8s %8s %8s %8s %8s %10s %10s %10s\n",
                  "node", "op", "chunks", "out", "Mpoints", "busy s", "thr s", "no thr s",
                  "no mem s", "blocked",
                  "starved", "Mpt/s", "MB/s", "spilled", "read back", "peak mem");
    out += line;
    for (const NodeMetrics* n : nodes) {
        const double busy = n->busySeconds;
        double points = double(std::max(n->pointsIn.load(), n->pointsOut.load()));
        double bytes = double(std::max(n->bytesIn.load(), n->bytesOut.load()));
        std::snprintf(line, sizeof line,
                      "%-14.14s %-12.12s %8llu %8llu %10.2f %8.2f %8.2f %8.2f %8.2f %8.2f %8.2f "
                      "%8.1f %8.1f %10s %10s %10s\n",
                      n->id.c_str(), n->op.c_str(),
                      static_cast<unsigned long long>(n->chunksIn.load()),
                      static_cast<unsigned long long>(n->chunksOut.load()), points / 1e6, busy,
                      n->busyThreadSeconds, n->waitingForThreadSeconds,
                      n->shortOfMemorySeconds, n->blockedSeconds,
                      n->starvedSeconds, perSecond(points, busy) / 1e6,
                      perSecond(bytes, busy) / 1e6,
                      formatBytes(n->spill.spilledBytes).c_str(),
                      formatBytes(n->spill.readBackBytes).c_str(),
                      formatBytes(n->peakAccountedBytes).c_str());
        out += line;
    }
    std::snprintf(line, sizeof line,
                  "run: %.2f s wall, %d threads, %u streams, peak RSS %s, peak accounted %s of %s "
                  "budget (--memory %s)\n",
                  run.wallSeconds, run.threads, run.streams, formatBytes(run.peakRssBytes).c_str(),
                  formatBytes(run.peakAccountedBytes).c_str(), formatBytes(run.budgetBytes).c_str(),
                  formatBytes(run.memoryBytes).c_str());
    out += line;
    return out;
}

} // namespace rf
