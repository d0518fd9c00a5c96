/// @file
/// @brief gridNormal: differences between grid neighbours, crossed.
#include "operators/range_image/grid_normals.h"

#include <cmath>

namespace rf {

RowNormals::RowNormals(const ImageTile& tile, int r, double reach)
    : mWidth(tile.width()), mReachSquared(reach * reach), mScanner(tile.scan().scanner) {
    const int s = tile.haloAbove() + r;
    mRow = tile.storedRow(s);
    mAbove = s - 1 >= 0 ? tile.storedRow(s - 1) : nullptr;
    mBelow = s + 1 < tile.storedRows() ? tile.storedRow(s + 1) : nullptr;
    const bool wraps = tile.scan().wrapsAround();
    mLeftOfFirst = wraps ? mRow + 3 * (mWidth - 1) : nullptr;
    mRightOfLast = wraps ? mRow : nullptr;
}

std::array<double, 3> gridNormal(const ImageTile& tile, int r, std::int64_t i, double reach) {
    return RowNormals(tile, r, reach).at(i);
}

std::array<std::int16_t, 3> packNormal(const std::array<double, 3>& n) {
    return packNormalInline(n);
}

} // namespace rf
