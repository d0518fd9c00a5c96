/// @file
/// @brief `subsample` (seed §3.2): keep every step-th pixel in i and j, by global index.
#include "operators/subsample.h"

#include "engine/errors.h"

#include <stdexcept>
#include <string>

namespace rf {

OperatorSpec Subsample::spec() {
    ParamSpec step;
    step.name = "step";
    step.type = ParamType::Int;
    step.defaultValue = std::int64_t{2};
    step.doc = "keep every step-th pixel in i and j (seed §3.2: 2)";
    step.min = 1;
    step.max = 1000;
    return OperatorSpec{
        .op = "subsample",
        .summary = "keep every step-th pixel in i and j (tiling-invariant)",
        .inputs = {{"in", kImageTileKind}},
        .outputs = {{"out", kImageTileKind}},
        .params = {step},
        .concurrency = Concurrency::Parallel,
    };
}

Subsample::Subsample(const Params& params) {
    const std::int64_t step = params.getInt("step");
    if (step < 1 || step > 1000)
        throw ParamError("step", "value " + std::to_string(step) + " must be 1..1000");
    mStep = static_cast<int>(step);
}

StreamInfo Subsample::open(const StreamInfo& in, Context& ctx) {
    (void)ctx;
    auto outScan = std::make_shared<ScanInfo>(scanInfoOf(in));
    outScan->width = subsampledSize(outScan->width, mStep);
    outScan->height = subsampledSize(outScan->height, mStep);
    // Kept columns 0, step, 2·step, ... end width mod step columns short of a whole turn when
    // step does not divide the width: the wrap's columns would sit closer than any other two,
    // so the result is no longer an evenly spaced panorama and says no field of view.
    mDropsWrap = scanInfoOf(in).wrapsAround() && scanInfoOf(in).width % mStep != 0;
    if (mDropsWrap) outScan->horizontalFovDeg = 0;
    mOutScan = outScan;

    StreamInfo out = in;
    out.header = mOutScan;
    out.expectedChunks = 0;
    out.expectedPoints =
        static_cast<std::uint64_t>(outScan->width) * static_cast<std::uint64_t>(outScan->height);
    return out;
}

std::size_t Subsample::workingBytes(const Chunk& in) const {
    const auto& tile = in.as<ImageTile>();
    const KeptRows kept = keptRows(tile.firstRow(), tile.rowCount(), mStep);
    if (kept.count == 0) return 0;
    // Mirrors ImageTile::bytes() of the tile subsampleTile() builds.
    return sizeof(ImageTile) + floatsPerPixel(tile.scan()) * sizeof(float) *
                                   static_cast<std::size_t>(subsampledSize(tile.width(), mStep)) *
                                   static_cast<std::size_t>(kept.count);
}

void Subsample::process(const Chunk& in, Emitter& out) {
    auto tile = subsampleTile(in.as<ImageTile>(), mStep, mOutScan);
    if (!tile) return;
    // Counted by the tile holding the scan's first row, so once per scan whatever the tiling.
    if (mDropsWrap && tile->firstRow() == 0) out.count("panoramas_unwrapped", 1);
    out.emit(std::move(tile));
}

KeptRows keptRows(std::int64_t firstRow, int rows, int step) {
    KeptRows kept;
    kept.firstOutRow = subsampledSize(firstRow, step);
    if (rows <= 0) return kept;
    const std::int64_t lastOutRow = (firstRow + rows - 1) / step;
    if (lastOutRow >= kept.firstOutRow)
        kept.count = static_cast<int>(lastOutRow - kept.firstOutRow + 1);
    return kept;
}

std::int64_t subsampledSize(std::int64_t size, int step) { return (size + step - 1) / step; }

std::shared_ptr<const ImageTile> subsampleTile(const ImageTile& tile, int step,
                                               std::shared_ptr<const ScanInfo> outScan) {
    if (step < 1) throw std::invalid_argument("subsampleTile: step must be >= 1");
    if (!outScan || outScan->width != subsampledSize(tile.width(), step) ||
        outScan->height != subsampledSize(tile.gridRows(), step))
        throw std::invalid_argument(
            "subsampleTile: outScan is not the subsampled size of the tile's scan");

    const KeptRows kept = keptRows(tile.firstRow(), tile.rowCount(), step);
    if (kept.count == 0) return nullptr;

    const auto outWidth = static_cast<std::size_t>(outScan->width);
    const auto stride = 3 * static_cast<std::size_t>(step);
    std::vector<float> xyz(3 * outWidth * static_cast<std::size_t>(kept.count));
    std::vector<float> intensity(tile.scan().hasIntensity ? outWidth * static_cast<std::size_t>(kept.count) : 0);
    float* dst = xyz.data();
    float* level = intensity.data();
    for (int k = 0; k < kept.count; ++k) {
        const std::int64_t globalRow = (kept.firstOutRow + k) * step;
        const int r = static_cast<int>(globalRow - tile.firstRow());
        const float* src = tile.row(r);
        for (std::size_t i = 0; i < outWidth; ++i, dst += 3) {
            const float* p = src + stride * i;
            dst[0] = p[0];
            dst[1] = p[1];
            dst[2] = p[2];
        }
        if (const float* levels = tile.intensityRow(r))
            for (std::size_t i = 0; i < outWidth; ++i) *level++ = levels[static_cast<std::size_t>(step) * i];
    }
    return std::make_shared<const ImageTile>(std::move(outScan), kept.firstOutRow, kept.count, 0, 0,
                                             std::move(xyz), std::move(intensity));
}

} // namespace rf
