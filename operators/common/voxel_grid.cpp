/// @file
/// @brief The big-voxel grid (seed §4.3.2): which voxels' boxes hold a point.
#include "operators/common/voxel_grid.h"

#include <cmath>
#include <stdexcept>

namespace rf {

namespace {

// Both box edges come from this one expression, so voxel k's max and voxel k+1's min are the
// same double and a point on the shared face is judged identically from both sides.
double faceOf(const VoxelGrid& grid, int axis, double index) {
    return grid.origin[static_cast<std::size_t>(axis)] + index * grid.sizeMeters;
}

// The indices along one axis whose interval holds c: [lo - margin, hi + margin] closed when
// margin > 0, [lo, hi) when margin == 0. Candidates come from floor(), then each is checked
// against the exact box edges, so the answer agrees with ownBox()/extendedBox() bit for bit.
int axisIndices(const VoxelGrid& grid, int axis, double c, double margin, std::int32_t out[2]) {
    const double count = grid.counts[static_cast<std::size_t>(axis)];
    const double rel = (c - grid.origin[static_cast<std::size_t>(axis)]) / grid.sizeMeters;
    const double reach = margin / grid.sizeMeters;
    double first = std::floor(rel - reach) - 1.0;
    double last = std::floor(rel + reach) + 1.0;
    // Written so that NaN fails too; clamping before the cast keeps huge or infinite c defined.
    if (!(last >= 0.0 && first <= count - 1.0)) return 0;
    first = std::fmax(first, 0.0);
    last = std::fmin(last, count - 1.0);
    int n = 0;
    for (auto k = static_cast<std::int32_t>(first); k <= static_cast<std::int32_t>(last); ++k) {
        const double lo = faceOf(grid, axis, k) - margin;
        const double hi = faceOf(grid, axis, k + 1.0) + margin;
        const bool holds = margin > 0.0 ? (lo <= c && c <= hi) : (lo <= c && c < hi);
        if (!holds) continue;
        if (n == 2) throw std::logic_error("VoxelGrid: a point in 3 voxels along one axis");
        out[n++] = k;
    }
    return n;
}

// Checked on every query: it costs three comparisons and keeps out[] within its 2 or 8 slots.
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

int VoxelGrid::voxelsContaining(const float p[3], VoxelKey out[8]) const {
    checkGrid(*this);
    std::int32_t xs[2], ys[2], zs[2];
    const int nx = axisIndices(*this, 0, p[0], overlapMeters, xs);
    if (nx == 0) return 0;
    const int ny = axisIndices(*this, 1, p[1], overlapMeters, ys);
    if (ny == 0) return 0;
    const int nz = axisIndices(*this, 2, p[2], overlapMeters, zs);
    int n = 0;
    for (int a = 0; a < nx; ++a)
        for (int b = 0; b < ny; ++b)
            for (int c = 0; c < nz; ++c) out[n++] = VoxelKey{xs[a], ys[b], zs[c]};
    return n;
}

bool VoxelGrid::ownerOf(const float p[3], VoxelKey& out) const {
    checkGrid(*this);
    std::int32_t xs[2], ys[2], zs[2];
    if (axisIndices(*this, 0, p[0], 0.0, xs) == 0 || axisIndices(*this, 1, p[1], 0.0, ys) == 0 ||
        axisIndices(*this, 2, p[2], 0.0, zs) == 0)
        return false;
    out = VoxelKey{xs[0], ys[0], zs[0]};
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
