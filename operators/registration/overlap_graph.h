/// @file
/// @brief Which scans to align: the overlap graph of their coarse occupancy (seed §3.3.3: "each
/// pair consists of two adjacent and overlapping range images"). A scan occupies the cells of a
/// coarse grid (about a metre) that hold any of its returns under its pose; two scans overlap by
/// the cells they share (to within a cell) over the cells of the smaller one, so a small scan
/// inside a large one overlaps it fully.
#pragma once

#include "operators/registration/point_samples.h"

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace rf {

/// The occupied cells of one scan: sorted, unique cell keys.
using CellSet = std::vector<std::uint64_t>;

/// The key of the cell of a grid of `cellSize` metres (origin at 0) holding p. Cells within
/// ±2^20 of the origin on every axis (a thousand kilometres at 1 m).
/// @throw std::invalid_argument if cellSize is not positive or p is beyond that range.
std::uint64_t cellKey(double x, double y, double z, double cellSize);

/// The centre of the cell `key` names.
Eigen::Vector3d cellCentre(std::uint64_t key, double cellSize);

/// The cells that hold a point of `samples` mapped by `pose`. @throw as cellKey().
CellSet occupiedCells(const PointSamples& samples, const RigidMotion& pose, double cellSize);

/// The cells that hold the centre of a cell of `cells` mapped by `motion`: the occupancy of a
/// scan moved by `motion`, to within a cell. @throw as cellKey().
CellSet movedCells(const CellSet& cells, double cellSize, const RigidMotion& motion);

/// A scan's occupancy built as its returns stream by: every return within `range` of the scanner
/// marks its cell. Bounded by the cells a ball of that radius can hold, whatever the scan's size.
class OccupancyGrid {
public:
    /// @throw std::invalid_argument unless cellSize and range are positive.
    OccupancyGrid(double cellSize, std::array<double, 3> scanner, double range);
    /// Marks p's cell, if p is within range of the scanner.
    void add(const float* p);
    /// Folds the cells marked since the last call into the set (call after each tile).
    void flush();
    /// The occupied cells (after a flush()).
    const CellSet& cells() const { return mCells; }
    double cellSize() const { return mCellSize; }
    /// Cells a ball of radius `range` can touch: the most cells() may hold.
    static std::size_t mostCells(double cellSize, double range);

private:
    double mCellSize;
    std::array<double, 3> mScanner;
    double mRangeSquared;
    CellSet mCells;
    std::vector<std::uint64_t> mPending;
};

/// The fraction of the smaller set's cells that the other set occupies, or one of their 26
/// neighbours: a surface that lies on a cell boundary (the ground at z = 0) falls in either
/// layer as noise and small misalignments have it, and counts as shared all the same. 0 when
/// either set is empty.
double overlapFraction(const CellSet& a, const CellSet& b);

struct OverlapPair {
    std::size_t first = 0, second = 0;  ///< scan indices, first < second
    double overlap = 0;
};

/// Every pair (i, j), i < j, of the scans' cells with overlapFraction >= minOverlap, ordered by
/// (i, j).
std::vector<OverlapPair> overlappingPairs(const std::vector<CellSet>& cells, double minOverlap);

/// Which of `scans` scans the pairs joined so far connect (union–find): each group is named by
/// its lowest index.
class JoinedScans {
public:
    explicit JoinedScans(std::size_t scans);
    /// Joins the groups of a and b; false when they were one group already.
    bool join(std::size_t a, std::size_t b);
    /// The lowest index of k's group.
    std::size_t root(std::size_t k);

private:
    std::vector<std::size_t> mParent;
};

/// The connected components of `scans` nodes joined by `edges`: each group's indices ascending,
/// groups ordered by their lowest index.
std::vector<std::vector<std::size_t>>
connectedGroups(std::size_t scans, const std::vector<std::pair<std::size_t, std::size_t>>& edges);

/// "{a, b, c} and {d, e}": the groups by scan name, for messages (long groups are shortened).
std::string describeGroups(const std::vector<std::vector<std::size_t>>& groups,
                           const std::vector<std::string>& names);

} // namespace rf
