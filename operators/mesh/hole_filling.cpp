#include "operators/mesh/hole_filling.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SparseCore>
#include <Eigen/SparseLU>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>

namespace rf {

namespace {

using Vec = Eigen::Vector3d;
using Face = std::array<std::uint32_t, 3>;

Vec toVec(const std::array<float, 3>& p) { return {p[0], p[1], p[2]}; }
Vec toVec(const std::array<double, 3>& p) { return {p[0], p[1], p[2]}; }

/// Unit normal of (a, b, c), or zero for a degenerate triangle.
Vec unitNormal(const Vec& a, const Vec& b, const Vec& c) {
    const Vec n = (b - a).cross(c - a);
    const double length = n.norm();
    return length > 0 ? Vec(n / length) : Vec::Zero();
}

/// The angle between two unit normals; a missing (zero) neighbour adds nothing, a degenerate
/// triangle counts as folded flat onto its neighbour.
double dihedral(const Vec& n, const Vec& neighbour) {
    if (neighbour.isZero()) return 0.0;
    if (n.isZero()) return std::numbers::pi;
    return std::acos(std::clamp(n.dot(neighbour), -1.0, 1.0));
}

std::uint64_t edgeKey(std::uint32_t from, std::uint32_t to) {
    return (static_cast<std::uint64_t>(from) << 32) | to;
}

std::pair<std::uint32_t, std::uint32_t> undirected(std::uint32_t a, std::uint32_t b) {
    return a < b ? std::pair{a, b} : std::pair{b, a};
}

/// A boundary loop: vertices[i] → vertices[i + 1] is a boundary half-edge of face faces[i].
struct Loop {
    std::vector<std::uint32_t> vertices;
    std::vector<std::uint32_t> faces;
    bool isAmbiguous = false;
};

/// Boundary half-edges grouped into loops in order of their smallest directed edge.
std::vector<Loop> findLoops(const BoundaryExits& exits) {
    const std::vector<BoundaryHalfEdge>& boundary = exits.boundary();
    std::vector<bool> isVisited(boundary.size(), false);
    std::vector<Loop> loops;
    for (std::size_t start = 0; start < boundary.size(); ++start) {
        if (isVisited[start]) continue;
        Loop loop;
        std::size_t at = start;
        while (true) {
            isVisited[at] = true;
            loop.vertices.push_back(boundary[at].from);
            loop.faces.push_back(boundary[at].face);
            const std::size_t next = exits.next(at);
            if (next == start) break;
            if (next == BoundaryExits::kNone || isVisited[next]) {
                loop.isAmbiguous = true;  // an open chain or an undecided way on
                break;
            }
            at = next;
        }
        loops.push_back(std::move(loop));
    }
    return loops;
}

/// The patch of one hole while it is refined: local triangles over global vertex ids.
struct Patch {
    std::vector<Face> faces;
};

double angleAt(const Vec& apex, const Vec& a, const Vec& b) {
    const Vec u = a - apex, v = b - apex;
    const double nu = u.norm(), nv = v.norm();
    if (nu == 0 || nv == 0) return std::numbers::pi;
    return std::acos(std::clamp(u.dot(v) / (nu * nv), -1.0, 1.0));
}

class HoleFiller {
public:
    HoleFiller(TriangleMesh& mesh, const HoleFillingSettings& settings)
        : mMesh(mesh), mSettings(settings) {}

    void fill(const HoleBoundary& hole, const std::map<std::uint32_t, HoleRing>& rings,
              HoleFillingReport& report);

private:
    Vec position(std::uint32_t v) const { return toVec(mMesh.vertices[v]); }
    std::uint32_t addVertex(const Vec& p) {
        mMesh.vertices.push_back({static_cast<float>(p.x()), static_cast<float>(p.y()),
                                  static_cast<float>(p.z())});
        return static_cast<std::uint32_t>(mMesh.vertices.size() - 1);
    }
    void refine(Patch& patch, std::map<std::uint32_t, double>& scale,
                const std::set<std::pair<std::uint32_t, std::uint32_t>>& meshEdges,
                const std::set<std::pair<std::uint32_t, std::uint32_t>>& loopEdges);
    bool relax(Patch& patch, const std::set<std::pair<std::uint32_t, std::uint32_t>>& meshEdges,
               const std::set<std::pair<std::uint32_t, std::uint32_t>>& loopEdges);
    void fair(const Patch& patch, std::uint32_t firstNew,
              const std::map<std::uint32_t, HoleRing>& rings);

