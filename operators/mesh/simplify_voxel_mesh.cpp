/// @file
/// @brief simplifyVoxelMesh: median splits into blocks, meshopt_simplify per block with locked
/// borders, compaction in order of first use.
#include "operators/mesh/simplify_voxel_mesh.h"

#include "engine/errors.h"

#include <meshoptimizer.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <unordered_map>
#include <utility>

namespace rf {

namespace {

constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
/// A block's face target when the error limit alone decides (the full level).
constexpr std::size_t kNoTarget = std::numeric_limits<std::size_t>::max();

// Measured peaks of meshopt_simplify 0.18 are below these (simplify_voxel_mesh_test checks).
constexpr std::uint64_t kMeshoptBytesPerVertex = 96;
constexpr std::uint64_t kMeshoptBytesPerFace = 80;

/// Faces [starts[b], starts[b + 1]) of a level form block b.
using BlockStarts = std::vector<std::size_t>;

/// Faces and distinct vertices of each block.
using BlockSizes = std::vector<std::pair<std::size_t, std::size_t>>;

/// A vertex that two blocks share must lie on the border of each (LockBorder keeps only border
/// vertices in place). Median cuts give that, except where two fans of faces meet at one vertex
/// (merged surfaces that touch, two filled holes that touched): each fan may be closed, and fall
/// in a block of its own, so the vertex is inside both. Such a vertex's faces in one block move
/// to another block that uses it, as long as that block stays within `blockFaces` faces and
/// vertices; their rim becomes a border of both blocks. What cannot move is left for
/// checkLockable to report. Costs a few entries per face next to a cut, none elsewhere.
void moveClosedFansOffCuts(const VoxelMesh& mesh, std::vector<std::uint32_t>& blockOf,
                           BlockSizes& sizes, std::size_t blockFaces) {
    constexpr int kPasses = 8;
    for (int pass = 0; pass < kPasses; ++pass) {
        std::vector<std::uint32_t> firstBlock(mesh.vertices.size(), kNone);
        std::vector<bool> isCut(mesh.vertices.size(), false);
        for (std::size_t f = 0; f < mesh.faces.size(); ++f)
            for (std::uint32_t v : mesh.faces[f]) {
                if (firstBlock[v] == kNone) firstBlock[v] = blockOf[f];
                else if (firstBlock[v] != blockOf[f]) isCut[v] = true;
            }
        std::vector<std::uint32_t>().swap(firstBlock);
        // (block, from, to) of every half-edge of a face at a cut vertex, and (vertex, face) of
        // each such corner.
        std::vector<std::array<std::uint32_t, 3>> halfEdges;
        std::vector<std::pair<std::uint32_t, std::uint32_t>> corners;
        for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
            const auto& face = mesh.faces[f];
            bool isNearCut = false;
            for (std::uint32_t v : face)
                if (isCut[v]) {
                    isNearCut = true;
                    corners.emplace_back(v, static_cast<std::uint32_t>(f));
                }
            if (!isNearCut) continue;
            for (int e = 0; e < 3; ++e) halfEdges.push_back({blockOf[f], face[e], face[(e + 1) % 3]});
        }
        std::sort(halfEdges.begin(), halfEdges.end());
        std::sort(corners.begin(), corners.end());
        // (vertex, block) of cut vertices on a border of the block, and of all uses.
        std::vector<std::pair<std::uint32_t, std::uint32_t>> onBorder, uses;
        for (const auto& [block, from, to] : halfEdges) {
            if (isCut[from]) uses.emplace_back(from, block);
            if (std::binary_search(halfEdges.begin(), halfEdges.end(),
                                   std::array<std::uint32_t, 3>{block, to, from}))
                continue;
            if (isCut[from]) onBorder.emplace_back(from, block);
            if (isCut[to]) onBorder.emplace_back(to, block);
        }
        std::vector<std::array<std::uint32_t, 3>>().swap(halfEdges);
        for (auto* list : {&onBorder, &uses}) {
            std::sort(list->begin(), list->end());
            list->erase(std::unique(list->begin(), list->end()), list->end());
        }
        bool isMoved = false;
        // A face moves at most once a pass, so every move is judged on the blocks as they are.
        std::vector<bool> isMovedFace(mesh.faces.size(), false);
        for (auto group = uses.begin(); group != uses.end();) {
            const std::uint32_t v = group->first;
            const auto groupEnd = std::find_if(group, uses.end(), [v](const auto& u) { return u.first != v; });
            // One move per vertex and pass: the tables describe the blocks before it.
            const auto inside = std::find_if(group, groupEnd, [&](const auto& u) {
                return !std::binary_search(onBorder.begin(), onBorder.end(), u);
            });
            if (inside != groupEnd) {
                const std::uint32_t block = inside->second;
                const auto first = std::lower_bound(corners.begin(), corners.end(), std::pair{v, 0u});
                auto last = first;
                std::size_t fan = 0;
                std::vector<std::uint32_t> fanVertices;
                bool isTouched = false;
                for (; last != corners.end() && last->first == v; ++last) {
                    if (blockOf[last->second] != block) continue;
                    ++fan;
                    isTouched = isTouched || isMovedFace[last->second];
                    const auto& face = mesh.faces[last->second];
                    fanVertices.insert(fanVertices.end(), face.begin(), face.end());
                }
                std::sort(fanVertices.begin(), fanVertices.end());
                const auto fanVertexCount = static_cast<std::size_t>(
                    std::unique(fanVertices.begin(), fanVertices.end()) - fanVertices.begin());
                for (auto to = group; to != groupEnd && !isTouched; ++to) {
                    const std::uint32_t target = to->second;
                    if (target == block || sizes[target].first + fan > blockFaces ||
                        sizes[target].second + fanVertexCount > blockFaces)
                        continue;
                    for (auto c = first; c != last; ++c)
                        if (blockOf[c->second] == block) {
                            blockOf[c->second] = target;
                            isMovedFace[c->second] = true;
                        }
                    sizes[target].first += fan;
                    sizes[target].second += fanVertexCount;
                    sizes[block].first -= fan;
                    isMoved = true;
                    break;
                }
            }
            group = groupEnd;
        }
        if (!isMoved) return;
    }
}

/// Reorders `mesh.faces` into blocks of at most `blockFaces` faces and vertices; within a block
/// faces keep their input order, so a mesh of one block is left as it is.
BlockStarts splitIntoBlocks(VoxelMesh& mesh, std::size_t blockFaces) {
    const std::size_t faceCount = mesh.faces.size();
    if (faceCount <= blockFaces && mesh.vertices.size() <= blockFaces) return {0, faceCount};

    std::vector<std::uint32_t> order(faceCount);
    for (std::size_t f = 0; f < faceCount; ++f) order[f] = static_cast<std::uint32_t>(f);
    // A vertex counts once per range: stamped with the range's number instead of cleared.
    std::vector<std::uint32_t> stamp(mesh.vertices.size(), 0);
    std::uint32_t ranges = 0;
    const auto distinctVertices = [&](std::size_t begin, std::size_t end) {
        ++ranges;
        std::size_t count = 0;
        for (std::size_t k = begin; k < end; ++k)
            for (std::uint32_t v : mesh.faces[order[k]])
                if (stamp[v] != ranges) {
                    stamp[v] = ranges;
                    ++count;
                }
        return count;
    };
    const auto centroidSum = [&](std::uint32_t face, std::size_t axis) {
        const auto& [a, b, c] = mesh.faces[face];
        return mesh.vertices[a][axis] + mesh.vertices[b][axis] + mesh.vertices[c][axis];
    };

    std::vector<std::pair<std::size_t, std::size_t>> blocks;
    std::vector<std::pair<float, std::uint32_t>> keys;
    const auto split = [&](auto& self, std::size_t begin, std::size_t end) -> void {
        if (end - begin <= 1 ||
            (end - begin <= blockFaces && distinctVertices(begin, end) <= blockFaces)) {
            blocks.emplace_back(begin, end);
            return;
        }
        // The median by count, not the middle of the box: a wall that fills one side of the
        // voxel still splits into equal halves.
        std::array<float, 3> lo{}, hi{};
        lo.fill(std::numeric_limits<float>::infinity());
        hi.fill(-std::numeric_limits<float>::infinity());
        for (std::size_t k = begin; k < end; ++k)
            for (std::size_t axis = 0; axis < 3; ++axis) {
                const float s = centroidSum(order[k], axis);
                lo[axis] = std::min(lo[axis], s);
                hi[axis] = std::max(hi[axis], s);
            }
        std::size_t axis = 0;
        for (std::size_t a = 1; a < 3; ++a)
            if (hi[a] - lo[a] > hi[axis] - lo[axis]) axis = a;
        keys.clear();
        for (std::size_t k = begin; k < end; ++k)
            keys.emplace_back(centroidSum(order[k], axis), order[k]);
        // (key, face) is a total order, so which faces fall below the median does not depend on
        // how nth_element orders the rest.
        const std::size_t half = (end - begin) / 2;
        std::nth_element(keys.begin(), keys.begin() + static_cast<std::ptrdiff_t>(half),
                         keys.end());
        for (std::size_t k = 0; k < keys.size(); ++k) order[begin + k] = keys[k].second;
        std::sort(order.begin() + static_cast<std::ptrdiff_t>(begin),
                  order.begin() + static_cast<std::ptrdiff_t>(begin + half));
        std::sort(order.begin() + static_cast<std::ptrdiff_t>(begin + half),
                  order.begin() + static_cast<std::ptrdiff_t>(end));
        self(self, begin, begin + half);
        self(self, begin + half, end);
    };
    split(split, 0, faceCount);
    std::vector<std::pair<float, std::uint32_t>>().swap(keys);

    BlockSizes sizes(blocks.size());
    std::vector<std::uint32_t> blockOf(faceCount);
    for (std::size_t b = 0; b < blocks.size(); ++b) {
        const auto [begin, end] = blocks[b];
        sizes[b] = {end - begin, distinctVertices(begin, end)};
        for (std::size_t k = begin; k < end; ++k) blockOf[order[k]] = static_cast<std::uint32_t>(b);
    }
    std::vector<std::uint32_t>().swap(order);
    std::vector<std::uint32_t>().swap(stamp);
    moveClosedFansOffCuts(mesh, blockOf, sizes, blockFaces);

    // Block by block, each block's faces in input order (as the median cuts left them).
    BlockStarts starts(blocks.size() + 1, 0);
    for (std::uint32_t b : blockOf) ++starts[b + 1];
    for (std::size_t b = 0; b < blocks.size(); ++b) starts[b + 1] += starts[b];
    std::vector<std::array<std::uint32_t, 3>> faces(faceCount);
    std::vector<std::size_t> next(starts.begin(), starts.end() - 1);
    for (std::size_t f = 0; f < faceCount; ++f) faces[next[blockOf[f]]++] = mesh.faces[f];
    mesh.faces = std::move(faces);
    return starts;
}

/// Half-edge (from, to) of local vertex numbers as one sortable key.
std::uint64_t halfEdge(std::uint32_t from, std::uint32_t to) {
    return std::uint64_t{from} << 32 | to;
}

/// One level made from another, block by block, with the scratch reused across blocks and
/// levels.
class LevelBuilder {
public:
    /// `lowerPlanes`: the voxel mesh's smallest coordinate on each axis, where the vertices on
    /// the voxel's lower faces lie.
    LevelBuilder(std::size_t maxVertices, const std::array<float, 3>& lowerPlanes)
        : mLocalOf(maxVertices, kNone), mShares(maxVertices, 0), mLowerPlanes(lowerPlanes) {}

