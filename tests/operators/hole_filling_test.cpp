#include "operators/mesh/hole_filling.h"

#include "tests/support/split_surface.h"

#include <catch2/catch.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <set>
#include <utility>

using namespace rf;

namespace {

/// A grid of n × n quads of `step` metres over a surface point(u, v), u and v in [0, n];
/// quads whose (i, j) satisfies `isHole` are left out.
template <class Surface, class Hole>
TriangleMesh gridMesh(int n, Surface point, Hole isHole) {
    TriangleMesh mesh;
    for (int j = 0; j <= n; ++j)
        for (int i = 0; i <= n; ++i) {
            const Eigen::Vector3d p = point(i, j);
            mesh.vertices.push_back({static_cast<float>(p.x()), static_cast<float>(p.y()),
                                     static_cast<float>(p.z())});
        }
    const auto id = [n](int i, int j) { return static_cast<std::uint32_t>(j * (n + 1) + i); };
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
            if (isHole(i, j)) continue;
            mesh.faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
            mesh.faces.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
        }
    return mesh;
}


/// A closed UV sphere of radius r.
TriangleMesh sphere(double r, int rings, int segments) {
    TriangleMesh mesh;
    mesh.vertices.push_back({0, 0, static_cast<float>(r)});
    for (int k = 1; k < rings; ++k) {
        const double theta = std::numbers::pi * k / rings;
        for (int s = 0; s < segments; ++s) {
            const double phi = 2 * std::numbers::pi * s / segments;
            mesh.vertices.push_back({static_cast<float>(r * std::sin(theta) * std::cos(phi)),
                                     static_cast<float>(r * std::sin(theta) * std::sin(phi)),
                                     static_cast<float>(r * std::cos(theta))});
        }
    }
    mesh.vertices.push_back({0, 0, static_cast<float>(-r)});
    const auto ringVertex = [&](int k, int s) {
        return static_cast<std::uint32_t>(1 + (k - 1) * segments + (s % segments));
    };
    const auto south = static_cast<std::uint32_t>(mesh.vertices.size() - 1);
    for (int s = 0; s < segments; ++s) {
        mesh.faces.push_back({0, ringVertex(1, s), ringVertex(1, s + 1)});
        for (int k = 1; k + 1 < rings; ++k) {
            mesh.faces.push_back({ringVertex(k, s), ringVertex(k + 1, s), ringVertex(k + 1, s + 1)});
            mesh.faces.push_back({ringVertex(k, s), ringVertex(k + 1, s + 1), ringVertex(k, s + 1)});
        }
        mesh.faces.push_back({ringVertex(rings - 1, s), south, ringVertex(rings - 1, s + 1)});
    }
    return mesh;
}

} // namespace

TEST_CASE("minimum-weight triangulation of a planar polygon keeps its orientation",
          "[operators][hole_filling]") {
    std::vector<std::array<double, 3>> polygon;
    for (int i = 0; i < 7; ++i) {
        const double a = 2 * std::numbers::pi * i / 7;
        polygon.push_back({std::cos(a), std::sin(a), 0});
    }
    const auto triangles = minimumWeightTriangulation(polygon, {});
    REQUIRE(triangles.size() == 5);
    double area = 0;
    for (const auto& t : triangles) {
        CHECK(t[0] < t[1]);
        CHECK(t[1] < t[2]);
        const Eigen::Vector3d a(polygon[t[0]].data()), b(polygon[t[1]].data()), c(polygon[t[2]].data());
        const Eigen::Vector3d n = (b - a).cross(c - a);
        CHECK(n.z() > 0);  // counter-clockwise like the polygon
        area += 0.5 * n.norm();
    }
    CHECK(area == Approx(0.5 * 7 * std::sin(2 * std::numbers::pi / 7)));
    CHECK_THROWS_AS(minimumWeightTriangulation({{0, 0, 0}, {1, 0, 0}}, {}), std::invalid_argument);
}

