/// @file
/// @brief The original binTile() (before the fast kernel), for rangeflow-bin-bench's A/B runs.
#pragma once

#include "operators/bin_to_voxel.h"

namespace rf::bench {

/// binTile() as first written: the same contract and, by construction of the new kernel, the
/// same bytes.
std::vector<std::pair<VoxelKey, std::vector<ShardPoint>>> binTileOriginal(
    const ImageTile& tile, const VoxelGrid& grid, BinCounts* counts = nullptr,
    double normalReach = kDefaultNormalReach, std::vector<ShardPoint>* outside = nullptr);

} // namespace rf::bench
