/// @file
/// @brief `filter` (seed §3.2, equation 3.1; §4.1): thresholded 3×3 Gaussian, repeated, by band.
#include "operators/filter.h"

#include "engine/errors.h"
#include "operators/range_image/smooth_row.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

namespace rf {

namespace {

constexpr double kMinThresholdMeters = 1e-6;
constexpr int kMaxPasses = 50;

struct Neighbour {
    std::ptrdiff_t offset;  ///< in pixels of the padded image
    double weight;
};
using Neighbourhood = std::array<Neighbour, 8>;

Neighbourhood neighbourhoodOf(std::size_t paddedWidth) {
    const auto w = static_cast<std::ptrdiff_t>(paddedWidth);
    return {{{-w - 1, 1.0}, {-w, 2.0}, {-w + 1, 1.0}, {-1, 2.0}, {1, 2.0}, {w - 1, 1.0}, {w, 2.0},
             {w + 1, 1.0}}};
}

void checkSettings(const FilterSettings& s) {
    if (!(s.thresholdMeters > 0.0) || !std::isfinite(s.thresholdMeters))
        throw std::invalid_argument("filter: threshold must be a finite number > 0");
    if (s.passes < 1 || s.passes > kMaxPasses)
        throw std::invalid_argument("filter: passes must be 1.." + std::to_string(kMaxPasses));
    if (s.fillMinNeighbours < 1 || s.fillMinNeighbours > 8)
        throw std::invalid_argument("filter: fill_min_neighbours must be 1..8");
}

// One copy of the image as planes (x, y, z, and 1 or 0 for return or not), so a row's pixels
// lie side by side for smoothRow's vector path.
struct Planes {
    std::vector<float> x, y, z, returns;
};

// The image with one pixel of zeros all around, so a border pixel needs no special case: its
// outside neighbours are no-return pixels. Around a panorama the left and right border columns
// hold copies of the last and first columns instead, so the wrap needs no special case either.
// Two copies, read and written alternately by passes.
class PassBuffers {
public:
    PassBuffers(const float* xyz, std::size_t width, int rows, bool wrapsAround)
        : mWidth(width), mPaddedWidth(width + 2), mRows(rows), mWrapsAround(wrapsAround) {
        const std::size_t pixels = mPaddedWidth * (static_cast<std::size_t>(rows) + 2);
        for (Planes& planes : mPlanes)
            for (std::vector<float>* plane : {&planes.x, &planes.y, &planes.z, &planes.returns})
                plane->assign(pixels, 0.0f);
        Planes& in = mPlanes[0];
        for (int r = 0; r < rows; ++r) {
            const float* src = xyz + 3 * mWidth * static_cast<std::size_t>(r);
            const std::size_t first = firstPixelOf(r);
            for (std::size_t i = 0; i < mWidth; ++i) {
                const float* v = src + 3 * i;
                in.x[first + i] = v[0];
                in.y[first + i] = v[1];
                in.z[first + i] = v[2];
                in.returns[first + i] = isReturn(v) ? 1.0f : 0.0f;
            }
        }
    }

    /// Filters rows [firstRow, endRow) of the current copy into the other, which becomes current.
    void runPass(int firstRow, int endRow, const FilterSettings& s) {
        const Neighbourhood hood = neighbourhoodOf(mPaddedWidth);
        if (mWrapsAround) wrapBorderColumns(std::max(0, firstRow - 1), std::min(mRows, endRow + 1));
        for (int r = firstRow; r < endRow; ++r)
            filterRow(firstPixelOf(r), hood, s);
        mCurrent ^= 1;
    }

