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

#include <filesystem>

namespace rf {

/// `path` + ".json".
std::filesystem::path sidecarPathFor(const std::filesystem::path& imagePath);

/// Reads the sidecar of `imagePath` if present, else the defaults above; width and height come
/// from the caller (the image header) and are checked against the sidecar's when it has them.
/// @throw InputError "FILE:LINE: ..." for malformed JSON, wrong types, a size mismatch or a
/// field of view outside (0, 360].
ScanInfo readScanSidecar(const std::filesystem::path& imagePath, std::int64_t width,
                         std::int64_t height);

/// Writes the sidecar of `imagePath` atomically. Deterministic text (fixed key order, numbers
/// printed round-trip exact). @throw RuntimeError naming the path.
void writeScanSidecar(const std::filesystem::path& imagePath, const ScanInfo& scan);

} // namespace rf
