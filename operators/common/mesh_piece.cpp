/// @file
/// @brief MeshPiece: construction checks and serialization.
#include "operators/common/mesh_piece.h"

#include "engine/errors.h"

#include <stdexcept>
#include <string>

namespace rf {

MeshPiece::MeshPiece(std::shared_ptr<const VoxelInfo> info, std::uint64_t firstVertex,
                     std::vector<std::array<float, 3>> vertices,
                     std::vector<std::array<std::uint32_t, 3>> faces)
    : mInfo(std::move(info)), mFirstVertex(firstVertex), mVertices(std::move(vertices)),
      mFaces(std::move(faces)) {
    if (!mInfo) throw std::invalid_argument("MeshPiece: no VoxelInfo");
    // Faces may name halo vertices held by the neighbouring pieces, so ranks outside this piece's
    // vertices are legal; only a repeated index is certainly wrong.
    for (std::size_t f = 0; f < mFaces.size(); ++f) {
        const auto& [a, b, c] = mFaces[f];
        if (a == b || b == c || a == c)
            throw std::invalid_argument("MeshPiece: face " + std::to_string(f) + " (" +
                                        std::to_string(a) + ", " + std::to_string(b) + ", " +
                                        std::to_string(c) +
                                        ") is degenerate; a face needs three distinct vertices");
    }
}

void MeshPiece::serialize(std::vector<std::byte>& out) const {
    std::vector<std::byte> info;
    mInfo->serialize(info);
    ByteWriter w(out);
    w.u64(info.size());
    w.raw(info.data(), info.size());
    w.u64(mFirstVertex);
    w.u64(mVertices.size());
    w.raw(mVertices.data(), mVertices.size() * sizeof(mVertices[0]));
    w.u64(mFaces.size());
    w.raw(mFaces.data(), mFaces.size() * sizeof(mFaces[0]));
}

namespace {

/// Reads a count of `itemBytes`-sized items, checked against what is left before anything is
/// allocated, since the count comes from untrusted bytes.
std::size_t readItemCount(ByteReader& r, std::size_t itemBytes, const char* what) {
    const std::uint64_t count = r.u64();
    if (count > r.remaining() / itemBytes)
        throw RuntimeError("malformed mesh_piece payload: " + std::to_string(count) + " " + what +
                           " need " + std::to_string(itemBytes) + " bytes each, only " +
                           std::to_string(r.remaining()) + " bytes remain");
    return static_cast<std::size_t>(count);
}

} // namespace

PayloadPtr MeshPiece::decode(std::span<const std::byte> bytes) {
    ByteReader r(bytes);
    std::vector<std::byte> infoBytes(readItemCount(r, 1, "voxel_info bytes"));
    r.raw(infoBytes.data(), infoBytes.size());
    std::shared_ptr<const VoxelInfo> info = VoxelInfo::decode(infoBytes);
    const std::uint64_t firstVertex = r.u64();

    std::vector<std::array<float, 3>> vertices(
        readItemCount(r, sizeof(std::array<float, 3>), "vertices"));
    r.raw(vertices.data(), vertices.size() * sizeof(vertices[0]));
    std::vector<std::array<std::uint32_t, 3>> faces(
        readItemCount(r, sizeof(std::array<std::uint32_t, 3>), "faces"));
    r.raw(faces.data(), faces.size() * sizeof(faces[0]));
    if (r.remaining() != 0)
        throw RuntimeError("malformed mesh_piece payload: " + std::to_string(r.remaining()) +
                           " trailing bytes");
    try {
        return std::make_shared<MeshPiece>(std::move(info), firstVertex, std::move(vertices),
                                           std::move(faces));
    } catch (const std::invalid_argument& e) {
        throw RuntimeError(std::string("malformed mesh_piece payload: ") + e.what());
    }
}

} // namespace rf
