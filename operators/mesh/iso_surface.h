/// @file
/// @brief The zero level set of a TsdfVolume as a triangle mesh, by marching tetrahedra on the
/// global fine lattice. Each lattice cube (i, j, k), with corners (i..i+1, j..j+1, k..k+1), is
/// split into the 6 Kuhn (Freudenthal) tetrahedra around its main diagonal; the split is the same
/// in every cube, so neighbouring cubes (and neighbouring voxels) agree on shared faces and the
/// surface is a crack-free 2-manifold wherever the cubes are usable. Every tetrahedron edge joins
/// lattice points a and b = a + d, d ∈ {0,1}³ \ {0}: a is always the lower endpoint, so whoever
/// computes the vertex of an edge computes the same bits.
#pragma once

#include "operators/mesh/seam_vertex.h"
#include "operators/mesh/tsdf_volume.h"

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <unordered_map>
#include <vector>

namespace rf {

/// Global key of the lattice edge from a to a + d, the same in every volume and unique per edge.
/// Bit layout (LSB first): bits 0–2 direction d (x = 1, y = 2, z = 4), bits 3–22 a_x + 2^19,
/// bits 23–42 a_y + 2^19, bits 43–62 a_z + 2^19; bit 63 is 0.
/// @throw std::invalid_argument if a coordinate of a is outside [−2^19, 2^19 − 1] or
/// `direction` is outside 1..7.
std::uint64_t latticeEdgeKey(const LatticeIndex& a, int direction);

/// Inverse of latticeEdgeKey (for tests and tools): the lower endpoint and the direction.
void decodeLatticeEdgeKey(std::uint64_t key, LatticeIndex& a, int& direction);

struct SurfacePiece {
    std::uint64_t firstVertex = 0;                    ///< voxel-wide index of vertices[0]
    std::vector<std::array<float, 3>> vertices;       ///< new vertices (metres), in order of first use
    /// Voxel-wide vertex indices, counter-clockwise seen from outside (tsdf > 0, the scanners'
    /// side); only vertices of this or earlier pieces.
    std::vector<std::array<std::uint32_t, 3>> faces;
    /// The vertices of this piece that lie on an edge some cube outside the owned box also uses,
    /// i.e. shared with a neighbouring owner; .vertex indexes this piece's `vertices`. In order
    /// of creation.
    std::vector<SeamVertex> seams;
};

/// Extracts the owned cubes of one big voxel, slab by slab, numbering vertices voxel-wide.
///
/// A cube is used only if all 8 corner samples were touched with weight >= minWeight; inside is
/// tsdf < 0. An edge with a sign change gets the vertex a + t·(b − a), t = fa/(fa − fb) clamped
/// to [0.01, 0.99] (vertices of different edges never coincide), computed in double from
/// index·resolution and stored as float. Orientation is decided combinatorially (the sign of the
/// tetrahedron's integer determinant and which corners are inside), never from float normals. The
/// 2-in/2-out tetrahedron gives a quad (ik, il, jl, jk) (i, j inside), split along (ik, jl).
///
/// Seam rule: the cubes using edge (a, d) are those with min corner c, c_axis ∈
/// [a_axis + d_axis − 1, a_axis]; since an owned cube created the vertex, that range leaves the
/// closed owned box [lo, hi] iff on some axis d_axis == 0 and (a_axis == lo_axis or
/// a_axis == hi_axis + 1).
class IsoSurfaceExtractor {
public:
    /// ownedCubes: closed box of cube indices (min corners) this voxel owns.
    /// @throw std::invalid_argument if resolution is not finite and > 0, minWeight is NaN,
    /// ownedCubes is empty or leaves [−2^19, 2^19 − 2] (its corners must have edge keys), or
    /// maxFacesPerPiece is 0.
    IsoSurfaceExtractor(double resolution, float minWeight, const LatticeBox& ownedCubes,
                        std::size_t maxFacesPerPiece = std::size_t{1} << 16);

    /// Cubes in `cubes` are not extracted even where owned (merge's `exclude_min`/`exclude_max`):
    /// the surface ends on the box's faces, with border edges there, and an edge those cubes
    /// share with extracted ones is no seam unless the seam rule says so anyway. Empty (the
    /// default) skips none. Call before the first extract().
    void skipCubes(const LatticeBox& cubes) { mSkipped = cubes; }

    /// Extracts the owned cubes with z index in [zFirst, zLast] (clipped to the owned box) in
    /// (k, j, i) ascending order, numbering vertices in order of first use, continuing across
    /// calls. Only touched samples are visited (not the dense box). Calls `sink` with non-empty
    /// pieces: a piece is cut when the voxel-wide face count reaches a multiple of
    /// maxFacesPerPiece, and at the end of each call. So extract(v, z0, z1) then
    /// extract(v2, z1 + 1, z2) yields the same concatenated vertices, faces and seams as
    /// extract(v, z0, z2) when v and v2 hold the same samples; the only difference is that the
    /// piece open at the end of the first call is cut there (its continuation opens the second
    /// call's output). The vertex map keeps only edges whose lower endpoint lies in the current
    /// or next sample layer.
    /// @throw std::invalid_argument if zFirst > zLast, if a previous call did not end at
    /// zFirst − 1, if volume.region() misses a corner sample of the cubes to extract, or if
    /// the resolution differs from the volume's.
    /// @throw std::length_error past 2^32 vertices.
    void extract(const TsdfVolume& volume, std::int32_t zFirst, std::int32_t zLast,
                 const std::function<void(SurfacePiece&&)>& sink);

    std::uint64_t vertexCount() const;
    std::uint64_t faceCount() const;

private:
    struct CubeCorners {
        std::array<float, 8> tsdf{};  ///< index = x + 2y + 4z offset bits
    };

    void advanceToLayer(std::int32_t z);
    void extractCube(const LatticeIndex& cube, const CubeCorners& corners,
                     const std::function<void(SurfacePiece&&)>& sink);
    std::uint32_t edgeVertex(const LatticeIndex& cube, int lowerCorner, int upperCorner,
                             const CubeCorners& corners);
    void addFace(std::uint32_t a, std::uint32_t b, std::uint32_t c,
                 const std::function<void(SurfacePiece&&)>& sink);
    void flush(const std::function<void(SurfacePiece&&)>& sink);
    bool isSeam(const LatticeIndex& a, int direction) const;

    double mResolution;
    float mMinWeight;
    LatticeBox mOwned;
    LatticeBox mSkipped;  ///< empty: none
    std::size_t mMaxFaces;
    std::uint64_t mVertexCount = 0;
    std::uint64_t mFaceCount = 0;
    bool mStarted = false;
    std::int64_t mNextZ = 0;
    /// Edge key → voxel-wide vertex, for lower endpoints in sample layer mLayerZ (index 0) and
    /// mLayerZ + 1 (index 1).
    std::int32_t mLayerZ = 0;
    std::array<std::unordered_map<std::uint64_t, std::uint32_t>, 2> mEdgeVertices;
    SurfacePiece mPiece;
};

} // namespace rf
