#include "tests/support/split_surface.h"

#include <algorithm>
#include <stdexcept>

namespace rf::test {

std::vector<VoxelPart> splitSurface(int nu, int nv, int voxels,
                                    const std::function<Eigen::Vector3d(int, int)>& point,
                                    const std::function<bool(int, int)>& isHole,
                                    const std::function<int(int, int)>& voxelOf) {
    const auto id = [nu](int i, int j) { return j * (nu + 1) + i; };
    const int count = (nu + 1) * (nv + 1);
    // Which voxels use each grid vertex, and which voxels' quads meet there, holes or not: a
    // vertex on the line between voxels is a seam vertex, as merge's vertices on a voxel face
    // are, whether or not the neighbour has it.
    std::vector<std::vector<int>> usedBy(static_cast<std::size_t>(count));
    std::vector<std::vector<int>> meetAt(static_cast<std::size_t>(count));
    const auto addTo = [](std::vector<int>& list, int v) {
        if (std::find(list.begin(), list.end(), v) == list.end()) list.push_back(v);
    };
    for (int j = 0; j < nv; ++j)
        for (int i = 0; i < nu; ++i) {
            const int v = voxelOf(i, j);
            for (int g : {id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)}) {
                addTo(meetAt[static_cast<std::size_t>(g)], v);
                if (!isHole(i, j)) addTo(usedBy[static_cast<std::size_t>(g)], v);
            }
        }
    std::vector<VoxelPart> parts(static_cast<std::size_t>(voxels));
    std::vector<std::vector<std::int64_t>> rankOf(static_cast<std::size_t>(voxels),
                                                  std::vector<std::int64_t>(static_cast<std::size_t>(count), -1));
    for (int g = 0; g < count; ++g) {
        const auto& users = usedBy[static_cast<std::size_t>(g)];
        const Eigen::Vector3d p = point(g % (nu + 1), g / (nu + 1));
        for (int v : users) {
            auto& part = parts[static_cast<std::size_t>(v)];
            rankOf[static_cast<std::size_t>(v)][static_cast<std::size_t>(g)] =
                static_cast<std::int64_t>(part.mesh.vertices.size());
            part.mesh.vertices.push_back({static_cast<float>(p.x()), static_cast<float>(p.y()),
                                          static_cast<float>(p.z())});
            part.seamKeys.push_back(meetAt[static_cast<std::size_t>(g)].size() > 1
                                        ? 1 + static_cast<std::uint64_t>(g)
                                        : 0);
        }
    }
    for (int j = 0; j < nv; ++j)
        for (int i = 0; i < nu; ++i) {
            if (isHole(i, j)) continue;
            const auto v = static_cast<std::size_t>(voxelOf(i, j));
            const auto r = [&](int g) {
                return static_cast<std::uint32_t>(rankOf[v][static_cast<std::size_t>(g)]);
            };
            parts[v].mesh.faces.push_back({r(id(i, j)), r(id(i + 1, j)), r(id(i + 1, j + 1))});
            parts[v].mesh.faces.push_back({r(id(i, j)), r(id(i + 1, j + 1)), r(id(i, j + 1))});
        }
    return parts;
}

std::shared_ptr<const MeshPiece> pieceOf(const VoxelPart& part,
                                         std::shared_ptr<const VoxelInfo> info) {
    std::vector<SeamVertex> seams;
    for (std::size_t v = 0; v < part.seamKeys.size(); ++v)
        if (part.seamKeys[v] != 0) seams.push_back({static_cast<std::uint32_t>(v), part.seamKeys[v]});
    return std::make_shared<MeshPiece>(std::move(info), 0, part.mesh.vertices, part.mesh.faces,
                                       std::move(seams));
}

TriangleMesh weldBySeamKeys(
    const std::vector<std::vector<std::shared_ptr<const MeshPiece>>>& voxels) {
    TriangleMesh mesh;
    std::map<std::uint64_t, std::uint32_t> byKey;
    for (const auto& pieces : voxels) {
        std::vector<std::uint32_t> output;  // by voxel rank
        for (const auto& piece : pieces) {
            if (piece->firstVertex() != output.size())
                throw std::logic_error("weldBySeamKeys: pieces out of order");
            std::map<std::uint32_t, std::uint64_t> keyOf;
            for (const SeamVertex& s : piece->seams()) keyOf[s.vertex] = s.key;
            for (std::uint32_t k = 0; k < piece->vertices().size(); ++k) {
                const auto key = keyOf.find(k);
                if (key != keyOf.end()) {
                    const auto [it, isNew] = byKey.try_emplace(
                        key->second, static_cast<std::uint32_t>(mesh.vertices.size()));
                    if (isNew) mesh.vertices.push_back(piece->vertices()[k]);
                    else if (mesh.vertices[it->second] != piece->vertices()[k])
                        throw std::logic_error("weldBySeamKeys: a key at two positions");
                    output.push_back(it->second);
                    continue;
                }
                output.push_back(static_cast<std::uint32_t>(mesh.vertices.size()));
                mesh.vertices.push_back(piece->vertices()[k]);
            }
        }
        for (const auto& piece : pieces)
            for (const auto& f : piece->faces())
                mesh.faces.push_back({output.at(f[0]), output.at(f[1]), output.at(f[2])});
    }
    return mesh;
}

namespace {
std::map<std::pair<std::uint32_t, std::uint32_t>, int> directedUses(const TriangleMesh& mesh) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> uses;
    for (const auto& f : mesh.faces)
        for (int e = 0; e < 3; ++e) uses[{f[static_cast<std::size_t>(e)], f[static_cast<std::size_t>((e + 1) % 3)]}] += 1;
    return uses;
}
} // namespace

std::size_t boundaryEdgeCount(const TriangleMesh& mesh) {
    const auto uses = directedUses(mesh);
    std::size_t count = 0;
    for (const auto& [edge, n] : uses)
        if (!uses.count({edge.second, edge.first})) count += static_cast<std::size_t>(n);
    return count;
}

bool isOrientedManifold(const TriangleMesh& mesh) {
    for (const auto& [edge, n] : directedUses(mesh))
        if (n != 1) return false;
    return true;
}

} // namespace rf::test
