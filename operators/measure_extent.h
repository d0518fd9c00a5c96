/// @file
/// @brief `measure_extent`: the first half of the first pass of the seed's dynamic voxel grid
/// (§4.3.2, first variant): the extent of one scan's returns, as one small `extent` payload.
/// write_grid gathers every scan's and writes the grid file bin_to_voxel's `grid_file` reads in
/// the second pass. For when the extent of the geometry is not known beforehand; the seed's final
/// model used the static grid instead.
///
/// Input: the image tiles of one scan (one instance per stream). Output: at close(), one
/// ScanExtent on that stream. The split is what keeps the pass streaming: a node that gathers
/// every scan into one stream only starts once everything upstream has finished, so if it took
/// the tiles, every tile of every scan would wait (and spill) for it; here each tile is reduced
/// as it arrives and the gathering node (write_grid) waits for one tiny chunk per scan.
#pragma once

#include "engine/chunk.h"
#include "engine/operator.h"

#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace rf {

inline constexpr ChunkKind kExtentKind = "extent";

/// The extent of one scan's returns: min and max of every coordinate over its return pixels, in
/// double (exact: each is one of the pixels' floats), and how many returns there were. A scan
/// with no return has returns == 0, min +infinity and max -infinity, which combine() leaves out
/// by itself. Min, max and sums of counts do not depend on order, so any order of combining
/// gives the same bits.
struct ScanExtent final : Payload {
    static constexpr double kInf = std::numeric_limits<double>::infinity();

    std::string scan;  ///< the stream's (scan's) name
    std::array<double, 3> min{kInf, kInf, kInf};
    std::array<double, 3> max{-kInf, -kInf, -kInf};
    std::uint64_t returns = 0;

    /// Widens this extent to hold `other`'s too (its name is kept).
    void combine(const ScanExtent& other);

    ChunkKind kind() const override { return kExtentKind; }
    std::size_t bytes() const override { return sizeof(ScanExtent) + scan.size(); }
    /// 0: it carries no point, only a summary of them (throughput figures count points moved).
    std::uint64_t points() const override { return 0; }
    /// Wire format: name (u32 length + bytes), min (3 × f64), max (3 × f64), u64 returns.
    void serialize(std::vector<std::byte>& out) const override;
    /// @throw RuntimeError for truncated or trailing bytes, or an extent that cannot be one
    /// (returns > 0 with a NaN, infinite or inverted axis; returns == 0 with a finite bound).
    static std::shared_ptr<const ScanExtent> decode(std::span<const std::byte> bytes);
};

/// Serial: process() folds each tile into a running ScanExtent, so the only state is that
/// (about 100 bytes) and no tile is held past its process() call.
class MeasureExtent final : public Operator {
public:
    static OperatorSpec spec();
    explicit MeasureExtent(const Params& params);
    /// Takes the stream's name for the extent. @return `in` unchanged.
    StreamInfo open(const StreamInfo& in, Context& ctx) override;
    /// 0: process() allocates nothing.
    std::size_t workingBytes(const Chunk& in) const override;
    void process(const Chunk& in, Emitter& out) override;
    /// Emits the scan's ScanExtent (also for a scan without returns, so write_grid sees every
    /// scan) and counts `returns`.
    void close(Emitter& out) override;

private:
    ScanExtent mExtent;
};

} // namespace rf
