/// @file
/// @brief Overlap graph: coarse occupancy cells, overlap fractions, connected groups.
#include "operators/registration/overlap_graph.h"

#include <algorithm>
#include <array>
#include <iterator>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace rf {

namespace {

constexpr int kCellBits = 21;
constexpr double kCellOffset = double(1 << (kCellBits - 1));

std::uint64_t cellCoordinate(double value, double cellSize) {
    const double cell = std::floor(value / cellSize) + kCellOffset;
    if (!(cell >= 0 && cell < double(1 << kCellBits)))
        throw std::invalid_argument("occupiedCells: a point at " + std::to_string(value) +
                                    " m is beyond the grid's range");
    return static_cast<std::uint64_t>(cell);
}

// A key's cell coordinates (x, y, z), each in [0, 2^kCellBits).
std::array<std::uint64_t, 3> cellCoordinates(std::uint64_t key) {
    const std::uint64_t mask = (std::uint64_t{1} << kCellBits) - 1;
    return {(key >> (2 * kCellBits)) & mask, (key >> kCellBits) & mask, key & mask};
}

} // namespace

namespace {

void sortUnique(CellSet& cells) {
    std::sort(cells.begin(), cells.end());
    cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
}

} // namespace

std::uint64_t cellKey(double x, double y, double z, double cellSize) {
    if (!(cellSize > 0)) throw std::invalid_argument("cellKey: cellSize must be positive");
    return cellCoordinate(x, cellSize) << (2 * kCellBits) |
           cellCoordinate(y, cellSize) << kCellBits | cellCoordinate(z, cellSize);
}

Eigen::Vector3d cellCentre(std::uint64_t key, double cellSize) {
    const auto cell = cellCoordinates(key);
    const auto axis = [&](int a) {
        return (static_cast<double>(cell[static_cast<std::size_t>(a)]) - kCellOffset + 0.5) * cellSize;
    };
    return {axis(0), axis(1), axis(2)};
}

CellSet occupiedCells(const PointSamples& samples, const RigidMotion& pose, double cellSize) {
    CellSet cells;
    cells.reserve(samples.size());
    for (const Eigen::Vector3f& point : samples.points) {
        const Eigen::Vector4d p = pose * Eigen::Vector4d(point.x(), point.y(), point.z(), 1.0);
        cells.push_back(cellKey(p.x(), p.y(), p.z(), cellSize));
    }
    sortUnique(cells);
    cells.shrink_to_fit();
    return cells;
}

CellSet movedCells(const CellSet& cells, double cellSize, const RigidMotion& motion) {
    CellSet moved;
    moved.reserve(cells.size());
    for (std::uint64_t key : cells) {
        const Eigen::Vector3d c = cellCentre(key, cellSize);
        const Eigen::Vector4d p = motion * Eigen::Vector4d(c.x(), c.y(), c.z(), 1.0);
        moved.push_back(cellKey(p.x(), p.y(), p.z(), cellSize));
    }
    sortUnique(moved);
    return moved;
}

OccupancyGrid::OccupancyGrid(double cellSize, std::array<double, 3> scanner, double range)
    : mCellSize(cellSize), mScanner(scanner), mRangeSquared(range * range) {
    if (!(cellSize > 0) || !(range > 0))
        throw std::invalid_argument("OccupancyGrid: cellSize and range must be positive");
}

void OccupancyGrid::add(const float* p) {
    const double dx = p[0] - mScanner[0], dy = p[1] - mScanner[1], dz = p[2] - mScanner[2];
    if (dx * dx + dy * dy + dz * dz > mRangeSquared) return;
    const std::uint64_t key = cellKey(p[0], p[1], p[2], mCellSize);
    // Neighbouring pixels mostly share a cell: the pending list stays near the cells touched.
    if (mPending.empty() || mPending.back() != key) mPending.push_back(key);
}

void OccupancyGrid::flush() {
    if (mPending.empty()) return;
    sortUnique(mPending);
    CellSet merged;
    merged.reserve(mCells.size() + mPending.size());
    std::set_union(mCells.begin(), mCells.end(), mPending.begin(), mPending.end(),
                   std::back_inserter(merged));
    mCells = std::move(merged);
    mPending.clear();
}

std::size_t OccupancyGrid::mostCells(double cellSize, double range) {
    // The cells a ball of radius r meets lie within a ball of radius r + a cell diagonal.
    const double r = range / cellSize + std::sqrt(3.0);
    return static_cast<std::size_t>(std::ceil(4.0 / 3.0 * 3.14159265358979323846 * r * r * r));
}

