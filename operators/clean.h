/// @file
/// @brief The `clean` operator (seed §3.6.2, §4.5.2): drops the merged model's small connected
/// components (the floaters that noise and misalignment leave) whole, also where they cross
/// voxel faces, and passes every voxel's remaining mesh on as merge sends it.
#pragma once

#include "engine/operator.h"
#include "operators/mesh/mesh_components.h"
#include "operators/voxels/voxel_grid.h"

#include <cstddef>
#include <cstdint>
#include <memory>
#include <set>
#include <string>
#include <vector>

namespace rf {

/// The `clean` parameters, validated. A check whose parameter is 0 is off.
struct CleanSettings {
    std::uint64_t minTriangles = 100;  ///< drop components with fewer triangles
    double minDiameter = 0.0;          ///< m: drop components whose box diagonal is shorter
};

/// Whether `component` goes: fewer than minTriangles triangles, or a bounding-box diagonal
/// shorter than minDiameter (either is enough; each check is off when its setting is 0).
bool isComponentDropped(const ComponentSummary& component, const CleanSettings& settings);

/// Takes all of merge's voxel streams (Gather::All: voxel after voxel, each voxel's pieces in
/// order) and sends each voxel's cleaned mesh on a sub-stream of its own, named after the voxel
/// ("voxel_3_1_0", seen downstream as "all/voxel_3_1_0") with the voxel's VoxelInfo as header:
/// mesh pieces as merge makes them (faces by voxel-wide vertex rank, each piece's firstVertex
/// continuing the ranks, seam vertices with their keys), so write_ply writes
/// voxel_<x>_<y>_<z>.ply per voxel and stitch welds them as it welds merge's output. A voxel
/// left without faces sends nothing (write_ply writes no file for it, stitch never sees it).
///
/// Components are the model's, not the voxels': a surface that crosses voxel faces is one
/// component even where each voxel's part of it is small. Within a voxel, faces that share a
/// vertex rank are joined (VoxelComponentLabeler); across voxels, components that share a seam
/// vertex (a lattice-edge key, the same vertex in both voxels) are joined
/// (SeamComponentJoiner). A component is dropped when isComponentDropped() says so; its faces
/// go, and so do the vertices no kept face names (a seam vertex with them, in every voxel that
/// has it, since the decision is the component's), and the kept vertices are renumbered in
/// order. With both checks off the output pieces are the input pieces, but for vertices that no
/// face names (merge makes none), which always go.
///
/// Two passes, because a component's fate is known only once every voxel it may reach has been
/// read. process(): labels each voxel's components, keeps per component only its fate or its
/// node in the joiner, and holds every piece in an accounted, spillable hold buffer. close():
/// decides every joined component, then replays the held pieces voxel by voxel: it labels each
/// voxel again from its pieces read in place (the same numbering), then pops them and sends what
/// is kept.
///
/// Memory. The pieces are in a hold buffer (accounted; they spill to disk in order when memory is
/// short). Between calls, in plain memory and growing with the model:
///   - SeamComponentJoiner::kSeamEntryBytes per distinct seam key and kNodeBytes per component
///     that touches a seam (the seam keys are dropped when close() starts deciding);
///   - kFateBytes per component of a voxel;
///   - kVoxelEntryBytes per voxel;
///   - VoxelComponentLabeler::kBytesPerVertex per vertex of the voxel being labeled.
/// workingBytes() counts what a call may add to these, closeWorkingBytes() everything close()
/// holds and allocates beyond the hold buffer (the tables, the largest voxel's labels, two
/// pieces), and heldBytesBound() estimates the total from the input's expected points.
///
/// Deterministic: the same bytes for any threads and budget. The input order is the gather's
/// (member names), spilling keeps bytes and order, components are numbered by lowest vertex
/// rank and joined roots are the lowest node, the seam-key hash map is only looked up, never
/// iterated, and a decision depends on integer sums and float min/max, which no order changes.
///
/// Reruns: a gathering node below clean (stitch) cannot have its streams predicted from the
/// journal, as clean makes sub-streams, so every rerun runs clean again for it, even when nothing
/// changed (stitch then finds its own unit done); with `checkpoint: true` clean replays its
/// checkpoint instead.
///
/// Counters: "components" (the model's), "components_dropped", "faces_kept", "faces_dropped",
/// "vertices_dropped", "voxels_emptied" (voxels left without faces).
class Clean final : public Operator {
public:
    static constexpr std::size_t kFateBytes = sizeof(std::uint32_t);
    /// The voxel's record and its entry in the set that refuses a voxel twice.
    static constexpr std::size_t kVoxelEntryBytes = 128;

    static OperatorSpec spec();
    /// @throw ParamError if min_triangles or min_diameter is negative (or not a number).
    explicit Clean(const Params& params);
    ~Clean() override;
    Clean(const Clean&) = delete;
    Clean& operator=(const Clean&) = delete;

    /// Makes the hold buffer.
    /// @throw RuntimeError if the stream header or a member header is not a merged voxel's
    /// VoxelInfo (per-scan meshes from triangulate are refused).
    StreamInfo open(const StreamInfo& in, Context& ctx) override;
    /// Labels the piece's faces and holds the piece.
    /// @throw RuntimeError if the piece is not a merged voxel's, a voxel comes back after another
    /// one, the piece's firstVertex does not continue its voxel's ranks, or a face names a rank
    /// the voxel has not sent yet.
    void process(const Chunk& in, Emitter& out) override;
    /// Decides the components and sends every voxel's kept faces.
    /// @throw RuntimeError if a held piece fails its checksum when read back.
    void close(Emitter& out) override;

    /// The held pieces (every expected point counted as a vertex with two faces and a seam key)
    /// plus the tables at their largest.
    std::size_t heldBytesBound(const StreamInfo& in) const override;
    /// What the labeler, and when the piece starts a voxel the tables, may grow by.
    std::size_t workingBytes(const Chunk& in) const override;
    std::size_t closeWorkingBytes() const override;

    const CleanSettings& settings() const { return mSettings; }

private:
    struct VoxelRecord {
        VoxelKey voxel;
        std::uint32_t pieces = 0;
        std::uint32_t components = 0;
        std::uint64_t firstFate = 0;  ///< index of its first component's fate in mFates
    };

    bool startsVoxel(const MeshPiece& piece) const;
    void startVoxel(const MeshPiece& piece, std::uint64_t seq);
    void finishVoxel();
    void decideJoinedComponents();
    void cleanVoxel(const VoxelRecord& record, Emitter& out);

    CleanSettings mSettings;
    std::unique_ptr<HoldBuffer> mHeld;       ///< every piece, in input order
    VoxelComponentLabeler mLabeler;
    SeamComponentJoiner mJoiner;
    /// Per component of every voxel, in order: kKeep, kDrop, or its node in mJoiner (until
    /// close() decides the joined ones).
    std::vector<std::uint32_t> mFates;
    std::vector<VoxelRecord> mVoxels;
    std::set<VoxelKey> mVoxelsSeen;
    bool mIsInVoxel = false;
    std::uint64_t mMostPieceBytes = 0;
    std::uint64_t mMostVoxelVertices = 0;
    std::uint64_t mMostVoxelSeams = 0;
    std::uint64_t mMostFinishBytes = 0;
    std::uint64_t mComponents = 0, mComponentsDropped = 0;
    std::uint64_t mFacesKept = 0, mFacesDropped = 0, mVerticesDropped = 0, mVoxelsEmptied = 0;
};

} // namespace rf
