#include "operators/mesh/seam_holes.h"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>

namespace rf {

namespace {

using Vec = Eigen::Vector3d;

Vec toVec(const std::array<float, 3>& p) { return {p[0], p[1], p[2]}; }

std::array<float, 3> faceNormal(const TriangleMesh& mesh, std::uint32_t face) {
    const auto& f = mesh.faces[face];
    const Vec a = toVec(mesh.vertices[f[0]]), b = toVec(mesh.vertices[f[1]]),
              c = toVec(mesh.vertices[f[2]]);
    const Vec n = (b - a).cross(c - a);
    const double length = n.norm();
    if (!(length > 0)) return {0, 0, 0};
    return {static_cast<float>(n.x() / length), static_cast<float>(n.y() / length),
            static_cast<float>(n.z() / length)};
}

std::size_t runBytes(const SeamRun& run) {
    return sizeof(SeamRun) + run.vertices.size() * sizeof(KeyedVertex) +
           run.outsideNormals.size() * sizeof(run.outsideNormals[0]);
}

std::size_t ringBytes(const SeamRing& ring) {
    return sizeof(SeamRing) + ring.neighbours.size() * sizeof(KeyedVertex);
}

/// Where a run is: voxel index in the input and run index in it.
struct RunRef {
    std::uint32_t voxel = 0;
    std::uint32_t run = 0;
};

} // namespace

std::uint64_t aliasKey(std::uint32_t voxelOrdinal, std::uint32_t rank) {
    if (voxelOrdinal >= (std::uint32_t{1} << 31))
        throw std::invalid_argument("alias key: voxel ordinal " + std::to_string(voxelOrdinal) +
                                    " is out of range: valid is below 2^31");
    return kAliasKeyBit | (std::uint64_t{voxelOrdinal} << 32) | rank;
}

std::size_t VoxelSeamRuns::bytes() const {
    std::size_t total = sizeof(VoxelSeamRuns);
    for (const SeamRun& run : runs) total += runBytes(run);
    for (const SeamRing& ring : rings) total += ringBytes(ring);
    return total;
}

VoxelSeamRuns extractSeamRuns(const TriangleMesh& mesh, const std::vector<std::uint64_t>& seamKeys,
                              std::uint32_t voxelOrdinal, std::size_t maxEdges,
                              std::size_t maxBytes) {
    const std::vector<BoundaryHalfEdge> boundary = boundaryHalfEdges(mesh);
    return extractSeamRuns(mesh, BoundaryExits(mesh, boundary), seamKeys, voxelOrdinal, maxEdges,
                           maxBytes);
}

VoxelSeamRuns extractSeamRuns(const TriangleMesh& mesh, const BoundaryExits& exits,
                              const std::vector<std::uint64_t>& seamKeys,
                              std::uint32_t voxelOrdinal, std::size_t maxEdges,
                              std::size_t maxBytes) {
    if (seamKeys.size() != mesh.vertices.size())
        throw std::invalid_argument("extractSeamRuns: " + std::to_string(seamKeys.size()) +
                                    " seam keys for " + std::to_string(mesh.vertices.size()) +
                                    " vertices");
    for (const auto& f : mesh.faces)
        for (std::uint32_t v : f)
            if (v >= mesh.vertices.size())
                throw std::invalid_argument("extractSeamRuns: a face names vertex " +
                                            std::to_string(v) + " of " +
                                            std::to_string(mesh.vertices.size()));
    VoxelSeamRuns out;
    out.voxel = voxelOrdinal;
    const auto keyOf = [&](std::uint32_t v) {
        return seamKeys[v] != 0 ? seamKeys[v] : aliasKey(voxelOrdinal, v);
    };
    const std::vector<BoundaryHalfEdge>& boundary = exits.boundary();
    std::vector<bool> isVisited(boundary.size(), false);
    // Vertices (ranks) of the runs with geometry of two edges or more, for their rings.
    std::vector<std::uint32_t> ringVertices;
    std::size_t bytes = sizeof(VoxelSeamRuns);
    for (std::size_t start = 0; start < boundary.size(); ++start) {
        if (seamKeys[boundary[start].from] == 0 || isVisited[start]) continue;
        SeamRun run;
        run.from = seamKeys[boundary[start].from];
        std::vector<std::uint32_t> ranks{boundary[start].from};
        std::vector<std::array<float, 3>> normals;
        std::size_t at = start;
        while (true) {
            isVisited[at] = true;
            const std::uint32_t to = boundary[at].to;
            run.edges += 1;
            if (run.edges <= maxEdges) {
                ranks.push_back(to);
                normals.push_back(faceNormal(mesh, boundary[at].face));
            }
            if (seamKeys[to] != 0) {
                run.to = seamKeys[to];
                break;
            }
            const std::size_t next = exits.next(at);
            if (next == BoundaryExits::kNone || isVisited[next]) {
                run.isAmbiguous = true;
                break;
            }
            at = next;
        }
        if (!run.isAmbiguous && run.edges <= maxEdges) {
            // Its vertices and normals, and (for runs of two edges or more) its rings.
            const std::size_t need =
                ranks.size() * (sizeof(KeyedVertex) + sizeof(normals[0])) +
                (run.edges >= 2 ? ranks.size() * kSeamRunBytesPerEdge : 0);
            if (bytes + need > maxBytes) {
                out.cappedRuns += 1;
            } else {
                bytes += need;
                for (std::uint32_t v : ranks) run.vertices.push_back({keyOf(v), mesh.vertices[v]});
                run.outsideNormals = std::move(normals);
                if (run.edges >= 2) ringVertices.insert(ringVertices.end(), ranks.begin(), ranks.end());
            }
        }
        bytes += runBytes(run);
        out.runs.push_back(std::move(run));
    }
    if (!ringVertices.empty()) {
        for (const auto& [v, ring] : holeRings(mesh, ringVertices)) {
            SeamRing keyed;
            keyed.key = keyOf(v);
            keyed.edgeLengthSum = ring.edgeLengthSum;
            keyed.edgeCount = ring.edgeCount;
            keyed.neighbours.reserve(ring.neighbours.size());
            for (std::uint32_t u : ring.neighbours)
                keyed.neighbours.push_back({keyOf(u), mesh.vertices[u]});
            out.rings.push_back(std::move(keyed));
        }
        std::sort(out.rings.begin(), out.rings.end(),
                  [](const SeamRing& a, const SeamRing& b) { return a.key < b.key; });
    }
    return out;
}

namespace {

/// Per voxel, every seam key its runs start or end at, sorted, with repeats: how many boundary
/// half-edges the voxel has at each seam vertex.
using SeamEnds = std::vector<std::vector<std::uint64_t>>;

SeamEnds seamEndsOf(const std::vector<VoxelSeamRuns>& voxels) {
    SeamEnds ends(voxels.size());
    for (std::size_t v = 0; v < voxels.size(); ++v) {
        for (const SeamRun& run : voxels[v].runs) {
            ends[v].push_back(run.from);
            if (run.to != 0) ends[v].push_back(run.to);
        }
        std::sort(ends[v].begin(), ends[v].end());
    }
    return ends;
}

/// Whether the voxel at index `voxel` may take the loop's patch: every seam vertex of the loop
/// whose two loop edges are both the voxel's must keep another boundary edge there, since a seam
/// vertex must stay on its voxel's border (decimate keeps only border vertices in place). The
/// patch covers the loop's edges, so a seam vertex where the hole only touches the face from the
/// voxel's side would otherwise end up inside the voxel's mesh.
bool canTake(const std::vector<RunRef>& loopRuns, const std::vector<VoxelSeamRuns>& voxels,
             const SeamEnds& ends, std::uint32_t voxel) {
    for (std::size_t m = 0; m < loopRuns.size(); ++m) {
        const RunRef& in = loopRuns[(m + loopRuns.size() - 1) % loopRuns.size()];
        const RunRef& out = loopRuns[m];
        if (in.voxel != voxel || out.voxel != voxel) continue;
        const std::uint64_t key = voxels[out.voxel].runs[out.run].from;
        const auto [first, last] = std::equal_range(ends[voxel].begin(), ends[voxel].end(), key);
        if (last - first <= 2) return false;
    }
    return true;
}

/// Fills one closed loop of runs; false (and counts why) when it cannot be filled.
bool fillLoop(const std::vector<VoxelSeamRuns>& voxels, const SeamEnds& ends,
              const std::vector<RunRef>& loopRuns, const HoleFillingSettings& settings,
              SeamHoleReport& report, SeamPatch& patch) {
    std::uint64_t edges = 0;
    bool hasAllGeometry = true;
    for (const RunRef& ref : loopRuns) {
        const SeamRun& run = voxels[ref.voxel].runs[ref.run];
        edges += run.edges;
        hasAllGeometry = hasAllGeometry && run.hasGeometry();
    }
    if (edges > settings.maxEdges) {
        ++report.tooLarge;
        return false;
    }
    if (!hasAllGeometry) {
        ++report.capped;
        return false;
    }
    if (edges < 3) {
        ++report.ambiguous;
        return false;
    }
    // The loop's vertices: each run without its last vertex, which starts the next run.
    TriangleMesh mesh;
    std::map<std::uint64_t, std::uint32_t> local;
    HoleBoundary hole;
    std::map<std::uint32_t, std::uint64_t> edgesPerVoxel;
    Vec lo = Vec::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    for (const RunRef& ref : loopRuns) {
        const SeamRun& run = voxels[ref.voxel].runs[ref.run];
        edgesPerVoxel[ref.voxel] += run.edges;
        for (std::size_t k = 0; k + 1 < run.vertices.size(); ++k) {
            const KeyedVertex& v = run.vertices[k];
            const auto [it, isNew] =
                local.try_emplace(v.key, static_cast<std::uint32_t>(mesh.vertices.size()));
            if (!isNew) {
                ++report.ambiguous;  // the loop passes this vertex twice
                return false;
            }
            mesh.vertices.push_back(v.position);
            patch.loop.push_back(v);
            hole.vertices.push_back(it->second);
            const auto& n = run.outsideNormals[k];
            hole.outsideNormals.push_back({n[0], n[1], n[2]});
            lo = lo.cwiseMin(toVec(v.position));
            hi = hi.cwiseMax(toVec(v.position));
        }
    }
    if ((hi - lo).norm() > settings.maxDiameter) {
        ++report.tooLarge;
        return false;
    }
    // The voxel with most of the loop's edges takes the patch (the fewest copies), if it can;
    // ties go to the lowest index.
    std::vector<std::pair<std::uint64_t, std::uint32_t>> candidates;  // (−edges, voxel index)
    for (const auto& [voxel, count] : edgesPerVoxel) candidates.push_back({count, voxel});
    std::sort(candidates.begin(), candidates.end(), [](const auto& a, const auto& b) {
        return a.first > b.first || (a.first == b.first && a.second < b.second);
    });
    bool hasOwner = false;
    for (const auto& [count, voxel] : candidates)
        if (canTake(loopRuns, voxels, ends, voxel)) {
            patch.owner = voxels[voxel].voxel;
            hasOwner = true;
            break;
        }
    if (!hasOwner) {
        ++report.unowned;
        return false;
    }
    // Rings: the union over the voxels of each loop vertex's neighbours there.
    std::map<std::uint32_t, HoleRing> rings;
    const std::size_t loopSize = mesh.vertices.size();
    for (std::size_t i = 0; i < loopSize; ++i) {
        const std::uint64_t key = patch.loop[i].key;
        HoleRing ring;
        for (const VoxelSeamRuns& voxel : voxels) {
            const auto found = std::lower_bound(
                voxel.rings.begin(), voxel.rings.end(), key,
                [](const SeamRing& r, std::uint64_t k) { return r.key < k; });
            if (found == voxel.rings.end() || found->key != key) continue;
            ring.edgeLengthSum += found->edgeLengthSum;
            ring.edgeCount += found->edgeCount;
            for (const KeyedVertex& u : found->neighbours) {
                const auto [it, isNew] =
                    local.try_emplace(u.key, static_cast<std::uint32_t>(mesh.vertices.size()));
                if (isNew) mesh.vertices.push_back(u.position);
                ring.neighbours.push_back(it->second);
            }
        }
        if (ring.edgeCount == 0) continue;
        std::sort(ring.neighbours.begin(), ring.neighbours.end());
        ring.neighbours.erase(std::unique(ring.neighbours.begin(), ring.neighbours.end()),
                              ring.neighbours.end());
        rings.emplace(static_cast<std::uint32_t>(i), std::move(ring));
    }
    const auto firstNew = static_cast<std::uint32_t>(mesh.vertices.size());
    HoleFillingReport filled;
    fillHole(mesh, hole, rings, settings, filled);
    patch.added.assign(mesh.vertices.begin() + firstNew, mesh.vertices.end());
    const auto loopCount = static_cast<std::uint32_t>(loopSize);
    for (const auto& f : mesh.faces) {
        std::array<std::uint32_t, 3> face{};
        for (int c = 0; c < 3; ++c) {
            const std::uint32_t v = f[static_cast<std::size_t>(c)];
            if (v >= loopCount && v < firstNew)
                throw std::logic_error("fillSeamHoles: a patch face uses a ring vertex");
            face[static_cast<std::size_t>(c)] = v < loopCount ? v : loopCount + (v - firstNew);
        }
        patch.faces.push_back(face);
    }
    report.filled += 1;
    report.addedFaces += patch.faces.size();
    report.addedVertices += patch.added.size();
    return true;
}

} // namespace

std::size_t patchBytes(const SeamPatch& patch) {
    return sizeof(SeamPatch) + patch.loop.size() * sizeof(KeyedVertex) +
           patch.added.size() * sizeof(patch.added[0]) + patch.faces.size() * sizeof(patch.faces[0]);
}

std::vector<SeamPatch> fillSeamHoles(const std::vector<VoxelSeamRuns>& voxels,
                                     const HoleFillingSettings& settings, SeamHoleReport& report,
                                     std::size_t maxPatchBytes) {
    std::vector<RunRef> refs;
    for (std::uint32_t v = 0; v < voxels.size(); ++v)
        for (std::uint32_t r = 0; r < voxels[v].runs.size(); ++r) refs.push_back({v, r});
    const auto runOf = [&](const RunRef& ref) -> const SeamRun& {
        return voxels[ref.voxel].runs[ref.run];
    };
    // Edges along a face, which both voxels have in opposite directions, cancel pairwise.
    std::vector<bool> isCancelled(refs.size(), false);
    {
        std::map<std::pair<std::uint64_t, std::uint64_t>, std::vector<std::size_t>> single;
        for (std::size_t i = 0; i < refs.size(); ++i) {
            const SeamRun& run = runOf(refs[i]);
            if (run.edges == 1 && !run.isAmbiguous) single[{run.from, run.to}].push_back(i);
        }
        for (auto& [edge, runs] : single) {
            const auto twin = single.find({edge.second, edge.first});
            if (twin == single.end()) continue;
            for (std::size_t i : runs) {
                if (isCancelled[i]) continue;
                for (std::size_t j : twin->second)
                    if (!isCancelled[j] && refs[j].voxel != refs[i].voxel) {
                        isCancelled[i] = isCancelled[j] = true;
                        break;
                    }
            }
        }
    }
    // What leaves each seam vertex, sorted by key, then by run.
    std::vector<std::pair<std::uint64_t, std::size_t>> exits;
    for (std::size_t i = 0; i < refs.size(); ++i)
        if (!isCancelled[i]) exits.push_back({runOf(refs[i]).from, i});
    std::sort(exits.begin(), exits.end());
    const auto exitsOf = [&](std::uint64_t key) {
        return std::equal_range(
            exits.begin(), exits.end(), std::pair<std::uint64_t, std::size_t>{key, 0},
            [](const auto& a, const auto& b) { return a.first < b.first; });
    };
    const SeamEnds ends = seamEndsOf(voxels);
    std::vector<bool> isVisited(refs.size(), false);
    std::vector<SeamPatch> patches;
    std::size_t keptBytes = 0;
    for (std::size_t start = 0; start < refs.size(); ++start) {
        if (isCancelled[start] || isVisited[start]) continue;
        std::vector<RunRef> loop;
        bool isClosed = false, isAmbiguous = false;
        std::size_t at = start;
        while (true) {
            isVisited[at] = true;
            loop.push_back(refs[at]);
            const SeamRun& run = runOf(refs[at]);
            if (run.isAmbiguous) {
                isAmbiguous = true;
                break;
            }
            const auto [first, last] = exitsOf(run.to);
            if (last - first != 1) {
                isAmbiguous = isAmbiguous || last != first;
                if (first == last) break;  // an open chain (the surface ends on a face)
            }
            const std::size_t next = first->second;
            if (next == start) {
                isClosed = !isAmbiguous;
                break;
            }
            if (isVisited[next]) break;
            at = next;
        }
        if (!isClosed) {
            if (isAmbiguous) ++report.ambiguous;
            continue;
        }
        ++report.loops;
        SeamPatch patch;
        if (!fillLoop(voxels, ends, loop, settings, report, patch)) continue;
        keptBytes += patchBytes(patch);
        if (keptBytes > maxPatchBytes) {
            // Undo its counts: it stays open.
            report.filled -= 1;
            report.addedFaces -= patch.faces.size();
            report.addedVertices -= patch.added.size();
            ++report.capped;
            keptBytes -= patchBytes(patch);
            continue;
        }
        patches.push_back(std::move(patch));
    }
    return patches;
}

} // namespace rf
