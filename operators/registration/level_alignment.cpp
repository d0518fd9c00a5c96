/// @file
/// @brief The level scanner's 4-DoF search: footprint cross-correlation by FFT over every yaw,
/// direct refinement of the best yaws, z from the heights of the up-facing samples.
#include "operators/registration/level_alignment.h"

#include <Eigen/Geometry>
#include <unsupported/Eigen/FFT>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdint>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

namespace rf {

namespace {

using Complex = std::complex<float>;

struct Point2 {
    double x = 0, y = 0;
};

// A sample on a vertical surface, weighted by how tall that surface is where it stands.
struct WallPoint {
    double x = 0, y = 0;
    float weight = 1;
};

constexpr double kExtentCellM = 0.5;
constexpr double kMaxWeightM = 8.0;

// The samples on vertical surfaces at least minHeight tall where they stand (the vertical extent
// of the wall samples in their cell of kExtentCellM, in the scan's own frame), weighted by that
// extent up to kMaxWeightM. A footprint of plain occupancy is ruled by long low lines, the risers
// of steps and kerbs, which match each other turned by 90° as well as in place: on the temple a
// quarter turn that puts both scanners together scored 3 times the truth. Columns and walls, tall,
// say where the scan is.
std::vector<WallPoint> wallPoints(const PointSamples& samples, double maxNormalZ,
                                  double minHeight) {
    std::vector<std::size_t> walls;
    for (std::size_t i = 0; i < samples.size(); ++i)
        if (std::abs(samples.normals[i].z()) < maxNormalZ) walls.push_back(i);
    struct Extent {
        std::int64_t x, y;
        float low, high;
    };
    std::vector<Extent> cells;
    cells.reserve(walls.size());
    const auto cellOf = [&](std::size_t i) {
        return std::pair<std::int64_t, std::int64_t>{
            static_cast<std::int64_t>(std::floor(samples.points[i].x() / kExtentCellM)),
            static_cast<std::int64_t>(std::floor(samples.points[i].y() / kExtentCellM))};
    };
    for (const std::size_t i : walls) {
        const auto [x, y] = cellOf(i);
        cells.push_back({x, y, samples.points[i].z(), samples.points[i].z()});
    }
    const auto byCell = [](const Extent& a, const Extent& b) {
        return a.x != b.x ? a.x < b.x : a.y < b.y;
    };
    std::sort(cells.begin(), cells.end(), byCell);
    std::vector<Extent> merged;
    for (const Extent& e : cells) {
        if (!merged.empty() && merged.back().x == e.x && merged.back().y == e.y) {
            merged.back().low = std::min(merged.back().low, e.low);
            merged.back().high = std::max(merged.back().high, e.high);
        } else {
            merged.push_back(e);
        }
    }
    std::vector<WallPoint> points;
    points.reserve(walls.size());
    for (const std::size_t i : walls) {
        const auto [x, y] = cellOf(i);
        const auto at = std::lower_bound(merged.begin(), merged.end(), Extent{x, y, 0, 0}, byCell);
        const double extent = static_cast<double>(at->high - at->low);
        if (extent < minHeight) continue;
        points.push_back({samples.points[i].x(), samples.points[i].y(),
                          static_cast<float>(std::min(extent, kMaxWeightM))});
    }
    return points;
}

Point2 rotated(const Point2& p, double cosYaw, double sinYaw) {
    return {cosYaw * p.x - sinYaw * p.y, sinYaw * p.x + cosYaw * p.y};
}

Point2 rotated(const WallPoint& p, double cosYaw, double sinYaw) {
    return rotated(Point2{p.x, p.y}, cosYaw, sinYaw);
}

// The smallest n >= at least whose only prime factors are 2, 3 and 5: kissfft's fast sizes.
int smoothSize(int atLeast) {
    for (int n = std::max(atLeast, 1);; ++n) {
        int m = n;
        for (const int p : {2, 3, 5})
            while (m % p == 0) m /= p;
        if (m == 1) return n;
    }
}

std::int64_t floorCell(double value, double cell) {
    return static_cast<std::int64_t>(std::floor(value / cell));
}

// A dense 2D grid, row-major, (x, y) cells from `origin`.
struct Grid {
    int width = 0, height = 0;
    Point2 origin;
    double cell = 1;
    std::vector<float> values;

