/// @file
/// @brief A piece of one (scan, voxel) mesh, as triangulate emits it and write_ply appends it:
/// the piece's own vertices and the faces whose first quad row lies in its rows. Faces name
/// vertices by shard-wide rank (see voxel_shard.h), so pieces append to one file in order
/// without any renumbering.
#pragma once

#include "engine/chunk.h"
#include "operators/common/voxel_shard.h"

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

namespace rf {

inline constexpr ChunkKind kMeshPieceKind = "mesh_piece";

class MeshPiece final : public Payload {
public:
    /// @param firstVertex rank of vertices[0] within the shard.
    MeshPiece(std::shared_ptr<const VoxelInfo> info, std::uint64_t firstVertex,
              std::vector<std::array<float, 3>> vertices,
              std::vector<std::array<std::uint32_t, 3>> faces);

    const VoxelInfo& info() const { return *mInfo; }
    const std::shared_ptr<const VoxelInfo>& infoPtr() const { return mInfo; }
    std::uint64_t firstVertex() const { return mFirstVertex; }
    const std::vector<std::array<float, 3>>& vertices() const { return mVertices; }
    /// Counter-clockwise seen from the scanner; indices are shard-wide vertex ranks.
    const std::vector<std::array<std::uint32_t, 3>>& faces() const { return mFaces; }

    ChunkKind kind() const override { return kMeshPieceKind; }
    std::size_t bytes() const override {
        return sizeof(MeshPiece) + mVertices.size() * sizeof(mVertices[0]) +
               mFaces.size() * sizeof(mFaces[0]);
    }
    std::uint64_t points() const override { return mVertices.size(); }
    void serialize(std::vector<std::byte>& out) const override;
    static PayloadPtr decode(std::span<const std::byte> bytes);

private:
    std::shared_ptr<const VoxelInfo> mInfo;
    std::uint64_t mFirstVertex;
    std::vector<std::array<float, 3>> mVertices;
    std::vector<std::array<std::uint32_t, 3>> mFaces;
};

} // namespace rf
