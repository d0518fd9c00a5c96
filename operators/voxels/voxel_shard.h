/// @file
/// @brief One scan's points inside one big voxel, as they flow from bin_to_voxel to triangulate:
/// a sub-stream per (scan, voxel), made of row-band pieces in image order.
///
/// Ranks: the points of one (scan, voxel) shard are numbered 0, 1, 2, ... in image order (row j,
/// then column i) across all its pieces; a piece knows the rank of its first own point, so faces
/// can name vertices shard-wide without any piece seeing the whole shard. Halo points (from the
/// neighbouring pieces' rows, for triangulate) have the ranks that follow from contiguity.
#pragma once

#include "engine/chunk.h"
#include "engine/operator.h"
#include "operators/range_image/range_image.h"
#include "operators/voxels/voxel_grid.h"

#include <cstdint>
#include <memory>
#include <span>
#include <string_view>
#include <string>
#include <vector>

namespace rf {

inline constexpr ChunkKind kVoxelInfoKind = "voxel_info";
inline constexpr ChunkKind kVoxelShardKind = "voxel_shard";

/// Header of a (scan, voxel) sub-stream, or of a merged voxel's stream (all scans of one voxel
/// merged into one mesh): then `scan` is null and `scans` names the scans merged. Or of a scan's
/// points outside the grid (bin_to_voxel's `outside` port, the seed's surrounding terrain, §4.7):
/// then `isOutside`, `voxel` is unused (0, 0, 0) and both boxes are all of space (±infinity).
/// A merged voxel's mesh at one level of detail (decimate's output) also names its `level`.
struct VoxelInfo final : Payload {
    std::shared_ptr<const ScanInfo> scan;  ///< null for a merged voxel
    VoxelKey voxel;
    bool isOutside = false;
    Box3 extendedBox;  ///< the box whose points this shard holds (own box + overlap)
    Box3 ownBox;       ///< the voxel's half-open own box (VoxelGrid::ownBox)
    std::vector<std::string> scans;  ///< scans merged into this voxel; empty for a shard
    /// Level of detail of a merged voxel's mesh ("full", "20pct", ...: a plain folder name);
    /// empty for merge's own mesh and for shards.
    std::string level;
    /// With a level: the level's error estimate (m) against merge's mesh, >= 0.
    double levelErrorM = 0;

    bool isMerged() const { return scan == nullptr; }
    bool hasLevel() const { return !level.empty(); }
    /// "voxel_3_0_12", or "outside".
    std::string shardName() const { return isOutside ? std::string(kOutsideName) : voxel.name(); }
    static constexpr std::string_view kOutsideName = "outside";

    ChunkKind kind() const override { return kVoxelInfoKind; }
    std::size_t bytes() const override {
        std::size_t names = 0;
        for (const auto& name : scans) names += sizeof(name) + name.size();
        return sizeof(VoxelInfo) + names + level.size();
    }
    /// Wire format: u32 flags (bit 0: has a scan; bit 1: outside, which needs a scan; bit 2: has
    /// a level, which needs no scan), [u64 length, ScanInfo bytes when it has a scan], voxel
    /// (3 × u32), extendedBox and ownBox (6 × f64 each), u64 scan-name count, names (u32 length +
    /// bytes), [level (u32 length + bytes), levelErrorM (f64) when it has a level]. Bit 2 came
    /// with decimate: bytes written before it still decode, and a build without it refuses the
    /// new bytes by their flags.
    void serialize(std::vector<std::byte>& out) const override;
    /// @throw RuntimeError "malformed <kind> payload: ..." for unknown flags, a level on a shard,
    /// an empty level name or a negative or NaN level error, or bytes that do not add up.
    static std::shared_ptr<const VoxelInfo> decode(std::span<const std::byte> bytes);
};

/// A return pixel kept by a shard: its image position, coordinates, surface normal and intensity.
struct ShardPoint {
    std::int32_t i = 0, j = 0;  ///< column and row in the scan's image
    float x = 0, y = 0, z = 0;
    /// Unit normal × 32767 (packNormal, grid_normals.h), towards the scanner, from the whole
    /// image's grid; (0, 0, 0) = unknown (no usable neighbours).
    std::int16_t nx = 0, ny = 0, nz = 0;
    /// The pixel's intensity (range_image.h) × 65535, rounded; 0 when the scan carries none.
    /// Also keeps the wire bytes free of padding.
    std::uint16_t intensity = 0;
};

/// A pixel's intensity in [0, 1] as ShardPoint::intensity (clamped, rounded to the nearest).
inline std::uint16_t packIntensity(float level) {
    const float clamped = level < 0.0f ? 0.0f : level > 1.0f ? 1.0f : level;
    return static_cast<std::uint16_t>(clamped * 65535.0f + 0.5f);
}
/// The inverse of packIntensity, to within 1 / 131070 (in double, so products round once).
inline double unpackIntensity(std::uint16_t packed) { return packed / 65535.0; }

/// The shard's points on image rows [firstRow, firstRow + rows), sorted by (j, i), plus optional
/// halo points on the rows just above and below (at most `halo` rows each side).
class VoxelShard final : public Payload, public RowBand {
public:
    /// `points` = halo-above points, own points, halo-below points, each sorted by (j, i).
    /// @throw std::invalid_argument if the counts do not add up or a point lies outside its rows.
    VoxelShard(std::shared_ptr<const VoxelInfo> info, std::int64_t firstRow, int rows,
               std::uint64_t firstRank, std::vector<ShardPoint> points,
               std::size_t haloAbovePoints, std::size_t haloBelowPoints);

    const VoxelInfo& info() const { return *mInfo; }
    const std::shared_ptr<const VoxelInfo>& infoPtr() const { return mInfo; }
    /// Shard-wide rank of the first own point.
    std::uint64_t firstRank() const { return mFirstRank; }
    /// All stored points (halo included); storedPoints()[k] has rank
    /// firstRank() - haloAbovePoints() + k.
    const std::vector<ShardPoint>& storedPoints() const { return mPoints; }
    std::size_t haloAbovePoints() const { return mHaloAbove; }
    std::size_t haloBelowPoints() const { return mHaloBelow; }
    std::span<const ShardPoint> ownPoints() const;

    // RowBand (gridRows = the scan's height)
    std::int64_t firstRow() const override { return mFirstRow; }
    int rowCount() const override { return mRows; }
    std::int64_t gridRows() const override { return mInfo->scan->height; }
    /// Neighbours of another voxel or rows that are not adjacent contribute nothing.
    PayloadPtr withHalo(const std::vector<const Payload*>& above,
                        const std::vector<const Payload*>& below, int halo) const override;

    // Payload
    ChunkKind kind() const override { return kVoxelShardKind; }
    std::size_t bytes() const override { return sizeof(VoxelShard) + mPoints.size() * sizeof(ShardPoint); }
    std::uint64_t points() const override { return ownPoints().size(); }
    void serialize(std::vector<std::byte>& out) const override;
    static PayloadPtr decode(std::span<const std::byte> bytes);

private:
    std::shared_ptr<const VoxelInfo> mInfo;
    std::int64_t mFirstRow;
    int mRows;
    std::uint64_t mFirstRank;
    std::vector<ShardPoint> mPoints;
    std::size_t mHaloAbove, mHaloBelow;
};

} // namespace rf