    float at(std::int64_t x, std::int64_t y) const {
        if (x < 0 || y < 0 || x >= width || y >= height) return 0.0f;
        return values[static_cast<std::size_t>(y * width + x)];
    }
};

// Occupancy of the points' cells (the largest weight in each), blurred by [1 2 1] ⊗ [1 2 1] / 16
// so that a shift by part of a cell, or a yaw between two steps, still scores.
Grid blurredOccupancy(const std::vector<WallPoint>& points, const Point2& origin, double cell,
                      int width, int height) {
    Grid occupied{width, height, origin, cell,
                  std::vector<float>(static_cast<std::size_t>(width) * static_cast<std::size_t>(height))};
    for (const WallPoint& p : points) {
        const std::int64_t x = floorCell(p.x - origin.x, cell);
        const std::int64_t y = floorCell(p.y - origin.y, cell);
        if (x >= 0 && y >= 0 && x < width && y < height) {
            float& v = occupied.values[static_cast<std::size_t>(y * width + x)];
            v = std::max(v, p.weight);
        }
    }
    Grid blurred = occupied;
    std::fill(blurred.values.begin(), blurred.values.end(), 0.0f);
    constexpr float kWeights[3] = {0.25f, 0.5f, 0.25f};
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) {
            float sum = 0;
            for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx)
                    sum += kWeights[dx + 1] * kWeights[dy + 1] * occupied.at(x + dx, y + dy);
            blurred.values[static_cast<std::size_t>(y * width + x)] = sum;
        }
    return blurred;
}

// 2D FFTs by rows then columns (Eigen's kissfft backend has no 2D transform).
class Fft2 {
public:
    Fft2(int width, int height)
        : mWidth(width), mHeight(height), mRow(static_cast<std::size_t>(width)),
          mColumn(static_cast<std::size_t>(height)), mOut(static_cast<std::size_t>(
                                                         std::max(width, height))) {}

    // Rows whose flag is false are zero and stay zero under their row transform.
    void forward(std::vector<Complex>& data, const std::vector<bool>& rowUsed) {
        for (int y = 0; y < mHeight; ++y) {
            if (!rowUsed[static_cast<std::size_t>(y)]) continue;
            Complex* row = data.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(mWidth);
            std::copy(row, row + mWidth, mRow.begin());
            mFft.fwd(row, mRow.data(), mWidth);
        }
        for (int x = 0; x < mWidth; ++x) columnTransform(data, x, false);
    }

    // Inverse over y for every column, then over x for the rows in [firstRow, lastRow] only
    // (modulo the height): the shifts that can be an answer.
    void inverse(std::vector<Complex>& data, const std::vector<int>& rows) {
        for (int x = 0; x < mWidth; ++x) columnTransform(data, x, true);
        for (const int y : rows) {
            Complex* row = data.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(mWidth);
            std::copy(row, row + mWidth, mRow.begin());
            mFft.inv(row, mRow.data(), mWidth);
        }
    }

private:
    void columnTransform(std::vector<Complex>& data, int x, bool inverse) {
        for (int y = 0; y < mHeight; ++y)
            mColumn[static_cast<std::size_t>(y)] = data[static_cast<std::size_t>(y * mWidth + x)];
        if (inverse)
            mFft.inv(mOut.data(), mColumn.data(), mHeight);
        else
            mFft.fwd(mOut.data(), mColumn.data(), mHeight);
        for (int y = 0; y < mHeight; ++y)
            data[static_cast<std::size_t>(y * mWidth + x)] = mOut[static_cast<std::size_t>(y)];
    }

