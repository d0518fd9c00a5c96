/// @file
/// @brief The topology of the welded union of meshes: welding, degenerate and duplicate faces,
/// edge classes and orientation, connected components, boundary loops, and boundary edges on
/// voxel faces (the crack metric of issue 12). A simple in-core reference for tests and for
/// bench/mesh_accuracy_main.cpp, not a streaming operator.
///
/// Welding: vertices with equal coordinates (float ==, found by hashing the bit patterns with
/// -0 taken as +0) become one vertex, within a file and across files. That is how our voxel files
/// share the vertices on their common faces, so the union of crack-free voxel files is one surface.
/// Welded vertices are numbered in the order first seen (file order, then vertex order), which
/// makes every figure, including the boundary loop tracing below, independent of hashing.
///
/// Faces with a repeated vertex after welding have no three edges: they are counted as degenerate
/// and left out of every edge, component and loop figure. Zero-area faces with three distinct
/// vertices are degenerate too but stay in (their edges are real edges of the surface). Duplicate
/// faces stay in as well, so they also show as non-manifold edges.
///
/// Memory (the whole union is in memory): while adding, 12 bytes per welded vertex, 8 to 16 per
/// welded vertex of weld table (kept at most half full), 12 per face, plus the file being added
/// (its PlyMesh and 4 bytes per vertex of index map). result() works in phases that free what
/// they used; the largest is either the edges (24 bytes per face: three sorted 64-bit keys) or
/// the components (8 bytes per welded vertex and 32 per component), plus 8 bytes per boundary
/// edge kept throughout and about 40 more per boundary edge while tracing loops. So about 28
/// bytes per vertex and 36 per face at the peak (26 M triangles, 13.7 M vertices: 1.3 GB).
/// heldBytes() and MeshTopology::analysisBytes give the figures of a run.
#pragma once

