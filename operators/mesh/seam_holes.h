/// @file
/// @brief Holes that cross voxel faces (seed §3.6.2): each voxel's boundary is cut into runs
/// from one seam vertex to the next; the runs of all voxels, joined by the seam vertices' keys,
/// are the model's boundary loops there; each small loop is filled (hole_filling.h) as one patch,
/// which one voxel takes.
///
/// Why runs: a hole that crosses a voxel face is, in each voxel, a stretch of boundary that
/// starts and ends on the face, and in the welded model one loop. Within a voxel its boundary
/// also runs along the face (the edges both voxels have there, each in its own direction); those
/// cancel when the runs are joined, so what remains is what the welded model would show, found
/// without welding it. Only the boundary near seams leaves the voxel: the data is small.
///
/// Identities across voxels: a seam vertex has its lattice-edge key (bit 63 clear); any other
/// vertex a patch uses has an alias key (aliasKey: bit 63 set, the voxel's ordinal, its rank).
/// The voxel that takes a patch carries copies of the other voxels' vertices with those keys,
/// and the other voxels mark the originals with the same keys, so stitch welds them and
/// decimate keeps them like seams: any mix of levels stays closed there.
///
/// Deterministic: runs are found in order of their first boundary half-edge, loops in order of
/// their first run, and ties (which voxel takes a patch) go to the lowest voxel ordinal.
#pragma once

#include "operators/mesh/hole_filling.h"

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace rf {

inline constexpr std::uint64_t kAliasKeyBit = std::uint64_t{1} << 63;

/// The key of vertex `rank` of the voxel with this ordinal (< 2^31) when it is not a seam vertex.
/// @throw std::invalid_argument for an ordinal of 2^31 or more.
std::uint64_t aliasKey(std::uint32_t voxelOrdinal, std::uint32_t rank);
inline bool isAliasKey(std::uint64_t key) { return (key & kAliasKeyBit) != 0; }
inline std::uint32_t aliasVoxel(std::uint64_t key) {
    return static_cast<std::uint32_t>((key & ~kAliasKeyBit) >> 32);
}
inline std::uint32_t aliasRank(std::uint64_t key) { return static_cast<std::uint32_t>(key); }

struct KeyedVertex {
    std::uint64_t key = 0;
    std::array<float, 3> position{0, 0, 0};
    bool operator==(const KeyedVertex&) const = default;
};

/// A stretch of one voxel's boundary from a seam vertex along its boundary half-edges (in the
/// faces' orientation) to the next seam vertex.
struct SeamRun {
    std::uint64_t from = 0;    ///< key of its first vertex (a seam vertex)
    std::uint64_t to = 0;      ///< key of its last vertex; 0 when the run is ambiguous
    std::uint32_t edges = 0;
    /// It reached a vertex with no boundary exit or several (holes touching at a vertex, a
    /// non-manifold spot) before a seam vertex: it is not part of a loop that can be filled.
    bool isAmbiguous = false;
    /// edges + 1 vertices and one outside normal (the face that has the half-edge) per edge; empty
    /// when the run is ambiguous, longer than the longest hole, or beyond the voxel's byte cap.
    std::vector<KeyedVertex> vertices;
    std::vector<std::array<float, 3>> outsideNormals;
    bool hasGeometry() const { return !vertices.empty(); }
    bool operator==(const SeamRun&) const = default;
};

/// Around one vertex of a run, within its voxel: what hole filling needs (HoleRing).
struct SeamRing {
    std::uint64_t key = 0;
    std::vector<KeyedVertex> neighbours;
    double edgeLengthSum = 0;
    std::uint32_t edgeCount = 0;
    bool operator==(const SeamRing&) const = default;
};

/// Everything one voxel contributes.
struct VoxelSeamRuns {
    std::uint32_t voxel = 0;        ///< the voxel's ordinal
    std::vector<SeamRun> runs;
    std::vector<SeamRing> rings;    ///< of the vertices of runs with geometry, sorted by key
    std::uint64_t cappedRuns = 0;   ///< runs left without geometry by the byte cap
    /// Bytes held in memory (what a payload carrying it accounts).
    std::size_t bytes() const;
    bool operator==(const VoxelSeamRuns&) const = default;
};

/// Bytes per boundary half-edge a run with geometry holds, with its ring, at most (for bounds).
inline constexpr std::size_t kSeamRunBytesPerEdge = 512;

/// The runs of one voxel's mesh. `seamKeys[v]` is vertex v's seam key, or 0 when v is not a
/// seam vertex (no lattice-edge key is 0). Runs keep geometry while they have at most maxEdges
/// edges and the voxel's runs stay within maxBytes (VoxelSeamRuns::bytes); later runs are kept
/// without it (counted in cappedRuns).
/// @throw std::invalid_argument if seamKeys is not one per vertex or a face names a vertex
/// outside the mesh.
VoxelSeamRuns extractSeamRuns(const TriangleMesh& mesh, const std::vector<std::uint64_t>& seamKeys,
                              std::uint32_t voxelOrdinal, std::size_t maxEdges,
                              std::size_t maxBytes);
/// The same, with the mesh's border already found (BoundaryExits over boundaryHalfEdges(mesh)).
VoxelSeamRuns extractSeamRuns(const TriangleMesh& mesh, const BoundaryExits& exits,
                              const std::vector<std::uint64_t>& seamKeys,
                              std::uint32_t voxelOrdinal, std::size_t maxEdges,
                              std::size_t maxBytes);

/// One filled hole: its faces go to voxel `owner`.
struct SeamPatch {
    std::uint32_t owner = 0;
    std::vector<KeyedVertex> loop;             ///< the hole's existing vertices
    std::vector<std::array<float, 3>> added;   ///< new vertices
    /// Counter-clockwise, over loop (index < loop.size()) then added (index − loop.size()).
    std::vector<std::array<std::uint32_t, 3>> faces;
};

struct SeamHoleReport {
    std::uint64_t loops = 0;      ///< closed loops of the joined runs
    std::uint64_t filled = 0;
    std::uint64_t tooLarge = 0;   ///< more than maxEdges edges or wider than maxDiameter
    std::uint64_t ambiguous = 0;  ///< through a vertex with several exits, or passing one twice
    std::uint64_t capped = 0;     ///< small enough, but a run lost its geometry to the byte cap
    /// No voxel can take the patch: in each, a seam vertex would end up inside its mesh (the
    /// hole touches a face from both sides at one vertex).
    std::uint64_t unowned = 0;
    std::uint64_t addedFaces = 0;
    std::uint64_t addedVertices = 0;
};

/// Bytes a patch holds (for the bound on what fillSeamHoles keeps).
std::size_t patchBytes(const SeamPatch& patch);

/// Joins every voxel's runs into loops and fills the small ones, in order, while the patches
/// kept stay within maxPatchBytes (patchBytes); the loops after that stay open, counted as
/// capped. `voxels` in ordinal order, each voxel once.
std::vector<SeamPatch> fillSeamHoles(const std::vector<VoxelSeamRuns>& voxels,
                                     const HoleFillingSettings& settings, SeamHoleReport& report,
                                     std::size_t maxPatchBytes);

} // namespace rf