    int mWidth, mHeight;
    Eigen::FFT<float> mFft;
    std::vector<Complex> mRow, mColumn, mOut;
};

struct YawPeak {
    double yawDeg = 0;
    double score = 0;
    Point2 translation;
    /// Runners-up at this yaw, at least kShiftSeparationM from better ones: a colonnade's
    /// pitch makes shifts by a column score almost as well as the truth.
    std::vector<Point2> otherTranslations;
};

constexpr double kShiftSeparationM = 1.0;
constexpr int kShiftsPerYaw = 3;

int positiveModulo(std::int64_t value, int modulus) {
    const auto m = static_cast<std::int64_t>(modulus);
    return static_cast<int>(((value % m) + m) % m);
}

// The global sweep: the best x/y shift and its score for every yaw step, at `cell`.
class CoarseSweep {
public:
    CoarseSweep(const std::vector<WallPoint>& target, const std::vector<WallPoint>& source, double cell,
                double maxOffset)
        : mSource(source), mCell(cell), mMaxOffset(maxOffset) {
        Point2 low{std::numeric_limits<double>::max(), std::numeric_limits<double>::max()};
        Point2 high{-low.x, -low.y};
        for (const WallPoint& p : target) {
            low = {std::min(low.x, p.x), std::min(low.y, p.y)};
            high = {std::max(high.x, p.x), std::max(high.y, p.y)};
        }
        for (const WallPoint& p : source) mCentre = {mCentre.x + p.x, mCentre.y + p.y};
        mCentre = {mCentre.x / static_cast<double>(source.size()),
                   mCentre.y / static_cast<double>(source.size())};
        for (const WallPoint& p : source)
            mRadius = std::max(mRadius, std::hypot(p.x - mCentre.x, p.y - mCentre.y));
        // Every linear shift between the two footprints has its own residue modulo the grid's
        // size, so the circular correlation has no aliases: size >= both extents + the blur.
        const int margin = 2;
        const int sourceCells = static_cast<int>(std::ceil(2 * mRadius / cell)) + 2 * margin;
        const int targetWidth = static_cast<int>(std::ceil((high.x - low.x) / cell)) + 2 * margin;
        const int targetHeight = static_cast<int>(std::ceil((high.y - low.y) / cell)) + 2 * margin;
        mWidth = smoothSize(targetWidth + sourceCells + 1);
        mHeight = smoothSize(targetHeight + sourceCells + 1);
        mSourceExtent = sourceCells;
        mTargetOrigin = {low.x - margin * cell, low.y - margin * cell};
        const Grid grid = blurredOccupancy(target, mTargetOrigin, cell, mWidth, mHeight);
        mTargetSpectrum.assign(grid.values.begin(), grid.values.end());
        Fft2 fft(mWidth, mHeight);
        fft.forward(mTargetSpectrum, std::vector<bool>(static_cast<std::size_t>(mHeight), true));
    }

