/// @file
/// @brief Filling the small holes of a triangle mesh with patches that follow the surface
/// (Liepa, "Filling holes in meshes", SGP 2003): each boundary loop small enough to be a hole is
/// triangulated with the minimum-weight triangulation of its polygon (smallest worst dihedral
/// angle, then smallest area), refined until its triangles are about as large as the edges
/// around the hole, and faired (bi-Laplacian, with the ring of triangles around the hole held
/// fixed) so a patch on a curved surface is curved like it.
///
/// Why these choices: merged range scans leave holes where no scanner saw the surface (occluded
/// corners, dark or shiny spots); the patch must continue the surface, not span it flat, and must
/// not change anything outside the hole, so the mesh's existing vertices never move.
///
/// What is a hole and what is left alone:
///   - a loop of boundary edges with at most maxEdges edges and a bounding-box diagonal of at most
///     maxDiameter; larger loops are the outer border of the scanned surface;
///   - a loop through a locked vertex is left alone (the caller locks the vertices it shares
///     with other meshes, e.g. the seams on a big voxel's faces, whose holes it fills elsewhere);
///   - at a vertex with two boundary edges leaving it (two holes touching at a vertex), each hole
///     goes on along the other fan of faces (BoundaryExits); a loop through a vertex where that
///     does not decide (three fans or more, a non-manifold spot) is left alone.
///
/// Deterministic: loops are found in order of their smallest directed edge, and every step
/// (triangulation ties, refinement order, the solve) depends only on the mesh's arrays.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <vector>