TEST_CASE("a hole in a plane is filled flat, manifold, oriented like the plane",
          "[operators][hole_filling]") {
    TriangleMesh mesh = gridMesh(
        20, [](int i, int j) { return Eigen::Vector3d(0.02 * i, 0.02 * j, 0.0); },
        [](int i, int j) { return i >= 8 && i < 13 && j >= 7 && j < 11; });
    const std::size_t before = mesh.faces.size();
    const std::size_t outerBorder = 4 * 20;
    REQUIRE(test::boundaryEdgeCount(mesh) == outerBorder + 2 * (5 + 4));
    const HoleFillingReport report = fillHoles(mesh, {}, {.maxEdges = 64, .maxDiameter = 0.3});
    CHECK(report.loops == 2);
    CHECK(report.filled == 1);
    CHECK(report.tooLarge == 1);  // the outer border
    CHECK(report.addedFaces == mesh.faces.size() - before);
    CHECK(report.addedVertices > 0);  // refined to the grid's density
    CHECK(test::boundaryEdgeCount(mesh) == outerBorder);
    CHECK(test::isOrientedManifold(mesh));  // every directed edge used once
    for (std::size_t v = 21 * 21; v < mesh.vertices.size(); ++v) {
        CHECK(std::abs(mesh.vertices[v][2]) < 1e-6);
        CHECK(mesh.vertices[v][0] > 0.16 - 1e-6);
        CHECK(mesh.vertices[v][0] < 0.26 + 1e-6);
    }
    for (std::size_t f = before; f < mesh.faces.size(); ++f) {
        const auto& t = mesh.faces[f];
        const Eigen::Vector3d a(mesh.vertices[t[0]][0], mesh.vertices[t[0]][1], 0);
        const Eigen::Vector3d b(mesh.vertices[t[1]][0], mesh.vertices[t[1]][1], 0);
        const Eigen::Vector3d c(mesh.vertices[t[2]][0], mesh.vertices[t[2]][1], 0);
        CHECK((b - a).cross(c - a).z() > 0);
    }
}

TEST_CASE("a hole in a column is filled curved, within 2 mm of the cylinder",
          "[operators][hole_filling]") {
    constexpr double radius = 0.5, step = 0.02;
    const int n = 40;
    TriangleMesh mesh = gridMesh(
        n,
        [&](int i, int j) {
            const double a = i * step / radius;
            return Eigen::Vector3d(radius * std::cos(a), radius * std::sin(a), j * step);
        },
        [](int i, int j) { return i >= 14 && i < 26 && j >= 15 && j < 25; });
    const std::size_t before = mesh.vertices.size();
    const HoleFillingReport report = fillHoles(mesh, {}, {.maxEdges = 100, .maxDiameter = 0.5});
    REQUIRE(report.filled == 1);
    REQUIRE(mesh.vertices.size() > before);
    double sum = 0, worst = 0;
    for (std::size_t v = before; v < mesh.vertices.size(); ++v) {
        const auto& p = mesh.vertices[v];
        const double d = std::abs(std::hypot(p[0], p[1]) - radius);
        sum += d;
        worst = std::max(worst, d);
    }
    const double mean = sum / static_cast<double>(mesh.vertices.size() - before);
    INFO("mean " << mean * 1000 << " mm, max " << worst * 1000 << " mm over "
                 << mesh.vertices.size() - before << " new vertices");
    CHECK(mean < 0.002);
    // A flat patch over the 24 cm wide hole would sag 14 mm below the arc at its middle.
    CHECK(worst < 0.005);
}

TEST_CASE("a sphere with a hole is closed again, every edge used once each way",
          "[operators][hole_filling]") {
    TriangleMesh mesh = sphere(1.0, 24, 48);
    // Punch out the faces around one vertex of the equator's ring.
    const std::uint32_t centre = 1 + 11 * 48 + 5;
    std::vector<std::array<std::uint32_t, 3>> kept;
    for (const auto& f : mesh.faces)
        if (f[0] != centre && f[1] != centre && f[2] != centre) kept.push_back(f);
    mesh.faces = kept;
    REQUIRE(test::boundaryEdgeCount(mesh) == 6);
    const HoleFillingReport report = fillHoles(mesh, {}, {});
    CHECK(report.filled == 1);
    CHECK(test::boundaryEdgeCount(mesh) == 0);
    CHECK(test::isOrientedManifold(mesh));
}

