/// @file
/// @brief Welding, edge classes, components and boundary loops of a union of meshes.
#include "tests/support/mesh_topology.h"

#include "engine/errors.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace rf {
namespace {

constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

std::array<std::uint32_t, 3> bitsOf(const std::array<float, 3>& v) {
    return {std::bit_cast<std::uint32_t>(v[0]), std::bit_cast<std::uint32_t>(v[1]),
            std::bit_cast<std::uint32_t>(v[2])};
}

std::uint64_t hashOf(const std::array<std::uint32_t, 3>& bits) {
    // Multiply-xorshift mixing: neighbouring grid coordinates differ in low mantissa bits only,
    // so those must reach the table index bits.
    std::uint64_t h = (std::uint64_t{bits[0]} << 32 | bits[1]) * 0x9e3779b97f4a7c15ULL;
    h ^= std::uint64_t{bits[2]} * 0xc2b2ae3d27d4eb4fULL;
    h ^= h >> 29;
    h *= 0xbf58476d1ce4e5b9ULL;
    h ^= h >> 32;
    return h;
}

std::size_t componentBucket(std::uint64_t triangles) {
    if (triangles <= 1) return 0;
    if (triangles <= 9) return 1;
    if (triangles <= 99) return 2;
    if (triangles <= 999) return 3;
    return 4;
}

std::size_t loopBucket(std::uint64_t edges) {
    if (edges <= 8) return 0;
    if (edges <= 32) return 1;
    if (edges <= 128) return 2;
    if (edges <= 512) return 3;
    return 4;
}

bool hasRepeatedVertex(const std::array<std::uint32_t, 3>& f) {
    return f[0] == f[1] || f[1] == f[2] || f[0] == f[2];
}

bool hasZeroArea(const std::array<float, 3>& a, const std::array<float, 3>& b,
                 const std::array<float, 3>& c) {
    double u[3], w[3];
    for (std::size_t i = 0; i < 3; ++i) {
        u[i] = static_cast<double>(b[i]) - a[i];
        w[i] = static_cast<double>(c[i]) - a[i];
    }
    return u[1] * w[2] - u[2] * w[1] == 0 && u[2] * w[0] - u[0] * w[2] == 0 &&
           u[0] * w[1] - u[1] * w[0] == 0;
}

/// Union-find over welded vertices (union by index, path halving): 4 bytes per vertex.
class VertexSets {
public:
    explicit VertexSets(std::size_t vertices) : mParent(vertices) {
        for (std::size_t i = 0; i < vertices; ++i) mParent[i] = static_cast<std::uint32_t>(i);
    }
    std::uint32_t find(std::uint32_t v) {
        while (mParent[v] != v) {
            mParent[v] = mParent[mParent[v]];
            v = mParent[v];
        }
        return v;
    }
    void join(std::uint32_t a, std::uint32_t b) {
        a = find(a);
        b = find(b);
        if (a != b) mParent[std::max(a, b)] = std::min(a, b);
    }
    std::uint64_t bytes() const { return mParent.capacity() * sizeof(std::uint32_t); }

private:
    std::vector<std::uint32_t> mParent;
};

struct ComponentExtent {
    std::uint64_t triangles = 0;
    std::array<float, 3> min{}, max{};
};

/// Edge (lo, hi) packed as lo << 32 | hi; lo < hi.
std::uint32_t edgeLow(std::uint64_t edge) { return static_cast<std::uint32_t>(edge >> 32); }
std::uint32_t edgeHigh(std::uint64_t edge) { return static_cast<std::uint32_t>(edge); }

bool onVoxelFace(const std::array<float, 3>& p, const std::array<float, 3>& q,
                 const VoxelFacePlanes& planes) {
    const double tolerance = kVoxelFaceTolerance * planes.size;
    for (std::size_t a = 0; a < 3; ++a) {
        // The nearest plane to p; the same doubles as VoxelGrid's faces, origin + k · size.
        const double k = std::nearbyint((p[a] - planes.origin[a]) / planes.size);
        const double plane = planes.origin[a] + k * planes.size;
        if (std::abs(p[a] - plane) <= tolerance && std::abs(q[a] - plane) <= tolerance)
            return true;
    }
    return false;
}

/// Traces boundary edges (sorted, distinct) into loops and open chains as
/// MeshTopologyBuilder::result() describes. Returns the bytes it held.
std::uint64_t traceBoundaryLoops(const std::vector<std::uint64_t>& boundary, MeshTopology& t) {
    // Boundary vertices, numbered locally in welded order so "lowest neighbour" is the same.
    std::vector<std::uint32_t> vertexOf;
    vertexOf.reserve(2 * boundary.size());
    for (std::uint64_t e : boundary) {
        vertexOf.push_back(edgeLow(e));
        vertexOf.push_back(edgeHigh(e));
    }
    std::sort(vertexOf.begin(), vertexOf.end());
    vertexOf.erase(std::unique(vertexOf.begin(), vertexOf.end()), vertexOf.end());
    const auto local = [&](std::uint32_t v) {
        return static_cast<std::uint32_t>(
            std::lower_bound(vertexOf.begin(), vertexOf.end(), v) - vertexOf.begin());
    };
    const std::size_t n = vertexOf.size();

    // Adjacency in CSR form: (neighbour, edge) per vertex, ascending by neighbour.
    std::vector<std::uint32_t> start(n + 1, 0);
    std::vector<std::array<std::uint32_t, 2>> ends(boundary.size());
    for (std::size_t e = 0; e < boundary.size(); ++e) {
        ends[e] = {local(edgeLow(boundary[e])), local(edgeHigh(boundary[e]))};
        ++start[ends[e][0] + 1];
        ++start[ends[e][1] + 1];
    }
    for (std::size_t v = 0; v < n; ++v) start[v + 1] += start[v];
    std::vector<std::array<std::uint32_t, 2>> adjacent(start[n]);
    {
        std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
        for (std::size_t e = 0; e < boundary.size(); ++e) {
            const auto edge = static_cast<std::uint32_t>(e);
            adjacent[fill[ends[e][0]]++] = {ends[e][1], edge};
            adjacent[fill[ends[e][1]]++] = {ends[e][0], edge};
        }
    }
    for (std::size_t v = 0; v < n; ++v)
        std::sort(adjacent.begin() + start[v], adjacent.begin() + start[v + 1]);

    std::vector<bool> used(boundary.size(), false);
    // Edges only ever become used, so each vertex's next candidate only moves forward.
    std::vector<std::uint32_t> cursor(start.begin(), start.end() - 1);
    const auto takeUnused = [&](std::uint32_t v) -> std::uint32_t {
        while (cursor[v] < start[v + 1] && used[adjacent[cursor[v]][1]]) ++cursor[v];
        if (cursor[v] == start[v + 1]) return kNone;
        const auto [neighbour, edge] = adjacent[cursor[v]++];
        used[edge] = true;
        return neighbour;
    };
    std::vector<std::uint32_t> positionOnPath(n, kNone);
    std::vector<std::uint32_t> path;

    const auto walkFrom = [&](std::uint32_t s) {
        path.assign(1, s);
        positionOnPath[s] = 0;
        while (true) {
            const std::uint32_t next = takeUnused(path.back());
            if (next == kNone) {
                if (path.size() > 1) {
                    ++t.openBoundaryChains;
                    t.openBoundaryChainEdges += path.size() - 1;
                }
                break;
            }
            const std::uint32_t seen = positionOnPath[next];
            if (seen == kNone) {
                positionOnPath[next] = static_cast<std::uint32_t>(path.size());
                path.push_back(next);
                continue;
            }
            // Back at a vertex of the path: the part from it on, closed by this edge, is a loop.
            const std::uint64_t loopEdges = path.size() - seen;
            ++t.boundaryLoops;
            ++t.boundaryLoopsByEdges[loopBucket(loopEdges)];
            t.longestBoundaryLoopEdges = std::max(t.longestBoundaryLoopEdges, loopEdges);
            for (std::size_t i = seen + 1; i < path.size(); ++i) positionOnPath[path[i]] = kNone;
            path.resize(seen + 1);
        }
        for (std::uint32_t v : path) positionOnPath[v] = kNone;
    };

    // Odd vertices first: a walk from one ends at another, so open chains come out whole
    // instead of in pieces.
    for (std::uint32_t v = 0; v < n; ++v)
        if ((start[v + 1] - start[v]) % 2 == 1) walkFrom(v);
    for (std::uint32_t v = 0; v < n; ++v)
        while (cursor[v] < start[v + 1]) walkFrom(v);

    return vertexOf.capacity() * 4 + start.capacity() * 4 + ends.capacity() * 8 +
           adjacent.capacity() * 8 + used.capacity() / 8 + cursor.capacity() * 4 +
           positionOnPath.capacity() * 4 + path.capacity() * 4;
}

} // namespace

