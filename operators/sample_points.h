/// @file
/// @brief `sample_points`: the first half of registration, per scan: a bounded set of oriented
/// points (normal-space sampling on the range-image grid), as one `point_samples` payload, for
/// `register` to gather. The split keeps registration streaming: each tile is reduced as it
/// arrives, and the gathering node waits for one small chunk per scan instead of every tile.
#pragma once

#include "engine/operator.h"
#include "operators/registration/normal_space_sampling.h"
#include "operators/registration/overlap_graph.h"
#include "operators/registration/uniform_surface_sampling.h"

#include <cstdint>
#include <memory>
#include <optional>

namespace rf {

/// Serial (the sampler's candidates are its state). Each tile comes with one halo row above and
/// below, so every own row has the neighbours its grid normal needs (gridNormal()), the same
/// normal bin_to_voxel gives the point. At most NormalSpaceSampler::heldBytesBound(max_points)
/// held between calls, whatever the scan's size: it is all reserved by the call that allocates
/// it (workingBytes()), as stitch reserves its tables' growth.
///
/// The payload also carries the scan's occupancy: the cells of an `occupancy_cell` grid that its
/// returns within max_range fall in (at most OccupancyGrid::mostCells(), also bounded whatever
/// the scan's size), for register's overlap graph.
///
/// With max_target_points > 0 it also keeps the scan's dense ICP target (one return per cell of
/// target_spacing, coarser when the scan has more such cells than max_target_points:
/// uniform_surface_sampling.h) and sends it as a second payload (SampleRole::Target), after the
/// samples, so register can load one scan's target at a time. The target is sent empty, which
/// means "the samples are the target", when the samples keep at least 1/kDenseTargetMinRatio of
/// the scan's candidates: at 1800 columns they keep about a third, and a target of every return
/// changes a pair's error by under 1 % (bench/RESULTS.md, issue 13, session 8); at 18000 they
/// keep 0.4 %, and pairs across the temple's corners only converge with the dense target.
///
/// Counters: "samples" (points kept), "sample_candidates" (returns within max_range with a
/// normal, offered to the sampler), "occupied_cells", "target_points".
class SamplePoints final : public Operator {
public:
    /// Candidates per sample above which the dense target is kept (see above).
    static constexpr std::uint64_t kDenseTargetMinRatio = 8;

    static OperatorSpec spec();
    /// @throw ParamError for max_points < 1, max_range or normal_reach not positive,
    /// occupancy_cell below 0.5 m, target_spacing not positive, max_target_points below 0.
    explicit SamplePoints(const Params& params);

    /// The scanner position and the name of the scan.
    /// @throw RuntimeError if the stream has no ScanInfo header.
    StreamInfo open(const StreamInfo& in, Context& ctx) override;
    int haloRows() const override { return 1; }
    std::size_t heldBytesBound(const StreamInfo& in) const override;
    /// The tile's pending cells, and on the first call the sampler's whole candidate storage and
    /// the occupancy's bound.
    std::size_t workingBytes(const Chunk& in) const override;
    void process(const Chunk& in, Emitter& out) override;
    /// The output payload and the selection's pointer tables.
    std::size_t closeWorkingBytes() const override;
    /// Emits the scan's samples (also when there are none: register then names the scan).
    void close(Emitter& out) override;

    const NormalSpaceSamplingSettings& settings() const { return mSettings; }

private:
    NormalSpaceSamplingSettings mSettings;
    std::size_t occupancyBytesBound() const;

    UniformSurfaceSamplingSettings mTargetSettings;
    bool mKeepsTarget = true;
    std::array<double, 3> mScanner{0, 0, 0};
    std::optional<NormalSpaceSampler> mSampler;
    std::optional<UniformSurfaceSampler> mTarget;
    std::optional<OccupancyGrid> mOccupancy;
    double mOccupancyCell = 1.0;
    std::size_t mNameBytes = 0;
};

} // namespace rf