TEST_CASE("holes through a locked vertex, too long or too wide are left alone",
          "[operators][hole_filling]") {
    const auto plane = [](int i, int j) { return Eigen::Vector3d(0.02 * i, 0.02 * j, 0.0); };
    const auto hole = [](int i, int j) { return i >= 8 && i < 13 && j >= 7 && j < 11; };
    const TriangleMesh original = gridMesh(20, plane, hole);

    TriangleMesh locked = original;
    std::vector<bool> flags(locked.vertices.size(), false);
    flags[7 * 21 + 8] = true;  // a corner of the hole
    const HoleFillingReport lockedReport = fillHoles(locked, flags, {.maxEdges = 64});
    CHECK(lockedReport.locked == 1);
    CHECK(lockedReport.filled == 0);
    CHECK(locked.faces == original.faces);

    TriangleMesh longLoop = original;
    CHECK(fillHoles(longLoop, {}, {.maxEdges = 17}).filled == 0);  // the hole has 18 edges
    CHECK(longLoop.faces == original.faces);
    TriangleMesh wide = original;
    CHECK(fillHoles(wide, {}, {.maxEdges = 64, .maxDiameter = 0.05}).filled == 0);

    TriangleMesh bad = original;
    CHECK_THROWS_AS(fillHoles(bad, std::vector<bool>(3, false), {}), std::invalid_argument);
}

TEST_CASE("two holes touching at a vertex are filled apart, each along the other fan",
          "[operators][hole_filling]") {
    // Two missing quads meeting diagonally at one vertex: a loop through it has two exits, one
    // into each fan of faces around it; each hole goes on along the other fan.
    TriangleMesh mesh = gridMesh(
        6, [](int i, int j) { return Eigen::Vector3d(i, j, 0.0); },
        [](int i, int j) { return (i == 2 && j == 2) || (i == 3 && j == 3); });
    const HoleFillingReport report = fillHoles(mesh, {}, {.maxEdges = 16, .maxDiameter = 100});
    CHECK(report.loops == 3);  // the two holes and the border
    CHECK(report.filled == 2);
    CHECK(report.ambiguous == 0);
    CHECK(test::boundaryEdgeCount(mesh) == 24);  // the border only
    CHECK(test::isOrientedManifold(mesh));
}

TEST_CASE("three holes touching at a vertex are ambiguous and left alone",
          "[operators][hole_filling]") {
    // Of the six triangles around vertex (3, 3), every other one is missing: three triangular
    // holes meet there between three fans, and which gap is which is not decided.
    TriangleMesh mesh = gridMesh(
        6, [](int i, int j) { return Eigen::Vector3d(i, j, 0.0); }, [](int, int) { return false; });
    const auto id = [](int i, int j) { return static_cast<std::uint32_t>(j * 7 + i); };
    const std::vector<std::array<std::uint32_t, 3>> missing = {
        {id(3, 3), id(4, 4), id(3, 4)}, {id(2, 2), id(3, 3), id(2, 3)}, {id(3, 2), id(4, 3), id(3, 3)}};
    std::erase_if(mesh.faces, [&](const std::array<std::uint32_t, 3>& f) {
        return std::find(missing.begin(), missing.end(), f) != missing.end();
    });
    REQUIRE(mesh.faces.size() == 72 - 3);
    const TriangleMesh original = mesh;
    const HoleFillingReport report = fillHoles(mesh, {}, {.maxEdges = 16, .maxDiameter = 100});
    CHECK(report.filled == 0);
    CHECK(report.ambiguous >= 1);
    CHECK(mesh.faces == original.faces);
}

TEST_CASE("hole filling is deterministic", "[operators][hole_filling]") {
    const auto build = [] {
        return gridMesh(
            30, [](int i, int j) { return Eigen::Vector3d(0.02 * i, 0.02 * j, 0.001 * std::sin(i + j)); },
            [](int i, int j) { return (i - 10) * (i - 10) + (j - 12) * (j - 12) < 12 || (i == 22 && j == 20); });
    };
    TriangleMesh a = build(), b = build();
    const HoleFillingReport ra = fillHoles(a, {}, {});
    fillHoles(b, {}, {});
    CHECK(ra.filled == 2);
    CHECK(a.faces == b.faces);
    CHECK(a.vertices == b.vertices);
}