    /// Simplifies each block of `from` (faces [starts[b], starts[b + 1])) to targetFaces[b]
    /// faces or as far as errorLimitM[b] more error allows (kNoTarget: the error alone decides;
    /// a negative limit: no pass, the block as it is), adds each block's error to errorM[b], and
    /// returns the level with its faces in block order, `starts` updated to them.
    VoxelMesh build(const VoxelMesh& from, BlockStarts& starts,
                    const std::vector<std::size_t>& targetFaces,
                    const std::vector<double>& errorLimitM, std::vector<double>& errorM,
                    SimplifyReport& report) {
        markShared(from, starts);
        std::vector<std::array<std::uint32_t, 3>> faces;
        BlockStarts newStarts{0};
        for (std::size_t b = 0; b + 1 < starts.size(); ++b) {
            gatherBlock(from, starts[b], starts[b + 1]);
            if (errorLimitM[b] >= 0 && !mIndices.empty())
                errorM[b] += simplifyBlock(targetFaces[b], errorLimitM[b], report);
            else
                mSimplified = mIndices;
            for (std::size_t k = 0; k + 2 < mSimplified.size(); k += 3)
                faces.push_back({mGlobalOf[mSimplified[k]], mGlobalOf[mSimplified[k + 1]],
                                 mGlobalOf[mSimplified[k + 2]]});
            newStarts.push_back(faces.size());
            releaseBlock();
        }
        clearShares(from.vertices.size());
        starts = std::move(newStarts);
        return compact(from, std::move(faces));
    }