    // Two yaws per transform: one footprint in the real part, the other in the imaginary.
    std::vector<YawPeak> sweep(double stepDeg) {
        const int steps = static_cast<int>(std::lround(360.0 / stepDeg));
        std::vector<YawPeak> peaks(static_cast<std::size_t>(steps));
        Fft2 fft(mWidth, mHeight);
        std::vector<Complex> data(static_cast<std::size_t>(mWidth) * static_cast<std::size_t>(mHeight));
        for (int first = 0; first < steps; first += 2) {
            std::fill(data.begin(), data.end(), Complex(0, 0));
            std::vector<bool> rowUsed(static_cast<std::size_t>(mHeight), false);
            const int pairCount = std::min(2, steps - first);
            Point2 origins[2];
            for (int k = 0; k < pairCount; ++k) {
                const double yaw = (first + k) * stepDeg * std::numbers::pi / 180.0;
                origins[k] = rasterize(yaw, k == 0 ? Complex(1, 0) : Complex(0, 1), data, rowUsed);
            }
            fft.forward(data, rowUsed);
            for (std::size_t i = 0; i < data.size(); ++i)
                data[i] = mTargetSpectrum[i] * std::conj(data[i]);
            for (int k = 0; k < pairCount; ++k) {
                // Shifts s with |origin difference + s·cell| <= maxOffset, per axis.
                const auto range = [&](double originDifference) {
                    return std::pair<std::int64_t, std::int64_t>{
                        static_cast<std::int64_t>(std::ceil((-mMaxOffset - originDifference) / mCell)),
                        static_cast<std::int64_t>(std::floor((mMaxOffset - originDifference) / mCell))};
                };
                mRangeX[k] = range(mTargetOrigin.x - origins[k].x);
                mRangeY[k] = range(mTargetOrigin.y - origins[k].y);
            }
            std::vector<int> rows;
            for (int k = 0; k < pairCount; ++k)
                for (std::int64_t sy = mRangeY[k].first; sy <= mRangeY[k].second; ++sy)
                    rows.push_back(positiveModulo(sy, mHeight));
            std::sort(rows.begin(), rows.end());
            rows.erase(std::unique(rows.begin(), rows.end()), rows.end());
            fft.inverse(data, rows);
            for (int k = 0; k < pairCount; ++k) {
                YawPeak& peak = peaks[static_cast<std::size_t>(first + k)];
                peak.yawDeg = (first + k) * stepDeg;
                std::vector<std::pair<std::int64_t, std::int64_t>> found;
                const auto separation =
                    static_cast<std::int64_t>(std::ceil(kShiftSeparationM / mCell));
                for (int pass = 0; pass < kShiftsPerYaw; ++pass) {
                    double bestScore = -1;
                    std::pair<std::int64_t, std::int64_t> best{0, 0};
                    for (std::int64_t sy = mRangeY[k].first; sy <= mRangeY[k].second; ++sy)
                        for (std::int64_t sx = mRangeX[k].first; sx <= mRangeX[k].second; ++sx) {
                            const bool taken = std::any_of(found.begin(), found.end(), [&](const auto& f) {
                                return std::abs(f.first - sx) < separation &&
                                       std::abs(f.second - sy) < separation;
                            });
                            if (taken) continue;
                            const Complex c = data[static_cast<std::size_t>(
                                positiveModulo(sy, mHeight) * mWidth + positiveModulo(sx, mWidth))];
                            const double score = k == 0 ? c.real() : -c.imag();
                            if (score > bestScore) {
                                bestScore = score;
                                best = {sx, sy};
                            }
                        }
                    if (bestScore < 0) break;
                    found.push_back(best);
                    const Point2 t{mTargetOrigin.x - origins[k].x + static_cast<double>(best.first) * mCell,
                                   mTargetOrigin.y - origins[k].y + static_cast<double>(best.second) * mCell};
                    if (pass == 0) {
                        peak.score = bestScore;
                        peak.translation = t;
                    } else {
                        peak.otherTranslations.push_back(t);
                    }
                }
            }
        }
        return peaks;
    }

private:
    // Writes the turned source's occupancy (value `unit`) into `data`; returns its grid origin.
    Point2 rasterize(double yaw, Complex unit, std::vector<Complex>& data,
                     std::vector<bool>& rowUsed) const {
        const double c = std::cos(yaw), s = std::sin(yaw);
        const Point2 centre = rotated(mCentre, c, s);
        const Point2 origin{centre.x - 0.5 * mSourceExtent * mCell,
                            centre.y - 0.5 * mSourceExtent * mCell};
        for (const WallPoint& p : mSource) {
            const Point2 q = rotated(p, c, s);
            const std::int64_t x = floorCell(q.x - origin.x, mCell);
            const std::int64_t y = floorCell(q.y - origin.y, mCell);
            if (x < 0 || y < 0 || x >= mWidth || y >= mHeight) continue;
            Complex& v = data[static_cast<std::size_t>(y * mWidth + x)];
            // Occupancy: a cell counts once, with its tallest sample's weight.
            if (unit.real() != 0) v.real(std::max(v.real(), p.weight));
            else v.imag(std::max(v.imag(), p.weight));
            rowUsed[static_cast<std::size_t>(y)] = true;
        }
        return origin;
    }

