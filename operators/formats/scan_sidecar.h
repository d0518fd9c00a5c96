/// @file
/// @brief The scan sidecar: `<image>.json` beside a range image (`scan.pfm` → `scan.pfm.json`),
/// holding what the pixels cannot: scan name, scanner position, the transform applied so far and
/// the horizontal field of view.
///
/// @code{.json}
/// { "format": "rangeflow-scan", "version": 1, "name": "scan_a", "width": 18000, "height": 3200,
///   "scanner": [12.5, -3.0, 1.7], "transform": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1],
///   "horizontal_fov_deg": 360 }
/// @endcode
/// `horizontal_fov_deg` (optional, a number in (0, 360]) is the turn the columns cover, evenly
/// spaced. 360 says the scan is a full panorama: its last column is one column short of its
/// first, so the two are neighbours (ScanInfo::wrapsAround, for 3 columns or more). Any other
/// value, or none, leaves the left and right edges borders. A sidecar without the key is read
/// as before it existed, and one is written only for a scan that states its field of view.
///
/// When no sidecar exists, the scan is named after the file stem, the scanner sits at the origin
/// and the transform is the identity (the scanner's own frame, as a raw scan export would be).
#pragma once

#include "operators/range_image/range_image.h"

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace rf {

/// `path` + ".json".
std::filesystem::path sidecarPathFor(const std::filesystem::path& imagePath);

/// Reads the sidecar of `imagePath` if present, else the defaults above; width and height come
/// from the caller (the image header) and are checked against the sidecar's when it has them.
/// @throw InputError "FILE:LINE: ..." for malformed JSON, wrong types, a size mismatch, a
/// field of view outside (0, 360] or a `name` scanNameProblem() rejects.
ScanInfo readScanSidecar(const std::filesystem::path& imagePath, std::int64_t width,
                         std::int64_t height);

/// Longest scan name accepted, in bytes: a name becomes an output file name (with a suffix),
/// and file systems stop at 255.
inline constexpr std::size_t kMaxScanNameBytes = 200;
/// Largest sidecar read; a real one is a few hundred bytes.
inline constexpr std::size_t kMaxSidecarBytes = 1 << 20;

/// Why `name` cannot be a scan name, or nullopt. Scan names become output file and folder names
/// (`dir: out/{scan}`), so they must stay one path component: not empty, not `.` or `..`, no
/// '/' or '\', no control characters (bytes below 0x20 and 0x7f), at most kMaxScanNameBytes.
std::optional<std::string> scanNameProblem(std::string_view name);

/// readScanSidecar() of a sidecar's text already in memory; `file` names it in messages and
/// `defaultName` is the scan's name when the sidecar gives none.
/// @throw InputError as readScanSidecar(), and "FILE: offset 0: ..." beyond kMaxSidecarBytes.
ScanInfo parseScanSidecar(const std::string& text, const std::string& file,
                          const std::string& defaultName, std::int64_t width,
                          std::int64_t height);

/// Writes the sidecar of `imagePath` atomically. Deterministic text (fixed key order, numbers
/// printed round-trip exact). @throw RuntimeError naming the path.
void writeScanSidecar(const std::filesystem::path& imagePath, const ScanInfo& scan);

} // namespace rf
