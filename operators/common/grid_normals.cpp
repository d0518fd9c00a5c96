/// @file
/// @brief gridNormal: differences between grid neighbours, crossed.
#include "operators/common/grid_normals.h"

#include <cmath>

namespace rf {

namespace {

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

} // namespace

std::array<double, 3> gridNormal(const ImageTile& tile, int r, std::int64_t i, double reach) {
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

std::array<std::int16_t, 3> packNormal(const std::array<double, 3>& n) {
    std::array<std::int16_t, 3> packed{};
    for (std::size_t a = 0; a < 3; ++a)
        packed[a] = static_cast<std::int16_t>(std::lround(std::fmax(-1.0, std::fmin(1.0, n[a])) * 32767.0));
    return packed;
}

} // namespace rf
