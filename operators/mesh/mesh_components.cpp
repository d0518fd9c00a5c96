/// @file
/// @brief Union-find over a voxel's vertex ranks, then over the voxels' seam-touching components.
#include "operators/mesh/mesh_components.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace rf {

void ComponentSummary::addVertex(const std::array<float, 3>& v) {
    for (std::size_t a = 0; a < 3; ++a) {
        min[a] = std::min(min[a], v[a]);
        max[a] = std::max(max[a], v[a]);
    }
}

void ComponentSummary::merge(const ComponentSummary& other) {
    triangles += other.triangles;
    for (std::size_t a = 0; a < 3; ++a) {
        min[a] = std::min(min[a], other.min[a]);
        max[a] = std::max(max[a], other.max[a]);
    }
}

double ComponentSummary::diameter() const {
    if (!(min[0] <= max[0] && min[1] <= max[1] && min[2] <= max[2])) return 0.0;
    double squared = 0.0;
    for (std::size_t a = 0; a < 3; ++a) {
        const double d = static_cast<double>(max[a]) - static_cast<double>(min[a]);
        squared += d * d;
    }
    return std::sqrt(squared);
}

std::uint32_t VoxelComponentLabeler::find(std::uint32_t v) {
    // Path halving: amortized O(log n) without a rank array, and the root stays the lowest rank.
    while (mParent[v] != v) {
        mParent[v] = mParent[mParent[v]];
        v = mParent[v];
    }
    return v;
}

void VoxelComponentLabeler::addPiece(const MeshPiece& piece) {
    const std::uint64_t base = mParent.size();
    if (piece.firstVertex() != base)
        throw std::invalid_argument("piece starts at vertex rank " +
                                    std::to_string(piece.firstVertex()) + " but the voxel has " +
                                    std::to_string(base) +
                                    " vertices; pieces must continue the ranks of the one before");
    const std::uint64_t total = base + piece.vertices().size();
    constexpr std::uint64_t kMostVertices = std::numeric_limits<std::uint32_t>::max();
    if (total > kMostVertices)
        throw std::invalid_argument("the voxel has more than " + std::to_string(kMostVertices) +
                                    " vertices, more than 32-bit ranks can label");
    if (mFaces + piece.faces().size() > std::numeric_limits<std::uint32_t>::max())
        throw std::invalid_argument("the voxel has more than " +
                                    std::to_string(std::numeric_limits<std::uint32_t>::max()) +
                                    " faces");
    for (std::size_t f = 0; f < piece.faces().size(); ++f)
        for (std::uint32_t rank : piece.faces()[f])
            if (rank >= total)
                throw std::invalid_argument("face " + std::to_string(f) + " names vertex rank " +
                                            std::to_string(rank) + " but the voxel has sent " +
                                            std::to_string(total) +
                                            " vertices; a face may name only vertices of its "
                                            "own or earlier pieces");

    const auto& vertices = piece.vertices();
    mParent.reserve(total);
    for (std::uint64_t v = base; v < total; ++v) mParent.push_back(static_cast<std::uint32_t>(v));
    mFacesAt.resize(total, 0);
    mPositions.insert(mPositions.end(), vertices.begin(), vertices.end());
    std::vector<SeamVertex> seams = piece.seams();
    std::sort(seams.begin(), seams.end(),
              [](const SeamVertex& a, const SeamVertex& b) { return a.vertex < b.vertex; });
    for (const SeamVertex& seam : seams)
        mSeams.emplace_back(static_cast<std::uint32_t>(base + seam.vertex), seam.key);
    for (const auto& face : piece.faces()) {
        ++mFacesAt[face[0]];
        for (std::size_t c = 1; c < 3; ++c) {
            const std::uint32_t a = find(face[0]);
            const std::uint32_t b = find(face[c]);
            if (a < b) mParent[b] = a;
            else if (b < a) mParent[a] = b;
        }
    }
    mFaces += piece.faces().size();
}

VoxelComponents VoxelComponentLabeler::finish() {
    const auto n = static_cast<std::uint32_t>(mParent.size());
    // Every vertex points at its root; each root sums its set's faces. A root is below every
    // vertex of its set, so it is final when its set's other vertices are reached.
    for (std::uint32_t v = 0; v < n; ++v) {
        const std::uint32_t r = find(v);
        mParent[v] = r;
        if (r != v) mFacesAt[r] += mFacesAt[v];
    }
    std::size_t roots = 0;
    for (std::uint32_t v = 0; v < n; ++v)
        if (mParent[v] == v && mFacesAt[v] > 0) ++roots;
    VoxelComponents out;
    out.components.reserve(roots);
    // In place, in rank order: a root becomes its component's index (or kNoComponent for a vertex
    // no face names), and any other vertex copies its root's, which came earlier.
    for (std::uint32_t v = 0; v < n; ++v) {
        std::uint32_t& label = mParent[v];
        if (label == v) {
            if (mFacesAt[v] == 0) {
                label = kNoComponent;
                continue;
            }
            label = static_cast<std::uint32_t>(out.components.size());
            out.components.emplace_back().triangles = mFacesAt[v];
        } else {
            label = mParent[label];
        }
        out.components[label].addVertex(mPositions[v]);
    }
    out.seams.reserve(mSeams.size());
    for (const auto& [rank, key] : mSeams)
        if (const std::uint32_t c = mParent[rank]; c != kNoComponent) out.seams.push_back({key, c});
    out.vertexComponent = std::move(mParent);
    clear();
    return out;
}

