/// @file
/// @brief The dense target: lowest pixel per grid cell, merged tile by tile, coarsened to a bound.
#include "operators/registration/uniform_surface_sampling.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace rf {

namespace {

constexpr int kAxisBits = 21;
constexpr std::int64_t kAxisHalf = std::int64_t{1} << (kAxisBits - 1);

} // namespace

UniformSurfaceSampler::UniformSurfaceSampler(std::string scan, std::array<double, 3> scanner,
                                             const UniformSurfaceSamplingSettings& settings)
    : mScan(std::move(scan)), mScanner(scanner), mSettings(settings), mSpacing(settings.spacing) {
    if (settings.maxPoints == 0)
        throw std::invalid_argument("UniformSurfaceSampler: maxPoints must be at least 1");
    if (!(settings.spacing > 0) || !std::isfinite(settings.spacing))
        throw std::invalid_argument("UniformSurfaceSampler: spacing must be positive");
}

bool UniformSurfaceSampler::keyOf(const std::array<float, 3>& point, std::uint64_t& key) const {
    key = 0;
    for (std::size_t a = 0; a < 3; ++a) {
        const double cell = std::floor((point[a] - mScanner[a]) / mSpacing);
        if (!(cell >= -static_cast<double>(kAxisHalf) && cell < static_cast<double>(kAxisHalf)))
            return false;
        key = key << kAxisBits | static_cast<std::uint64_t>(static_cast<std::int64_t>(cell) +
                                                           kAxisHalf);
    }
    return true;
}

void UniformSurfaceSampler::offer(std::uint64_t pixel, const float* point,
                                  const std::array<double, 3>& normal) {
    Cell cell{0, pixel, {point[0], point[1], point[2]},
              {static_cast<float>(normal[0]), static_cast<float>(normal[1]),
               static_cast<float>(normal[2])}};
    if (!keyOf(cell.point, cell.key)) return;
    // Neighbouring pixels of a row mostly share a cell: of two in a row, the one offered first
    // is kept when its pixel is lower, which is what the merge would keep, without sorting both.
    if (!mPending.empty() && mPending.back().key == cell.key) {
        if (cell.pixel < mPending.back().pixel) mPending.back() = cell;
        return;
    }
    mPending.push_back(cell);
}

namespace {

bool byKeyThenPixel(const auto& a, const auto& b) {
    return a.key != b.key ? a.key < b.key : a.pixel < b.pixel;
}

// Keeps the first of each run of equal keys (the lowest pixel, the cells being sorted).
template <class Cells> void keepFirstPerKey(Cells& cells) {
    cells.erase(std::unique(cells.begin(), cells.end(),
                            [](const auto& a, const auto& b) { return a.key == b.key; }),
                cells.end());
}

} // namespace

void UniformSurfaceSampler::flush() {
    // Merging costs what is held: only once the pending cells are as many, so a scan's merges
    // cost about as much as sorting its cells once, not the held cells once per tile.
    if (mPending.size() < std::max(mHeld.size(), kLeastMerge)) return;
    merge();
}

void UniformSurfaceSampler::merge() {
    if (mPending.empty()) return;
    std::sort(mPending.begin(), mPending.end(), byKeyThenPixel<Cell, Cell>);
    keepFirstPerKey(mPending);
    std::vector<Cell> merged;
    merged.reserve(mHeld.size() + mPending.size());
    std::merge(mHeld.begin(), mHeld.end(), mPending.begin(), mPending.end(),
               std::back_inserter(merged), byKeyThenPixel<Cell, Cell>);
    keepFirstPerKey(merged);
    mHeld = std::move(merged);
    mPending.clear();
    mPending.shrink_to_fit();
    coarsen();
}

void UniformSurfaceSampler::coarsen() {
    while (mHeld.size() > mSettings.maxPoints) {
        mSpacing *= 2;
        std::size_t out = 0;
        for (const Cell& c : mHeld) {
            Cell moved = c;
            // A point inside the grid at the fine spacing is inside it at the coarse one.
            keyOf(moved.point, moved.key);
            mHeld[out++] = moved;
        }
        std::sort(mHeld.begin(), mHeld.end(), byKeyThenPixel<Cell, Cell>);
        keepFirstPerKey(mHeld);
    }
}

PointSamples UniformSurfaceSampler::finish() {
    merge();
    std::sort(mHeld.begin(), mHeld.end(),
              [](const Cell& a, const Cell& b) { return a.pixel < b.pixel; });
    PointSamples samples;
    samples.scan = mScan;
    samples.scanner = mScanner;
    samples.points.reserve(mHeld.size());
    samples.normals.reserve(mHeld.size());
    for (const Cell& c : mHeld) {
        samples.points.emplace_back(c.point[0], c.point[1], c.point[2]);
        samples.normals.emplace_back(c.normal[0], c.normal[1], c.normal[2]);
    }
    mHeld.clear();
    mHeld.shrink_to_fit();
    return samples;
}

} // namespace rf