    /// Checks, on the input, that every seam vertex and every vertex two blocks share lies on
    /// the border of each block that uses it, which is what LockBorder keeps in place.
    void checkLockable(const VoxelMesh& mesh, const BlockStarts& starts) {
        markShared(mesh, starts);
        for (std::size_t b = 0; b + 1 < starts.size(); ++b) {
            gatherBlock(mesh, starts[b], starts[b + 1]);
            for (std::size_t local = 0; local < mGlobalOf.size(); ++local) {
                const std::uint32_t v = mGlobalOf[local];
                if (mIsBorder[local] || mShares[v] == 0) continue;
                const auto seam = std::lower_bound(
                    mesh.seams.begin(), mesh.seams.end(), v,
                    [](const SeamVertex& s, std::uint32_t vertex) { return s.vertex < vertex; });
                const bool isSeam = seam != mesh.seams.end() && seam->vertex == v;
                const std::string what =
                    isSeam ? "seam vertex " + std::to_string(v) + " (lattice edge key " +
                                 std::to_string(seam->key) + ")"
                           : "vertex " + std::to_string(v) + ", which two blocks share,";
                throw RuntimeError(what + " is not on the border of its mesh" +
                                   (starts.size() > 2 ? " block " + std::to_string(b) : "") +
                                   "; meshoptimizer 0.18 keeps only border vertices in place, "
                                   "so simplifying would move it and crack the seam");
            }
            releaseBlock();
        }
        clearShares(mesh.vertices.size());
    }

private:
    /// Marks what a level's vertices share with other meshes: seam vertices (with neighbouring
    /// voxels), and among them those on a lower face of the voxel, and the vertices on block cuts
    /// (with the other blocks).
    void markShared(const VoxelMesh& mesh, const BlockStarts& starts) {
        for (const SeamVertex& s : mesh.seams) {
            std::uint8_t share = kSeam;
            for (std::size_t axis = 0; axis < 3; ++axis)
                if (mesh.vertices[s.vertex][axis] == mLowerPlanes[axis])
                    share |= static_cast<std::uint8_t>(kLowerFaceX << axis);
            mShares[s.vertex] = share;
        }
        if (starts.size() <= 2) return;
        std::vector<std::uint32_t> lastBlock(mesh.vertices.size(), kNone);
        for (std::size_t b = 0; b + 1 < starts.size(); ++b)
            for (std::size_t f = starts[b]; f < starts[b + 1]; ++f)
                for (std::uint32_t v : mesh.faces[f]) {
                    if (lastBlock[v] != kNone && lastBlock[v] != b) mShares[v] |= kCut;
                    lastBlock[v] = static_cast<std::uint32_t>(b);
                }
    }