double overlapFraction(const CellSet& a, const CellSet& b) {
    if (a.empty() || b.empty()) return 0;
    const CellSet& smaller = a.size() <= b.size() ? a : b;
    const CellSet& larger = a.size() <= b.size() ? b : a;
    const std::uint64_t one[3] = {std::uint64_t{1} << (2 * kCellBits),
                                  std::uint64_t{1} << kCellBits, 1};
    std::size_t shared = 0;
    for (std::uint64_t key : smaller) {
        bool isShared = false;
        // The cell or one of its 26 neighbours; cells at the grid's edge have no outer ones.
        for (int dx = -1; dx <= 1 && !isShared; ++dx)
            for (int dy = -1; dy <= 1 && !isShared; ++dy)
                for (int dz = -1; dz <= 1 && !isShared; ++dz) {
                    std::uint64_t neighbour = key;
                    const int steps[3] = {dx, dy, dz};
                    bool isInside = true;
                    for (int axis = 0; axis < 3; ++axis) {
                        const std::uint64_t coordinate =
                            (key / one[axis]) & ((std::uint64_t{1} << kCellBits) - 1);
                        if ((steps[axis] < 0 && coordinate == 0) ||
                            (steps[axis] > 0 && coordinate + 1 == (std::uint64_t{1} << kCellBits)))
                            isInside = false;
                        else if (steps[axis] < 0)
                            neighbour -= one[axis];
                        else if (steps[axis] > 0)
                            neighbour += one[axis];
                    }
                    isShared = isInside &&
                               std::binary_search(larger.begin(), larger.end(), neighbour);
                }
        shared += isShared;
    }
    return static_cast<double>(shared) / static_cast<double>(smaller.size());
}

namespace {

// The smallest box of cell coordinates holding a set's cells.
struct CellBounds {
    std::uint64_t low[3] = {~std::uint64_t{0}, ~std::uint64_t{0}, ~std::uint64_t{0}};
    std::uint64_t high[3] = {0, 0, 0};
};

CellBounds cellBounds(const CellSet& cells) {
    CellBounds bounds;
    for (const std::uint64_t key : cells) {
        const auto cell = cellCoordinates(key);
        for (std::size_t axis = 0; axis < 3; ++axis) {
            bounds.low[axis] = std::min(bounds.low[axis], cell[axis]);
            bounds.high[axis] = std::max(bounds.high[axis], cell[axis]);
        }
    }
    return bounds;
}

// Sets whose boxes are more than a cell apart share no cell nor neighbour: overlap 0.
bool mayShare(const CellBounds& a, const CellBounds& b) {
    for (int axis = 0; axis < 3; ++axis)
        if (a.low[axis] > b.high[axis] + 1 || b.low[axis] > a.high[axis] + 1) return false;
    return true;
}

} // namespace

std::vector<OverlapPair> overlappingPairs(const std::vector<CellSet>& cells, double minOverlap) {
    // The bounds spare the cell-by-cell count for pairs far apart: among the seed's 120 scans
    // most of the 7,140 pairs.
    std::vector<CellBounds> bounds;
    bounds.reserve(cells.size());
    for (const CellSet& set : cells) bounds.push_back(cellBounds(set));
    std::vector<OverlapPair> pairs;
    for (std::size_t i = 0; i < cells.size(); ++i)
        for (std::size_t j = i + 1; j < cells.size(); ++j) {
            if (cells[i].empty() || cells[j].empty() || !mayShare(bounds[i], bounds[j])) continue;
            const double overlap = overlapFraction(cells[i], cells[j]);
            if (overlap >= minOverlap && overlap > 0) pairs.push_back({i, j, overlap});
        }
    return pairs;
}

JoinedScans::JoinedScans(std::size_t scans) : mParent(scans) {
    std::iota(mParent.begin(), mParent.end(), std::size_t{0});
}

std::size_t JoinedScans::root(std::size_t k) {
    while (mParent[k] != k) k = mParent[k] = mParent[mParent[k]];
    return k;
}

bool JoinedScans::join(std::size_t a, std::size_t b) {
    const std::size_t ra = root(a), rb = root(b);
    if (ra == rb) return false;
    // The lower root stays, so every root is its group's lowest index.
    mParent[std::max(ra, rb)] = std::min(ra, rb);
    return true;
}

std::vector<std::vector<std::size_t>>
connectedGroups(std::size_t scans, const std::vector<std::pair<std::size_t, std::size_t>>& edges) {
    JoinedScans joined(scans);
    for (const auto& [a, b] : edges) joined.join(a, b);
    // Roots are each group's lowest index, so visiting scans in order orders the groups.
    std::vector<std::vector<std::size_t>> groups;
    std::vector<std::size_t> groupOfRoot(scans, scans);
    for (std::size_t k = 0; k < scans; ++k) {
        const std::size_t root = joined.root(k);
        if (groupOfRoot[root] == scans) {
            groupOfRoot[root] = groups.size();
            groups.emplace_back();
        }
        groups[groupOfRoot[root]].push_back(k);
    }
    return groups;
}

std::string describeGroups(const std::vector<std::vector<std::size_t>>& groups,
                           const std::vector<std::string>& names) {
    constexpr std::size_t kShown = 8;
    std::string text;
    for (std::size_t g = 0; g < groups.size(); ++g) {
        text += g == 0 ? "" : g + 1 == groups.size() ? " and " : ", ";
        text += "{";
        for (std::size_t k = 0; k < groups[g].size() && k < kShown; ++k)
            text += (k ? ", " : "") + names[groups[g][k]];
        if (groups[g].size() > kShown)
            text += ", ... (" + std::to_string(groups[g].size()) + " scans)";
        text += "}";
    }
    return text;
}

} // namespace rf