    TriangleMesh& mMesh;
    const HoleFillingSettings& mSettings;
};

void HoleFiller::fill(const HoleBoundary& hole, const std::map<std::uint32_t, HoleRing>& rings,
                      HoleFillingReport& report) {
    const std::vector<std::uint32_t>& loop = hole.vertices;
    const std::size_t k = loop.size();
    // The patch runs against the mesh: polygon w_0 = v_0, w_i = v_{k-i}, so its edge
    // w_i → w_{i+1} is the mesh's half-edge v_{k-1-i} → v_{k-i} reversed.
    std::vector<std::array<double, 3>> polygon(k);
    std::vector<std::array<double, 3>> outside(k);
    std::vector<std::uint32_t> ids(k);
    for (std::size_t i = 0; i < k; ++i) {
        ids[i] = loop[(k - i) % k];
        const Vec p = position(ids[i]);
        polygon[i] = {p.x(), p.y(), p.z()};
        outside[i] = hole.outsideNormals[k - 1 - i];
    }
    Patch patch;
    for (const auto& t : minimumWeightTriangulation(polygon, outside))
        patch.faces.push_back({ids[t[0]], ids[t[1]], ids[t[2]]});

    const std::uint32_t firstNew = static_cast<std::uint32_t>(mMesh.vertices.size());
    if (mSettings.refine && k > 3) {
        std::set<std::pair<std::uint32_t, std::uint32_t>> meshEdges, loopEdges;
        std::map<std::uint32_t, double> scale;
        for (std::size_t i = 0; i < k; ++i) {
            const std::uint32_t v = loop[i];
            loopEdges.insert(undirected(v, loop[(i + 1) % k]));
            const auto ring = rings.find(v);
            if (ring == rings.end()) {
                scale[v] = 0.0;
                continue;
            }
            scale[v] = ring->second.edgeCount > 0
                           ? ring->second.edgeLengthSum / ring->second.edgeCount
                           : 0.0;
            for (std::uint32_t u : ring->second.neighbours) meshEdges.insert(undirected(v, u));
        }
        refine(patch, scale, meshEdges, loopEdges);
        if (mSettings.fair) fair(patch, firstNew, rings);
    }
    for (const Face& f : patch.faces) mMesh.faces.push_back(f);
    report.filled += 1;
    report.addedFaces += patch.faces.size();
    report.addedVertices += mMesh.vertices.size() - firstNew;
}

void HoleFiller::refine(Patch& patch, std::map<std::uint32_t, double>& scale,
                        const std::set<std::pair<std::uint32_t, std::uint32_t>>& meshEdges,
                        const std::set<std::pair<std::uint32_t, std::uint32_t>>& loopEdges) {
    // Liepa's density rule: split a triangle at its centroid when the centroid is farther (× √2)
    // from each corner than both the local edge scale there and at the centroid.
    constexpr double kAlpha = std::numbers::sqrt2;
    const std::size_t maxFaces = 64 * std::max<std::size_t>(patch.faces.size(), 1);
    relax(patch, meshEdges, loopEdges);
    for (int pass = 0; pass < 64; ++pass) {
        bool isSplit = false;
        const std::size_t count = patch.faces.size();
        for (std::size_t t = 0; t < count && patch.faces.size() + 2 <= maxFaces; ++t) {
            const Face f = patch.faces[t];
            const Vec a = position(f[0]), b = position(f[1]), c = position(f[2]);
            const Vec centroid = (a + b + c) / 3.0;
            const double sigma = (scale[f[0]] + scale[f[1]] + scale[f[2]]) / 3.0;
            bool shouldSplit = sigma > 0;
            for (int m = 0; m < 3 && shouldSplit; ++m) {
                const double reach = kAlpha * (centroid - position(f[m])).norm();
                shouldSplit = reach > sigma && reach > scale[f[m]];
            }
            if (!shouldSplit) continue;
            const std::uint32_t mid = addVertex(centroid);
            scale[mid] = sigma;
            patch.faces[t] = {f[0], f[1], mid};
            patch.faces.push_back({f[1], f[2], mid});
            patch.faces.push_back({f[2], f[0], mid});
            isSplit = true;
        }
        if (!isSplit) break;
        relax(patch, meshEdges, loopEdges);
    }
}

bool HoleFiller::relax(Patch& patch,
                       const std::set<std::pair<std::uint32_t, std::uint32_t>>& meshEdges,
                       const std::set<std::pair<std::uint32_t, std::uint32_t>>& loopEdges) {
    // Edge swaps towards a Delaunay patch: an interior edge whose two opposite angles sum to more
    // than π is replaced by the other diagonal, unless that edge exists already.
    bool isChanged = false;
    for (int pass = 0; pass < 32; ++pass) {
        std::map<std::uint64_t, std::uint32_t> faceOf;  // directed edge → patch face
        std::set<std::pair<std::uint32_t, std::uint32_t>> edges;
        for (std::uint32_t t = 0; t < patch.faces.size(); ++t)
            for (int e = 0; e < 3; ++e) {
                const std::uint32_t p = patch.faces[t][e], q = patch.faces[t][(e + 1) % 3];
                faceOf[edgeKey(p, q)] = t;
                edges.insert(undirected(p, q));
            }
        bool isSwapped = false;
        std::set<std::uint32_t> touched;
        for (const auto& [key, t1] : faceOf) {
            const auto p = static_cast<std::uint32_t>(key >> 32);
            const auto q = static_cast<std::uint32_t>(key);
            if (p > q || loopEdges.count(undirected(p, q))) continue;
            const auto twin = faceOf.find(edgeKey(q, p));
            if (twin == faceOf.end()) continue;
            const std::uint32_t t2 = twin->second;
            if (touched.count(t1) || touched.count(t2)) continue;
            const auto opposite = [&](std::uint32_t t) {
                for (std::uint32_t v : patch.faces[t])
                    if (v != p && v != q) return v;
                return p;
            };
            const std::uint32_t r = opposite(t1), s = opposite(t2);
            if (r == s || edges.count(undirected(r, s)) || meshEdges.count(undirected(r, s))) continue;
            const double sum = angleAt(position(r), position(p), position(q)) +
                               angleAt(position(s), position(p), position(q));
            if (sum <= std::numbers::pi + 1e-12) continue;
            // Not across a reflex corner: both new triangles must face the way the old pair did.
            const Vec before = unitNormal(position(p), position(q), position(r)) +
                               unitNormal(position(q), position(p), position(s));
            if (unitNormal(position(s), position(q), position(r)).dot(before) <= 0 ||
                unitNormal(position(r), position(p), position(s)).dot(before) <= 0)
                continue;
            // t1 = (p, q, r) and t2 = (q, p, s), rotated; the new ones keep their orientation.
            patch.faces[t1] = {s, q, r};
            patch.faces[t2] = {r, p, s};
            edges.insert(undirected(r, s));
            touched.insert(t1);
            touched.insert(t2);
            isSwapped = true;
        }
        if (!isSwapped) break;
        isChanged = true;
    }
    return isChanged;
}

void HoleFiller::fair(const Patch& patch, std::uint32_t firstNew,
                      const std::map<std::uint32_t, HoleRing>& rings) {
    const std::uint32_t total = static_cast<std::uint32_t>(mMesh.vertices.size());
    const std::uint32_t unknowns = total - firstNew;
    if (unknowns == 0) return;
    // Neighbours over the patch and, for the loop's vertices, their ring in the mesh, which stays
    // fixed: bi-Laplacian fairing then continues the surrounding surface's curvature.
    std::map<std::uint32_t, std::set<std::uint32_t>> neighbours;
    for (const Face& f : patch.faces)
        for (int e = 0; e < 3; ++e) {
            neighbours[f[e]].insert(f[(e + 1) % 3]);
            neighbours[f[(e + 1) % 3]].insert(f[e]);
        }
    for (auto& [v, set] : neighbours)
        if (v < firstNew)
            if (const auto ring = rings.find(v); ring != rings.end())
                for (std::uint32_t u : ring->second.neighbours) set.insert(u);
    // (L x)_j = mean of the neighbours − x_j, as coefficients over vertex ids.
    const auto laplacian = [&](std::uint32_t j) {
        std::map<std::uint32_t, double> row;
        const auto it = neighbours.find(j);
        if (it == neighbours.end() || it->second.empty()) return row;
        const double w = 1.0 / static_cast<double>(it->second.size());
        for (std::uint32_t u : it->second) row[u] += w;
        row[j] -= 1.0;
        return row;
    };
    std::vector<Eigen::Triplet<double>> triplets;
    Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(unknowns, 3);
    for (std::uint32_t i = firstNew; i < total; ++i) {
        std::map<std::uint32_t, double> row;
        const std::map<std::uint32_t, double> li = laplacian(i);
        for (const auto& [j, cij] : li)
            for (const auto& [k, cjk] : laplacian(j)) row[k] += cij * cjk;
        for (const auto& [k, c] : row) {
            if (k >= firstNew)
                triplets.emplace_back(static_cast<int>(i - firstNew), static_cast<int>(k - firstNew), c);
            else
                rhs.row(i - firstNew) -= c * position(k).transpose();
        }
    }
    Eigen::SparseMatrix<double> a(unknowns, unknowns);
    a.setFromTriplets(triplets.begin(), triplets.end());
    Eigen::SparseLU<Eigen::SparseMatrix<double>> solver;
    solver.compute(a);
    if (solver.info() != Eigen::Success) return;  // keep the refined, unfaired positions
    const Eigen::MatrixXd x = solver.solve(rhs);
    if (solver.info() != Eigen::Success || !x.allFinite()) return;
    for (std::uint32_t i = 0; i < unknowns; ++i)
        mMesh.vertices[firstNew + i] = {static_cast<float>(x(i, 0)), static_cast<float>(x(i, 1)),
                                        static_cast<float>(x(i, 2))};
}

} // namespace

std::vector<std::array<std::uint32_t, 3>>
minimumWeightTriangulation(const std::vector<std::array<double, 3>>& polygon,
                           const std::vector<std::array<double, 3>>& outsideNormals) {
    const std::size_t n = polygon.size();
    if (n < 3) throw std::invalid_argument("a polygon needs at least 3 points");
    const auto outside = [&](std::size_t edge) {
        return edge < outsideNormals.size() ? toVec(outsideNormals[edge]) : Vec::Zero();
    };
    std::vector<Vec> p(n);
    for (std::size_t i = 0; i < n; ++i) p[i] = toVec(polygon[i]);
    // Per sub-polygon (i, j): the best worst angle, area, apex and that triangle's normal.
    std::vector<double> angle(n * n, 0.0), area(n * n, 0.0);
    std::vector<std::uint32_t> apex(n * n, 0);
    std::vector<Vec> normal(n * n, Vec::Zero());
    const auto at = [n](std::size_t i, std::size_t j) { return i * n + j; };
    for (std::size_t span = 2; span < n; ++span) {
        for (std::size_t i = 0; i + span < n; ++i) {
            const std::size_t j = i + span;
            double bestAngle = std::numeric_limits<double>::infinity();
            double bestArea = std::numeric_limits<double>::infinity();
            std::size_t bestM = i + 1;
            Vec bestNormal = Vec::Zero();
            // A candidate whose worst angle passes bestAngle + 1e-9 cannot win. The cosine of
            // that bound rejects most dihedrals without their acos (the search's main cost);
            // the margin keeps every candidate that might win, so the result is the same.
            double cosineBound = -2.0;
            const auto isSurelyWorse = [&](const Vec& nrm, const Vec& neighbour) {
                return !nrm.isZero() && !neighbour.isZero() &&
                       nrm.dot(neighbour) < cosineBound - 1e-12;
            };
            for (std::size_t m = i + 1; m < j; ++m) {
                double worst = std::max(angle[at(i, m)], angle[at(m, j)]);
                if (worst > bestAngle + 1e-9) continue;
                const Vec cross = (p[m] - p[i]).cross(p[j] - p[i]);
                const double triangleArea = 0.5 * cross.norm();
                const Vec nrm = triangleArea > 0 ? Vec(cross.normalized()) : Vec::Zero();
                const Vec& before = m == i + 1 ? outside(i) : normal[at(i, m)];
                const Vec& after = j == m + 1 ? outside(m) : normal[at(m, j)];
                const bool isClosing = i == 0 && j == n - 1;
                if (isSurelyWorse(nrm, before) || isSurelyWorse(nrm, after) ||
                    (isClosing && isSurelyWorse(nrm, outside(n - 1))))
                    continue;
                worst = std::max(worst, dihedral(nrm, before));
                worst = std::max(worst, dihedral(nrm, after));
                if (isClosing) worst = std::max(worst, dihedral(nrm, outside(n - 1)));
                const double total = area[at(i, m)] + area[at(m, j)] + triangleArea;
                // Angles within 1e-9 rad tie, and then the smaller area wins.
                if (worst < bestAngle - 1e-9 || (worst <= bestAngle + 1e-9 && total < bestArea)) {
                    bestAngle = worst;
                    bestArea = total;
                    bestM = m;
                    bestNormal = nrm;
                    cosineBound = bestAngle + 1e-9 < std::numbers::pi ? std::cos(bestAngle + 1e-9) : -2.0;
                }
            }
            angle[at(i, j)] = bestAngle;
            area[at(i, j)] = bestArea;
            apex[at(i, j)] = static_cast<std::uint32_t>(bestM);
            normal[at(i, j)] = bestNormal;
        }
    }
    std::vector<std::array<std::uint32_t, 3>> triangles;
    triangles.reserve(n - 2);
    std::vector<std::pair<std::size_t, std::size_t>> todo{{0, n - 1}};
    while (!todo.empty()) {
        const auto [i, j] = todo.back();
        todo.pop_back();
        if (j - i < 2) continue;
        const std::size_t m = apex[at(i, j)];
        triangles.push_back({static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(m),
                             static_cast<std::uint32_t>(j)});
        todo.push_back({m, j});
        todo.push_back({i, m});
    }
    return triangles;
}

std::vector<BoundaryHalfEdge> boundaryHalfEdges(const TriangleMesh& mesh) {
    // By undirected edge: an edge is a border when one face alone has it, in either direction
    // (two faces with it the same way round, or three, are a fold, not a border).
    struct HalfEdge {
        std::uint64_t undirected;
        std::uint32_t face;
        std::uint8_t corner;  ///< the half-edge is face[corner] → face[corner + 1]
    };
    std::vector<HalfEdge> halfEdges;
    halfEdges.reserve(mesh.faces.size() * 3);
    for (std::uint32_t f = 0; f < mesh.faces.size(); ++f) {
        const Face& face = mesh.faces[f];
        for (std::uint8_t e = 0; e < 3; ++e) {
            const auto [lo, hi] = undirected(face[e], face[(e + 1) % 3]);
            halfEdges.push_back({edgeKey(lo, hi), f, e});
        }
    }
    std::sort(halfEdges.begin(), halfEdges.end(), [](const HalfEdge& a, const HalfEdge& b) {
        return a.undirected < b.undirected;
    });
    std::vector<BoundaryHalfEdge> boundary;
    for (std::size_t i = 0; i < halfEdges.size(); ++i) {
        const std::uint64_t key = halfEdges[i].undirected;
        const bool isSingle = (i == 0 || halfEdges[i - 1].undirected != key) &&
                              (i + 1 == halfEdges.size() || halfEdges[i + 1].undirected != key);
        if (!isSingle) continue;
        const Face& face = mesh.faces[halfEdges[i].face];
        const std::uint8_t e = halfEdges[i].corner;
        boundary.push_back({face[e], face[(e + 1) % 3], halfEdges[i].face});
    }
    std::sort(boundary.begin(), boundary.end(), [](const BoundaryHalfEdge& a, const BoundaryHalfEdge& b) {
        return a.from < b.from || (a.from == b.from && (a.to < b.to || (a.to == b.to && a.face < b.face)));
    });
    return boundary;
}

BoundaryExits::BoundaryExits(const TriangleMesh& mesh,
                             const std::vector<BoundaryHalfEdge>& boundary)
    : mBoundary(boundary) {
    for (std::size_t i = 0; i + 1 < boundary.size(); ++i)
        if (boundary[i].from == boundary[i + 1].from) mFans[boundary[i].from] = 0;
    if (mFans.empty()) return;
    std::vector<bool> isPinch(mesh.vertices.size(), false);
    for (const auto& [vertex, fans] : mFans) isPinch[vertex] = true;
    // The faces around each such vertex, with the neighbours they go out to and come in from.
    struct Corner {
        std::uint32_t face, out, in;
    };
    std::map<std::uint32_t, std::vector<Corner>> corners;
    for (std::uint32_t f = 0; f < mesh.faces.size(); ++f) {
        const Face& face = mesh.faces[f];
        for (int c = 0; c < 3; ++c)
            if (face[c] < isPinch.size() && isPinch[face[c]])
                corners[face[c]].push_back({f, face[(c + 1) % 3], face[(c + 2) % 3]});
    }
    for (auto& [vertex, around] : corners) {
        // Faces that share an edge at the vertex (one goes out where the other comes in) are in
        // one fan: a small union-find over the vertex's faces.
        std::vector<std::uint32_t> root(around.size());
        for (std::uint32_t k = 0; k < root.size(); ++k) root[k] = k;
        const auto find = [&](std::uint32_t k) {
            while (root[k] != k) k = root[k] = root[root[k]];
            return k;
        };
        for (std::uint32_t a = 0; a < around.size(); ++a)
            for (std::uint32_t b = 0; b < around.size(); ++b)
                if (around[a].out == around[b].in) {
                    const std::uint32_t ra = find(a), rb = find(b);
                    if (ra != rb) root[std::max(ra, rb)] = std::min(ra, rb);
                }
        std::map<std::uint32_t, std::uint32_t> fanOfRoot;
        for (std::uint32_t k = 0; k < around.size(); ++k) {
            const auto [it, isNew] =
                fanOfRoot.try_emplace(find(k), static_cast<std::uint32_t>(fanOfRoot.size()));
            mFanOf[{vertex, around[k].face}] = it->second;
        }
        mFans[vertex] = static_cast<std::uint32_t>(fanOfRoot.size());
    }
}

std::size_t BoundaryExits::next(std::size_t in) const {
    const std::uint32_t vertex = mBoundary[in].to;
    const auto [first, last] = std::equal_range(
        mBoundary.begin(), mBoundary.end(), BoundaryHalfEdge{vertex, 0, 0},
        [](const BoundaryHalfEdge& a, const BoundaryHalfEdge& b) { return a.from < b.from; });
    if (first == last) return kNone;
    if (last - first == 1) return static_cast<std::size_t>(first - mBoundary.begin());
    const auto fans = mFans.find(vertex);
    if (fans == mFans.end() || fans->second != 2) return kNone;
    const std::uint32_t fanIn = mFanOf.at({vertex, mBoundary[in].face});
    std::size_t found = kNone;
    for (auto it = first; it != last; ++it)
        if (mFanOf.at({vertex, it->face}) != fanIn) {
            if (found != kNone) return kNone;
            found = static_cast<std::size_t>(it - mBoundary.begin());
        }
    return found;
}

std::map<std::uint32_t, HoleRing> holeRings(const TriangleMesh& mesh,
                                            const std::vector<std::uint32_t>& vertices,
                                            std::size_t faces) {
    // Rings by slot, found from each face corner by one look-up in a table over the vertices
    // (a map look-up per corner was most of fill_holes' time on large voxels).
    constexpr std::uint32_t kNoSlot = 0xffffffffu;
    std::vector<std::uint32_t> slotOf(mesh.vertices.size(), kNoSlot);
    std::vector<std::uint32_t> order;
    for (std::uint32_t v : vertices)
        if (v < slotOf.size() && slotOf[v] == kNoSlot) {
            slotOf[v] = static_cast<std::uint32_t>(order.size());
            order.push_back(v);
        }
    std::vector<HoleRing> slots(order.size());
    const std::size_t count = std::min(faces, mesh.faces.size());
    for (std::size_t f = 0; f < count; ++f) {
        const Face& face = mesh.faces[f];
        for (int e = 0; e < 3; ++e) {
            const std::uint32_t slot = slotOf[face[e]];
            if (slot == kNoSlot) continue;
            HoleRing& ring = slots[slot];
            for (int o = 1; o < 3; ++o) {
                const std::uint32_t u = face[(e + o) % 3];
                ring.neighbours.push_back(u);
                ring.edgeLengthSum += (toVec(mesh.vertices[u]) - toVec(mesh.vertices[face[e]])).norm();
                ring.edgeCount += 1;
            }
        }
    }
    std::map<std::uint32_t, HoleRing> rings;
    for (std::size_t k = 0; k < order.size(); ++k) rings.emplace(order[k], std::move(slots[k]));
    for (auto& [v, ring] : rings) {
        std::sort(ring.neighbours.begin(), ring.neighbours.end());
        ring.neighbours.erase(std::unique(ring.neighbours.begin(), ring.neighbours.end()),
                              ring.neighbours.end());
    }
    return rings;
}

void fillHole(TriangleMesh& mesh, const HoleBoundary& hole,
              const std::map<std::uint32_t, HoleRing>& rings, const HoleFillingSettings& settings,
              HoleFillingReport& report) {
    const std::size_t k = hole.vertices.size();
    if (k < 3)
        throw std::invalid_argument("fillHole: a loop of " + std::to_string(k) +
                                    " vertices; a hole needs at least 3");
    if (hole.outsideNormals.size() != k)
        throw std::invalid_argument("fillHole: " + std::to_string(hole.outsideNormals.size()) +
                                    " outside normals for a loop of " + std::to_string(k));
    std::vector<std::uint32_t> sorted = hole.vertices;
    std::sort(sorted.begin(), sorted.end());
    if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end())
        throw std::invalid_argument("fillHole: the loop passes a vertex twice");
    if (sorted.back() >= mesh.vertices.size())
        throw std::invalid_argument("fillHole: the loop names vertex " +
                                    std::to_string(sorted.back()) + " of " +
                                    std::to_string(mesh.vertices.size()));
    HoleFiller filler(mesh, settings);
    filler.fill(hole, rings, report);
}