    void copyRows(int firstRow, int count, float* dst) const {
        const Planes& in = mPlanes[mCurrent];
        for (int r = firstRow; r < firstRow + count; ++r) {
            const std::size_t first = firstPixelOf(r);
            for (std::size_t i = 0; i < mWidth; ++i, dst += 3) {
                dst[0] = in.x[first + i];
                dst[1] = in.y[first + i];
                dst[2] = in.z[first + i];
            }
        }
    }

private:
    // Rows [firstRow, endRow) of the current copy: the left border takes the last column, the
    // right border the first, as the pass about to run reads them.
    void wrapBorderColumns(int firstRow, int endRow) {
        Planes& in = mPlanes[mCurrent];
        for (int r = firstRow; r < endRow; ++r) {
            const std::size_t first = firstPixelOf(r), last = first + mWidth - 1;
            for (std::vector<float>* plane : {&in.x, &in.y, &in.z, &in.returns}) {
                (*plane)[first - 1] = (*plane)[last];
                (*plane)[last + 1] = (*plane)[first];
            }
        }
    }

    std::size_t firstPixelOf(int row) const {
        return (static_cast<std::size_t>(row) + 1) * mPaddedWidth + 1;
    }

    // Every pixel as a return first (smoothRow, vectorised), then the no-return ones redone:
    // left alone, or filled.
    void filterRow(std::size_t first, const Neighbourhood& hood, const FilterSettings& s) {
        const Planes& in = mPlanes[mCurrent];
        Planes& out = mPlanes[mCurrent ^ 1];
        const SmoothRowInput row{in.x.data() + first, in.y.data() + first, in.z.data() + first,
                                 in.returns.data() + first,
                                 static_cast<std::ptrdiff_t>(mPaddedWidth)};
        smoothRow(row, mWidth, s.thresholdMeters, out.x.data() + first, out.y.data() + first,
                  out.z.data() + first, out.returns.data() + first);
        for (std::size_t p = first; p < first + mWidth; ++p) {
            if (in.returns[p] != 0.0f) continue;
            double sx = 0, sy = 0, sz = 0, sw = 0;
            if (s.fillHoles && fillHole(in, p, hood, s, sx, sy, sz, sw)) {
                out.x[p] = static_cast<float>(sx / sw);
                out.y[p] = static_cast<float>(sy / sw);
                out.z[p] = static_cast<float>(sz / sw);
            } else {
                out.x[p] = out.y[p] = out.z[p] = 0.0f;
            }
            const bool isReturnNow = out.x[p] != 0.0f || out.y[p] != 0.0f || out.z[p] != 0.0f;
            out.returns[p] = isReturnNow ? 1.0f : 0.0f;
        }
    }

    // A hole is filled only where its return neighbours agree, so it never bridges a depth edge.
    static bool fillHole(const Planes& in, std::size_t p, const Neighbourhood& hood,
                         const FilterSettings& s, double& sx, double& sy, double& sz, double& sw) {
        int returns = 0;
        for (const Neighbour& n : hood) {
            const auto q = static_cast<std::size_t>(static_cast<std::ptrdiff_t>(p) + n.offset);
            if (in.returns[q] == 0.0f) continue;
            sx += n.weight * in.x[q];
            sy += n.weight * in.y[q];
            sz += n.weight * in.z[q];
            sw += n.weight;
            ++returns;
        }
        if (returns < s.fillMinNeighbours) return false;
        const double mx = sx / sw, my = sy / sw, mz = sz / sw;
        const double t = s.thresholdMeters;
        for (const Neighbour& n : hood) {
            const auto q = static_cast<std::size_t>(static_cast<std::ptrdiff_t>(p) + n.offset);
            if (in.returns[q] == 0.0f) continue;
            if (std::abs(in.x[q] - mx) > t || std::abs(in.y[q] - my) > t ||
                std::abs(in.z[q] - mz) > t)
                return false;
        }
        return true;
    }

