/// @file
/// @brief `bin_to_voxel`: sort a scan's return pixels into the big voxels of a static grid, one
/// sub-stream per (scan, voxel) (seed §3.4.1, §4.3.2, the final "known measurements" variant).
#pragma once

#include "engine/operator.h"
#include "operators/range_image/range_image.h"
#include "operators/voxels/grid_file.h"
#include "operators/voxels/voxel_grid.h"
#include "operators/range_image/grid_normals.h"
#include "operators/voxels/voxel_shard.h"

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
/// that write_grid wrote in a first pass (the seed's dynamic variant).
///
/// Ordered (Concurrency::ParallelOrdered): process() bins tiles concurrently, which is the
/// costly part, into one internal "binned tile" payload each; release() takes them in row order
/// and sends their pieces, since the pieces of one sub-stream must leave in row order with ranks
/// counted on from the previous piece and sub-streams must be created in a fixed order. The
/// outputs are therefore the same, piece for piece, as binning the tiles one after the other.
/// Per-stream state is one entry per voxel touched so far (its VoxelInfo and how many points it
/// received), so it is bounded by the grid's voxel count, not by the image; only release()
/// touches it.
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
    /// Kind of what process() emits for release(): never leaves the operator, so it has no codec.
    static constexpr ChunkKind kBinnedTileKind = "bin_to_voxel/binned_tile";
    static constexpr std::int32_t kMaxCount = kGridMaxCount;
    static constexpr std::int64_t kMaxVoxels = kGridMaxVoxels;

    /// Notes whether the `outside` port has a consumer.
    /// @return the input stream with no chunks expected on it (its sub-streams carry the data).
    /// @throw RuntimeError if the stream has no ScanInfo header.
    StreamInfo open(const StreamInfo& in, Context& ctx) override;

    /// The per-voxel entries of one stream: at most the grid's voxel count of them.
    std::size_t heldBytesBound(const StreamInfo& in) const override;

    /// An upper bound: every return of the own rows in 8 voxels, plus per-piece overheads. It
    /// covers both steps, as the engine keeps it reserved until release() returns: process()'s
    /// binned tile (its points and vectors), then in release() the shards that take over those
    /// points and the VoxelInfo headers and map entries of voxels new to the stream.
    std::size_t workingBytes(const Chunk& in) const override;

    /// One halo row, for the normals of the tile's first and last rows.
    int haloRows() const override { return 1; }

    /// Bins the tile's own rows (halo rows only feed normals) and emits one binned tile
    /// (kBinnedTileKind) with the tile's pieces in VoxelKey order, its outside points (if the
    /// port is taken) and its counts. Reads only what the constructor and open() set, so it may
    /// run on several tiles at once, also while release() runs.
    void process(const Chunk& in, Emitter& out) override;

    /// Takes the binned tiles in row order: sends each piece to its voxel's sub-stream with the
    /// voxel's running rank, in VoxelKey order, then the outside piece (if the port is taken and
    /// the tile has outside returns), and adds the tile's counters.
    /// @throw std::logic_error if `partial` is not a binned tile of this operator.
    void release(PayloadPtr partial, Emitter& out) override;

    const VoxelGrid& grid() const { return mGrid; }

private:
    struct VoxelState {
        std::shared_ptr<const VoxelInfo> info;
        std::uint64_t pointsSent = 0;  ///< rank of the next point of this (scan, voxel)
    };

    VoxelGrid mGrid;
    double mNormalReach = 0;
    bool mSendsOutside = false;
    // release() only:
    std::map<VoxelKey, VoxelState> mVoxels;  ///< of the one stream this instance serves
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