std::uint32_t MeshTopologyBuilder::weld(const std::array<float, 3>& v) {
    std::array<float, 3> key = v;
    for (float& c : key)
        if (c == 0) c = 0.0f;  // -0 == +0 as floats: weld them, so store one bit pattern
    const auto bits = bitsOf(key);
    if (2 * (mVertices.size() + 1) > mWeldTable.size()) growWeldTable();
    const std::size_t mask = mWeldTable.size() - 1;
    for (std::size_t slot = hashOf(bits) & mask;; slot = (slot + 1) & mask) {
        const std::uint32_t entry = mWeldTable[slot];
        if (entry == 0) {
            if (mVertices.size() >= kMaxVertices) return kNone;
            mVertices.push_back(key);
            mWeldTable[slot] = static_cast<std::uint32_t>(mVertices.size());
            return static_cast<std::uint32_t>(mVertices.size() - 1);
        }
        if (bitsOf(mVertices[entry - 1]) == bits) return entry - 1;
    }
}

void MeshTopologyBuilder::growWeldTable() {
    std::size_t size = std::max<std::size_t>(1024, mWeldTable.size());
    while (size < 2 * (mVertices.size() + 1)) size *= 2;
    if (size == mWeldTable.size()) size *= 2;
    mWeldTable.assign(size, 0);
    const std::size_t mask = size - 1;
    for (std::size_t i = 0; i < mVertices.size(); ++i) {
        std::size_t slot = hashOf(bitsOf(mVertices[i])) & mask;
        while (mWeldTable[slot] != 0) slot = (slot + 1) & mask;
        mWeldTable[slot] = static_cast<std::uint32_t>(i + 1);
    }
}

