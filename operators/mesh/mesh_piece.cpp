/// @file
/// @brief MeshPiece: construction checks and serialization.
#include "operators/mesh/mesh_piece.h"

#include "engine/errors.h"

#include <stdexcept>
#include <string>

namespace rf {

MeshPiece::MeshPiece(std::shared_ptr<const VoxelInfo> info, std::uint64_t firstVertex,
                     std::vector<std::array<float, 3>> vertices,
                     std::vector<std::array<std::uint32_t, 3>> faces,
                     std::vector<SeamVertex> seams,
                     std::vector<std::array<float, 3>> normals, std::vector<float> confidence)
    : mInfo(std::move(info)), mFirstVertex(firstVertex), mVertices(std::move(vertices)),
      mFaces(std::move(faces)), mSeams(std::move(seams)), mNormals(std::move(normals)),
      mConfidence(std::move(confidence)) {
    if (!mInfo) throw std::invalid_argument("MeshPiece: no VoxelInfo");
    const auto checkPerVertex = [&](std::size_t count, const char* what) {
        if (count != 0 && count != mVertices.size())
            throw std::invalid_argument("MeshPiece: " + std::to_string(count) + " " + what +
                                        " for " + std::to_string(mVertices.size()) +
                                        " vertices; give none or one per vertex");
    };
    checkPerVertex(mNormals.size(), "normals");
    checkPerVertex(mConfidence.size(), "confidence values");
    for (std::size_t v = 0; v < mConfidence.size(); ++v)
        if (!(mConfidence[v] >= 0.0f && mConfidence[v] <= 1.0f))
            throw std::invalid_argument("MeshPiece: confidence " + std::to_string(mConfidence[v]) +
                                        " of vertex " + std::to_string(v) +
                                        " is outside [0, 1]");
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
    // A vertex with two keys would sit on two lattice edges at once, which no vertex does.
    std::vector<bool> isSeam(mVertices.size(), false);
    for (std::size_t s = 0; s < mSeams.size(); ++s) {
        const std::uint32_t v = mSeams[s].vertex;
        if (v >= mVertices.size())
            throw std::invalid_argument("MeshPiece: seam " + std::to_string(s) + " names vertex " +
                                        std::to_string(v) + " but the piece has " +
                                        std::to_string(mVertices.size()) + " vertices");
        if (isSeam[v])
            throw std::invalid_argument("MeshPiece: seam " + std::to_string(s) + " names vertex " +
                                        std::to_string(v) +
                                        " again; a vertex lies on at most one lattice edge");
        isSeam[v] = true;
    }
}

void MeshPiece::serialize(std::vector<std::byte>& out) const {
    std::vector<std::byte> info;
    mInfo->serialize(info);
    ByteWriter w(out);
    w.u32(kMeshPieceFormat);
    w.u64(info.size());
    w.raw(info.data(), info.size());
    w.u64(mFirstVertex);
    w.u64(mVertices.size());
    w.raw(mVertices.data(), mVertices.size() * sizeof(mVertices[0]));
    w.u64(mFaces.size());
    w.raw(mFaces.data(), mFaces.size() * sizeof(mFaces[0]));
    w.u64(mSeams.size());
    // Field by field: SeamVertex has padding, whose bytes must not reach the wire.
    for (const SeamVertex& seam : mSeams) {
        w.u32(seam.vertex);
        w.u64(seam.key);
    }
    w.u64(mNormals.size());
    w.raw(mNormals.data(), mNormals.size() * sizeof(mNormals[0]));
    w.u64(mConfidence.size());
    w.raw(mConfidence.data(), mConfidence.size() * sizeof(float));
}

namespace {

constexpr std::size_t kSeamWireBytes = sizeof(std::uint32_t) + sizeof(std::uint64_t);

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

/// Fills `items` from raw bytes; an empty vector's data() may be null, which memcpy must not see.
template <typename T> void readInto(ByteReader& r, std::vector<T>& items) {
    if (!items.empty()) r.raw(items.data(), items.size() * sizeof(T));
}

} // namespace

PayloadPtr MeshPiece::decode(std::span<const std::byte> bytes) {
    ByteReader r(bytes);
    const std::uint32_t format = r.u32();
    if (format != kMeshPieceFormat)
        throw RuntimeError("malformed mesh_piece payload: format " + std::to_string(format) +
                           ", this build reads format " + std::to_string(kMeshPieceFormat));
    std::vector<std::byte> infoBytes(readItemCount(r, 1, "voxel_info bytes"));
    readInto(r, infoBytes);
    std::shared_ptr<const VoxelInfo> info = VoxelInfo::decode(infoBytes);
    const std::uint64_t firstVertex = r.u64();

    std::vector<std::array<float, 3>> vertices(
        readItemCount(r, sizeof(std::array<float, 3>), "vertices"));
    readInto(r, vertices);
    std::vector<std::array<std::uint32_t, 3>> faces(
        readItemCount(r, sizeof(std::array<std::uint32_t, 3>), "faces"));
    readInto(r, faces);
    std::vector<SeamVertex> seams(readItemCount(r, kSeamWireBytes, "seam vertices"));
    for (SeamVertex& seam : seams) {
        seam.vertex = r.u32();
        seam.key = r.u64();
    }
    std::vector<std::array<float, 3>> normals(
        readItemCount(r, sizeof(std::array<float, 3>), "normals"));
    readInto(r, normals);
    std::vector<float> confidence(readItemCount(r, sizeof(float), "confidence values"));
    readInto(r, confidence);
    if (r.remaining() != 0)
        throw RuntimeError("malformed mesh_piece payload: " + std::to_string(r.remaining()) +
                           " trailing bytes");
    try {
        return std::make_shared<MeshPiece>(std::move(info), firstVertex, std::move(vertices),
                                           std::move(faces), std::move(seams),
                                           std::move(normals), std::move(confidence));
    } catch (const std::invalid_argument& e) {
        throw RuntimeError(std::string("malformed mesh_piece payload: ") + e.what());
    }
}

} // namespace rf
