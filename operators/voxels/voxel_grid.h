/// @file
/// @brief The big-voxel grid (seed §3.4.1, §4.3.2): a regular grid of cubes with an overlap
/// margin, so a point near a boundary belongs to every voxel whose extended box holds it (up to 8).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <compare>
#include <cstdint>
#include <stdexcept>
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

/// VoxelGrid::voxelsContaining() for many points: the grid is checked once, the constants it
/// needs are taken once, and the per-point work is inline. The same doubles, the same
/// comparisons, so the same answers bit for bit (voxelsContaining() is this class's locate()).
class VoxelLocator {
public:
    /// @throw std::invalid_argument if the grid breaks VoxelGrid's ranges.
    explicit VoxelLocator(const VoxelGrid& grid);

    /// The indices along axis `a` (0..2) whose interval holds c, ascending and consecutive:
    /// [lo - margin, hi + margin] closed when the overlap is > 0, [lo, hi) when it is 0.
    /// @return how many (0..2); the first is written to `first`.
    [[gnu::always_inline]] int axis(int a, double c, std::int32_t& first) const;

    /// As VoxelGrid::voxelsContaining.
    int locate(const float p[3], VoxelKey out[8]) const;

private:
    struct Axis {
        double origin = 0, count = 0;
    };
    /// floor(x), for the candidate window; -0.0 may come back as +0.0, which the window's
    /// +-1.0 turns into the same bounds.
    static double floorOf(double x) {
        if (!(std::fabs(x) < 4503599627370496.0)) return std::floor(x);  // 2^52, NaN, inf
        const double t = static_cast<double>(static_cast<std::int64_t>(x));
        return t > x ? t - 1.0 : t;
    }
    double face(const Axis& axis, double index) const { return axis.origin + index * mSize; }

    std::array<Axis, 3> mAxes{};
    double mSize = 1, mMargin = 0, mReach = 0;
};

inline int VoxelLocator::axis(int a, double c, std::int32_t& first) const {
    // VoxelGrid::voxelsContaining's rule: candidates from floor(), each checked against the
    // exact box edges (faceOf() in voxel_grid.cpp: origin + index * size).
    const Axis& ax = mAxes[static_cast<std::size_t>(a)];
    const double rel = (c - ax.origin) / mSize;
    double lowest = floorOf(rel - mReach) - 1.0;
    double highest = floorOf(rel + mReach) + 1.0;
    // Written so that NaN fails too; clamping before the cast keeps huge or infinite c defined.
    if (!(highest >= 0.0 && lowest <= ax.count - 1.0)) return 0;
    // Neither is NaN here: std::max/min (maxsd, minsd), not fmax()/fmin() (library calls).
    lowest = std::max(lowest, 0.0);
    highest = std::min(highest, ax.count - 1.0);
    int n = 0;
    const auto last = static_cast<std::int32_t>(highest);
    auto k = static_cast<std::int32_t>(lowest);
    // Voxel k's upper face is voxel k + 1's lower one: the same double (k + 1.0 is exact).
    double lower = face(ax, k);
    for (; k <= last; ++k) {
        const double upper = face(ax, k + 1.0);
        const double lo = lower - mMargin;
        const double hi = upper + mMargin;
        lower = upper;
        const bool holds = mMargin > 0.0 ? (lo <= c && c <= hi) : (lo <= c && c < hi);
        if (!holds) continue;
        if (n == 2) throw std::logic_error("VoxelGrid: a point in 3 voxels along one axis");
        if (n == 0) first = k;
        ++n;
    }
    return n;
}

inline int VoxelLocator::locate(const float p[3], VoxelKey out[8]) const {
    std::int32_t x = 0, y = 0, z = 0;
    const int nx = axis(0, p[0], x);
    if (nx == 0) return 0;
    const int ny = axis(1, p[1], y);
    if (ny == 0) return 0;
    const int nz = axis(2, p[2], z);
    int n = 0;
    for (std::int32_t a = 0; a < nx; ++a)
        for (std::int32_t b = 0; b < ny; ++b)
            for (std::int32_t c = 0; c < nz; ++c) out[n++] = VoxelKey{x + a, y + b, z + c};
    return n;
}

} // namespace rf
