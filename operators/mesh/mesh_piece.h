/// @file
/// @brief A piece of one (scan, voxel) mesh, as triangulate emits it and write_ply appends it:
/// the piece's own vertices and the faces whose first quad row lies in its rows. Faces name
/// vertices by shard-wide rank (see voxel_shard.h), so pieces append to one file in order
/// without any renumbering.
///
/// A merged voxel's pieces (merge's output, VoxelInfo::isMerged()) also carry seam vertices: the
/// vertices shared with neighbouring voxels, by global lattice-edge key, so stitch can weld the
/// union of voxel meshes without any geometric search.
///
/// A piece may also carry, per vertex, a unit surface normal and a confidence in [0, 1] (what
/// triangulate derives from the shard's grid normals; write_ply can write both).
#pragma once

#include "engine/chunk.h"
#include "operators/mesh/seam_vertex.h"
#include "operators/voxels/voxel_shard.h"

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

namespace rf {

inline constexpr ChunkKind kMeshPieceKind = "mesh_piece";
/// Version tag leading every serialized mesh_piece; 2 added seam vertices, 3 normals and
/// confidence.
inline constexpr std::uint32_t kMeshPieceFormat = 3;

class MeshPiece final : public Payload {
public:
    /// @param firstVertex rank of vertices[0] within the shard.
    /// @param seams vertices of this piece shared with neighbouring voxels, in any order.
    /// @param normals empty (none) or one per vertex: unit length, or (0, 0, 0) when unknown.
    /// @param confidence empty (none) or one per vertex, each in [0, 1].
    /// @throw std::invalid_argument if info is null, a face repeats a vertex, a seam names a
    /// vertex outside this piece or one vertex twice, normals or confidence are neither empty nor
    /// one per vertex, or a confidence lies outside [0, 1] (or is NaN).
    MeshPiece(std::shared_ptr<const VoxelInfo> info, std::uint64_t firstVertex,
              std::vector<std::array<float, 3>> vertices,
              std::vector<std::array<std::uint32_t, 3>> faces,
              std::vector<SeamVertex> seams = {},
              std::vector<std::array<float, 3>> normals = {},
              std::vector<float> confidence = {});

    const VoxelInfo& info() const { return *mInfo; }
    const std::shared_ptr<const VoxelInfo>& infoPtr() const { return mInfo; }
    std::uint64_t firstVertex() const { return mFirstVertex; }
    const std::vector<std::array<float, 3>>& vertices() const { return mVertices; }
    /// Counter-clockwise seen from the scanner; indices are shard-wide vertex ranks.
    const std::vector<std::array<std::uint32_t, 3>>& faces() const { return mFaces; }
    /// Seam vertices; `vertex` indexes vertices() (not a shard-wide rank). Empty for shards.
    const std::vector<SeamVertex>& seams() const { return mSeams; }
    /// Per-vertex normals, parallel to vertices(); empty when the piece carries none.
    const std::vector<std::array<float, 3>>& normals() const { return mNormals; }
    /// Per-vertex confidence in [0, 1], parallel to vertices(); empty when the piece carries none.
    const std::vector<float>& confidence() const { return mConfidence; }

    ChunkKind kind() const override { return kMeshPieceKind; }
    std::size_t bytes() const override {
        return sizeof(MeshPiece) + mVertices.size() * sizeof(mVertices[0]) +
               mFaces.size() * sizeof(mFaces[0]) + mSeams.size() * sizeof(SeamVertex) +
               mNormals.size() * sizeof(mNormals[0]) + mConfidence.size() * sizeof(float);
    }
    std::uint64_t points() const override { return mVertices.size(); }
    /// Wire format: u32 kMeshPieceFormat, u64 length + VoxelInfo bytes, u64 firstVertex, u64 V +
    /// V × 3 f32, u64 F + F × 3 u32, u64 S + S × (u32 vertex, u64 key), u64 N + N × 3 f32
    /// normals, u64 C + C × f32 confidence, native byte order.
    void serialize(std::vector<std::byte>& out) const override;
    /// @throw RuntimeError "malformed mesh_piece payload: ..." for another format version, a
    /// count larger than the bytes left, trailing bytes, or contents the constructor refuses.
    static PayloadPtr decode(std::span<const std::byte> bytes);

private:
    std::shared_ptr<const VoxelInfo> mInfo;
    std::uint64_t mFirstVertex;
    std::vector<std::array<float, 3>> mVertices;
    std::vector<std::array<std::uint32_t, 3>> mFaces;
    std::vector<SeamVertex> mSeams;
    std::vector<std::array<float, 3>> mNormals;
    std::vector<float> mConfidence;
};

} // namespace rf
