/// @file
/// @brief The big-voxel grid (seed §4.3.2): which voxels' boxes hold a point.
#include "operators/voxels/voxel_grid.h"

#include <cmath>
#include <stdexcept>

namespace rf {

namespace {

// Both box edges come from this one expression, so voxel k's max and voxel k+1's min are the
// same double and a point on the shared face is judged identically from both sides.
// VoxelLocator::face() is the same expression.
double faceOf(const VoxelGrid& grid, int axis, double index) {
    return grid.origin[static_cast<std::size_t>(axis)] + index * grid.sizeMeters;
}

// Checked by every VoxelLocator (so on every voxelsContaining() query): it keeps out[] within
// its 2 or 8 slots.
void checkGrid(const VoxelGrid& grid) {
    if (!(grid.sizeMeters > 0.0) || !std::isfinite(grid.sizeMeters))
        throw std::invalid_argument("VoxelGrid: size " + std::to_string(grid.sizeMeters) +
                                    " m must be a finite number > 0");
    if (!(grid.overlapMeters >= 0.0 && grid.overlapMeters < grid.sizeMeters / 2))
        throw std::invalid_argument("VoxelGrid: overlap " + std::to_string(grid.overlapMeters) +
                                    " m must be >= 0 and < size / 2 = " +
                                    std::to_string(grid.sizeMeters / 2) + " m");
    for (std::int32_t count : grid.counts)
        if (count < 1)
            throw std::invalid_argument("VoxelGrid: count " + std::to_string(count) +
                                        " must be >= 1");
}

} // namespace

std::string VoxelKey::name() const {
    return "voxel_" + std::to_string(x) + "_" + std::to_string(y) + "_" + std::to_string(z);
}

VoxelLocator::VoxelLocator(const VoxelGrid& grid) {
    checkGrid(grid);
    for (std::size_t a = 0; a < 3; ++a) mAxes[a] = Axis{grid.origin[a], double(grid.counts[a])};
    mSize = grid.sizeMeters;
    mMargin = grid.overlapMeters;
    mReach = grid.overlapMeters / grid.sizeMeters;
}

int VoxelGrid::voxelsContaining(const float p[3], VoxelKey out[8]) const {
    return VoxelLocator(*this).locate(p, out);
}

bool VoxelGrid::ownerOf(const float p[3], VoxelKey& out) const {
    checkGrid(*this);
    VoxelGrid own = *this;
    own.overlapMeters = 0.0;  // half-open own boxes
    const VoxelLocator locator(own);
    std::int32_t x = 0, y = 0, z = 0;
    if (locator.axis(0, p[0], x) == 0 || locator.axis(1, p[1], y) == 0 ||
        locator.axis(2, p[2], z) == 0)
        return false;
    out = VoxelKey{x, y, z};
    return true;
}

Box3 VoxelGrid::ownBox(const VoxelKey& key) const {
    const double index[3] = {static_cast<double>(key.x), static_cast<double>(key.y),
                             static_cast<double>(key.z)};
    Box3 box;
    for (int a = 0; a < 3; ++a) {
        box.min[static_cast<std::size_t>(a)] = faceOf(*this, a, index[a]);
        box.max[static_cast<std::size_t>(a)] = faceOf(*this, a, index[a] + 1.0);
    }
    return box;
}

Box3 VoxelGrid::extendedBox(const VoxelKey& key) const {
    Box3 box = ownBox(key);
    for (std::size_t a = 0; a < 3; ++a) {
        box.min[a] -= overlapMeters;
        box.max[a] += overlapMeters;
    }
    return box;
}

} // namespace rf
