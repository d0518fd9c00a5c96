/// @file
/// @brief `sample_points`: the first half of registration, per scan: a bounded set of oriented
/// points (normal-space sampling on the range-image grid), as one `point_samples` payload, for
/// `register` to gather. The split keeps registration streaming: each tile is reduced as it
/// arrives, and the gathering node waits for one small chunk per scan instead of every tile.
#pragma once

#include "engine/operator.h"
#include "operators/registration/normal_space_sampling.h"
#include "operators/registration/overlap_graph.h"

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
/// Counters: "samples" (points kept), "sample_candidates" (returns within max_range with a
/// normal, offered to the sampler), "occupied_cells".
class SamplePoints final : public Operator {
public:
    static OperatorSpec spec();
    /// @throw ParamError for max_points < 1, max_range or normal_reach not positive,
    /// occupancy_cell below 0.5 m.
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

    std::optional<NormalSpaceSampler> mSampler;
    std::optional<OccupancyGrid> mOccupancy;
    double mOccupancyCell = 1.0;
    std::size_t mNameBytes = 0;
};

} // namespace rf
