/// @file
/// @brief The returns of a tile that registration samples from: within range of the scanner and
/// with a grid normal, each visited once with its pixel index, so one pass feeds every sampler.
#pragma once

#include "operators/range_image/grid_normals.h"
#include "operators/range_image/range_image.h"

#include <array>
#include <cstdint>

namespace rf {

/// Calls visit(pixel, point, normal) for every return of the tile's own rows within maxRange of
/// `scanner` that has a grid normal (gridNormal(), from the halo rows), in pixel order; pixel is
/// row × width + column of the whole image.
template <class Visit>
void forEachOrientedReturn(const ImageTile& tile, const std::array<double, 3>& scanner,
                           double maxRange, double normalReach, Visit&& visit) {
    const std::int64_t width = tile.width();
    const double maxRangeSquared = maxRange * maxRange;
    for (int r = 0; r < tile.rowCount(); ++r) {
        const float* row = tile.row(r);
        const RowNormals normals(tile, r, normalReach);
        const auto rowIndex = static_cast<std::uint64_t>(tile.firstRow() + r);
        for (std::int64_t i = 0; i < width; ++i) {
            const float* p = row + 3 * i;
            if (!isReturn(p)) continue;
            const double dx = p[0] - scanner[0], dy = p[1] - scanner[1], dz = p[2] - scanner[2];
            if (dx * dx + dy * dy + dz * dz > maxRangeSquared) continue;
            const std::array<double, 3> n = normals.at(i);
            if (n[0] == 0 && n[1] == 0 && n[2] == 0) continue;
            visit(rowIndex * static_cast<std::uint64_t>(width) + static_cast<std::uint64_t>(i), p,
                  n);
        }
    }
}

} // namespace rf