    void clearShares(std::size_t vertices) {
        std::fill(mShares.begin(), mShares.begin() + static_cast<std::ptrdiff_t>(vertices), 0);
    }

    /// Whether a new edge between these two vertices could also appear in the mesh on the other
    /// side of what they share, which would give the edge four faces in the union: two vertices
    /// of one block cut, or two seam vertices on one lower face. On an upper face the voxel may
    /// add such an edge, since its neighbour, for whom that face is a lower one, never does.
    bool isRiskyNewEdge(std::uint32_t a, std::uint32_t b) const {
        return (mShares[a] & mShares[b] & (kCut | kLowerFaces)) != 0;
    }

    /// The block's vertices, numbered in order of first use, its faces in those numbers, its
    /// half-edges (sorted) and which of its vertices lie on its border.
    void gatherBlock(const VoxelMesh& mesh, std::size_t begin, std::size_t end) {
        for (std::size_t f = begin; f < end; ++f)
            for (std::uint32_t v : mesh.faces[f]) {
                if (mLocalOf[v] == kNone) {
                    mLocalOf[v] = static_cast<std::uint32_t>(mGlobalOf.size());
                    mGlobalOf.push_back(v);
                    mPositions.push_back(mesh.vertices[v]);
                }
                mIndices.push_back(mLocalOf[v]);
            }
        for (std::size_t k = 0; k < mIndices.size(); k += 3)
            for (std::size_t e = 0; e < 3; ++e)
                mInputEdges.push_back(halfEdge(mIndices[k + e], mIndices[k + (e + 1) % 3]));
        std::sort(mInputEdges.begin(), mInputEdges.end());
        mIsBorder.assign(mGlobalOf.size(), false);
        for (std::uint64_t edge : mInputEdges)
            if (!hasInputEdge(static_cast<std::uint32_t>(edge & 0xffffffffu),
                              static_cast<std::uint32_t>(edge >> 32))) {
                mIsBorder[edge >> 32] = true;
                mIsBorder[edge & 0xffffffffu] = true;
            }
    }

    bool hasInputEdge(std::uint32_t from, std::uint32_t to) const {
        return std::binary_search(mInputEdges.begin(), mInputEdges.end(), halfEdge(from, to));
    }

    void releaseBlock() {
        for (std::uint32_t v : mGlobalOf) mLocalOf[v] = kNone;
        mGlobalOf.clear();
        mPositions.clear();
        mIndices.clear();
        mSimplified.clear();
        mInputEdges.clear();
    }

    struct Folds;

    /// Simplifies the gathered block into mSimplified, guarded as simplifyVoxelMesh says: with
    /// only what it shares locked, else with its whole border locked, each with flips and rounds
    /// with more vertices locked, else the block as it was.
    /// @return the pass's error (m).
    double simplifyBlock(std::size_t targetFaces, double errorLimitM, SimplifyReport& report) {
        const float scale =
            meshopt_simplifyScale(mPositions[0].data(), mPositions.size(), sizeof(mPositions[0]));
        if (!(scale > 0)) {
            mSimplified = mIndices;
            return 0;
        }
        // Merged meshes can fold already (non-manifold spots where surfaces touch): only what
        // the simplification adds is a defect, else no round would ever be clean.
        const Folds inherited = foldsOf(mIndices);
        for (const bool isBorderLocked : {false, true})
            if (const auto error =
                    simplifyRounds(isBorderLocked, targetFaces, errorLimitM, scale, inherited, report))
                return *error;
        mSimplified = mIndices;
        report.unsimplifiedBlocks += 1;
        return 0;
    }

