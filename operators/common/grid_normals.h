/// @file
/// @brief Surface normals of a range image from its (i, j) grid: the cross product of the
/// horizontal and vertical differences between neighbouring returns, oriented towards the
/// scanner. Computed on the whole image (with halo rows at tile borders) before binning, so a
/// point's normal is the same in every voxel that holds it: merge's seams depend on that.
#pragma once

#include "operators/common/range_image.h"

#include <array>
#include <cstdint>

namespace rf {

/// Neighbours farther than this from the centre (m) are a depth edge, not surface: the default
/// of bin_to_voxel's normal_reach.
inline constexpr double kDefaultNormalReach = 0.1;

/// The unit normal at own pixel (i, r) of `tile` (r in [0, rowCount()); rows r - 1 and r + 1 are
/// read when the tile stores them, as halo or own rows), or (0, 0, 0) when it has no return or
/// lacks a usable neighbour along a row or a column. Along each axis the difference is central
/// where both neighbours are returns within `reach` of the centre, else one-sided. Oriented so
/// that n · (scanner − p) > 0. Computed in double, in a fixed order.
std::array<double, 3> gridNormal(const ImageTile& tile, int r, std::int64_t i, double reach);

/// n × 32767 rounded, for ShardPoint's compact normal; (0, 0, 0) stays (0, 0, 0).
std::array<std::int16_t, 3> packNormal(const std::array<double, 3>& n);

} // namespace rf