void MeshTopologyBuilder::addMesh(const PlyMesh& mesh, const std::string& source) {
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i)
        for (float c : mesh.vertices[i])
            if (!std::isfinite(c))
                throw RuntimeError(source + ": vertex " + std::to_string(i) +
                                   ": a coordinate is not finite (it cannot be welded)");
    for (std::size_t f = 0; f < mesh.faces.size(); ++f)
        for (std::uint32_t v : mesh.faces[f])
            if (v >= mesh.vertices.size())
                throw RuntimeError(source + ": face " + std::to_string(f) + ": names vertex " +
                                   std::to_string(v) + ", the mesh has " +
                                   std::to_string(mesh.vertices.size()));
    if (mFaces.size() + mesh.faces.size() > std::numeric_limits<std::uint32_t>::max())
        throw RuntimeError(source + ": more than 2^32 faces in all meshes");

    const std::size_t verticesBefore = mVertices.size();
    std::vector<std::uint32_t> welded(mesh.vertices.size());
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
        welded[i] = weld(mesh.vertices[i]);
        if (welded[i] == kNone) {
            // Undo this mesh's new vertices so the builder stays as it was.
            mVertices.resize(verticesBefore);
            mWeldTable.clear();
            growWeldTable();
            throw RuntimeError(source + ": more than 2^31 distinct vertices in all meshes");
        }
    }
    mFaces.reserve(mFaces.size() + mesh.faces.size());
    for (const auto& f : mesh.faces) mFaces.push_back({welded[f[0]], welded[f[1]], welded[f[2]]});
    ++mMeshes;
    mInputVertices += mesh.vertices.size();
}

std::uint64_t MeshTopologyBuilder::heldBytes() const {
    return mVertices.capacity() * sizeof(mVertices[0]) + mFaces.capacity() * sizeof(mFaces[0]) +
           mWeldTable.capacity() * sizeof(std::uint32_t);
}

