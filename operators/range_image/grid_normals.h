/// @file
/// @brief Surface normals of a range image from its (i, j) grid: the cross product of the
/// horizontal and vertical differences between neighbouring returns, oriented towards the
/// scanner. Computed on the whole image (with halo rows at tile borders) before binning, so a
/// point's normal is the same in every voxel that holds it: merge's seams depend on that.
#pragma once

#include "operators/range_image/range_image.h"

#include <array>
#include <cmath>
#include <cstdint>

namespace rf {

/// Neighbours farther than this from the centre (m) are a depth edge, not surface: the default
/// of bin_to_voxel's normal_reach.
inline constexpr double kDefaultNormalReach = 0.1;

/// The unit normal at own pixel (i, r) of `tile` (r in [0, rowCount()); rows r - 1 and r + 1 are
/// read when the tile stores them, as halo or own rows), or (0, 0, 0) when it has no return or
/// lacks a usable neighbour along a row or a column. Along each axis the difference is central
/// where both neighbours are returns within `reach` of the centre, else one-sided. Around a full
/// panorama (ScanInfo::wrapsAround) column 0's left neighbour is column width − 1 and the other
/// way round; else those columns have a neighbour on one side only. Oriented so
/// that n · (scanner − p) > 0. Computed in double, in a fixed order.
std::array<double, 3> gridNormal(const ImageTile& tile, int r, std::int64_t i, double reach);

/// n × 32767 rounded, for ShardPoint's compact normal; (0, 0, 0) stays (0, 0, 0).
std::array<std::int16_t, 3> packNormal(const std::array<double, 3>& n);

/// gridNormal() along one own row, for many pixels: the rows, sizes and scanner are looked up
/// once, the per-pixel work is inline. at(i) == gridNormal(tile, r, i, reach) bit for bit: the
/// same doubles, the same operations in the same order (gridNormal() is RowNormals::at()).
class RowNormals {
public:
    /// Own row r of `tile` (r in [0, rowCount())), which must outlive this.
    RowNormals(const ImageTile& tile, int r, double reach);

    [[gnu::always_inline]] std::array<double, 3> at(std::int64_t i) const;

private:
    const float* mRow;    ///< the stored row
    const float* mAbove;  ///< the stored row above, or null
    const float* mBelow;  ///< the stored row below, or null
    const float* mLeftOfFirst;   ///< column 0's left neighbour: the last column, or null
    const float* mRightOfLast;   ///< the last column's right neighbour: column 0, or null
    std::int64_t mWidth;
    double mReachSquared;
    std::array<double, 3> mScanner;
};

/// packNormal(), inline: the same clamp and the same rounding (half away from zero, as lround)
/// without the library calls.
std::array<std::int16_t, 3> packNormalInline(const std::array<double, 3>& n);

inline std::array<double, 3> RowNormals::at(std::int64_t i) const {
    const float* p = mRow + 3 * i;
    if (!isReturn(p)) return {0, 0, 0};
    const double cx = p[0], cy = p[1], cz = p[2];
    // A neighbour counts if it is a return within reach of the centre: |q - centre|^2, summed
    // x, y, z, <= reach * reach.
    const auto near = [&](const float* q, double& x, double& y, double& z) {
        if (!isReturn(q)) return false;
        x = q[0];
        y = q[1];
        z = q[2];
        const double dx = x - cx, dy = y - cy, dz = z - cz;
        return dx * dx + dy * dy + dz * dz <= mReachSquared;
    };
    double lx = 0, ly = 0, lz = 0, rx = 0, ry = 0, rz = 0;
    double ux = 0, uy = 0, uz = 0, bx = 0, by = 0, bz = 0;
    const float* left = i > 0 ? p - 3 : mLeftOfFirst;
    const float* right = i + 1 < mWidth ? p + 3 : mRightOfLast;
    const bool hasLeft = left && near(left, lx, ly, lz);
    const bool hasRight = right && near(right, rx, ry, rz);
    const bool hasUp = mAbove && near(mAbove + 3 * i, ux, uy, uz);
    const bool hasDown = mBelow && near(mBelow + 3 * i, bx, by, bz);
    // Central difference if both sides exist, else one-sided.
    double du0 = 0, du1 = 0, du2 = 0, dv0 = 0, dv1 = 0, dv2 = 0;
    if (hasLeft && hasRight) {
        du0 = rx - lx, du1 = ry - ly, du2 = rz - lz;
    } else if (hasRight) {
        du0 = rx - cx, du1 = ry - cy, du2 = rz - cz;
    } else if (hasLeft) {
        du0 = cx - lx, du1 = cy - ly, du2 = cz - lz;
    } else {
        return {0, 0, 0};
    }
    if (hasUp && hasDown) {
        dv0 = bx - ux, dv1 = by - uy, dv2 = bz - uz;
    } else if (hasDown) {
        dv0 = bx - cx, dv1 = by - cy, dv2 = bz - cz;
    } else if (hasUp) {
        dv0 = cx - ux, dv1 = cy - uy, dv2 = cz - uz;
    } else {
        return {0, 0, 0};
    }
    std::array<double, 3> n{du1 * dv2 - du2 * dv1, du2 * dv0 - du0 * dv2, du0 * dv1 - du1 * dv0};
    const double length = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (!(length > 0) || !std::isfinite(length)) return {0, 0, 0};
    const double towards = n[0] * (mScanner[0] - cx) + n[1] * (mScanner[1] - cy) +
                           n[2] * (mScanner[2] - cz);
    const double sign = towards < 0 ? -1.0 : 1.0;
    for (double& c : n) c *= sign / length;
    return n;
}

inline std::array<std::int16_t, 3> packNormalInline(const std::array<double, 3>& n) {
    std::array<std::int16_t, 3> packed{};
    for (std::size_t a = 0; a < 3; ++a) {
        // fmax(-1, fmin(1, c)): NaN becomes 1.
        double c = n[a];
        c = c <= 1.0 ? c : 1.0;
        c = c >= -1.0 ? c : -1.0;
        const double v = c * 32767.0;
        // lround(v) for |v| <= 32767: truncate, then one away from zero if the rest is at
        // least a half (the rest v - t is exact). Without branches: the rest's side is a coin
        // toss per component.
        const auto t = static_cast<std::int32_t>(v);
        const double rest = v - static_cast<double>(t);
        packed[a] = static_cast<std::int16_t>(t + static_cast<std::int32_t>(rest >= 0.5) -
                                              static_cast<std::int32_t>(rest <= -0.5));
    }
    return packed;
}

} // namespace rf
