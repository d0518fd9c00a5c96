/// @file
/// @brief Connected components of a mesh that arrives as voxel meshes of mesh pieces: within one
/// voxel, faces joined through the vertex ranks they share (union-find over the ranks); across
/// voxels, components joined through their seam vertices' lattice-edge keys. For `clean`, and for
/// whatever else needs components per voxel (hole filling, a mesh report).
#pragma once

#include "operators/mesh/mesh_piece.h"

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <unordered_map>
#include <vector>

namespace rf {

/// A vertex that no face names belongs to no component.
inline constexpr std::uint32_t kNoComponent = std::numeric_limits<std::uint32_t>::max();

/// What a component is made of: its triangles and the bounding box of its vertices.
struct ComponentSummary {
    std::uint64_t triangles = 0;
    std::array<float, 3> min{std::numeric_limits<float>::infinity(),
                             std::numeric_limits<float>::infinity(),
                             std::numeric_limits<float>::infinity()};
    std::array<float, 3> max{-std::numeric_limits<float>::infinity(),
                             -std::numeric_limits<float>::infinity(),
                             -std::numeric_limits<float>::infinity()};

    /// Grows the box to hold `v`.
    void addVertex(const std::array<float, 3>& v);
    /// Both components' triangles and the box holding both boxes.
    void merge(const ComponentSummary& other);
    /// The box's diagonal (m, computed in double); 0 for a box without vertices.
    double diameter() const;
};

/// A seam vertex of a voxel and the component it belongs to.
struct ComponentSeam {
    std::uint64_t key = 0;        ///< the lattice edge (seam_vertex.h)
    std::uint32_t component = 0;  ///< index into VoxelComponents::components
    bool operator==(const ComponentSeam&) const = default;
};

/// One voxel's components.
struct VoxelComponents {
    /// By voxel-wide vertex rank: the vertex's component, or kNoComponent if no face names it.
    std::vector<std::uint32_t> vertexComponent;
    /// In order of their lowest vertex rank (so the numbering depends only on the mesh).
    std::vector<ComponentSummary> components;
    /// The voxel's seam vertices that some face names, in rank order.
    std::vector<ComponentSeam> seams;
};

/// Labels the connected components of one voxel's mesh as its pieces arrive, in order; finish()
/// ends the voxel and starts the next one. Two faces are in one component when a chain of faces,
/// each sharing a vertex rank with the next, joins them (so two faces touching only at one vertex
/// are connected; vertices at the same position with different ranks are not).
///
/// Memory: kBytesPerVertex per vertex of the voxel (union-find parent, faces counted at the
/// vertex, position) and kBytesPerSeam per seam vertex, held until finish(); the vectors keep
/// their capacity for the next voxel, except the parents, which finish() hands out.
class VoxelComponentLabeler {
public:
    static constexpr std::size_t kBytesPerVertex =
        2 * sizeof(std::uint32_t) + sizeof(std::array<float, 3>);
    static constexpr std::size_t kBytesPerSeam = 2 * sizeof(std::uint64_t);

    /// Appends the voxel's next piece: its vertices take ranks vertexCount(), vertexCount() + 1,
    /// ..., and its faces may name those and the ranks of earlier pieces.
    /// @throw std::invalid_argument (nothing of the piece is added) if piece.firstVertex() is not
    /// vertexCount(), a face names a rank not added yet, or the voxel would exceed 2^32 − 2
    /// vertices or 2^32 − 1 faces.
    void addPiece(const MeshPiece& piece);

    std::uint64_t vertexCount() const { return mParent.size(); }
    std::uint64_t faceCount() const { return mFaces; }
    std::uint64_t seamCount() const { return mSeams.size(); }

    /// The voxel's components; then the labeler is empty, for the next voxel. O(vertices).
    VoxelComponents finish();
    /// Forgets the voxel being labeled.
    void clear();

    /// Bytes held now (capacities).
    std::size_t heldBytes() const;
    /// Most bytes finish() allocates for the current voxel beyond heldBytes() (the component and
    /// seam lists; the per-vertex labels reuse the parents).
    std::size_t finishBytesBound() const;
    /// Most bytes addPiece(piece) adds to heldBytes(), counting a reallocation of every vector at
    /// twice its size while the old one still exists.
    std::size_t addBytesBound(const MeshPiece& piece) const;

private:
    std::uint32_t find(std::uint32_t v);

    std::vector<std::uint32_t> mParent;   ///< union-find over ranks; a root is its set's lowest
    std::vector<std::uint32_t> mFacesAt;  ///< faces counted at their first corner
    std::vector<std::array<float, 3>> mPositions;
    std::vector<std::pair<std::uint32_t, std::uint64_t>> mSeams;  ///< (rank, key), rank order
    std::uint64_t mFaces = 0;
};

/// Joins the components of a model's voxels that share seam vertices (a seam vertex is in both
/// voxels with the same lattice-edge key) into the model's components. Voxels are added one after
/// another; a component that touches no seam is whole within its voxel and is not stored.
///
/// Memory: kNodeBytes per component that touches a seam, kSeamEntryBytes per distinct seam key
/// (until forgetSeams()).
class SeamComponentJoiner {
public:
    /// addVoxel()'s answer for a component that touches no seam.
    static constexpr std::uint32_t kWithinVoxel = std::numeric_limits<std::uint32_t>::max();
    static constexpr std::size_t kNodeBytes = sizeof(std::uint32_t) + sizeof(ComponentSummary);
    /// Hash node (key, node, next pointer, allocator overhead) and its bucket.
    static constexpr std::size_t kSeamEntryBytes = 48;

    /// Adds the next voxel's components. @return per component of `voxel`, kWithinVoxel if it
    /// touches no seam (then it is a whole component of the model, and
    /// `voxel.components[c]` its summary), else its node, joined with every node, of this and of
    /// the voxels before and after, that shares one of its seam keys.
    /// @throw std::length_error past 2^32 − 1 nodes; std::logic_error after forgetSeams().
    std::vector<std::uint32_t> addVoxel(const VoxelComponents& voxel);

    /// The node that stands for `node`'s model component: once every voxel is added, the same
    /// (the lowest) node for every node of one component. @throw std::out_of_range for a node
    /// addVoxel() did not return.
    std::uint32_t rootOf(std::uint32_t node);
    /// The summary of a root: triangles summed and boxes merged over the joined components.
    const ComponentSummary& summary(std::uint32_t root) const { return mSummaries.at(root); }
    std::uint32_t nodeCount() const { return static_cast<std::uint32_t>(mParent.size()); }

    /// Drops the seam keys, keeping the joins: once every voxel is added they are not needed.
    void forgetSeams();

    /// Bytes held now.
    std::size_t heldBytes() const;
    /// Most bytes addVoxel(voxel) adds to heldBytes(), with reallocations at twice the size.
    std::size_t addBytesBound(const VoxelComponents& voxel) const;
    /// The same before finish(), from what the labeler holds: at most one component per face and
    /// per three vertices, one seam key per seam vertex.
    std::size_t addBytesBound(const VoxelComponentLabeler& labeler) const;

private:
    std::size_t addBytesBound(std::uint64_t components, std::uint64_t seams) const;
    void join(std::uint32_t a, std::uint32_t b);

    std::vector<std::uint32_t> mParent;
    std::vector<ComponentSummary> mSummaries;  ///< valid at roots
    std::unordered_map<std::uint64_t, std::uint32_t> mSeamNodes;
    bool mAreSeamsForgotten = false;
};

} // namespace rf
