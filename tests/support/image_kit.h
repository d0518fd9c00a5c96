/// @file
/// @brief Range-image helpers for operator tests: a ramp image whose pixels tell where they are,
/// cutting an image into tiles, and typed access to emitted tiles. Needs operators/, so it is
/// compiled into the operators test executable, not the engine-only support library.
#pragma once

#include "engine/chunk.h"
#include "operators/range_image/range_image.h"

#include <cstdint>
#include <memory>
#include <vector>

namespace rf::test {

/// A payload that must be an ImageTile. @throw std::bad_cast otherwise.
const ImageTile& asTile(const PayloadPtr& payload);

/// A width × height ramp, row 0 first: pixel (i, j) = (i + 0.25, j + 0.5, 100 j + i + 1), except
/// a scatter of no-return pixels (those with (7 i + 3 j) % 5 == 0), which are (0, 0, 0).
std::vector<float> rampImage(std::int64_t width, std::int64_t height);

/// A full panorama of a cylinder wall around a scanner at the origin, row 0 first: pixel (i, j)
/// looks along azimuth (i + 0.5) / width · 360° and lies `radiusM` away (1.5 × that on columns
/// [width / 3, width / 3 + 2], a depth step), z = `rowStepM` · (height − 1 − j), each axis moved
/// by a fixed pseudo-random noise of up to ± `noiseM`. No-return pixels where (5 i + 3 j) % 13
/// == 0, which puts holes on both sides of the wrap (columns 0 and width − 1).
std::vector<float> cylinderPanorama(std::int64_t width, std::int64_t height, double radiusM,
                                    double rowStepM, double noiseM);

/// Rows [first, first + count) of a row-major xyz image `width` pixels wide.
std::vector<float> rowsOf(const std::vector<float>& image, std::int64_t width, std::int64_t first,
                          std::int64_t count);

/// The whole `image` of `scan` as tiles of `tileRows` own rows (the last one shorter), no halos;
/// with `intensity` (one float per pixel) for scans that carry it.
std::vector<std::shared_ptr<const ImageTile>> tilesOf(const std::shared_ptr<const ScanInfo>& scan,
                                                      const std::vector<float>& image,
                                                      int tileRows,
                                                      const std::vector<float>& intensity = {});

/// An intensity per pixel of `image`: distinct-ish levels in [0, 1] for returns, 0 elsewhere.
std::vector<float> intensityOf(const std::vector<float>& image);

} // namespace rf::test