    /// One way of simplifying the block, in rounds until no defect is left.
    /// isBorderLocked = false: what the voxel shares with others stays in place (seam vertices,
    /// block cuts) and the border vertices next to them (collapsing one would join two shared
    /// vertices by a new edge along the border); the rest of the border (holes, the scanned
    /// surface's edge) simplifies along itself like any border, so levels reach their shares.
    /// meshoptimizer 0.18 has no per-vertex lock, but it keeps a vertex that shares its position
    /// with another one it cannot pair it with: an unused copy locks it.
    /// isBorderLocked = true: every border vertex stays (meshopt_SimplifyLockBorder); fewer
    /// collapses are possible, so fewer go wrong.
    /// @return the error (m), or nullopt if the rounds did not end clean.
    std::optional<double> simplifyRounds(bool isBorderLocked, std::size_t targetFaces,
                                         double errorLimitM, float scale, const Folds& inherited,
                                         SimplifyReport& report) {
        const std::size_t vertexCount = mPositions.size();
        const std::size_t targetIndices = targetFaces == kNoTarget ? 0 : 3 * targetFaces;
        std::vector<bool> isLocked(isBorderLocked ? mIsBorder : std::vector<bool>(vertexCount));
        const auto lock = [&](std::uint32_t v) {
            if (isLocked[v]) return false;
            isLocked[v] = true;
            mPositions.push_back(mPositions[v]);
            return true;
        };
        if (!isBorderLocked)
            for (std::uint64_t edge : mInputEdges) {
                const auto from = static_cast<std::uint32_t>(edge >> 32);
                const auto to = static_cast<std::uint32_t>(edge & 0xffffffffu);
                if (mShares[mGlobalOf[from]] == 0) continue;
                lock(from);
                if (mIsBorder[to]) lock(to);
            }
        std::size_t locked = 0;
        for (std::size_t round = 0; round < kMaxRounds; ++round) {
            mSimplified.resize(mIndices.size());
            float relativeError = 0;
            const std::size_t count = meshopt_simplify(
                mSimplified.data(), mIndices.data(), mIndices.size(), mPositions[0].data(),
                mPositions.size(), sizeof(mPositions[0]), targetIndices,
                static_cast<float>(errorLimitM / scale),
                isBorderLocked ? static_cast<unsigned>(meshopt_SimplifyLockBorder) : 0u,
                &relativeError);
            mSimplified.resize(count);
            ++report.passes;
            const std::uint64_t flips = flipRiskyEdges();
            const std::vector<std::uint32_t> defects = defectVertices(inherited);
            if (defects.empty()) {
                mPositions.resize(vertexCount);
                report.lockedVertices += locked;
                report.flippedEdges += flips;
                if (isBorderLocked) report.borderLockedBlocks += 1;
                const double error = static_cast<double>(relativeError) * scale;
                // meshoptimizer compares in float: its error may pass the limit by a rounding
                // step.
                return std::min(error, std::max(errorLimitM, 0.0));
            }
            // The defect's vertices and their neighbours in the input stay in place next time.
            std::size_t added = 0;
            for (std::uint32_t v : defects) {
                added += lock(v) ? 1 : 0;
                const auto first = std::lower_bound(mInputEdges.begin(), mInputEdges.end(),
                                                    halfEdge(v, 0));
                for (auto e = first; e != mInputEdges.end() && (*e >> 32) == v; ++e)
                    added += lock(static_cast<std::uint32_t>(*e & 0xffffffffu)) ? 1 : 0;
            }
            locked += added;
            if (added == 0 || 4 * locked > vertexCount) break;
        }
        mPositions.resize(vertexCount);
        return std::nullopt;
    }

