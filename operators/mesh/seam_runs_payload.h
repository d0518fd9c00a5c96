/// @file
/// @brief One voxel's seam runs (seam_holes.h) as a payload, so fill_holes can hold them in an
/// accounted, spillable hold buffer until every voxel has been read.
#pragma once

#include "engine/chunk.h"
#include "operators/mesh/seam_holes.h"

#include <span>

namespace rf {

inline constexpr ChunkKind kSeamRunsKind = "seam_runs";
inline constexpr std::uint32_t kSeamRunsFormat = 1;

class SeamRunsPayload final : public Payload {
public:
    explicit SeamRunsPayload(VoxelSeamRuns runs) : mRuns(std::move(runs)) {}
    const VoxelSeamRuns& runs() const { return mRuns; }

    ChunkKind kind() const override { return kSeamRunsKind; }
    std::size_t bytes() const override { return sizeof(SeamRunsPayload) + mRuns.bytes(); }
    /// Wire format: u32 kSeamRunsFormat, u32 voxel, u64 cappedRuns, u64 R runs (u64 from, u64 to,
    /// u32 edges, u32 ambiguous, u64 V × (u64 key, 3 f32), u64 N × 3 f32), u64 G rings (u64 key,
    /// f64 edgeLengthSum, u32 edgeCount, u64 M × (u64 key, 3 f32)); native byte order.
    void serialize(std::vector<std::byte>& out) const override;
    /// @throw RuntimeError "malformed seam_runs payload: ..." for another format, a count larger
    /// than the bytes left, or trailing bytes.
    static PayloadPtr decode(std::span<const std::byte> bytes);

private:
    VoxelSeamRuns mRuns;
};

} // namespace rf