MeshTopology MeshTopologyBuilder::result(const TopologyOptions& options) const {
    if (options.voxelFaces) {
        const VoxelFacePlanes& p = *options.voxelFaces;
        if (!(p.size > 0) || !std::isfinite(p.size) || !std::isfinite(p.origin[0]) ||
            !std::isfinite(p.origin[1]) || !std::isfinite(p.origin[2]))
            throw std::invalid_argument("voxel face planes need a finite origin and a finite "
                                        "size > 0, got size " + std::to_string(p.size));
    }
    if (options.minDiameterM && !std::isfinite(*options.minDiameterM))
        throw std::invalid_argument("the minimum component diameter must be finite");

    MeshTopology t;
    t.meshes = mMeshes;
    t.inputVertices = mInputVertices;
    t.vertices = mVertices.size();
    t.faces = mFaces.size();
    std::uint64_t peak = 0;
    const auto notePeak = [&](std::uint64_t bytes) { peak = std::max(peak, bytes); };

    // Faces: referenced vertices, degenerate faces.
    std::vector<bool> referenced(mVertices.size(), false);
    for (const auto& f : mFaces) {
        for (std::uint32_t v : f) referenced[v] = true;
        if (hasRepeatedVertex(f)) {
            ++t.facesWithRepeatedVertex;
            ++t.degenerateFaces;
        } else if (hasZeroArea(mVertices[f[0]], mVertices[f[1]], mVertices[f[2]])) {
            ++t.degenerateFaces;
        }
    }
    t.unreferencedVertices =
        static_cast<std::uint64_t>(std::count(referenced.begin(), referenced.end(), false));
    referenced = {};

    // Duplicates: equal sorted vertex triples.
    {
        std::vector<std::array<std::uint32_t, 3>> sets(mFaces);
        for (auto& s : sets) std::sort(s.begin(), s.end());
        std::sort(sets.begin(), sets.end());
        for (std::size_t i = 1; i < sets.size(); ++i)
            if (sets[i] == sets[i - 1]) ++t.duplicateFaces;
        notePeak(sets.capacity() * sizeof(sets[0]));
    }

    // Edges: one key per face edge, lo << 33 | hi << 1 | (traversed lo -> hi), sorted, so the
    // faces of one edge are adjacent and the direction bit tells their orientations apart.
    std::vector<std::uint64_t> boundary;  ///< lo << 32 | hi, ascending
    {
        std::vector<std::uint64_t> keys;
        keys.reserve(3 * mFaces.size());
        for (const auto& f : mFaces) {
            if (hasRepeatedVertex(f)) continue;
            for (std::size_t i = 0; i < 3; ++i) {
                const std::uint32_t from = f[i], to = f[(i + 1) % 3];
                const std::uint64_t lo = std::min(from, to), hi = std::max(from, to);
                keys.push_back(lo << 33 | hi << 1 | (from < to ? 1 : 0));
            }
        }
        std::sort(keys.begin(), keys.end());
        for (std::size_t i = 0; i < keys.size();) {
            std::size_t j = i;
            std::uint64_t forward = 0;
            while (j < keys.size() && keys[j] >> 1 == keys[i] >> 1) forward += keys[j++] & 1;
            const std::uint64_t faces = j - i;
            ++t.edges;
            if (faces == 1) {
                ++t.boundaryEdges;
                boundary.push_back(keys[i] >> 1);
            } else if (faces == 2) {
                ++t.manifoldEdges;
                if (forward != 1) ++t.inconsistentlyOrientedEdges;
            } else {
                ++t.nonManifoldEdges;
            }
            i = j;
        }
        notePeak(keys.capacity() * sizeof(std::uint64_t) + boundary.capacity() * 8);
    }

    // Components: faces joined through shared vertices, numbered by their first face.
    {
        VertexSets sets(mVertices.size());
        for (const auto& f : mFaces) {
            if (hasRepeatedVertex(f)) continue;
            sets.join(f[0], f[1]);
            sets.join(f[1], f[2]);
        }
        std::vector<std::uint32_t> componentOf(mVertices.size(), kNone);
        std::vector<ComponentExtent> extents;
        for (const auto& f : mFaces) {
            if (hasRepeatedVertex(f)) continue;
            std::uint32_t& label = componentOf[sets.find(f[0])];
            if (label == kNone) {
                label = static_cast<std::uint32_t>(extents.size());
                extents.push_back({0, mVertices[f[0]], mVertices[f[0]]});
            }
            ComponentExtent& c = extents[label];
            ++c.triangles;
            for (std::uint32_t v : f)
                for (std::size_t a = 0; a < 3; ++a) {
                    c.min[a] = std::min(c.min[a], mVertices[v][a]);
                    c.max[a] = std::max(c.max[a], mVertices[v][a]);
                }
        }
        t.components = extents.size();
        if (options.minTriangles) t.componentsBelowMinTriangles = 0;
        if (options.minDiameterM) t.componentsBelowMinDiameter = 0;
        for (const ComponentExtent& c : extents) {
            ++t.componentsByTriangles[componentBucket(c.triangles)];
            if (options.minTriangles && c.triangles < *options.minTriangles)
                ++*t.componentsBelowMinTriangles;
            double diagonal2 = 0;
            for (std::size_t a = 0; a < 3; ++a) {
                const double d = static_cast<double>(c.max[a]) - c.min[a];
                diagonal2 += d * d;
            }
            if (options.minDiameterM && std::sqrt(diagonal2) < *options.minDiameterM)
                ++*t.componentsBelowMinDiameter;
        }
        notePeak(sets.bytes() + componentOf.capacity() * 4 +
                 extents.capacity() * sizeof(ComponentExtent) + boundary.capacity() * 8);
    }

    if (options.voxelFaces) {
        t.boundaryEdgesOnVoxelFaces = 0;
        for (std::uint64_t e : boundary)
            if (onVoxelFace(mVertices[edgeLow(e)], mVertices[edgeHigh(e)], *options.voxelFaces))
                ++*t.boundaryEdgesOnVoxelFaces;
    }
    notePeak(boundary.capacity() * 8 + traceBoundaryLoops(boundary, t));
    t.analysisBytes = peak;
    return t;
}

} // namespace rf
