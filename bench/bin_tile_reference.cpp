/// @file
/// @brief binTile() as it was before it was made faster (HEAD 9eaa516: two passes with a
/// std::map lookup per point, VoxelGrid::voxelsContaining() twice per point, gridNormal() with
/// a call per neighbour, packNormal() with library fmin, fmax, lround), copied verbatim into
/// its own namespace (gridNormal and packNormal renamed, so that argument-dependent lookup does
/// not find rf's), so rangeflow-bin-bench can time both kernels on the same tiles in one
/// process and check that they return the same bytes.
#include "bench/bin_tile_reference.h"

#include <cmath>
#include <map>
#include <stdexcept>
#include <string>

namespace rf::bench {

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

int voxelsContaining(const VoxelGrid& grid, const float p[3], VoxelKey out[8]) {
    checkGrid(grid);
    std::int32_t xs[2], ys[2], zs[2];
    const int nx = axisIndices(grid, 0, p[0], grid.overlapMeters, xs);
    if (nx == 0) return 0;
    const int ny = axisIndices(grid, 1, p[1], grid.overlapMeters, ys);
    if (ny == 0) return 0;
    const int nz = axisIndices(grid, 2, p[2], grid.overlapMeters, zs);
    int n = 0;
    for (int a = 0; a < nx; ++a)
        for (int b = 0; b < ny; ++b)
            for (int c = 0; c < nz; ++c) out[n++] = VoxelKey{xs[a], ys[b], zs[c]};
    return n;
}

using Vec = std::array<double, 3>;

Vec at(const float* p) { return {p[0], p[1], p[2]}; }
Vec minus(const Vec& a, const Vec& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot(const Vec& a, const Vec& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/// The pixel at (i, stored row s), if it is a return within `reach` of `centre`.
bool neighbour(const ImageTile& tile, int s, std::int64_t i, const Vec& centre, double reach,
               Vec& out) {
    if (s < 0 || s >= tile.storedRows() || i < 0 || i >= tile.width()) return false;
    const float* p = tile.storedRow(s) + 3 * i;
    if (!isReturn(p)) return false;
    out = at(p);
    const Vec d = minus(out, centre);
    return dot(d, d) <= reach * reach;
}

/// Central difference if both sides exist, else one-sided; false if neither does.
bool difference(bool hasBefore, const Vec& before, bool hasAfter, const Vec& after,
                const Vec& centre, Vec& out) {
    if (hasBefore && hasAfter) out = minus(after, before);
    else if (hasAfter) out = minus(after, centre);
    else if (hasBefore) out = minus(centre, before);
    else return false;
    return true;
}

std::array<double, 3> originalGridNormal(const ImageTile& tile, int r, std::int64_t i,
                                         double reach) {
    const int s = tile.haloAbove() + r;
    const float* p = tile.storedRow(s) + 3 * i;
    if (!isReturn(p)) return {0, 0, 0};
    const Vec centre = at(p);
    Vec left{}, right{}, up{}, down{}, du{}, dv{};
    const bool hasLeft = neighbour(tile, s, i - 1, centre, reach, left);
    const bool hasRight = neighbour(tile, s, i + 1, centre, reach, right);
    const bool hasUp = neighbour(tile, s - 1, i, centre, reach, up);
    const bool hasDown = neighbour(tile, s + 1, i, centre, reach, down);
    if (!difference(hasLeft, left, hasRight, right, centre, du) ||
        !difference(hasUp, up, hasDown, down, centre, dv))
        return {0, 0, 0};
    Vec n{du[1] * dv[2] - du[2] * dv[1], du[2] * dv[0] - du[0] * dv[2],
          du[0] * dv[1] - du[1] * dv[0]};
    const double length = std::sqrt(dot(n, n));
    if (!(length > 0) || !std::isfinite(length)) return {0, 0, 0};
    const double sign = dot(n, minus(tile.scan().scanner, centre)) < 0 ? -1.0 : 1.0;
    for (double& c : n) c *= sign / length;
    return n;
}

std::array<std::int16_t, 3> originalPackNormal(const std::array<double, 3>& n) {
    std::array<std::int16_t, 3> packed{};
    for (std::size_t a = 0; a < 3; ++a)
        packed[a] = static_cast<std::int16_t>(
            std::lround(std::fmax(-1.0, std::fmin(1.0, n[a])) * 32767.0));
    return packed;
}

} // namespace

std::vector<std::pair<VoxelKey, std::vector<ShardPoint>>> binTileOriginal(
    const ImageTile& tile, const VoxelGrid& grid, BinCounts* counts, double normalReach,
    std::vector<ShardPoint>* outside) {
    const auto width = static_cast<std::size_t>(tile.width());
    VoxelKey keys[8];
    // Two passes, counting then filling, so each piece's vector is allocated once at its exact
    // size: workingBytes() and the pieces' bytes() then tell the budget the truth.
    std::map<VoxelKey, std::size_t> sizes;
    BinCounts seen;
    for (int r = 0; r < tile.rowCount(); ++r) {
        const float* row = tile.row(r);
        for (std::size_t i = 0; i < width; ++i) {
            const float* p = row + 3 * i;
            if (!isReturn(p)) continue;
            ++seen.returns;
            const int n = voxelsContaining(grid, p, keys);
            if (n == 0) ++seen.outside;
            seen.binned += static_cast<std::uint64_t>(n);
            for (int k = 0; k < n; ++k) ++sizes[keys[k]];
        }
    }
    if (counts) *counts = seen;
    if (outside) outside->reserve(static_cast<std::size_t>(seen.outside));

    std::vector<std::pair<VoxelKey, std::vector<ShardPoint>>> pieces;
    pieces.reserve(sizes.size());
    std::map<VoxelKey, std::vector<ShardPoint>*> slots;
    for (const auto& [key, size] : sizes) {
        pieces.emplace_back(key, std::vector<ShardPoint>());
        pieces.back().second.reserve(size);
        slots.emplace_hint(slots.end(), key, &pieces.back().second);
    }
    for (int r = 0; r < tile.rowCount(); ++r) {
        const float* row = tile.row(r);
        const float* levels = tile.intensityRow(r);
        const auto j = static_cast<std::int32_t>(tile.firstRow() + r);
        for (std::size_t i = 0; i < width; ++i) {
            const float* p = row + 3 * i;
            if (!isReturn(p)) continue;
            const int n = voxelsContaining(grid, p, keys);
            if (n == 0 && !outside) continue;
            const auto normal = originalPackNormal(
                originalGridNormal(tile, r, static_cast<std::int64_t>(i), normalReach));
            const std::uint16_t level = levels ? packIntensity(levels[i]) : 0;
            if (n == 0)
                outside->push_back(ShardPoint{static_cast<std::int32_t>(i), j, p[0], p[1], p[2],
                                              normal[0], normal[1], normal[2], level});
            for (int k = 0; k < n; ++k)
                slots.find(keys[k])->second->push_back(ShardPoint{static_cast<std::int32_t>(i), j,
                                                                  p[0], p[1], p[2], normal[0],
                                                                  normal[1], normal[2], level});
        }
    }
    return pieces;
}

} // namespace rf::bench
