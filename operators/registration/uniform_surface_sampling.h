/// @file
/// @brief A scan's dense ICP target: one oriented return per cell of a 3-D grid, bounded.
///
/// Normal-space samples (normal_space_sampling.h) are what a pair's source should be: few, and
/// spread over every direction the surfaces allow. As a target they fail at full resolution: at
/// 18000 columns 50,000 samples keep 0.4 % of a scan, and on the ground and the walls, most of
/// what two scans share, a source sample's nearest target sample lies metres away, beyond any
/// correspondence distance (inliers 0.01–0.04 on pairs 30° apart that share 53–76 % of their
/// coarse cells). A target must be where the scan saw surface, everywhere it saw it; it need not
/// be sparse, since only one scan's target is held at a time (register loads them in turn).
///
/// Selection: in every cell of `spacing` metres (the grid starts at the scanner) the return with
/// the lowest pixel index (row × width + column) is kept. When more than maxPoints cells are
/// held, the spacing doubles and each coarse cell keeps the lowest pixel of its fine cells' ones,
/// which is the lowest pixel of the coarse cell: the result is the one a sampler started at the
/// final spacing would give, so it does not depend on the tiling or on when the spacing grew.
/// Cell coordinates are floor((p − scanner) / spacing) per axis, each within ±2²⁰.
#pragma once

#include "operators/registration/point_samples.h"

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace rf {

struct UniformSurfaceSamplingSettings {
    double spacing = 0.05;           ///< m: the finest cell, where the scan is sparse enough
    /// Most points kept; the spacing grows to stay within it. A full-size scan of the ruin
    /// (18000 × 3200, subsampled by 2, within 40 m) holds 825,000 cells of 5 cm, 303,000 of
    /// 10 cm, 57,000 of 20 cm. The target's spacing is most of a pair's error there: 5 cm
    /// instead of 20 cm takes the ring of 16 from 2.7 to 1.1 mm worst and the ruin from 2.8 to
    /// 1.6 mm (bench/RESULTS.md, issue 13, session 16); its points cost 64 bytes each, loaded
    /// with their tree, one target at a time.
    std::size_t maxPoints = 1'200'000;
};

class UniformSurfaceSampler {
public:
    /// Bytes of one held cell (key, pixel, point, normal).
    static constexpr std::size_t kCellBytes = 40;

    /// @param scanner the scanner's position in the frame of the points offered.
    /// @throw std::invalid_argument if maxPoints is 0 or spacing is not positive and finite.
    UniformSurfaceSampler(std::string scan, std::array<double, 3> scanner,
                          const UniformSurfaceSamplingSettings& settings);

    /// A return with its unit normal. Pixels may come in any order; a cell keeps its lowest.
    /// Points farther than 2²⁰ cells from the scanner along an axis are not kept.
    void offer(std::uint64_t pixel, const float* point, const std::array<double, 3>& normal);
    /// Call after each tile: merges what was offered into the held cells once it is at least as
    /// many as them (and kLeastMerge), so pending cells stay below max(held, kLeastMerge) plus
    /// one tile's, and merging costs O(n log n) over the scan, not the held cells per tile.
    void flush();

    /// The selection in pixel order, in the frame of the points offered. Call once, last.
    PointSamples finish();

    /// The cell's size now (settings.spacing × 2^k).
    double spacing() const { return mSpacing; }
    std::size_t heldCells() const { return mHeld.size(); }
    std::size_t pendingCells() const { return mPending.size(); }
    /// Pending cells below which flush() does not merge.
    static constexpr std::size_t kLeastMerge = 65'536;
    /// Bytes held between tiles at most: maxPoints held cells and the pending ones.
    static std::size_t heldBytesBound(std::size_t maxPoints) {
        return (maxPoints + std::max(maxPoints, kLeastMerge)) * kCellBytes;
    }
    /// Bytes a tile of `points` may add to heldBytesBound() while it is offered and flushed: its
    /// pending cells, and the merged copy of the held and pending cells.
    static std::size_t flushBytesBound(std::size_t maxPoints, std::size_t points) {
        return (2 * points + maxPoints + std::max(maxPoints, kLeastMerge)) * kCellBytes;
    }

private:
    struct Cell {
        std::uint64_t key;
        std::uint64_t pixel;
        std::array<float, 3> point;
        std::array<float, 3> normal;
    };
    static_assert(sizeof(Cell) == kCellBytes);

    /// The cell key of `point` at the current spacing, or false when it is out of the grid.
    bool keyOf(const std::array<float, 3>& point, std::uint64_t& key) const;
    /// Sorts the pending cells into the held ones, keeping each cell's lowest pixel.
    void merge();
    /// Doubles the spacing until at most maxPoints cells are held.
    void coarsen();

    std::string mScan;
    std::array<double, 3> mScanner;
    UniformSurfaceSamplingSettings mSettings;
    double mSpacing;
    std::vector<Cell> mHeld;     ///< sorted by key, one per key
    std::vector<Cell> mPending;  ///< this tile's, in any order
};

} // namespace rf