    /// Flips each new edge between two shared vertices that isRiskyNewEdge refuses, where the
    /// flip is valid: the quad of its two faces (a, c, y) and (c, a, x) becomes (x, c, y) and
    /// (y, a, x), if edge (x, y) is new, not risky itself, and both new faces turn the way the
    /// old ones did. Most such edges are slivers (a, b, c) of three seam vertices, whose flip
    /// gives the natural faces (a, b, y) and (b, c, y). Faces keep their places in the order.
    /// In passes over the faces with such an edge, with a sorted half-edge table built once
    /// (not a hash map: 48 B per face, not ~150) and a small map of what flips changed, each
    /// pass flipping quads that share no vertex, so that no two flips make one edge.
    /// @return flips made.
    std::uint64_t flipRiskyEdges() {
        auto& idx = mSimplified;
        const std::size_t faceCount = idx.size() / 3;
        const auto isRisky = [&](std::uint32_t a, std::uint32_t b) {
            return isRiskyNewEdge(mGlobalOf[a], mGlobalOf[b]) && !hasInputEdge(a, b) &&
                   !hasInputEdge(b, a);
        };
        const auto normal = [&](std::uint32_t p, std::uint32_t q, std::uint32_t r) {
            const auto& a = mPositions[p];
            const auto& b = mPositions[q];
            const auto& c = mPositions[r];
            const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
            const double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
            return std::array<double, 3>{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                                         u[0] * v[1] - u[1] * v[0]};
        };
        const auto dot = [](const std::array<double, 3>& p, const std::array<double, 3>& q) {
            return p[0] * q[0] + p[1] * q[1] + p[2] * q[2];
        };
        const auto thirdOf = [&](std::uint32_t f, std::uint32_t a, std::uint32_t b) {
            for (std::size_t c = 0; c < 3; ++c)
                if (idx[3 * f + c] != a && idx[3 * f + c] != b) return idx[3 * f + c];
            return kNone;
        };
        // Faces with a refused edge: a flip makes no new one (x–y is checked, its other edges
        // were there), so later passes look at these faces only.
        std::vector<std::uint32_t> candidates;
        for (std::uint32_t f = 0; f < faceCount; ++f)
            for (std::size_t e = 0; e < 3; ++e)
                if (isRisky(idx[3 * f + e], idx[3 * f + (e + 1) % 3])) {
                    candidates.push_back(f);
                    break;
                }
        if (candidates.empty()) return 0;
        std::uint64_t flips = 0;
        // The half-edge table is sorted once; what flips change goes to a small overlay.
        std::vector<std::pair<std::uint64_t, std::uint32_t>> faceOf;  // (half-edge, face)
        faceOf.reserve(idx.size());
        for (std::uint32_t f = 0; f < faceCount; ++f)
            for (std::size_t e = 0; e < 3; ++e)
                faceOf.emplace_back(halfEdge(idx[3 * f + e], idx[3 * f + (e + 1) % 3]), f);
        std::sort(faceOf.begin(), faceOf.end());
        std::unordered_map<std::uint64_t, std::uint32_t> changed;  // kNone: no longer used
        const auto find = [&](std::uint32_t a, std::uint32_t b) {
            const std::uint64_t edge = halfEdge(a, b);
            if (const auto c = changed.find(edge); c != changed.end()) return c->second;
            const auto it =
                std::lower_bound(faceOf.begin(), faceOf.end(), std::pair{edge, std::uint32_t{0}});
            return it != faceOf.end() && it->first == edge ? it->second : kNone;
        };
        const auto setFace = [&](std::uint32_t f, std::uint32_t p, std::uint32_t q,
                                 std::uint32_t r) {
            for (std::size_t e = 0; e < 3; ++e)
                changed[halfEdge(idx[3 * f + e], idx[3 * f + (e + 1) % 3])] = kNone;
            idx[3 * f] = p, idx[3 * f + 1] = q, idx[3 * f + 2] = r;
        };
        const auto addEdges = [&](std::uint32_t f) {
            for (std::size_t e = 0; e < 3; ++e)
                changed[halfEdge(idx[3 * f + e], idx[3 * f + (e + 1) % 3])] = f;
        };
        std::vector<bool> isTouched(mPositions.size());
        std::vector<std::uint32_t> gained;  // faces a flip gave one of f1's other edges
        for (bool isFlipped = true; isFlipped;) {
            isFlipped = false;
            isTouched.assign(mPositions.size(), false);
            if (!gained.empty()) {
                candidates.insert(candidates.end(), gained.begin(), gained.end());
                std::sort(candidates.begin(), candidates.end());
                candidates.erase(std::unique(candidates.begin(), candidates.end()),
                                 candidates.end());
                gained.clear();
            }
            for (const std::uint32_t f1 : candidates)
                for (std::size_t e = 0; e < 3; ++e) {
                    const std::uint32_t a = idx[3 * f1 + e], c = idx[3 * f1 + (e + 1) % 3];
                    if (!isRisky(a, c)) continue;
                    const std::uint32_t f2 = find(c, a);
                    if (f2 == kNone) continue;
                    const std::uint32_t y = thirdOf(f1, a, c), x = thirdOf(f2, a, c);
                    if (x == kNone || y == kNone || x == y || isTouched[a] || isTouched[c] ||
                        isTouched[x] || isTouched[y] || find(x, y) != kNone ||
                        find(y, x) != kNone || isRisky(x, y))
                        continue;
                    const auto n1 = normal(a, c, y), n2 = normal(c, a, x);
                    const std::array<double, 3> before{n1[0] + n2[0], n1[1] + n2[1],
                                                       n1[2] + n2[2]};
                    if (!(dot(normal(x, c, y), before) > 0) || !(dot(normal(y, a, x), before) > 0))
                        continue;
                    setFace(f1, x, c, y);
                    setFace(f2, y, a, x);
                    addEdges(f1);
                    addEdges(f2);
                    gained.push_back(f2);
                    for (const std::uint32_t v : {a, c, x, y}) isTouched[v] = true;
                    ++flips;
                    isFlipped = true;
                    break;  // f1 changed: its other edges wait for the next pass
                }
        }
        return flips;
    }

    /// Where faces fold onto each other: half-edges used more than once and vertex triples used
    /// by more than one face, each sorted and listed once.
    struct Folds {
        std::vector<std::uint64_t> halfEdges;
        std::vector<std::array<std::uint32_t, 3>> triples;
    };

