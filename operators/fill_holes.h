/// @file
/// @brief The `fill_holes` operator (seed §3.6.2, §4.5.2): patches the small holes of every merged
/// voxel mesh with surfaces that continue the mesh around them (mesh/hole_filling.h: Liepa's
/// minimum-weight triangulation, refinement and bi-Laplacian fairing).
///
/// Input: merge's (or clean's) per-voxel streams of mesh pieces. Output: the same pieces, byte
/// for byte, then one more piece with the patches' new vertices (the next ranks after the
/// voxel's) and faces. Seam vertices keep their keys, so write_ply and stitch take the output as
/// they take merge's.
///
/// What is filled: a boundary loop of at most `max_edges` edges whose bounding-box diagonal is at
/// most `max_diameter`. Larger loops are the border of the scanned surface and stay open. A loop
/// through one of the voxel's seam vertices (the vertices it shares with a neighbour, on its
/// faces) is not filled here: it is part of a hole that crosses the voxel face, and a patch made
/// by one voxel alone could overlap one made by its neighbour. Those are counted
/// ("holes_on_seams") and left open: filling them consistently across voxels is not built yet.
///
/// Memory: the voxel's pieces wait in an accounted, spillable hold buffer; close() builds the
/// voxel's whole mesh, kMeshBytesPerVertex per vertex and kMeshBytesPerFace per face
/// (closeWorkingBytes), and reads the pieces back once more to send them.
///
/// Deterministic: the patches depend only on the voxel's mesh, so the bytes are the same for any
/// threads, budget or spilling.
///
/// Counters: "loops", "holes_filled", "holes_too_large", "holes_on_seams", "holes_ambiguous"
/// (loops through a vertex with two boundary exits), "added_faces", "added_vertices".
#pragma once

#include "engine/operator.h"
#include "operators/mesh/hole_filling.h"

#include <cstddef>
#include <cstdint>
#include <memory>

namespace rf {

class FillHoles final : public Operator {
public:
    /// The mesh's vertex, its lock flag and its share of the loop search.
    static constexpr std::size_t kMeshBytesPerVertex = 3 * sizeof(float) + 1;
    /// The face, its three half-edges (sorted), and the boundary and ring data around holes.
    static constexpr std::size_t kMeshBytesPerFace = 3 * sizeof(std::uint32_t) + 3 * 16 + 16;
    /// Patches, refinement and the fairing solve of the largest hole allowed.
    static constexpr std::size_t kPatchBytes = 8u << 20;

    static OperatorSpec spec();
    /// @throw ParamError for max_edges < 3 or a max_diameter that is not positive.
    explicit FillHoles(const Params& params);
    ~FillHoles() override;
    FillHoles(const FillHoles&) = delete;
    FillHoles& operator=(const FillHoles&) = delete;

    /// @throw RuntimeError if the stream is not a merged voxel's (per-scan meshes have no seams
    /// to respect and are refused).
    StreamInfo open(const StreamInfo& in, Context& ctx) override;
    std::size_t workingBytes(const Chunk& in) const override;
    std::size_t closeWorkingBytes() const override;
    /// Holds the piece. @throw RuntimeError if its firstVertex does not continue the voxel's
    /// ranks.
    void process(const Chunk& in, Emitter& out) override;
    /// Fills the voxel's holes and sends its pieces and the patch piece.
    void close(Emitter& out) override;

    const HoleFillingSettings& settings() const { return mSettings; }

private:
    struct State;
    HoleFillingSettings mSettings;
    std::unique_ptr<State> mState;
};

} // namespace rf
