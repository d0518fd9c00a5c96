/// @file
/// @brief The `stitch` sink (seed §4.5): the welded union of every merged voxel mesh, as one PLY.
#pragma once

#include "engine/operator.h"
#include "engine/params.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/formats/ply_format.h"
#include "operators/voxels/voxel_grid.h"

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <set>
#include <string>
#include <unordered_map>
#include <vector>

namespace rf {

/// Gathers all of merge's voxel streams (Gather::All: voxel after voxel, each voxel's pieces in
/// order) and writes them to one PLY file `file` (binary little-endian, or ASCII with
/// `ascii: true`) through PlyWriter, so nothing appears under the final name unless close()
/// succeeds.
///
/// Levels: behind decimate every voxel comes once per level (VoxelInfo::level); `level` names
/// the one to weld, and the other levels' streams are passed over. Without `level` the input must
/// carry no levels (merge's own output).
///
/// Welding: vertices are written as they arrive, except a seam vertex whose lattice-edge key an
/// earlier voxel already wrote: it becomes that earlier output vertex, and must have bit-identical
/// coordinates (merge computes both from the same lattice samples). Faces are remapped from the
/// voxel's vertex ranks to output indices; nothing is dropped. Counters: "welded_vertices"
/// (seam vertices mapped to an earlier one) and "faces" (faces written).
///
/// A voxel starts when a piece has firstVertex 0 or a different voxel key than the one before;
/// each piece's firstVertex must continue the voxel's ranks, and a voxel may appear only once.
///
/// Memory, held in plain memory between calls and growing with the data:
///   - kSeamEntryBytes per distinct seam key (hash node with output index, position, voxel);
///   - kRankEntryBytes per vertex of the voxel being stitched (its rank → output index table,
///     reused, not freed, by the next voxel);
///   - kVoxelEntryBytes per voxel seen (to refuse a voxel twice).
/// A run with S distinct seam keys, V vertices in its largest voxel and N voxels holds about
/// S·kSeamEntryBytes + V·kRankEntryBytes + N·kVoxelEntryBytes.
class Stitch final : public Operator {
public:
    static constexpr std::size_t kSeamEntryBytes = 96;
    static constexpr std::size_t kRankEntryBytes = 2 * sizeof(std::uint32_t);
    static constexpr std::size_t kVoxelEntryBytes = 64;

    static OperatorSpec spec();
    /// @throw ParamError if `file` is empty or contains `{scan}` (the union belongs to no scan), or
    /// `level` is not a plain name.
    explicit Stitch(const Params& params);
    ~Stitch() override;
    Stitch(const Stitch&) = delete;
    Stitch& operator=(const Stitch&) = delete;

    /// Claims `file` and creates the PLY writer's temporaries.
    /// @throw RuntimeError if the stream header or a member header is not a merged voxel's
    /// VoxelInfo, if members carry levels but `level` is not given, or `level` is given and a
    /// member carries none or no member carries it (naming the levels there), or the temporaries
    /// cannot be created; ParamError if another stream is writing the same file.
    StreamInfo open(const StreamInfo& in, Context& ctx) override;
    /// Welds and appends the piece; passes over a piece of another level than `level`.
    /// @throw RuntimeError if the piece is not a merged voxel's, a seam key was written before with
    /// other coordinates or twice in one voxel, a voxel comes back after another one, or a face
    /// names a rank this voxel has not sent yet; std::logic_error if firstVertex does not continue
    /// the voxel's ranks.
    void process(const Chunk& in, Emitter& out) override;
    /// Publishes the PLY. @throw RuntimeError on an I/O error.
    void close(Emitter& out) override;

    /// From in.expectedPoints (every vertex counted as a seam vertex) and the member count;
    /// 0 points known gives the per-voxel part only.
    std::size_t heldBytesBound(const StreamInfo& in) const override;
    /// The call's temporaries (new vertices, remapped faces, sorted seams) plus what the seam map
    /// and the rank table may grow by, counting a reallocation of the table at twice its size.
    std::size_t workingBytes(const Chunk& in) const override;

private:
    struct SeamEntry {
        std::uint32_t output = 0;       ///< index in the output file
        std::uint32_t lastVoxel = 0;    ///< ordinal of the last voxel that named the key
        std::array<float, 3> position{};
        VoxelKey firstVoxel;            ///< the voxel that wrote it, for error messages
    };

    void startVoxel(const VoxelInfo& info, std::uint64_t seq);

    std::filesystem::path mPath;
    PlyEncoding mEncoding;
    std::string mLevel;  ///< "" = the input carries no levels
    std::filesystem::path mClaim;  ///< registry key; empty until claimed
    std::unique_ptr<PlyWriter> mWriter;
    std::unordered_map<std::uint64_t, SeamEntry> mSeams;
    std::vector<std::uint32_t> mRankToOutput;  ///< the current voxel's ranks
    std::set<VoxelKey> mVoxelsSeen;
    VoxelKey mVoxel;
    std::uint32_t mVoxelOrdinal = 0;  ///< 0 = no voxel yet
};

} // namespace rf