    const std::vector<WallPoint>& mSource;
    double mCell, mMaxOffset;
    Point2 mCentre;
    double mRadius = 0;
    int mWidth = 0, mHeight = 0, mSourceExtent = 0;
    Point2 mTargetOrigin;
    std::vector<Complex> mTargetSpectrum;
    std::pair<std::int64_t, std::int64_t> mRangeX[2], mRangeY[2];
};

// The fine stage: direct correlation of the turned source's occupied cells with the blurred
// target grid, in a small window of shifts around a coarse peak.
class FineSearch {
public:
    FineSearch(const std::vector<WallPoint>& target, const std::vector<WallPoint>& source, double cell)
        : mSource(source), mCell(cell) {
        for (const WallPoint& p : source) mCentre = {mCentre.x + p.x, mCentre.y + p.y};
        mCentre = {mCentre.x / static_cast<double>(source.size()),
                   mCentre.y / static_cast<double>(source.size())};
        Point2 low{std::numeric_limits<double>::max(), std::numeric_limits<double>::max()};
        Point2 high{-low.x, -low.y};
        for (const WallPoint& p : target) {
            low = {std::min(low.x, p.x), std::min(low.y, p.y)};
            high = {std::max(high.x, p.x), std::max(high.y, p.y)};
        }
        const int margin = 2;
        const Point2 origin{low.x - margin * cell, low.y - margin * cell};
        mTarget = blurredOccupancy(target, origin, cell,
                                   static_cast<int>(std::ceil((high.x - low.x) / cell)) + 2 * margin,
                                   static_cast<int>(std::ceil((high.y - low.y) / cell)) + 2 * margin);
    }

    // The best (yaw, translation) with yaw in [yawDeg - span, yawDeg + span] by `stepDeg`, and
    // the translation within `window` cells of where `guess` puts the source's centroid
    // (sub-cell by a parabola).
    YawPeak refine(double yawDeg, const Point2& guess, double spanDeg, double stepDeg,
                   int window) const {
        YawPeak best{yawDeg, -1, guess, {}};
        const int steps = static_cast<int>(std::lround(spanDeg / stepDeg));
        std::vector<WeightedCell> cells;
        const double guessRadians = yawDeg * std::numbers::pi / 180.0;
        const Point2 guessCentre =
            rotated(mCentre, std::cos(guessRadians), std::sin(guessRadians));
        for (int k = -steps; k <= steps; ++k) {
            const double yaw = yawDeg + k * stepDeg;
            const double radians = yaw * std::numbers::pi / 180.0;
            occupiedCells(radians, cells);
            // Turning about the frame's origin swings the footprint by metres; the window
            // follows its centroid, which the guess put in place.
            const Point2 centre = rotated(mCentre, std::cos(radians), std::sin(radians));
            const Point2 shifted{guess.x + guessCentre.x - centre.x, guess.y + guessCentre.y - centre.y};
            // Source cell (x, y) holds world points in [x, x + 1) · cell: shifted by the
            // translation t they land in target cell x + (t − origin) / cell.
            const std::int64_t baseX = std::llround((shifted.x - mTarget.origin.x) / mCell);
            const std::int64_t baseY = std::llround((shifted.y - mTarget.origin.y) / mCell);
            const int side = 2 * window + 1;
            std::vector<double> scores(static_cast<std::size_t>(side * side), 0.0);
            for (int dy = -window; dy <= window; ++dy)
                for (int dx = -window; dx <= window; ++dx) {
                    double sum = 0;
                    for (const WeightedCell& c : cells)
                        sum += c.weight * mTarget.at(c.x + baseX + dx, c.y + baseY + dy);
                    scores[static_cast<std::size_t>((dy + window) * side + dx + window)] = sum;
                }
            for (int dy = -window; dy <= window; ++dy)
                for (int dx = -window; dx <= window; ++dx) {
                    const auto at = [&](int x, int y) {
                        return scores[static_cast<std::size_t>((y + window) * side + x + window)];
                    };
                    const double score = at(dx, dy);
                    if (score <= best.score) continue;
                    // A parabola through the neighbours, where they exist, places the peak
                    // within its cell.
                    const auto offset = [](double before, double middle, double after) {
                        const double curvature = before - 2 * middle + after;
                        return curvature < 0 ? std::clamp(0.5 * (before - after) / curvature, -0.5, 0.5)
                                             : 0.0;
                    };
                    const double ox = dx > -window && dx < window
                                          ? offset(at(dx - 1, dy), score, at(dx + 1, dy))
                                          : 0.0;
                    const double oy = dy > -window && dy < window
                                          ? offset(at(dx, dy - 1), score, at(dx, dy + 1))
                                          : 0.0;
                    best.score = score;
                    best.yawDeg = yaw;
                    best.translation = {
                        mTarget.origin.x + (static_cast<double>(baseX + dx) + ox) * mCell,
                        mTarget.origin.y + (static_cast<double>(baseY + dy) + oy) * mCell};
                }
        }
        return best;
    }

private:
    struct WeightedCell {
        std::int64_t x, y;
        float weight;
    };