#include "operators/formats/ply_format.h"

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace rf {

/// The planes of a voxel grid: x = origin[0] + k·size for every integer k, and y, z likewise
/// (the faces of VoxelGrid's own boxes, however many voxels the grid has).
struct VoxelFacePlanes {
    std::array<double, 3> origin{0, 0, 0};
    double size = 1;  ///< > 0
};

/// What MeshTopologyBuilder::result() is asked beyond the fixed figures.
struct TopologyOptions {
    /// Count boundary edges on these planes (MeshTopology::boundaryEdgesOnVoxelFaces).
    std::optional<VoxelFacePlanes> voxelFaces;
    /// Count components with fewer triangles than this.
    std::optional<std::uint64_t> minTriangles;
    /// Count components whose bounding-box diagonal is shorter than this (metres).
    std::optional<double> minDiameterM;
};

/// Bucket labels of MeshTopology::componentsByTriangles and boundaryLoopsByEdges, for reports.
inline constexpr std::array<const char*, 5> kComponentTriangleBuckets = {
    "1", "2-9", "10-99", "100-999", ">=1000"};
inline constexpr std::array<const char*, 5> kBoundaryLoopEdgeBuckets = {
    "<=8", "9-32", "33-128", "129-512", ">512"};

/// Two endpoints within this fraction of the grid size of the same plane lie on it.
inline constexpr double kVoxelFaceTolerance = 1e-6;

struct MeshTopology {
    std::uint64_t meshes = 0;
    std::uint64_t inputVertices = 0;  ///< summed over the files, before welding
    std::uint64_t vertices = 0;       ///< after welding
    std::uint64_t faces = 0;          ///< every face of every file
    std::uint64_t unreferencedVertices = 0;  ///< welded vertices no face names
    /// Faces with a repeated vertex (after welding) or a zero cross product of two edges.
    std::uint64_t degenerateFaces = 0;
    /// The degenerate faces with a repeated vertex: left out of the figures below.
    std::uint64_t facesWithRepeatedVertex = 0;
    /// Faces with the same vertex set as an earlier face (any order or orientation): a face and
    /// two copies count 2.
    std::uint64_t duplicateFaces = 0;

    /// Distinct vertex pairs joined by a face, by how many faces hold them.
    std::uint64_t edges = 0;
    std::uint64_t boundaryEdges = 0;     ///< 1 face
    std::uint64_t manifoldEdges = 0;     ///< 2 faces
    std::uint64_t nonManifoldEdges = 0;  ///< 3 or more faces
    /// Manifold edges whose two faces traverse them in the same direction (the faces disagree on
    /// orientation). With 3 or more faces no orientation can agree, so those only count above.
    std::uint64_t inconsistentlyOrientedEdges = 0;

    /// Sets of faces connected through shared (welded) vertices.
    std::uint64_t components = 0;
    /// By triangle count; buckets as kComponentTriangleBuckets.
    std::array<std::uint64_t, 5> componentsByTriangles{};
    std::optional<std::uint64_t> componentsBelowMinTriangles;  ///< when asked
    std::optional<std::uint64_t> componentsBelowMinDiameter;   ///< when asked

    /// Boundary edges traced into closed loops in which no vertex repeats (see result()).
    std::uint64_t boundaryLoops = 0;
    /// By edge count; buckets as kBoundaryLoopEdgeBuckets.
    std::array<std::uint64_t, 5> boundaryLoopsByEdges{};
    std::uint64_t longestBoundaryLoopEdges = 0;  ///< 0 without loops
    /// Boundary paths that cannot close: they end at vertices with an odd number of boundary
    /// edges, which only non-manifold edges make. 0 on a manifold surface.
    std::uint64_t openBoundaryChains = 0;
    std::uint64_t openBoundaryChainEdges = 0;

    /// Boundary edges whose two endpoints lie on the same voxel face plane (when planes were
    /// given). On a crack-free union of voxel files this is 0, except where the scanned surface
    /// itself ends on a face.
    std::optional<std::uint64_t> boundaryEdgesOnVoxelFaces;

    /// Peak bytes result() held beyond the builder's heldBytes().
    std::uint64_t analysisBytes = 0;
};

/// Welds meshes added one at a time (they may be freed after addMesh) and analyses their union.
/// Not thread-safe.
class MeshTopologyBuilder {
public:
    /// Most welded vertices: edge keys pack two vertex numbers and a direction into 64 bits.
    static constexpr std::uint64_t kMaxVertices = std::uint64_t{1} << 31;

    /// Adds the vertices (welded) and faces of `mesh`; `source` names it in errors.
    /// @throw RuntimeError "SOURCE: vertex N: ..." for a non-finite coordinate, "SOURCE: face N:
    /// ..." for an index beyond the mesh's vertices, and "SOURCE: ..." beyond kMaxVertices welded
    /// vertices or 2^32 faces in all. Nothing of the mesh is added then.
    void addMesh(const PlyMesh& mesh, const std::string& source);

    /// The figures over every mesh added so far. Boundary loops are traced over the boundary
    /// edges as undirected edges (orientation is reported apart, and one flipped face must not
    /// break a hole's loop): walks start at vertices with an odd boundary count first, then at
    /// every vertex in welded order; a walk always takes the unused boundary edge to the lowest
    /// numbered neighbour, and whenever it reaches a vertex already on its path, the closed part
    /// is cut off as one loop. So two holes touching at a vertex are two loops, and the result
    /// is the same on every run.
    /// @throw std::invalid_argument for voxel planes with a size that is not finite and > 0, or
    /// a minimum diameter that is not finite.
    MeshTopology result(const TopologyOptions& options = {}) const;

    std::uint64_t vertices() const { return mVertices.size(); }
    std::uint64_t faces() const { return mFaces.size(); }
    /// Bytes held between calls: welded vertices, weld table, faces.
    std::uint64_t heldBytes() const;

private:
    /// The welded number of `v`, adding it when new.
    std::uint32_t weld(const std::array<float, 3>& v);
    void growWeldTable();

    std::vector<std::array<float, 3>> mVertices;        ///< welded, -0 stored as +0
    std::vector<std::array<std::uint32_t, 3>> mFaces;   ///< welded vertex numbers
    /// Open addressing, linear probing: 1 + a welded vertex number, 0 = empty. Size a power of 2.
    std::vector<std::uint32_t> mWeldTable;
    std::uint64_t mMeshes = 0, mInputVertices = 0;
};

} // namespace rf