    static Folds foldsOf(const std::vector<std::uint32_t>& indices) {
        Folds folds;
        std::vector<std::uint64_t> edges;
        std::vector<std::array<std::uint32_t, 3>> triples;
        edges.reserve(indices.size());
        triples.reserve(indices.size() / 3);
        for (std::size_t k = 0; k + 2 < indices.size(); k += 3) {
            std::array<std::uint32_t, 3> face{indices[k], indices[k + 1], indices[k + 2]};
            for (std::size_t e = 0; e < 3; ++e) edges.push_back(halfEdge(face[e], face[(e + 1) % 3]));
            std::sort(face.begin(), face.end());
            triples.push_back(face);
        }
        std::sort(edges.begin(), edges.end());
        for (std::size_t k = 1; k < edges.size(); ++k)
            if (edges[k] == edges[k - 1] &&
                (folds.halfEdges.empty() || folds.halfEdges.back() != edges[k]))
                folds.halfEdges.push_back(edges[k]);
        std::sort(triples.begin(), triples.end());
        for (std::size_t k = 1; k < triples.size(); ++k)
            if (triples[k] == triples[k - 1] &&
                (folds.triples.empty() || folds.triples.back() != triples[k]))
                folds.triples.push_back(triples[k]);
        return folds;
    }

    /// The vertices of every face of mSimplified that folds onto another (a half-edge used
    /// twice, or two faces on the same three vertices) where the input did not already, or that
    /// has a new edge between two shared vertices.
    std::vector<std::uint32_t> defectVertices(const Folds& inherited) {
        const std::size_t faceCount = mSimplified.size() / 3;
        std::vector<std::pair<std::uint64_t, std::uint32_t>> edges;  // (half-edge, face)
        edges.reserve(3 * faceCount);
        std::vector<std::pair<std::array<std::uint32_t, 3>, std::uint32_t>> corners;
        corners.reserve(faceCount);
        std::vector<bool> isDefect(faceCount, false);
        for (std::uint32_t f = 0; f < faceCount; ++f) {
            std::array<std::uint32_t, 3> face{mSimplified[3 * f], mSimplified[3 * f + 1],
                                              mSimplified[3 * f + 2]};
            for (std::size_t e = 0; e < 3; ++e) {
                const std::uint32_t a = face[e], b = face[(e + 1) % 3];
                edges.emplace_back(halfEdge(a, b), f);
                if (isRiskyNewEdge(mGlobalOf[a], mGlobalOf[b]) && !hasInputEdge(a, b) &&
                    !hasInputEdge(b, a))
                    isDefect[f] = true;
            }
            std::sort(face.begin(), face.end());
            corners.emplace_back(face, f);
        }
        std::sort(edges.begin(), edges.end());
        for (std::size_t k = 1; k < edges.size(); ++k)
            if (edges[k].first == edges[k - 1].first &&
                !std::binary_search(inherited.halfEdges.begin(), inherited.halfEdges.end(),
                                    edges[k].first))
                isDefect[edges[k].second] = isDefect[edges[k - 1].second] = true;
        std::sort(corners.begin(), corners.end());
        for (std::size_t k = 1; k < corners.size(); ++k)
            if (corners[k].first == corners[k - 1].first &&
                !std::binary_search(inherited.triples.begin(), inherited.triples.end(),
                                    corners[k].first))
                isDefect[corners[k].second] = isDefect[corners[k - 1].second] = true;
        std::vector<std::uint32_t> vertices;
        for (std::uint32_t f = 0; f < faceCount; ++f)
            if (isDefect[f])
                for (std::size_t c = 0; c < 3; ++c) vertices.push_back(mSimplified[3 * f + c]);
        std::sort(vertices.begin(), vertices.end());
        vertices.erase(std::unique(vertices.begin(), vertices.end()), vertices.end());
        return vertices;
    }

    /// The mesh of `faces` (indices into from.vertices): the vertices they use in order of first
    /// use, the faces renumbered, the seam vertices that remain.
    VoxelMesh compact(const VoxelMesh& from, std::vector<std::array<std::uint32_t, 3>> faces) {
        VoxelMesh out;
        std::vector<std::uint32_t>& newIndex = mLocalOf;
        std::vector<std::uint32_t> used;
        for (auto& face : faces)
            for (std::uint32_t& v : face) {
                if (newIndex[v] == kNone) {
                    newIndex[v] = static_cast<std::uint32_t>(used.size());
                    used.push_back(v);
                }
                v = newIndex[v];
            }
        out.vertices.reserve(used.size());
        for (std::uint32_t v : used) out.vertices.push_back(from.vertices[v]);
        for (const SeamVertex& s : from.seams)
            if (newIndex[s.vertex] != kNone) out.seams.push_back({newIndex[s.vertex], s.key});
        std::sort(out.seams.begin(), out.seams.end(),
                  [](const SeamVertex& a, const SeamVertex& b) { return a.vertex < b.vertex; });
        for (std::uint32_t v : used) newIndex[v] = kNone;
        out.faces = std::move(faces);
        return out;
    }

    static constexpr std::size_t kMaxRounds = 8;

    std::vector<std::uint32_t> mLocalOf;  ///< level vertex → block vertex; kNone between blocks
    static constexpr std::uint8_t kSeam = 1, kCut = 2, kLowerFaceX = 4;
    static constexpr std::uint8_t kLowerFaces = kLowerFaceX * 7;
    std::vector<std::uint8_t> mShares;    ///< by level vertex: k* bits; 0 between levels
    std::array<float, 3> mLowerPlanes;
    std::vector<std::uint32_t> mGlobalOf;
    std::vector<std::array<float, 3>> mPositions;
    std::vector<std::uint32_t> mIndices, mSimplified;
    std::vector<std::uint64_t> mInputEdges;
    std::vector<bool> mIsBorder;
};

} // namespace

