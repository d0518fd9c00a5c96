/// @file
/// @brief IsoSurfaceExtractor: a plane lands on its true position facing the scanner; a sphere
/// gives a closed, consistently oriented 2-manifold of genus 0; slab splits and piece limits do
/// not change the output; adjacent owners weld along their seam keys into one closed surface;
/// latticeEdgeKey round-trips and rejects what it cannot encode.
#include "operators/mesh/iso_surface.h"

#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <numbers>
#include <set>
#include <stdexcept>
#include <utility>
#include <vector>

namespace {

using namespace rf;

constexpr double kResolution = 0.012;
constexpr TsdfSettings kSettings{kResolution, 0.04};

/// Every piece of one or more extract() calls, concatenated.
struct Mesh {
    std::vector<std::array<float, 3>> vertices;
    std::vector<std::array<std::uint32_t, 3>> faces;
    std::vector<SeamVertex> seams;  ///< .vertex is voxel-wide here
    std::vector<std::size_t> pieceFaces;
};

std::function<void(SurfacePiece&&)> collectInto(Mesh& mesh, std::size_t maxFaces)
{
    return [&mesh, maxFaces](SurfacePiece&& piece) {
        REQUIRE(piece.firstVertex == mesh.vertices.size());
        REQUIRE_FALSE(piece.faces.empty());
        REQUIRE(piece.faces.size() <= maxFaces);
        const std::uint64_t end = piece.firstVertex + piece.vertices.size();
        for (const auto& face : piece.faces) {
            for (std::uint32_t v : face) {
                REQUIRE(v < end);
            }
        }
        for (const SeamVertex& seam : piece.seams) {
            REQUIRE(seam.vertex < piece.vertices.size());
            mesh.seams.push_back({static_cast<std::uint32_t>(piece.firstVertex + seam.vertex), seam.key});
        }
        mesh.vertices.insert(mesh.vertices.end(), piece.vertices.begin(), piece.vertices.end());
        mesh.faces.insert(mesh.faces.end(), piece.faces.begin(), piece.faces.end());
        mesh.pieceFaces.push_back(piece.faces.size());
    };
}

std::array<double, 3> toDouble(const std::array<float, 3>& v)
{
    return {static_cast<double>(v[0]), static_cast<double>(v[1]), static_cast<double>(v[2])};
}

std::array<double, 3> faceNormal(const Mesh& mesh, const std::array<std::uint32_t, 3>& face)
{
    const auto a = toDouble(mesh.vertices[face[0]]);
    const auto b = toDouble(mesh.vertices[face[1]]);
    const auto c = toDouble(mesh.vertices[face[2]]);
    const std::array<double, 3> u{b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    const std::array<double, 3> v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    return {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
}

LatticeBox grow(const LatticeBox& box, std::int32_t margin)
{
    return {{box.lo[0] - margin, box.lo[1] - margin, box.lo[2] - margin},
            {box.hi[0] + margin, box.hi[1] + margin, box.hi[2] + margin}};
}

// Fibonacci points on a sphere, each seen head-on by a scanner 1 m further out.
constexpr std::array<double, 3> kCentre{0.3013, 0.2987, 0.3051};
constexpr double kRadius = 0.15;

void integrateSphere(TsdfVolume& volume)
{
    constexpr int count = 20000;
    const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
    for (int n = 0; n < count; ++n) {
        const double z = 1.0 - 2.0 * (n + 0.5) / count;
        const double ring = std::sqrt(1.0 - z * z);
        const double angle = golden * n;
        const std::array<double, 3> normal{ring * std::cos(angle), ring * std::sin(angle), z};
        std::array<float, 3> p{};
        std::array<double, 3> origin{};
        for (std::size_t axis = 0; axis < 3; ++axis) {
            p[axis] = static_cast<float>(kCentre[axis] + kRadius * normal[axis]);
            origin[axis] = kCentre[axis] + (kRadius + 1.0) * normal[axis];
        }
        volume.integrate(p, origin, 1.0f);
    }
}

// Cubes covering the sphere with room to spare: lattice 5..47 on every axis (0.06 .. 0.564 m).
constexpr LatticeBox kSphereCubes{{5, 5, 5}, {47, 47, 47}};

Mesh extractAll(const TsdfVolume& volume, const LatticeBox& owned, std::size_t maxFaces = 1 << 16)
{
    Mesh mesh;
    IsoSurfaceExtractor extractor(kResolution, 0.5f, owned, maxFaces);
    extractor.extract(volume, owned.lo[2], owned.hi[2], collectInto(mesh, maxFaces));
    CHECK(extractor.vertexCount() == mesh.vertices.size());
    CHECK(extractor.faceCount() == mesh.faces.size());
    return mesh;
}

// Every directed edge once, its reverse once: closed, each edge in two faces, consistently
// oriented. Returns the undirected edge count.
std::size_t checkClosedOrientedManifold(const std::vector<std::array<std::uint64_t, 3>>& faces)
{
    std::map<std::pair<std::uint64_t, std::uint64_t>, int> directed;
    for (const auto& face : faces) {
        for (std::size_t e = 0; e < 3; ++e) {
            ++directed[{face[e], face[(e + 1) % 3]}];
        }
    }
    std::size_t bad = 0;
    for (const auto& [edge, count] : directed) {
        const auto reverse = directed.find({edge.second, edge.first});
        if (count != 1 || reverse == directed.end() || reverse->second != 1) {
            ++bad;
        }
    }
    CHECK(bad == 0);
    return directed.size() / 2;
}

std::vector<std::array<std::uint64_t, 3>> wideFaces(const Mesh& mesh)
{
    std::vector<std::array<std::uint64_t, 3>> faces;
    for (const auto& face : mesh.faces) {
        faces.push_back({face[0], face[1], face[2]});
    }
    return faces;
}

} // namespace

TEST_CASE("a plane seen from above is extracted on its true height with normals towards the scanner")
{
    constexpr double planeZ = 0.0371;
    const LatticeBox owned{{0, 0, -3}, {25, 25, 8}};
    TsdfVolume volume(kSettings, grow(owned, 1));
    for (int i = -10; i <= 60; ++i) {
        for (int j = -10; j <= 60; ++j) {
            const double x = 0.0061 * i;
            const double y = 0.0059 * j;
            volume.integrate({static_cast<float>(x), static_cast<float>(y), static_cast<float>(planeZ)},
                             {x, y, 1.5}, 1.0f);
        }
    }
    const Mesh mesh = extractAll(volume, owned);
    // 26 × 26 cubes straddle the plane, 2 to 4 triangles each.
    CHECK(mesh.faces.size() >= 26 * 26 * 2);
    for (const auto& v : mesh.vertices) {
        CHECK(std::fabs(static_cast<double>(v[2]) - static_cast<float>(planeZ)) < kResolution * 0.01);
    }
    for (const auto& face : mesh.faces) {
        const auto n = faceNormal(mesh, face);
        const double length = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        REQUIRE(length > 0.0);
        CHECK(n[2] / length > 0.999);
    }
}

TEST_CASE("a sphere seen from all around gives a closed oriented 2-manifold of genus 0 without degenerate faces")
{
    TsdfVolume volume(kSettings, grow(kSphereCubes, 1));
    integrateSphere(volume);
    const Mesh mesh = extractAll(volume, kSphereCubes);
    REQUIRE(mesh.faces.size() > 1000);

    double volumeTimesSix = 0.0;
    for (const auto& face : mesh.faces) {
        CHECK((face[0] != face[1] && face[1] != face[2] && face[0] != face[2]));
        const auto n = faceNormal(mesh, face);
        CHECK(std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) > 1e-12);
        const auto a = toDouble(mesh.vertices[face[0]]);
        const auto b = toDouble(mesh.vertices[face[1]]);
        const auto c = toDouble(mesh.vertices[face[2]]);
        volumeTimesSix += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
                          a[2] * (b[0] * c[1] - b[1] * c[0]);
    }
    const std::size_t edges = checkClosedOrientedManifold(wideFaces(mesh));
    std::set<std::uint32_t> used;
    for (const auto& face : mesh.faces) {
        used.insert(face.begin(), face.end());
    }
    CHECK(used.size() == mesh.vertices.size());
    const auto euler = static_cast<long long>(mesh.vertices.size()) - static_cast<long long>(edges) +
                       static_cast<long long>(mesh.faces.size());
    CHECK(euler == 2);
    // Outward orientation: positive enclosed volume, close to the true one.
    const double enclosed = volumeTimesSix / 6.0;
    const double expected = 4.0 / 3.0 * std::numbers::pi * kRadius * kRadius * kRadius;
    CHECK(enclosed > 0.95 * expected);
    CHECK(enclosed < 1.05 * expected);
    for (const auto& v : mesh.vertices) {
        const auto p = toDouble(v);
        const double r = std::sqrt((p[0] - kCentre[0]) * (p[0] - kCentre[0]) +
                                   (p[1] - kCentre[1]) * (p[1] - kCentre[1]) +
                                   (p[2] - kCentre[2]) * (p[2] - kCentre[2]));
        CHECK(std::fabs(r - kRadius) < kResolution / 2);
    }
    CHECK(mesh.seams.empty());  // the sphere stays clear of the owned box's faces
}

TEST_CASE("extracting in two z slabs from two volumes gives the same output as one call")
{
    constexpr std::size_t maxFaces = 100;
    TsdfVolume whole(kSettings, grow(kSphereCubes, 1));
    integrateSphere(whole);
    const Mesh single = extractAll(whole, kSphereCubes, maxFaces);
    for (std::size_t n = 0; n + 1 < single.pieceFaces.size(); ++n) {
        CHECK(single.pieceFaces[n] == maxFaces);
    }

    for (std::int32_t zSplit : {20, 26, 33}) {
        // The second volume stores only what the upper slab needs.
        TsdfVolume upper(kSettings, {{4, 4, zSplit + 1}, {48, 48, 48}});
        integrateSphere(upper);
        Mesh split;
        IsoSurfaceExtractor extractor(kResolution, 0.5f, kSphereCubes, maxFaces);
        extractor.extract(whole, kSphereCubes.lo[2], zSplit, collectInto(split, maxFaces));
        const std::size_t firstCallPieces = split.pieceFaces.size();
        const std::size_t firstCallFaces = split.faces.size();
        CHECK(firstCallFaces % maxFaces != 0);
        extractor.extract(upper, zSplit + 1, kSphereCubes.hi[2], collectInto(split, maxFaces));
        CHECK(split.pieceFaces.size() > firstCallPieces);
        CHECK(split.vertices.size() == single.vertices.size());
        CHECK(split.faces == single.faces);
        CHECK(split.seams == single.seams);
        CHECK(std::memcmp(split.vertices.data(), single.vertices.data(),
                          split.vertices.size() * sizeof(split.vertices[0])) == 0);
        // Pieces are cut at the face limit, and once more where the first call ended.
        const auto pieceEnds = [](const Mesh& mesh) {
            std::set<std::size_t> ends;
            std::size_t faces = 0;
            for (std::size_t count : mesh.pieceFaces) {
                ends.insert(faces += count);
            }
            return ends;
        };
        std::set<std::size_t> expectedEnds = pieceEnds(single);
        expectedEnds.insert(firstCallFaces);
        CHECK(pieceEnds(split) == expectedEnds);
    }
}

TEST_CASE("adjacent owners over different regions weld along seam keys into one closed surface")
{
    constexpr std::int32_t xSplit = 25;  // the sphere crosses x = 0.3 m
    const LatticeBox ownedA{{kSphereCubes.lo[0], kSphereCubes.lo[1], kSphereCubes.lo[2]},
                            {xSplit - 1, kSphereCubes.hi[1], kSphereCubes.hi[2]}};
    const LatticeBox ownedB{{xSplit, kSphereCubes.lo[1], kSphereCubes.lo[2]},
                            {kSphereCubes.hi[0], kSphereCubes.hi[1], kSphereCubes.hi[2]}};
    // Regions overlap by a margin beyond the +1 each owner needs, and differ from each other.
    TsdfVolume volumeA(kSettings, {{0, 2, 3}, {xSplit + 4, 50, 49}});
    TsdfVolume volumeB(kSettings, {{xSplit - 3, 4, 4}, {60, 48, 48}});
    integrateSphere(volumeA);
    integrateSphere(volumeB);
    const Mesh a = extractAll(volumeA, ownedA);
    const Mesh b = extractAll(volumeB, ownedB);
    TsdfVolume whole(kSettings, grow(kSphereCubes, 1));
    integrateSphere(whole);
    const Mesh single = extractAll(whole, kSphereCubes);

    // Each surface cube is emitted by exactly one owner.
    CHECK(a.faces.size() + b.faces.size() == single.faces.size());

    const float seamX = static_cast<float>(xSplit * kResolution);
    std::map<std::uint64_t, std::uint32_t> seamOfA;
    for (const SeamVertex& seam : a.seams) {
        CHECK(a.vertices[seam.vertex][0] == seamX);
        seamOfA[seam.key] = seam.vertex;
    }
    std::size_t onPlaneA = 0;
    for (const auto& v : a.vertices) {
        onPlaneA += v[0] == seamX ? 1 : 0;
    }
    CHECK(onPlaneA == a.seams.size());
    REQUIRE(a.seams.size() > 20);
    CHECK(b.seams.size() == a.seams.size());

    // Weld: B's seam vertices become A's; the rest of B is numbered after A.
    std::vector<std::uint64_t> idOfB(b.vertices.size());
    for (std::size_t v = 0; v < b.vertices.size(); ++v) {
        idOfB[v] = a.vertices.size() + v;
    }
    for (const SeamVertex& seam : b.seams) {
        const auto found = seamOfA.find(seam.key);
        REQUIRE(found != seamOfA.end());
        CHECK(std::memcmp(&a.vertices[found->second], &b.vertices[seam.vertex], sizeof(b.vertices[0])) == 0);
        idOfB[seam.vertex] = found->second;
    }
    std::vector<std::array<std::uint64_t, 3>> welded = wideFaces(a);
    for (const auto& face : b.faces) {
        welded.push_back({idOfB[face[0]], idOfB[face[1]], idOfB[face[2]]});
    }
    const std::size_t edges = checkClosedOrientedManifold(welded);
    const auto vertices = static_cast<long long>(a.vertices.size() + b.vertices.size() - b.seams.size());
    CHECK(vertices == static_cast<long long>(single.vertices.size()));
    CHECK(vertices - static_cast<long long>(edges) + static_cast<long long>(welded.size()) == 2);
}

TEST_CASE("extract rejects a gap between z ranges and a volume missing corner samples")
{
    TsdfVolume volume(kSettings, grow(kSphereCubes, 1));
    integrateSphere(volume);
    Mesh mesh;
    IsoSurfaceExtractor extractor(kResolution, 0.5f, kSphereCubes);
    extractor.extract(volume, 0, 10, collectInto(mesh, 1 << 16));
    CHECK_THROWS_AS(extractor.extract(volume, 12, 20, collectInto(mesh, 1 << 16)), std::invalid_argument);
    CHECK_THROWS_AS(extractor.extract(volume, 11, 10, collectInto(mesh, 1 << 16)), std::invalid_argument);
    TsdfVolume tooSmall(kSettings, kSphereCubes);
    IsoSurfaceExtractor other(kResolution, 0.5f, kSphereCubes);
    CHECK_THROWS_AS(other.extract(tooSmall, 5, 47, collectInto(mesh, 1 << 16)), std::invalid_argument);
    CHECK_THROWS_AS(IsoSurfaceExtractor(kResolution, 0.5f, LatticeBox{}), std::invalid_argument);
    CHECK_THROWS_AS(IsoSurfaceExtractor(kResolution, 0.5f, kSphereCubes, 0), std::invalid_argument);
    CHECK_THROWS_AS(IsoSurfaceExtractor(0.0, 0.5f, kSphereCubes), std::invalid_argument);
    CHECK_THROWS_AS(IsoSurfaceExtractor(kResolution, 0.5f, LatticeBox{{0, 0, 0}, {524287, 1, 1}}),
                    std::invalid_argument);
    CHECK_NOTHROW(IsoSurfaceExtractor(kResolution, 0.5f, LatticeBox{{-524288, 0, 0}, {524286, 1, 1}}));
}

TEST_CASE("cubes with a corner below the minimum weight are skipped")
{
    TsdfVolume volume(kSettings, grow(kSphereCubes, 1));
    integrateSphere(volume);
    IsoSurfaceExtractor extractor(kResolution, 1e9f, kSphereCubes);
    std::size_t pieces = 0;
    extractor.extract(volume, kSphereCubes.lo[2], kSphereCubes.hi[2], [&](SurfacePiece&&) { ++pieces; });
    CHECK(pieces == 0);
    CHECK(extractor.faceCount() == 0);
}

TEST_CASE("latticeEdgeKey round-trips, is unique on a small range and rejects what it cannot encode")
{
    std::set<std::uint64_t> keys;
    std::size_t count = 0;
    const std::array<std::int32_t, 6> coordinates{-524288, -2, -1, 0, 1, 524287};
    for (std::int32_t x : coordinates) {
        for (std::int32_t y : coordinates) {
            for (std::int32_t z : coordinates) {
                for (int d = 1; d <= 7; ++d) {
                    const std::uint64_t key = latticeEdgeKey({x, y, z}, d);
                    CHECK(key >> 63 == 0);
                    LatticeIndex a{};
                    int direction = 0;
                    decodeLatticeEdgeKey(key, a, direction);
                    CHECK(a == LatticeIndex{x, y, z});
                    CHECK(direction == d);
                    keys.insert(key);
                    ++count;
                }
            }
        }
    }
    CHECK(keys.size() == count);
    CHECK(latticeEdgeKey({0, 0, 0}, 1) == ((std::uint64_t{1} << 19) << 3 | (std::uint64_t{1} << 19) << 23 |
                                           (std::uint64_t{1} << 19) << 43 | 1));
    CHECK_THROWS_AS(latticeEdgeKey({524288, 0, 0}, 1), std::invalid_argument);
    CHECK_THROWS_AS(latticeEdgeKey({0, -524289, 0}, 1), std::invalid_argument);
    CHECK_THROWS_AS(latticeEdgeKey({0, 0, 0}, 0), std::invalid_argument);
    CHECK_THROWS_AS(latticeEdgeKey({0, 0, 0}, 8), std::invalid_argument);
}
