/// @file
/// @brief The JSON report of a registration: what `register` did, for people and for tests.
///
/// @code{.json}
/// { "format": "rangeflow-registration", "version": 1, "initial": "given",
///   "min_overlap": 0.3, "identity_scan": "scan_03", "pose_graph_iterations": 4,
///   "scans": [ { "name": "scan_00", "samples": 50000, "matrix": [16 numbers, row-major] } ],
///   "pairs": [ { "target": "scan_00", "source": "scan_01", "overlap": 0.62,
///                "rms_before": 0.031, "rms_after": 0.0021, "inlier_fraction": 0.71,
///                "iterations": 23, "converged": true, "status": "kept",
///                "residual": 0.8, "candidates": 0, "motion": [16 numbers] } ] }
/// @endcode
/// A matrix maps the scan's frame as register saw it to the identity scan's (as in the .aln);
/// `residual` is the pair's normalized residual after the global solve, null for a pair not in
/// the pose graph; `candidates` is how many level-search candidates ICP refined (0 for `given`);
/// `motion` is ICP's result for the pair, row-major (target ≈ motion · source): with it a chain
/// of pairwise steps can be compared with the global solve.
/// When the scans did not join up, "error" (after "min_overlap") says why, "identity_scan" is
/// null and the matrices are the identity. Deterministic text: fixed key order, numbers
/// round-trip exact.
#pragma once

#include "operators/registration/scan_registration.h"

#include <cstddef>
#include <string>
#include <vector>

namespace rf {

/// @param samples per scan, its sample count.
std::string registrationReportJson(const ScanRegistration& registration,
                                   const ScanRegistrationSettings& settings,
                                   const std::vector<std::size_t>& samples);

} // namespace rf