std::uint64_t VoxelMesh::bytesFor(std::uint64_t vertices, std::uint64_t faces,
                                  std::uint64_t seams) {
    return vertices * sizeof(std::array<float, 3>) +
           faces * sizeof(std::array<std::uint32_t, 3>) + seams * sizeof(SeamVertex);
}

std::uint64_t meshoptSimplifyBytes(std::uint64_t vertices, std::uint64_t faces) {
    return vertices * kMeshoptBytesPerVertex + faces * kMeshoptBytesPerFace;
}

std::uint64_t simplifyWorkingBytes(std::uint64_t vertices, std::uint64_t faces,
                                   std::uint64_t seams, std::size_t blockFaces) {
    const std::uint64_t blockV =
        std::min<std::uint64_t>(vertices, std::max<std::size_t>(blockFaces, 3));
    const std::uint64_t blockF = std::min<std::uint64_t>(faces, blockFaces);
    // Splitting: face order, sort keys, the reordered faces and a stamp per vertex.
    const std::uint64_t split = faces * (4 + 8 + 12) + vertices * 4;
    // A block: its positions (and the locked copies, at most a quarter more), vertex map and
    // flags, indices before and after, sorted half-edges; then either meshoptimizer's state or
    // the defect check's half-edges and corners.
    const std::uint64_t block =
        blockV * (15 + 4 + 1) + blockF * (12 + 12 + 24) +
        std::max(meshoptSimplifyBytes(blockV + blockV / 4, blockF), blockF * 64 + blockV * 4);
    // Levels: the one being made; the one it is made from is the input (which the caller
    // counts) for the full level, and takes the input's place, freed by then, for the others.
    // Then the vertex map, the first-use list, the cut marks and flags.
    const std::uint64_t levels =
        VoxelMesh::bytesFor(vertices, faces, seams) + vertices * (4 + 4 + 4 + 1) + block;
    return std::max(split, levels);
}

SimplifyReport simplifyVoxelMesh(VoxelMesh input, const SimplifySettings& settings,
                                 const std::function<void(const MeshLevel&)>& sink) {
    const std::size_t vertexCount = input.vertices.size();
    for (std::size_t f = 0; f < input.faces.size(); ++f)
        for (std::uint32_t v : input.faces[f])
            if (v >= vertexCount)
                throw RuntimeError("face " + std::to_string(f) + " names vertex " +
                                   std::to_string(v) + " but the mesh has " +
                                   std::to_string(vertexCount) + " vertices");
    BlockStarts starts = splitIntoBlocks(input, settings.blockFaces);
    const std::size_t blocks = starts.size() - 1;
    SimplifyReport report;
    report.blocks = blocks;
    // Vertices on a lower face of the voxel lie on its lowest lattice plane, which no vertex
    // passes: the smallest coordinate. Where no vertex lies on a lower face, that marks a few
    // vertices of an inner plane instead, which only refuses more.
    std::array<float, 3> lowerPlanes{};
    lowerPlanes.fill(std::numeric_limits<float>::infinity());
    for (const auto& v : input.vertices)
        for (std::size_t axis = 0; axis < 3; ++axis)
            lowerPlanes[axis] = std::min(lowerPlanes[axis], v[axis]);
    LevelBuilder builder(vertexCount, lowerPlanes);
    builder.checkLockable(input, starts);

    std::vector<double> errorM(blocks, 0.0);
    MeshLevel level;
    level.inputFaces = input.faces.size();
    level.mesh = builder.build(input, starts,
                               std::vector<std::size_t>(blocks, kNoTarget),
                               std::vector<double>(blocks, settings.fullErrorM > 0
                                                               ? settings.fullErrorM
                                                               : -1.0),
                               errorM, report);
    input = VoxelMesh{};
    level.errorM = *std::max_element(errorM.begin(), errorM.end());
    sink(level);

    std::vector<std::size_t> fullBlockFaces(blocks);
    for (std::size_t b = 0; b < blocks; ++b) fullBlockFaces[b] = starts[b + 1] - starts[b];
    for (std::size_t k = 0; k < settings.ratios.size(); ++k) {
        std::vector<std::size_t> targets(blocks);
        std::vector<double> limits(blocks);
        for (std::size_t b = 0; b < blocks; ++b) {
            targets[b] = static_cast<std::size_t>(
                std::floor(settings.ratios[k] * static_cast<double>(fullBlockFaces[b])));
            limits[b] = std::max(0.0, settings.maxErrorM - errorM[b]);
        }
        MeshLevel next;
        next.index = k + 1;
        next.inputFaces = level.mesh.faces.size();
        next.mesh = builder.build(level.mesh, starts, targets, limits, errorM, report);
        next.errorM = *std::max_element(errorM.begin(), errorM.end());
        level = std::move(next);
        sink(level);
    }
    return report;
}

} // namespace rf
