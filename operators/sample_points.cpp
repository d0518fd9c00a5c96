/// @file
/// @brief sample_points: one scan's tiles through a NormalSpaceSampler, one payload at close().
#include "operators/sample_points.h"

#include "engine/errors.h"
#include "operators/range_image/range_image.h"
#include "operators/registration/oriented_returns.h"
#include "operators/registration/point_samples_payload.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace rf {

OperatorSpec SamplePoints::spec() {
    return OperatorSpec{
        .op = "sample_points",
        .summary = "registration samples per scan: at most max_points oriented points, spread "
                   "evenly over the directions of the scan's grid normals",
        .inputs = {{"in", kImageTileKind}},
        .outputs = {{"out", kPointSamplesKind}},
        .params =
            {
                paramSpec("max_points", ParamType::Int, std::int64_t{50'000}, "points",
                          "most samples per scan, whatever its size (registration memory is "
                          "bounded by it)",
                          1.0),
                paramSpec("max_range", ParamType::Double, 40.0, "m",
                          "only returns at most this far from the scanner are sampled (farther "
                          "ones are noisier)"),
                paramSpec("normal_reach", ParamType::Double, kDefaultNormalReach, "m",
                          "grid neighbours farther than this from a point are a depth edge, not "
                          "surface, for its normal (as bin_to_voxel's normal_reach)"),
                paramSpec("occupancy_cell", ParamType::Double, 1.0, "m",
                          "cell size of the coarse occupancy grid (every return within max_range "
                          "marks its cell) that register measures overlaps on",
                          0.5),
                paramSpec("target_spacing", ParamType::Double, 0.05, "m",
                          "the dense ICP target keeps one return per cell of this size (doubled "
                          "until max_target_points hold the scan)"),
                paramSpec("max_target_points", ParamType::Int,
                          std::int64_t{UniformSurfaceSamplingSettings{}.maxPoints}, "points",
                          "most points of the scan's dense ICP target, whatever its size; 0 = "
                          "no dense target: pairs align sample to sample, as they do anyway "
                          "when the samples keep an eighth or more of the scan's returns "
                          "(scans of 1800 columns)",
                          0.0),
            },
        .concurrency = Concurrency::Serial,
    };
}

SamplePoints::SamplePoints(const Params& params) {
    const std::int64_t maxPoints = params.getInt("max_points");
    if (maxPoints < 1)
        throw ParamError("max_points", "must be at least 1, got " + std::to_string(maxPoints));
    mSettings.maxPoints = static_cast<std::size_t>(maxPoints);
    mSettings.maxRange = params.getDouble("max_range");
    if (!(mSettings.maxRange > 0))
        throw ParamError("max_range", "must be more than 0 m, got " +
                                          std::to_string(mSettings.maxRange));
    mOccupancyCell = params.getDouble("occupancy_cell");
    if (!(mOccupancyCell >= 0.5))
        throw ParamError("occupancy_cell", "must be at least 0.5 m, got " +
                                               std::to_string(mOccupancyCell));
    const double targetSpacing = params.getDouble("target_spacing");
    if (!(targetSpacing > 0) || !std::isfinite(targetSpacing))
        throw ParamError("target_spacing", "must be more than 0 m, got " +
                                               std::to_string(targetSpacing));
    mTargetSettings.spacing = targetSpacing;
    const std::int64_t maxTarget = params.getInt("max_target_points");
    if (maxTarget < 0)
        throw ParamError("max_target_points",
                         "must be 0 (no dense target) or more, got " + std::to_string(maxTarget));
    mKeepsTarget = maxTarget > 0;
    mTargetSettings.maxPoints = static_cast<std::size_t>(std::max<std::int64_t>(maxTarget, 1));
    mSettings.normalReach = params.getDouble("normal_reach");
    if (!(mSettings.normalReach > 0))
        throw ParamError("normal_reach", "must be more than 0 m, got " +
                                             std::to_string(mSettings.normalReach));
}

StreamInfo SamplePoints::open(const StreamInfo& in, Context& ctx) {
    (void)ctx;
    if (mSampler) throw std::logic_error("sample_points: open() called twice on one instance");
    const ScanInfo& scan = scanInfoOf(in);
    mScanner = scan.scanner;
    mSampler.emplace(scan.name, scan.scanner, mSettings);
    if (mKeepsTarget) mTarget.emplace(scan.name, scan.scanner, mTargetSettings);
    mOccupancy.emplace(mOccupancyCell, scan.scanner, mSettings.maxRange);
    mNameBytes = scan.name.size();
    StreamInfo out = in;
    out.expectedChunks = mKeepsTarget ? 2 : 1;
    out.expectedPoints = 0;
    return out;
}

std::size_t SamplePoints::heldBytesBound(const StreamInfo& in) const {
    (void)in;
    return NormalSpaceSampler::heldBytesBound(mSettings.maxPoints) + occupancyBytesBound() +
           (mKeepsTarget ? UniformSurfaceSampler::heldBytesBound(mTargetSettings.maxPoints) : 0);
}

std::size_t SamplePoints::occupancyBytesBound() const {
    // The cells and, while a tile's cells are merged in, their new copy.
    return 2 * OccupancyGrid::mostCells(mOccupancyCell, mSettings.maxRange) *
           sizeof(std::uint64_t);
}

std::size_t SamplePoints::workingBytes(const Chunk& in) const {
    const auto points = static_cast<std::size_t>(in.payload->points());
    const std::size_t pending =
        points * sizeof(std::uint64_t) +
        (mKeepsTarget ? UniformSurfaceSampler::flushBytesBound(mTargetSettings.maxPoints, points)
                      : 0);
    const bool isFirst = !mSampler || !mSampler->isAllocated();
    return pending + (isFirst ? heldBytesBound(StreamInfo{}) : 0);
}

void SamplePoints::process(const Chunk& in, Emitter& out) {
    (void)out;
    if (!mSampler) throw std::logic_error("sample_points: process() before open()");
    const ImageTile& tile = in.as<ImageTile>();
    forEachOrientedReturn(tile, mScanner, mSettings.maxRange, mSettings.normalReach,
                          [this](std::uint64_t pixel, const float* p,
                                 const std::array<double, 3>& n) {
                              mSampler->offer(pixel, p, n);
                              if (mTarget) mTarget->offer(pixel, p, n);
                          });
    if (mTarget) mTarget->flush();
    for (int r = 0; r < tile.rowCount(); ++r) {
        const float* row = tile.row(r);
        for (std::int64_t i = 0; i < tile.width(); ++i)
            if (isReturn(row + 3 * i)) mOccupancy->add(row + 3 * i);
    }
    mOccupancy->flush();
}

std::size_t SamplePoints::closeWorkingBytes() const {
    const std::size_t points = mSettings.maxPoints;
    const std::size_t target =
        mKeepsTarget ? PointSamplesPayload::bytesFor(mNameBytes, mTargetSettings.maxPoints) : 0;
    return PointSamplesPayload::bytesFor(mNameBytes, points) + target +
           OccupancyGrid::mostCells(mOccupancyCell, mSettings.maxRange) * sizeof(std::uint64_t) +
           (points + static_cast<std::size_t>(kNormalBuckets)) * sizeof(void*);
}

void SamplePoints::close(Emitter& out) {
    if (!mSampler) throw std::logic_error("sample_points: close() before open()");
    const std::uint64_t offered = mSampler->offered();
    out.count("sample_candidates", offered);
    PointSamples samples = mSampler->finish();
    const std::size_t sampleCount = samples.size();
    out.count("samples", samples.size());
    out.count("occupied_cells", mOccupancy->cells().size());
    out.emit(std::make_shared<const PointSamplesPayload>(std::move(samples), mOccupancy->cells(),
                                                         mOccupancyCell));
    mSampler.reset();
    mOccupancy.reset();
    if (mTarget) {
        // Where the samples already keep a good share of the scan's returns they are as dense a
        // target as a uniform one: an empty target then says "align to my samples".
        const bool samplesAreDense =
            offered <= kDenseTargetMinRatio * static_cast<std::uint64_t>(sampleCount);
        PointSamples target = mTarget->finish();
        if (samplesAreDense) target.points.clear(), target.normals.clear();
        out.count("target_points", target.size());
        out.emit(std::make_shared<const PointSamplesPayload>(std::move(target), CellSet{},
                                                             mOccupancyCell, SampleRole::Target));
        mTarget.reset();
    }
}

} // namespace rf