    // The turned source's occupied cells, each once with its largest weight, in a fixed order.
    void occupiedCells(double yaw, std::vector<WeightedCell>& cells) const {
        const double c = std::cos(yaw), s = std::sin(yaw);
        cells.clear();
        cells.reserve(mSource.size());
        for (const WallPoint& p : mSource) {
            const Point2 q = rotated(p, c, s);
            // Cell centres, so that the shift's rounding above lands on the nearest cell.
            cells.push_back({std::llround(q.x / mCell - 0.5), std::llround(q.y / mCell - 0.5), p.weight});
        }
        std::sort(cells.begin(), cells.end(), [](const WeightedCell& a, const WeightedCell& b) {
            return a.x != b.x ? a.x < b.x : a.y != b.y ? a.y < b.y : a.weight > b.weight;
        });
        cells.erase(std::unique(cells.begin(), cells.end(),
                                [](const WeightedCell& a, const WeightedCell& b) {
                                    return a.x == b.x && a.y == b.y;
                                }),
                    cells.end());
    }

    const std::vector<WallPoint>& mSource;
    double mCell;
    Point2 mCentre;
    Grid mTarget;
};

// The z offset: the shift of the source's up-facing heights that best matches the target's.
double heightOffset(const PointSamples& target, const PointSamples& source,
                    const LevelAlignmentSettings& settings) {
    const auto heights = [&](const PointSamples& samples) {
        std::vector<double> z;
        for (std::size_t i = 0; i < samples.size(); ++i)
            if (samples.normals[i].z() > settings.minUpNormalZ) z.push_back(samples.points[i].z());
        return z;
    };
    const std::vector<double> targetZ = heights(target), sourceZ = heights(source);
    if (targetZ.empty() || sourceZ.empty()) return 0.0;
    const auto [targetLow, targetHigh] = std::minmax_element(targetZ.begin(), targetZ.end());
    const auto [sourceLow, sourceHigh] = std::minmax_element(sourceZ.begin(), sourceZ.end());
    const double bin = settings.heightBin;
    const double origin = std::min(*targetLow, *sourceLow) - settings.maxZOffset - 2 * bin;
    const auto bins = static_cast<std::size_t>(
        std::ceil((std::max(*targetHigh, *sourceHigh) + settings.maxZOffset - origin) / bin) + 3);
    // Histograms blurred by [1 2 1]: a height between two bins scores in both.
    const auto histogram = [&](const std::vector<double>& z) {
        std::vector<double> counts(bins, 0.0), blurred(bins, 0.0);
        for (const double h : z) counts[static_cast<std::size_t>(std::floor((h - origin) / bin))] += 1;
        for (std::size_t i = 1; i + 1 < bins; ++i)
            blurred[i] = 0.25 * counts[i - 1] + 0.5 * counts[i] + 0.25 * counts[i + 1];
        return blurred;
    };
    const std::vector<double> t = histogram(targetZ), s = histogram(sourceZ);
    const auto maxShift = static_cast<std::int64_t>(std::floor(settings.maxZOffset / bin));
    std::vector<double> scores;
    for (std::int64_t shift = -maxShift; shift <= maxShift; ++shift) {
        double sum = 0;
        for (std::size_t i = 0; i < bins; ++i) {
            const std::int64_t j = static_cast<std::int64_t>(i) + shift;
            if (j >= 0 && j < static_cast<std::int64_t>(bins))
                sum += s[i] * t[static_cast<std::size_t>(j)];
        }
        scores.push_back(sum);
    }
    const auto best = static_cast<std::size_t>(
        std::max_element(scores.begin(), scores.end()) - scores.begin());
    double offset = 0;
    if (best > 0 && best + 1 < scores.size()) {
        const double curvature = scores[best - 1] - 2 * scores[best] + scores[best + 1];
        if (curvature < 0)
            offset = std::clamp(0.5 * (scores[best - 1] - scores[best + 1]) / curvature, -0.5, 0.5);
    }
    return (static_cast<double>(best) - static_cast<double>(maxShift) + offset) * bin;
}