    std::size_t mWidth, mPaddedWidth;
    int mRows;
    bool mWrapsAround;
    std::array<Planes, 2> mPlanes;
    std::size_t mCurrent = 0;  ///< which copy holds the latest pass
};

// Pass k (1-based) only computes the rows within passes − k of the own rows: those are all the
// later passes read, so the own rows come out as if every pass had covered every stored row.
std::vector<float> filterRows(const float* xyz, std::size_t width, int storedRows, int ownFirst,
                              int ownCount, const FilterSettings& s, bool wrapsAround) {
    checkSettings(s);
    PassBuffers buffers(xyz, width, storedRows, wrapsAround && width > 0);
    for (int k = 1; k <= s.passes; ++k) {
        const int reach = s.passes - k;
        buffers.runPass(std::max(0, ownFirst - reach),
                        std::min(storedRows, ownFirst + ownCount + reach), s);
    }
    std::vector<float> out(3 * width * static_cast<std::size_t>(ownCount));
    buffers.copyRows(ownFirst, ownCount, out.data());
    return out;
}

std::int64_t intParam(const Params& params, const char* name, std::int64_t min, std::int64_t max) {
    const std::int64_t value = params.getInt(name);
    if (value < min || value > max)
        throw ParamError(name, "value " + std::to_string(value) + " must be " +
                                   std::to_string(min) + ".." + std::to_string(max));
    return value;
}

} // namespace

OperatorSpec Filter::spec() {
    ParamSpec threshold;
    threshold.name = "threshold";
    threshold.type = ParamType::Double;
    threshold.defaultValue = 0.05;
    threshold.unit = "m";
    threshold.doc = "a neighbour whose x, y or z differs from the centre's by more than this gets "
                    "weight 0; 0.05 lets through what the seed's worst noise (3 cm) puts between "
                    "two pixels of one surface, 3 cm × √2 ≈ 4.2 cm, yet keeps steps of 10 cm";
    threshold.min = kMinThresholdMeters;
    threshold.max = std::nullopt;
    threshold.choices = {};

    ParamSpec passes;
    passes.name = "passes";
    passes.type = ParamType::Int;
    passes.defaultValue = std::int64_t{5};
    passes.unit = "";
    passes.doc = "times the 3x3 kernel is applied, each to the previous result (seed §3.2: 5)";
    passes.min = 1;
    passes.max = kMaxPasses;
    passes.choices = {};

    ParamSpec fillHoles;
    fillHoles.name = "fill_holes";
    fillHoles.type = ParamType::Bool;
    fillHoles.defaultValue = true;
    fillHoles.unit = "";
    fillHoles.doc = "fill a no-return pixel with the weighted mean of its return neighbours when "
                    "they agree within threshold (the seed's small holes filled)";
    fillHoles.min = std::nullopt;
    fillHoles.max = std::nullopt;
    fillHoles.choices = {};

    ParamSpec fillMin;
    fillMin.name = "fill_min_neighbours";
    fillMin.type = ParamType::Int;
    fillMin.defaultValue = std::int64_t{3};
    fillMin.unit = "";
    fillMin.doc = "return pixels among its 8 neighbours that a hole needs to be filled";
    fillMin.min = 1;
    fillMin.max = 8;
    fillMin.choices = {};

    return OperatorSpec{
        .op = "filter",
        .summary = "edge-preserving 3x3 Gaussian blur, repeated (seed §3.2)",
        .inputs = {{"in", kImageTileKind}},
        .outputs = {{"out", kImageTileKind}},
        .params = {threshold, passes, fillHoles, fillMin},
        .concurrency = Concurrency::Parallel,
    };
}

Filter::Filter(const Params& params) {
    const double threshold = params.getDouble("threshold");
    if (!(threshold >= kMinThresholdMeters) || !std::isfinite(threshold))
        throw ParamError("threshold", "value " + formatParamValue(threshold) +
                                          " must be a finite number of metres, at least " +
                                          formatParamValue(kMinThresholdMeters));
    mSettings.thresholdMeters = threshold;
    mSettings.passes = static_cast<int>(intParam(params, "passes", 1, kMaxPasses));
    mSettings.fillHoles = params.getBool("fill_holes");
    mSettings.fillMinNeighbours = static_cast<int>(intParam(params, "fill_min_neighbours", 1, 8));
}

StreamInfo Filter::open(const StreamInfo& in, Context& ctx) {
    (void)ctx;
    (void)scanInfoOf(in);
    return in;
}

std::size_t Filter::workingBytes(const Chunk& in) const {
    const auto& tile = in.as<ImageTile>();
    const std::int64_t halo = mSettings.passes;
    const std::int64_t end = tile.firstRow() + tile.rowCount();
    const std::int64_t storedWithHalo = std::min(halo, tile.firstRow()) + tile.rowCount() +
                                        std::min(halo, tile.gridRows() - end);
    const std::int64_t stored = std::max<std::int64_t>(tile.storedRows(), storedWithHalo);
    // The output mirrors ImageTile::bytes() of the halo-free tile filterTile() builds.
    return sizeof(ImageTile) +
           floatsPerPixel(tile.scan()) * sizeof(float) * static_cast<std::size_t>(tile.width()) *
               static_cast<std::size_t>(tile.rowCount()) +
           filterScratchBytes(tile.width(), stored);
}

void Filter::process(const Chunk& in, Emitter& out) {
    const auto& tile = in.as<ImageTile>();
    const std::int64_t end = tile.firstRow() + tile.rowCount();
    const std::int64_t needAbove = std::min<std::int64_t>(mSettings.passes, tile.firstRow());
    const std::int64_t needBelow = std::min<std::int64_t>(mSettings.passes, tile.gridRows() - end);
    if (tile.haloAbove() < needAbove || tile.haloBelow() < needBelow)
        throw std::logic_error("filter: tile of rows [" + std::to_string(tile.firstRow()) + ", " +
                               std::to_string(end) + ") has " + std::to_string(tile.haloAbove()) +
                               " halo rows above and " + std::to_string(tile.haloBelow()) +
                               " below, needs " + std::to_string(needAbove) + " and " +
                               std::to_string(needBelow));

    auto result = filterTile(tile, mSettings);
    const std::size_t pixels = static_cast<std::size_t>(tile.points());
    const float* before = tile.row(0);
    const float* after = result->row(0);
    std::uint64_t filled = 0;
    for (std::size_t k = 0; k < 3 * pixels; k += 3)
        filled += !isReturn(before + k) && isReturn(after + k) ? 1 : 0;
    out.count("holes_filled", filled);
    out.emit(std::move(result));
}

std::vector<float> filterImage(const std::vector<float>& xyz, int width, int rows,
                               const FilterSettings& settings, bool wrapsAround) {
    if (width < 0 || rows < 0)
        throw std::invalid_argument("filterImage: width and rows must be >= 0");
    if (xyz.size() != 3 * static_cast<std::size_t>(width) * static_cast<std::size_t>(rows))
        throw std::invalid_argument("filterImage: xyz holds " + std::to_string(xyz.size()) +
                                    " floats, 3 * width * rows = " +
                                    std::to_string(3 * static_cast<std::size_t>(width) *
                                                   static_cast<std::size_t>(rows)));
    return filterRows(xyz.data(), static_cast<std::size_t>(width), rows, 0, rows, settings,
                      wrapsAround);
}

std::shared_ptr<const ImageTile> filterTile(const ImageTile& withHalo,
                                            const FilterSettings& settings) {
    std::vector<float> own =
        filterRows(withHalo.xyz().data(), static_cast<std::size_t>(withHalo.width()),
                   withHalo.storedRows(), withHalo.haloAbove(), withHalo.rowCount(), settings,
                   withHalo.scan().wrapsAround());
    // Intensity is the measurement's, and smoothing a point's position does not change it; a
    // pixel the filter filled was never measured, so it gets 0.
    std::vector<float> intensity = withHalo.ownIntensityRows(0, withHalo.rowCount());
    for (std::size_t k = 0; k < intensity.size(); ++k)
        if (!isReturn(own.data() + 3 * k) || !isReturn(withHalo.row(0) + 3 * k)) intensity[k] = 0;
    return std::make_shared<const ImageTile>(withHalo.scanPtr(), withHalo.firstRow(),
                                             withHalo.rowCount(), 0, 0, std::move(own),
                                             std::move(intensity));
}

std::size_t filterScratchBytes(std::int64_t width, std::int64_t storedRows) {
    const std::size_t paddedPixels =
        (static_cast<std::size_t>(width) + 2) * (static_cast<std::size_t>(storedRows) + 2);
    return 2 * paddedPixels * 4 * sizeof(float);
}

} // namespace rf