HoleFillingReport fillHoles(TriangleMesh& mesh, const std::vector<bool>& locked,
                            const HoleFillingSettings& settings) {
    const std::vector<BoundaryHalfEdge> boundary = boundaryHalfEdges(mesh);
    return fillHoles(mesh, BoundaryExits(mesh, boundary), locked, settings);
}

HoleFillingReport fillHoles(TriangleMesh& mesh, const BoundaryExits& exits,
                            const std::vector<bool>& locked, const HoleFillingSettings& settings) {
    if (!locked.empty() && locked.size() != mesh.vertices.size())
        throw std::invalid_argument("fillHoles: " + std::to_string(locked.size()) +
                                    " lock flags for " + std::to_string(mesh.vertices.size()) +
                                    " vertices");
    for (const Face& f : mesh.faces)
        for (std::uint32_t v : f)
            if (v >= mesh.vertices.size())
                throw std::invalid_argument("fillHoles: a face names vertex " + std::to_string(v) +
                                            " of " + std::to_string(mesh.vertices.size()));
    HoleFillingReport report;
    const std::vector<Loop> loops = findLoops(exits);
    report.loops = loops.size();
    std::vector<const Loop*> fillable;
    for (const Loop& loop : loops) {
        if (loop.isAmbiguous || loop.vertices.size() < 3) {
            ++report.ambiguous;
            continue;
        }
        if (loop.vertices.size() > settings.maxEdges) {
            ++report.tooLarge;
            continue;
        }
        Vec lo = Vec::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
        bool isLocked = false;
        for (std::uint32_t v : loop.vertices) {
            const Vec p = toVec(mesh.vertices[v]);
            lo = lo.cwiseMin(p);
            hi = hi.cwiseMax(p);
            isLocked = isLocked || (!locked.empty() && locked[v]);
        }
        if (isLocked) {
            ++report.locked;
            continue;
        }
        if ((hi - lo).norm() > settings.maxDiameter) {
            ++report.tooLarge;
            continue;
        }
        fillable.push_back(&loop);
    }
    if (fillable.empty()) return report;
    // One pass over the faces gathers what refinement and fairing need around every hole.
    std::vector<std::uint32_t> ringVertices;
    for (const Loop* loop : fillable)
        ringVertices.insert(ringVertices.end(), loop->vertices.begin(), loop->vertices.end());
    const std::map<std::uint32_t, HoleRing> rings = holeRings(mesh, ringVertices);
    HoleFiller filler(mesh, settings);
    for (const Loop* loop : fillable) {
        // The loop's outside normals, taken before any patch adds faces.
        HoleBoundary hole{loop->vertices, {}};
        hole.outsideNormals.reserve(loop->faces.size());
        for (std::uint32_t f : loop->faces) {
            const Face& face = mesh.faces[f];
            const Vec n = unitNormal(toVec(mesh.vertices[face[0]]), toVec(mesh.vertices[face[1]]),
                                     toVec(mesh.vertices[face[2]]));
            hole.outsideNormals.push_back({n.x(), n.y(), n.z()});
        }
        filler.fill(hole, rings, report);
    }
    return report;
}

} // namespace rf
