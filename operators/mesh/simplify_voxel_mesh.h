/// @file
/// @brief Levels of detail of one voxel's welded mesh (seed §2.5.2, §3.6.3: quadric-error edge
/// collapses, Garland & Heckbert 1997) with meshoptimizer 0.18, the seam vertices (and the border
/// vertices next to them) locked, so that neighbouring voxels at any mix of levels still weld
/// along their seams, while the rest of the border (holes, the scanned surface's edge) simplifies
/// along itself; a block that this leaves folded is simplified again with its whole border
/// locked; in sub-blocks when one meshoptimizer call would need too much memory.
#pragma once

#include "operators/mesh/seam_vertex.h"

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

namespace rf {

/// One voxel's welded, indexed triangle mesh.
struct VoxelMesh {
    std::vector<std::array<float, 3>> vertices;        ///< metres
    std::vector<std::array<std::uint32_t, 3>> faces;   ///< indices into vertices, 3 distinct
    /// Vertices shared with neighbouring voxels (merge's seam vertices); .vertex indexes
    /// vertices, ascending, each at most once.
    std::vector<SeamVertex> seams;

    /// Heap bytes of a mesh of these counts (every vector at exactly its size).
    static std::uint64_t bytesFor(std::uint64_t vertices, std::uint64_t faces,
                                  std::uint64_t seams);
};

/// What to build. Validated by the caller (decimate's parameters): 0 <= fullErrorM <= maxErrorM,
/// ratios strictly decreasing in (0, 1], blockFaces >= 1.
struct SimplifySettings {
    /// The first level, "full": the input simplified as far as an error of fullErrorM (m)
    /// allows, with no face target; 0 = the input as it is.
    double fullErrorM = 0.003;
    /// One level per ratio, each made from the level before it, with the target ratio × the
    /// full level's faces (per block).
    std::vector<double> ratios{0.2, 0.1, 0.05};
    /// No level's error (see MeshLevel::errorM) exceeds this (m); a level that would need more to
    /// reach its target stops short of it.
    double maxErrorM = 0.01;
    /// Most faces, and most vertices, one meshoptimizer call is given: a mesh with more is split
    /// into blocks of at most this many, by face centroid.
    std::size_t blockFaces = 500000;
};

/// One level of a voxel's mesh, as simplifyVoxelMesh hands it over.
struct MeshLevel {
    std::size_t index = 0;  ///< 0 = full, k = SimplifySettings::ratios[k - 1]
    /// Vertices are those the faces use, in order of first use; seams are the input's seam
    /// vertices that its faces use (all of merge's), at bit-identical positions, with their keys.
    VoxelMesh mesh;
    std::uint64_t inputFaces = 0;  ///< faces of the level it was made from (the input for full)
    /// meshoptimizer's error estimate (m, its quadric distance) summed over the passes that made
    /// this level from the input: an estimate of how far it lies from the input mesh. The largest
    /// over the blocks; <= maxErrorM.
    double errorM = 0;
};

/// How simplifyVoxelMesh went, over all levels.
struct SimplifyReport {
    std::size_t blocks = 0;  ///< blocks the mesh was split into (1 = one call per level)
    /// Vertices locked besides the borders so that a block's level stays manifold and adds no
    /// edge between shared vertices (see simplifyVoxelMesh).
    std::uint64_t lockedVertices = 0;
    /// Block passes that kept their input because no such locking sufficed.
    std::uint64_t unsimplifiedBlocks = 0;
    /// New edges between shared vertices turned into edges between their faces' other vertices.
    std::uint64_t flippedEdges = 0;
    /// meshopt_simplify calls: one per block and level, and one more per pass run again.
    std::uint64_t passes = 0;
    /// Block passes that were clean only with their whole border locked (see simplifyVoxelMesh).
    std::uint64_t borderLockedBlocks = 0;
};

/// Builds every level of `input` and calls `sink` with each, full first, then one per ratio.
/// A level is freed once the next one is made from it, so at most two are held at a time (the
/// sink must copy what it keeps).
///
/// Method: meshopt_simplify with the vertices each block shares locked, by an unused copy of
/// each (0.18 has no per-vertex lock, but cannot pair a vertex with a copy it does not use, so
/// keeps it): merge's seam vertices, the block's cut vertices, and the border vertices next to
/// either; so every level keeps the seams exactly, while the rest of the border moves along
/// itself. A block pass that stays folded after the rounds below runs again with
/// meshopt_SimplifyLockBorder (every vertex on the topological border, an edge with one face,
/// in place: fewer collapses, fewer that go wrong), then, if still folded, keeps the level
/// before. Seam vertices are border vertices (a voxel's own cells end at its faces). Blocks: the
/// mesh's faces are split in halves by the median of their centroids along the longest side of
/// their bounds, until each half has at most blockFaces faces and vertices; each block is
/// simplified alone (its cut is a border of its own, so also locked) and the blocks' faces are
/// concatenated in block order, sharing the cut vertices. Where two closed fans of faces meet at
/// one vertex (surfaces that touch, two filled holes that touched) and the cut puts one fan in each
/// block, the vertex would be inside both blocks: one fan moves to the other block (if it has room
/// within blockFaces), so the vertex is in one block only. The blocks are made once, for the full
/// level, and kept for every level.
///
/// Guarded: meshoptimizer 0.18 does not check that a collapse keeps the mesh manifold, and next
/// to locked borders it sometimes folds two faces onto each other, or joins two shared vertices
/// by a new edge: mostly a sliver of three seam vertices lying in the voxel face, which the
/// neighbour may make as well, so that the union would hold it twice (an edge with four faces).
/// Such a new edge is refused where the neighbour could make it too: between two vertices of one
/// block cut, or two seam vertices on one of the voxel's lower faces (its neighbour across an
/// upper face refuses them there, so one of the two voxels may keep a sliver, which leaves the
/// union manifold). A refused edge is flipped where its quad allows; what is left, and every
/// fold the input did not have already (merged meshes have a few non-manifold spots where
/// surfaces touch; counting those, no pass of a large voxel was ever clean), makes the block's
/// pass run again from its input with the vertices around the defect
/// locked too (by an unused copy of each: 0.18 cannot pair it, so it stays). A block that is not
/// clean after 8 passes, or would need more than a quarter of its vertices locked, keeps the
/// level before (SimplifyReport counts all three). So every level is as manifold as its input,
/// and any mix of levels welds into a manifold.
///
/// Deterministic: the result depends on the input and the settings only.
/// @throw RuntimeError if a seam vertex, or a vertex two blocks share, is not on the border of
/// its block's mesh (meshoptimizer 0.18 can lock nothing else, so the levels would crack there),
/// or a face names a vertex outside `input.vertices`.
SimplifyReport simplifyVoxelMesh(VoxelMesh input, const SimplifySettings& settings,
                                 const std::function<void(const MeshLevel&)>& sink);

/// Most bytes one meshopt_simplify call (0.18) allocates for a mesh of these counts: about
/// 88 B per vertex and 72 B per face (adjacency, quadrics, collapse candidates and their order),
/// with margin.
std::uint64_t meshoptSimplifyBytes(std::uint64_t vertices, std::uint64_t faces);

/// Most bytes simplifyVoxelMesh allocates besides `input` for an input of these counts: the level
/// being made (the one it is made from takes the place of the input, freed after the full
/// level), the per-vertex tables, and one block's copy, its edge tables, its locked copies and
/// meshoptimizer's state.
std::uint64_t simplifyWorkingBytes(std::uint64_t vertices, std::uint64_t faces,
                                   std::uint64_t seams, std::size_t blockFaces);

} // namespace rf