double yawDistanceDeg(double a, double b) {
    const double d = std::fmod(std::abs(a - b), 360.0);
    return std::min(d, 360.0 - d);
}

[[noreturn]] void badSetting(const std::string& what) {
    throw std::invalid_argument("level alignment setting " + what);
}

} // namespace

void checkLevelAlignmentSettings(const LevelAlignmentSettings& s) {
    const auto positive = [](double v, const char* name) {
        if (!(v > 0) || !std::isfinite(v))
            badSetting(std::string(name) + " = " + std::to_string(v) + ": must be positive");
    };
    positive(s.cellSize, "cellSize");
    positive(s.maxOffset, "maxOffset");
    positive(s.maxZOffset, "maxZOffset");
    positive(s.heightBin, "heightBin");
    if (!(s.yawStepDeg > 0 && s.yawStepDeg <= 90))
        badSetting("yawStepDeg = " + std::to_string(s.yawStepDeg) + ": must be in (0, 90]");
    if (!(s.refineYawStepDeg > 0 && s.refineYawStepDeg <= s.yawStepDeg))
        badSetting("refineYawStepDeg = " + std::to_string(s.refineYawStepDeg) +
                   ": must be in (0, yawStepDeg]");
    if (s.candidates < 1)
        badSetting("candidates = " + std::to_string(s.candidates) + ": must be at least 1");
    if (!(s.minCandidateSeparationDeg >= 0 && s.minCandidateSeparationDeg <= 180))
        badSetting("minCandidateSeparationDeg = " + std::to_string(s.minCandidateSeparationDeg) +
                   ": must be in [0, 180]");
    if (!(s.maxWallNormalZ > 0 && s.maxWallNormalZ < 1))
        badSetting("maxWallNormalZ = " + std::to_string(s.maxWallNormalZ) + ": must be in (0, 1)");
    if (!(s.minWallHeight >= 0) || !std::isfinite(s.minWallHeight))
        badSetting("minWallHeight = " + std::to_string(s.minWallHeight) + ": must be >= 0");
    if (!(s.minUpNormalZ > 0 && s.minUpNormalZ < 1))
        badSetting("minUpNormalZ = " + std::to_string(s.minUpNormalZ) + ": must be in (0, 1)");
}

