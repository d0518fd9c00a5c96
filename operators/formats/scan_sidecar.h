/// @file
/// @brief The scan sidecar: `<image>.json` beside a range image (`scan.pfm` → `scan.pfm.json`),
/// holding what the pixels cannot: scan name, scanner position and the transform applied so far.
///
/// @code{.json}
/// { "format": "rangeflow-scan", "version": 1, "name": "scan_a", "width": 18000, "height": 3200,
///   "scanner": [12.5, -3.0, 1.7], "transform": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1] }
/// @endcode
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
/// @throw InputError "FILE: ..." for malformed JSON, wrong types or a size mismatch.
ScanInfo readScanSidecar(const std::filesystem::path& imagePath, std::int64_t width,
                         std::int64_t height);

/// Writes the sidecar of `imagePath` atomically. Deterministic text (fixed key order, numbers
/// printed round-trip exact). @throw RuntimeError naming the path.
void writeScanSidecar(const std::filesystem::path& imagePath, const ScanInfo& scan);

} // namespace rf
