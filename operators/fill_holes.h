/// @file
/// @brief The `fill_holes` operator (seed §3.6.2, §4.5.2): patches the merged model's small
/// holes with surfaces that continue the mesh around them (mesh/hole_filling.h: Liepa's
/// minimum-weight triangulation, refinement and bi-Laplacian fairing), also the holes that cross
/// voxel faces (mesh/seam_holes.h).
///
/// Input: all of merge's (or clean's) voxel streams (Gather::All: voxel after voxel, each voxel's
/// pieces in order). Output: each voxel's mesh on a sub-stream of its own, named after the voxel
/// ("voxel_3_1_0") with the voxel's VoxelInfo as header, as clean sends it: the voxel's pieces
/// (their vertices and faces unchanged), then a piece with the patches of the holes inside the
/// voxel, then a piece with the patches of crossing holes that the voxel takes. Seam vertices
/// keep their keys, so write_ply, decimate and stitch take the output as they take merge's.
///
/// What is filled: a boundary loop of the welded model with at most `max_edges` edges whose
/// bounding-box diagonal is at most `max_diameter`. Larger loops are the border of the scanned
/// surface and stay open. A loop inside one voxel is filled from that voxel's mesh alone. A loop
/// that reaches a voxel face is joined across the voxels (each voxel's stretches of boundary
/// between seam vertices, cancelled where two voxels share a face edge) and filled once; the
/// voxel with most of its edges takes the patch, with copies of the other voxels' vertices under
/// shared keys, which those voxels' pieces then also carry as seam vertices (an alias key:
/// seam_holes.h), so stitch welds the patch in and decimate keeps its rim exactly in every
/// voxel. Loops through a vertex with two boundary exits are left open (counted).
///
/// Two passes, because a crossing hole is known only once every voxel it reaches has been read.
/// process() holds each voxel's pieces; when the voxel ends it builds the voxel's mesh, fills its
/// inner holes, and keeps its seam runs; close() joins the runs, fills the crossing holes, then
/// replays every voxel and sends it.
///
/// Memory: the pieces, the inner patches and the seam runs wait in accounted, spillable hold
/// buffers. Ending a voxel builds its whole mesh: kMeshBytesPerVertex per vertex and
/// kMeshBytesPerFace per face, plus kPatchBytes and at most runBytesCap() of seam runs
/// (reserved by workingBytes of the piece that starts the next voxel, or by closeWorkingBytes).
/// close() holds every voxel's seam runs at once (their bytes, counted as they are made) and one
/// voxel's pieces while it is sent. A voxel whose runs would pass their cap keeps the
/// rest without geometry; the holes they belong to stay open ("seam_holes_capped").
///
/// Deterministic: the input order is the gather's, patches depend only on the meshes, and
/// spilling keeps bytes and order, so the bytes are the same for any threads, budget or spilling.
///
/// Counters: inner holes "loops", "holes_filled", "holes_too_large", "holes_ambiguous" (loops
/// through a vertex with two boundary exits); "holes_on_seams" (the voxels' loops through seam
/// vertices, handed to the crossing-hole step); crossing holes "seam_loops", "seam_holes_filled",
/// "seam_holes_too_large", "seam_holes_ambiguous", "seam_holes_capped"; "added_faces",
/// "added_vertices" (both kinds).
#pragma once

#include "engine/operator.h"
#include "operators/mesh/hole_filling.h"
#include "operators/voxels/voxel_grid.h"

#include <cstddef>
#include <cstdint>
#include <memory>
#include <set>
#include <vector>

namespace rf {

class FillHoles final : public Operator {
public:
    /// The mesh's vertex, its seam key and lock flag, and its share of the loop search.
    static constexpr std::size_t kMeshBytesPerVertex = 3 * sizeof(float) + 8 + 1 + 8;
    /// The face, its three half-edges (sorted), and the boundary and ring data around holes.
    static constexpr std::size_t kMeshBytesPerFace = 3 * sizeof(std::uint32_t) + 3 * 16 + 16;
    /// Patches, refinement and the fairing solve of the largest hole allowed.
    static constexpr std::size_t kPatchBytes = 8u << 20;
    /// Most bytes of seam runs kept with geometry per voxel: kRunBytesPerFace per face of the
    /// voxel, at least kMinRunBytes and at most kMaxRunBytesPerVoxel (a voxel's boundary near its
    /// seams is a small part of it).
    static constexpr std::size_t kMaxRunBytesPerVoxel = 4u << 20;
    static constexpr std::size_t kMinRunBytes = 64u << 10;
    static constexpr std::size_t kRunBytesPerFace = 16;
    /// A voxel's record.
    static constexpr std::size_t kVoxelEntryBytes = 160;

    static OperatorSpec spec();
    /// @throw ParamError for max_edges < 3 or a max_diameter that is not positive.
    explicit FillHoles(const Params& params);
    ~FillHoles() override;
    FillHoles(const FillHoles&) = delete;
    FillHoles& operator=(const FillHoles&) = delete;

    /// @throw RuntimeError if the stream or a member is not a merged voxel's (per-scan meshes
    /// have no seams to respect and are refused).
    StreamInfo open(const StreamInfo& in, Context& ctx) override;
    std::size_t workingBytes(const Chunk& in) const override;
    std::size_t closeWorkingBytes() const override;
    std::size_t heldBytesBound(const StreamInfo& in) const override;
    /// Holds the piece; ends the voxel before it when the piece starts another.
    /// @throw RuntimeError if a voxel comes back after another one, a piece's firstVertex does
    /// not continue its voxel's ranks, or a face names a rank the voxel has not sent.
    void process(const Chunk& in, Emitter& out) override;
    /// Fills the crossing holes and sends every voxel.
    void close(Emitter& out) override;

    const HoleFillingSettings& settings() const { return mSettings; }

private:
    struct VoxelRecord;
    struct Sending;
    bool startsVoxel(const Chunk& in) const;
    void finishVoxel();
    void sendVoxel(const VoxelRecord& record, Sending& sending, Emitter& out);
    std::size_t finishBytes() const;
    std::size_t runBytesCap() const;

    HoleFillingSettings mSettings;
    std::unique_ptr<HoldBuffer> mHeld;       ///< every voxel's pieces and inner patch, in order
    std::unique_ptr<HoldBuffer> mRunsHeld;   ///< every voxel's seam runs, in order
    std::vector<VoxelRecord> mVoxels;
    std::set<VoxelKey> mVoxelsSeen;
    bool mIsInVoxel = false;
    std::uint64_t mVertices = 0, mFaces = 0;  ///< of the voxel being read
    std::uint64_t mRunBytes = 0;              ///< of every voxel's seam runs
    std::uint64_t mMostPieceBytes = 0;
    HoleFillingReport mInner;
};

} // namespace rf