void VoxelComponentLabeler::clear() {
    mParent.clear();
    mFacesAt.clear();
    mPositions.clear();
    mSeams.clear();
    mFaces = 0;
}

std::size_t VoxelComponentLabeler::heldBytes() const {
    return mParent.capacity() * sizeof(std::uint32_t) +
           mFacesAt.capacity() * sizeof(std::uint32_t) +
           mPositions.capacity() * sizeof(std::array<float, 3>) +
           mSeams.capacity() * kBytesPerSeam;
}

std::size_t VoxelComponentLabeler::finishBytesBound() const {
    const std::uint64_t components = std::min<std::uint64_t>(mFaces, mParent.size() / 3);
    return static_cast<std::size_t>(components * sizeof(ComponentSummary) +
                                    mSeams.size() * sizeof(ComponentSeam));
}

std::size_t VoxelComponentLabeler::addBytesBound(const MeshPiece& piece) const {
    const std::size_t vertices = mParent.size() + piece.vertices().size();
    const std::size_t seams = mSeams.size() + piece.seams().size();
    return 2 * vertices * kBytesPerVertex + 2 * seams * kBytesPerSeam +
           piece.seams().size() * sizeof(SeamVertex);
}

std::vector<std::uint32_t> SeamComponentJoiner::addVoxel(const VoxelComponents& voxel) {
    if (mAreSeamsForgotten)
        throw std::logic_error("SeamComponentJoiner: addVoxel() after forgetSeams()");
    std::vector<std::uint32_t> nodes(voxel.components.size(), kWithinVoxel);
    for (const ComponentSeam& seam : voxel.seams) {
        std::uint32_t& node = nodes.at(seam.component);
        if (node == kWithinVoxel) {
            if (mParent.size() >= kWithinVoxel)
                throw std::length_error("more than " + std::to_string(kWithinVoxel) +
                                        " components touch voxel seams");
            node = static_cast<std::uint32_t>(mParent.size());
            mParent.push_back(node);
            mSummaries.push_back(voxel.components[seam.component]);
        }
        const auto [it, isNewKey] = mSeamNodes.try_emplace(seam.key, node);
        if (!isNewKey) join(it->second, node);
    }
    return nodes;
}

std::uint32_t SeamComponentJoiner::rootOf(std::uint32_t node) {
    if (node >= mParent.size())
        throw std::out_of_range("SeamComponentJoiner: node " + std::to_string(node) + " of " +
                                std::to_string(mParent.size()));
    while (mParent[node] != node) {
        mParent[node] = mParent[mParent[node]];
        node = mParent[node];
    }
    return node;
}

void SeamComponentJoiner::join(std::uint32_t a, std::uint32_t b) {
    a = rootOf(a);
    b = rootOf(b);
    if (a == b) return;
    if (b < a) std::swap(a, b);
    mParent[b] = a;
    mSummaries[a].merge(mSummaries[b]);
}

void SeamComponentJoiner::forgetSeams() {
    std::unordered_map<std::uint64_t, std::uint32_t>().swap(mSeamNodes);
    mAreSeamsForgotten = true;
}

std::size_t SeamComponentJoiner::heldBytes() const {
    return mParent.capacity() * sizeof(std::uint32_t) +
           mSummaries.capacity() * sizeof(ComponentSummary) +
           mSeamNodes.size() * kSeamEntryBytes;
}

std::size_t SeamComponentJoiner::addBytesBound(std::uint64_t components,
                                               std::uint64_t seams) const {
    const std::uint64_t nodes = mParent.size() + std::min(components, seams);
    return static_cast<std::size_t>(2 * nodes * kNodeBytes + seams * kSeamEntryBytes +
                                    components * sizeof(std::uint32_t));
}

std::size_t SeamComponentJoiner::addBytesBound(const VoxelComponents& voxel) const {
    return addBytesBound(voxel.components.size(), voxel.seams.size());
}

std::size_t SeamComponentJoiner::addBytesBound(const VoxelComponentLabeler& labeler) const {
    return addBytesBound(std::min<std::uint64_t>(labeler.faceCount(), labeler.vertexCount() / 3),
                         labeler.seamCount());
}

} // namespace rf
