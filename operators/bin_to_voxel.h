/// @file
/// @brief `bin_to_voxel`: sort a scan's return pixels into the big voxels of a static grid, one
/// sub-stream per (scan, voxel) (seed §3.4.1, §4.3.2, the final "known measurements" variant).
#pragma once

#include "engine/operator.h"
#include "operators/common/range_image.h"
#include "operators/common/voxel_grid.h"
#include "operators/common/grid_normals.h"
#include "operators/common/voxel_shard.h"

#include <cstdint>
#include <map>
#include <memory>
#include <utility>
#include <vector>

namespace rf {

/// For each image tile, emits one VoxelShard piece per voxel the tile's own rows touch, on the
/// sub-stream named VoxelKey::name() of the tile's stream, whose header is that voxel's
/// VoxelInfo. A return lands in every voxel whose extended box holds it (1..8 voxels). Returns
/// outside the grid and its margin (the seed's surrounding terrain, §4.7) go to the `outside`
/// port as one more shard per scan, the sub-stream "outside" (VoxelInfo::isOutside), when a node
/// takes that port; otherwise they are dropped. Either way they are counted ("outside_points").
/// Nothing flows on the main stream. The grid comes from the parameters, or from a grid file
/// that measure_extent wrote in a first pass (the seed's dynamic variant).
///
/// Serial: pieces of one sub-stream must leave in row order, with ranks counted on from the
/// previous piece. Per-stream state is one entry per voxel touched so far (its VoxelInfo and how
/// many points it received), so it is bounded by the grid's voxel count, not by the image.
///
/// Counters: "returns_in" (return pixels of own rows), "binned_points" (points put in voxels, a
/// point in k voxels counted k times), "outside_points" (returns in no voxel, sent or dropped).
class BinToVoxel final : public Operator {
public:
    static OperatorSpec spec();

    /// @throw ParamError if origin is not 3 finite numbers, counts not 3 whole numbers in
    /// 1..kMaxCount with a product of at most kMaxVoxels, size not > 0, or overlap not in
    /// [0, size / 2).
    explicit BinToVoxel(const Params& params);

    static constexpr std::size_t kOutsidePort = 1;  ///< index of `outside` in spec().outputs
    static constexpr std::int32_t kMaxCount = 4096;
    static constexpr std::int64_t kMaxVoxels = std::int64_t{1} << 20;

    /// Notes whether the `outside` port has a consumer.
    /// @return the input stream with no chunks expected on it (its sub-streams carry the data).
    /// @throw RuntimeError if the stream has no ScanInfo header.
    StreamInfo open(const StreamInfo& in, Context& ctx) override;

    /// The per-voxel entries of one stream: at most the grid's voxel count of them.
    std::size_t heldBytesBound(const StreamInfo& in) const override;

    /// An upper bound: every return of the own rows in 8 voxels, plus per-piece overheads.
    std::size_t workingBytes(const Chunk& in) const override;

    /// One halo row, for the normals of the tile's first and last rows.
    int haloRows() const override { return 1; }

    /// Bins the tile's own rows (halo rows only feed normals) and emits its pieces in VoxelKey
    /// order, then its outside piece (if the port is taken and the tile has outside returns).
    void process(const Chunk& in, Emitter& out) override;

    const VoxelGrid& grid() const { return mGrid; }

private:
    struct VoxelState {
        std::shared_ptr<const VoxelInfo> info;
        std::uint64_t pointsSent = 0;  ///< rank of the next point of this (scan, voxel)
    };

    VoxelGrid mGrid;
    double mNormalReach = 0;
    std::map<VoxelKey, VoxelState> mVoxels;  ///< of the one stream this instance serves
    bool mSendsOutside = false;
    VoxelState mOutside;
};

/// What binTile() saw in the tile's own rows.
struct BinCounts {
    std::uint64_t returns = 0;  ///< return pixels
    std::uint64_t binned = 0;   ///< sum over voxels of the points put in each
    std::uint64_t outside = 0;  ///< returns in no voxel
};

/// The kernel: for every voxel that holds at least one return of `tile`'s own rows, those
/// points in row-major image order (global i, j), voxels in VoxelKey order. Each vector's
/// capacity equals its size. Each point carries its gridNormal() (with `normalReach`), from the
/// tile's stored rows. @param counts if not null, receives the tile's counts.
/// @param outside if not null, receives the returns in no voxel, in the same order and form.
/// @throw std::invalid_argument if the grid breaks VoxelGrid's ranges.
std::vector<std::pair<VoxelKey, std::vector<ShardPoint>>> binTile(
    const ImageTile& tile, const VoxelGrid& grid, BinCounts* counts = nullptr,
    double normalReach = kDefaultNormalReach, std::vector<ShardPoint>* outside = nullptr);

} // namespace rf
