/// @file
/// @brief The run's HTML report: one self-contained page (inline SVG, script and style; nothing
/// fetched, so it opens from disk) made from the work directory's `metrics.json` and
/// `timeline.json` alone. It shows the timeline (one lane per node, its busy spans per thread
/// lane), accounted memory and RSS over time against the budget and its thresholds, bytes spilled
/// and read back over time, the per-stage table, a top-down map of the units whose names end in
/// grid coordinates (`<name>_<i>_<j>_<k>`, e.g. a voxel) coloured by points or triangles, what a
/// rerun reused, and the run's settings, inputs and graph. The engine writes it at the end of
/// every run (also a clean stop or a failure); `rangeflow report WORKDIR` makes it again.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

namespace rf {

/// The page for the given metrics.json and timeline.json texts; @param readBandwidthMBps as
/// writeRunReport's.
/// @throw RuntimeError if either is not valid JSON.
std::string runReportHtml(const std::string& metricsJson, const std::string& timelineJson,
                          std::optional<double> readBandwidthMBps = std::nullopt);

/// Reads `workDir`'s metrics.json and timeline.json and writes the page to `path` atomically.
/// @param readBandwidthMBps when given, the device's read bandwidth the stage table compares
/// against, instead of the one the run recorded (RunDescription::readBandwidthMBps).
/// @throw RuntimeError naming the missing or unreadable file and what to do.
void writeRunReport(const std::filesystem::path& workDir, const std::filesystem::path& path,
                    std::optional<double> readBandwidthMBps = std::nullopt);

} // namespace rf