namespace rf {

/// What fillHoles may fill and how.
struct HoleFillingSettings {
    std::size_t maxEdges = 200;  ///< loops with more edges are borders, not holes
    double maxDiameter = 0.5;    ///< m: loops with a larger bounding-box diagonal are left alone
    bool refine = true;          ///< add vertices so patch triangles match the surrounding density
    bool fair = true;            ///< move the added vertices to a smooth (bi-Laplacian) surface
};

/// Counts of one fillHoles call.
struct HoleFillingReport {
    std::uint64_t loops = 0;           ///< boundary loops found
    std::uint64_t filled = 0;          ///< loops patched
    std::uint64_t tooLarge = 0;        ///< left alone: more than maxEdges edges or too wide
    std::uint64_t locked = 0;          ///< left alone: through a locked vertex
    std::uint64_t ambiguous = 0;       ///< left alone: through a vertex with two boundary exits
    std::uint64_t addedFaces = 0;
    std::uint64_t addedVertices = 0;
};

/// A triangle mesh as flat arrays; faces are counter-clockwise seen from outside.
struct TriangleMesh {
    std::vector<std::array<float, 3>> vertices;
    std::vector<std::array<std::uint32_t, 3>> faces;
};

/// Fills the holes of `mesh` in place: new vertices are appended after the existing ones and new
/// faces after the existing faces; nothing existing changes.
/// @param locked empty (none locked) or one flag per vertex of mesh.
/// @throw std::invalid_argument if locked is neither empty nor one per vertex, or a face names a
/// vertex that does not exist.
HoleFillingReport fillHoles(TriangleMesh& mesh, const std::vector<bool>& locked,
                            const HoleFillingSettings& settings);

/// A half-edge that no other face has, in either direction: the mesh's border there.
struct BoundaryHalfEdge {
    std::uint32_t from = 0, to = 0;
    std::uint32_t face = 0;  ///< the one face that has it
    bool operator==(const BoundaryHalfEdge&) const = default;
};

/// Every boundary half-edge of `mesh`, sorted by (from, to, face): those leaving a vertex are
/// contiguous.
std::vector<BoundaryHalfEdge> boundaryHalfEdges(const TriangleMesh& mesh);


/// Where the border goes on at each vertex. At a vertex with one boundary exit, that exit. At a
/// vertex with several (two holes touching at a vertex), the faces around the vertex fall into
/// fans, faces joined by the edges they share; with two fans, the border that comes in along one
/// fan goes on along the other (the gap between them is one hole). With more fans the way on is
/// ambiguous.
class BoundaryExits {
public:
    static constexpr std::size_t kNone = SIZE_MAX;
    /// `boundary` as boundaryHalfEdges(mesh) gives it; both must outlive this.
    BoundaryExits(const TriangleMesh& mesh, const std::vector<BoundaryHalfEdge>& boundary);
    /// The index in `boundary` of the half-edge after boundary[in] on its loop, or kNone when the
    /// border ends there or its way on is ambiguous.
    std::size_t next(std::size_t in) const;
    const std::vector<BoundaryHalfEdge>& boundary() const { return mBoundary; }

private:
    const std::vector<BoundaryHalfEdge>& mBoundary;
    /// (vertex, face) → the face's fan at the vertex, for vertices with several exits.
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> mFanOf;
    std::map<std::uint32_t, std::uint32_t> mFans;  ///< vertex → its number of fans
};

/// One hole given explicitly, for a hole whose surroundings are not all in one mesh (a hole that
/// crosses voxel faces is gathered from several voxels).
struct HoleBoundary {
    /// The loop: vertices[i] → vertices[i + 1], and the last → the first, are boundary
    /// half-edges in their faces' orientation. Indices into the mesh's vertices, all distinct.
    std::vector<std::uint32_t> vertices;
    /// Per half-edge i, the unit normal of the face that has it (zero when unknown).
    std::vector<std::array<double, 3>> outsideNormals;
};

/// Around one vertex of a loop: its neighbours in the mesh (held fixed when fairing, and edges a
/// patch must not repeat) and the sum and count of its edge lengths (the density a patch
/// matches).
struct HoleRing {
    std::vector<std::uint32_t> neighbours;  ///< sorted, distinct
    double edgeLengthSum = 0;
    std::uint32_t edgeCount = 0;
};

/// The rings of `vertices` over the first `faces` faces of `mesh` (all of them by default).
std::map<std::uint32_t, HoleRing> holeRings(const TriangleMesh& mesh,
                                            const std::vector<std::uint32_t>& vertices,
                                            std::size_t faces = SIZE_MAX);

/// Fills one hole: triangulates, refines and fairs it as fillHoles does, appending the new
/// vertices to mesh.vertices and the patch's faces to mesh.faces (the mesh's faces are not read:
/// the hole and its rings say all it needs). A loop vertex without a ring is taken as having no
/// neighbours. Counts into `report` (filled, addedFaces, addedVertices).
/// @throw std::invalid_argument for fewer than 3 vertices, a repeated vertex, outsideNormals not
/// one per vertex, or an index outside mesh.vertices.
void fillHole(TriangleMesh& mesh, const HoleBoundary& hole,
              const std::map<std::uint32_t, HoleRing>& rings, const HoleFillingSettings& settings,
              HoleFillingReport& report);

/// fillHoles with the mesh's border already found (BoundaryExits over boundaryHalfEdges(mesh)),
/// for callers that need it too.
HoleFillingReport fillHoles(TriangleMesh& mesh, const BoundaryExits& exits,
                            const std::vector<bool>& locked, const HoleFillingSettings& settings);

/// The minimum-weight triangulation of a closed polygon (Liepa's weight: the largest dihedral
/// angle between adjacent triangles first, then the total area), as triangles (a, b, c) of
/// polygon indices with a < b < c, oriented like the polygon's order. `outsideNormals[i]`, when
/// given (one per polygon edge i → i+1), is the normal of the mesh face across that edge, so
/// the patch's angle with its surroundings counts too; a zero vector means none. Exposed for
/// tests. @throw std::invalid_argument for fewer than 3 points.
std::vector<std::array<std::uint32_t, 3>>
minimumWeightTriangulation(const std::vector<std::array<double, 3>>& polygon,
                           const std::vector<std::array<double, 3>>& outsideNormals);

} // namespace rf
