/// @file
/// @brief A simulated panoramic time-of-flight scanner (seed §3.1: 18,000 × 3,200 points, 360° by
/// 74.5°, 40 m range, 0.5–3 cm depth noise) that renders one range-image row at a time.
///
/// Pixel (column i, row j) of a width × height image looks along
///   azimuth   = (i + 0.5) / width · horizontalFovDeg, from +x towards +y,
///   elevation = verticalFovDeg / 2 − (j + 0.5) / height · verticalFovDeg,
/// so row 0 (the top of the image) looks up, +37.25° − half a row for the default field of view,
/// and the last row looks down as far: from 1.7 m above the ground, that sees the ground from
/// 2.2 m out, and the top of 9.5 m columns from about 10 m away.
///
/// Every pixel is a pure function of (scene, setup, row, column): its noise and dropout come from
/// a counter-based hash of (seed, row, column), not a stateful generator, so any row can be made
/// alone, in any order, on any thread, with bit-identical results.
#pragma once

#include "operators/synth/scene.h"

#include <Eigen/Dense>

#include <cstdint>

namespace rf::synth {

struct ScannerSetup {
    Eigen::Vector3d position{0, 0, 0}; ///< scanner centre, world frame (m); outside every solid
    int width = 0, height = 0;         ///< image size in pixels, each >= 1
    double horizontalFovDeg = 360;     ///< (0, 360]
    double verticalFovDeg = 74.5;      ///< (0, 180)
    double maxRangeM = 40;             ///< > 0; surfaces farther away give no return
    double minNoiseM = 0.005;          ///< range noise sigma at 0 m, >= 0
    double maxNoiseM = 0.03;           ///< range noise sigma at maxRangeM, >= minNoiseM
    double dropoutFraction = 0.003;    ///< [0, 1]: share of pixels that lose their return
    std::uint64_t seed = 1;
};

/// @throw std::invalid_argument naming the first field out of its documented range.
void checkScannerSetup(const ScannerSetup& setup);

/// Unit direction (world frame) of pixel (row, column), as in the file comment.
Eigen::Vector3d pixelDirection(const ScannerSetup& setup, std::int64_t row, std::int64_t column);

/// Standard deviation of the range noise at a true range: linear from minNoiseM at 0 m to
/// maxNoiseM at maxRangeM.
double noiseSigmaM(const ScannerSetup& setup, double rangeM);

/// Renders image row `row` (0 = top) into xyz[0 .. 3*width): world-frame points in metres, as if
/// the scan had been pre-aligned (seed §3.1, fiducial pre-alignment); the scanner position belongs
/// in the scan's sidecar. A pixel whose ray meets the surface within maxRangeM returns the hit
/// moved along the ray by Gaussian noise of sigma noiseSigmaM(true range); pixels whose ray meets
/// nothing, and the dropoutFraction chosen by the hash, are exactly (+0, +0, +0).
/// Safe to call concurrently for different rows (and for the same row into different buffers).
/// @return the number of returns written.
/// @throw std::invalid_argument for a bad setup (checkScannerSetup) or row outside [0, height).
std::int64_t scanRow(const Scene& scene, const ScannerSetup& setup, std::int64_t row, float* xyz);

} // namespace rf::synth