std::vector<LevelCandidate> levelAlignmentCandidates(const PointSamples& target,
                                                     const PointSamples& source,
                                                     const LevelAlignmentSettings& settings) {
    checkLevelAlignmentSettings(settings);
    const std::vector<WallPoint> targetWalls =
        wallPoints(target, settings.maxWallNormalZ, settings.minWallHeight);
    const std::vector<WallPoint> sourceWalls =
        wallPoints(source, settings.maxWallNormalZ, settings.minWallHeight);
    if (targetWalls.empty() || sourceWalls.empty()) return {};

    const double coarseCell = 2 * settings.cellSize;
    CoarseSweep coarse(targetWalls, sourceWalls, coarseCell, settings.maxOffset);
    const std::vector<YawPeak> peaks = coarse.sweep(settings.yawStepDeg);

    // Local maxima over yaw, best first; ties by the smaller yaw.
    const auto count = static_cast<std::int64_t>(peaks.size());
    const auto separation = static_cast<std::int64_t>(
        std::ceil(settings.minCandidateSeparationDeg / settings.yawStepDeg));
    std::vector<std::size_t> order(peaks.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t a, std::size_t b) { return peaks[a].score > peaks[b].score; });
    std::vector<YawPeak> chosen;
    for (const std::size_t i : order) {
        if (chosen.size() >= 2 * static_cast<std::size_t>(settings.candidates)) break;
        bool isMaximum = true;
        for (std::int64_t d = 1; d <= std::max<std::int64_t>(separation / 2, 1) && isMaximum; ++d)
            for (const std::int64_t j : {static_cast<std::int64_t>(i) - d, static_cast<std::int64_t>(i) + d})
                if (peaks[static_cast<std::size_t>((j % count + count) % count)].score > peaks[i].score)
                    isMaximum = false;
        if (!isMaximum) continue;
        const bool distinct = std::none_of(chosen.begin(), chosen.end(), [&](const YawPeak& c) {
            return yawDistanceDeg(c.yawDeg, peaks[i].yawDeg) < settings.minCandidateSeparationDeg;
        });
        if (distinct) chosen.push_back(peaks[i]);
    }

    const FineSearch fine(targetWalls, sourceWalls, settings.cellSize);
    const double z = heightOffset(target, source, settings);
    std::vector<YawPeak> refined;
    for (const YawPeak& peak : chosen) {
        refined.push_back(fine.refine(peak.yawDeg, peak.translation, 2 * settings.yawStepDeg,
                                      settings.refineYawStepDeg, 3));
        for (const Point2& other : peak.otherTranslations)
            refined.push_back(fine.refine(peak.yawDeg, other, 2 * settings.yawStepDeg,
                                          settings.refineYawStepDeg, 3));
    }
    std::stable_sort(refined.begin(), refined.end(),
                     [](const YawPeak& a, const YawPeak& b) { return a.score > b.score; });

    std::vector<LevelCandidate> candidates;
    std::vector<YawPeak> kept;
    for (const YawPeak& peak : refined) {
        if (candidates.size() >= static_cast<std::size_t>(settings.candidates)) break;
        // Two coarse peaks can refine to one place: ICP would only repeat itself.
        const bool repeated = std::any_of(kept.begin(), kept.end(), [&](const YawPeak& k) {
            return yawDistanceDeg(k.yawDeg, peak.yawDeg) < 1.0 &&
                   std::hypot(k.translation.x - peak.translation.x,
                              k.translation.y - peak.translation.y) < 0.5;
        });
        if (repeated) continue;
        kept.push_back(peak);
        LevelCandidate candidate;
        candidate.motion.topLeftCorner<3, 3>() =
            Eigen::AngleAxisd(peak.yawDeg * std::numbers::pi / 180.0, Eigen::Vector3d::UnitZ())
                .toRotationMatrix();
        candidate.motion.topRightCorner<3, 1>() = Eigen::Vector3d(peak.translation.x, peak.translation.y, z);
        candidate.score = peak.score;
        candidates.push_back(candidate);
    }
    return candidates;
}

} // namespace rf
