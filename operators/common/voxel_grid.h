/// @file
/// @brief The big-voxel grid (seed §3.4.1, §4.3.2): a regular grid of cubes with an overlap
/// margin, so a point near a boundary belongs to every voxel whose extended box holds it (up to 8).
#pragma once

#include <array>
#include <compare>
#include <cstdint>
#include <string>

namespace rf {

/// Index of a big voxel; "voxel_<x>_<y>_<z>" as in the seed's file names.
struct VoxelKey {
    std::int32_t x = 0, y = 0, z = 0;
    auto operator<=>(const VoxelKey&) const = default;
    /// "voxel_3_0_12"
    std::string name() const;
};

struct Box3 {
    std::array<double, 3> min{0, 0, 0}, max{0, 0, 0};
};

/// Voxel (x, y, z) owns the half-open box origin + size·[x, x+1) × [y, y+1) × [z, z+1); its
/// extended box adds `overlapMeters` on every side (closed). Coordinates are in the grid's frame
/// (after adjust_frame).
struct VoxelGrid {
    std::array<double, 3> origin{0, 0, 0};
    double sizeMeters = 4.2;                  ///< > 0 (seed: 4.2 m)
    std::array<std::int32_t, 3> counts{8, 5, 17};  ///< >= 1 each (seed: 8 × 5 × 17)
    double overlapMeters = 0.0;               ///< >= 0 and < sizeMeters / 2

    /// Writes the voxels whose extended box holds p into `out` in (x, y, z) lexicographic order.
    /// With overlapMeters > 0 the extended boxes are closed, so a point exactly on an extended
    /// face counts; with overlapMeters == 0 the extended box is the half-open own box, so every
    /// point inside the grid lands in exactly one voxel (and the grid's upper faces are outside).
    /// Membership is tested against the same doubles ownBox()/extendedBox() return.
    /// @return how many (0..8; 0 = outside the grid and its margin, or a NaN coordinate).
    /// @throw std::invalid_argument if the grid breaks the ranges above.
    int voxelsContaining(const float p[3], VoxelKey out[8]) const;
    /// The voxel owning p (half-open boxes), false if p is outside the grid.
    /// @throw std::invalid_argument if the grid breaks the ranges above.
    bool ownerOf(const float p[3], VoxelKey& out) const;
    Box3 ownBox(const VoxelKey& key) const;
    Box3 extendedBox(const VoxelKey& key) const;
};

} // namespace rf
