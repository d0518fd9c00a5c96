/// @file
/// @brief Mesh accuracy measures: vertex distances to the scene, point-to-triangle coverage, the
/// shifted frame, and the reference filter (box, stride, no-return pixels).
#include "tests/support/mesh_accuracy.h"

#include "engine/errors.h"
#include "operators/formats/pfm_format.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

using rf::ReferenceFilter;
using rf::TriangleGrid;
using Eigen::Vector3d;

namespace {

// Far from the temple (its bounds end at y = 9), the nearest surface to (0, 40, z) for a small
// z > 0 is the ground plane z = 0, so the distance is z itself.
constexpr double kGroundY = 40;

// Heights k / 1024 m are exact in float and double, so every statistic is exact.
std::vector<std::array<float, 3>> groundVertices(const Vector3d& shift) {
    std::vector<std::array<float, 3>> vertices;
    for (int k : {7, 1, 20, 13, 2, 19, 8, 3, 14, 4, 18, 9, 5, 15, 10, 17, 6, 11, 16, 12})
        vertices.push_back({static_cast<float>(0 + shift.x()),
                            static_cast<float>(kGroundY + shift.y()),
                            static_cast<float>(k / 1024.0 + shift.z())});
    return vertices;
}

// The unit right triangle in the z = 0 plane.
rf::PlyMesh unitTriangle(const Vector3d& shift = Vector3d::Zero()) {
    rf::PlyMesh mesh;
    for (const Vector3d& v : {Vector3d(0, 0, 0), Vector3d(1, 0, 0), Vector3d(0, 1, 0)}) {
        const Vector3d s = v + shift;
        mesh.vertices.push_back(
            {static_cast<float>(s.x()), static_cast<float>(s.y()), static_cast<float>(s.z())});
    }
    mesh.faces.push_back({0, 1, 2});
    return mesh;
}

TriangleGrid finishedGrid(const rf::PlyMesh& mesh, double radius,
                          const Vector3d& translation = Vector3d::Zero()) {
    TriangleGrid grid(radius, 0, translation);
    grid.addMesh(mesh, "unit.ply");
    grid.finish();
    return grid;
}

} // namespace

TEST_CASE("vertices at known heights above the ground give their exact mean RMS 95th percentile "
          "and maximum") {
    const rf::synth::Scene scene = rf::synth::Scene::makeDefault();
    REQUIRE(scene.bounds().max.y() < kGroundY - 30);
    const auto vertices = groundVertices(Vector3d::Zero());

    rf::VertexAccuracyMeter meter(scene, Vector3d::Zero());
    // Two meshes, added one at a time.
    meter.addVertices(std::span(vertices).first(8));
    meter.addVertices(std::span(vertices).subspan(8));
    const rf::VertexAccuracy r = meter.result();

    CHECK(r.vertices == 20);
    CHECK(r.meanM == 10.5 / 1024);                       // (1 + ... + 20) / 20
    CHECK(r.rmsM == Approx(std::sqrt(2870.0 / 20) / 1024).epsilon(1e-14));  // Σk² = 2870
    CHECK(r.p95M == 19.0 / 1024);                        // 19th of 20 by nearest rank
    CHECK(r.maxM == 20.0 / 1024);
}

TEST_CASE("a meter without vertices reports zeros") {
    const rf::synth::Scene scene = rf::synth::Scene::makeDefault();
    rf::VertexAccuracyMeter meter(scene, Vector3d::Zero());
    const rf::VertexAccuracy r = meter.result();
    CHECK(r.vertices == 0);
    CHECK(r.meanM == 0);
    CHECK(r.p95M == 0);
}

TEST_CASE("vertices of a shifted mesh are measured after subtracting the translation") {
    const rf::synth::Scene scene = rf::synth::Scene::makeDefault();
    const Vector3d translation(100, -50, 3);  // mesh = world + translation
    const auto shifted = groundVertices(translation);

    rf::VertexAccuracyMeter right(scene, translation);
    right.addVertices(shifted);
    const rf::VertexAccuracy r = right.result();
    CHECK(r.meanM == 10.5 / 1024);
    CHECK(r.maxM == 20.0 / 1024);

    rf::VertexAccuracyMeter wrongWay(scene, -translation);
    wrongWay.addVertices(shifted);
    CHECK(wrongWay.result().meanM > 1.0);
}

TEST_CASE("the closest point on a triangle is on its face edges or vertices as the point lies") {
    const Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
    CHECK(rf::closestPointOnTriangle({0.25, 0.25, 0.5}, a, b, c) == Vector3d(0.25, 0.25, 0));
    CHECK(rf::closestPointOnTriangle({0.5, -2, 1}, a, b, c) == Vector3d(0.5, 0, 0));
    CHECK(rf::closestPointOnTriangle({-2, 0.5, 1}, a, b, c) == Vector3d(0, 0.5, 0));
    CHECK(rf::closestPointOnTriangle({1, 1, -1}, a, b, c) == Vector3d(0.5, 0.5, 0));
    CHECK(rf::closestPointOnTriangle({-1, -1, 3}, a, b, c) == a);
    CHECK(rf::closestPointOnTriangle({3, -1, 0}, a, b, c) == b);
    CHECK(rf::closestPointOnTriangle({-1, 3, 0}, a, b, c) == c);
    // A degenerate (collinear) triangle behaves as its longest edge.
    CHECK(rf::closestPointOnTriangle({0.5, 1, 0}, a, b, Vector3d(0.25, 0, 0)) ==
          Vector3d(0.5, 0, 0));
}

TEST_CASE("completeness covers points within the radius of a triangle inclusively and none "
          "beyond") {
    const double radius = 5.0 / 512;  // a 3-4-5 triangle away puts points exactly on it
    const TriangleGrid grid = finishedGrid(unitTriangle(), radius);
    const double u = 1.0 / 512;
    rf::CompletenessMeter meter(grid, ReferenceFilter{});

    struct Case {
        Vector3d point;
        bool covered;
    };
    const std::vector<Case> cases = {
        {{0.2, 0.2, 2 * u}, true},           // over the face
        {{0.25, 0.25, -5 * u}, true},        // under the face, exactly at the radius
        {{0.2, 0.2, 6 * u}, false},          // over the face, beyond the radius
        {{0.5, -3 * u, 4 * u}, true},        // beside edge ab, exactly at the radius
        {{0.5, -4 * u, 4 * u}, false},       // beside edge ab, just beyond
        {{-3 * u, -4 * u, 0}, true},         // beside vertex a, exactly at the radius
        {{-4 * u, -4 * u, -4 * u}, false},   // beside vertex a, sqrt(48) u away
        {{1 + 4 * u, 0, 3 * u}, true},       // beyond vertex b, exactly at the radius
        {{0.5 + 4 * u, 0.5 + 4 * u, 0}, false},  // in the plane beyond the hypotenuse, 5.66 u
    };
    for (const Case& c : cases) {
        INFO("point " << c.point.transpose());
        CHECK(grid.covers(c.point) == c.covered);
        meter.addPoint(c.point);
    }
    const rf::Completeness r = meter.result();
    CHECK(r.referencePoints == 9);
    CHECK(r.covered == 5);
    CHECK(r.fraction == 5.0 / 9);
    CHECK(r.radiusM == radius);
}

TEST_CASE("the triangle grid agrees with brute force for points scattered around many triangles") {
    std::mt19937 random(12345);
    std::uniform_real_distribution<double> coordinate(-0.3, 0.3), small(-0.05, 0.05);
    rf::PlyMesh mesh;
    for (std::uint32_t t = 0; t < 40; ++t) {
        const Vector3d base(coordinate(random), coordinate(random), coordinate(random));
        for (int corner = 0; corner < 3; ++corner)
            mesh.vertices.push_back({static_cast<float>(base.x() + small(random)),
                                     static_cast<float>(base.y() + small(random)),
                                     static_cast<float>(base.z() + small(random))});
        mesh.faces.push_back({3 * t, 3 * t + 1, 3 * t + 2});
    }
    const double radius = 0.01;
    for (double cellSize : {0.0, radius, 0.037}) {
        TriangleGrid grid(radius, cellSize, Vector3d::Zero());
        grid.addMesh(mesh, "random.ply");
        grid.finish();
        int covered = 0;
        for (int i = 0; i < 3000; ++i) {
            const Vector3d p(coordinate(random), coordinate(random), coordinate(random));
            double nearest = std::numeric_limits<double>::infinity();
            for (const auto& f : mesh.faces) {
                const auto v = [&](int k) {
                    const auto& q = mesh.vertices[f[static_cast<std::size_t>(k)]];
                    return Vector3d(q[0], q[1], q[2]);
                };
                nearest =
                    std::min(nearest, (rf::closestPointOnTriangle(p, v(0), v(1), v(2)) - p).norm());
            }
            const bool expected = nearest <= radius;
            covered += expected ? 1 : 0;
            INFO("cell size " << cellSize << ", point " << p.transpose() << ", nearest "
                              << nearest);
            REQUIRE(grid.covers(p) == expected);
        }
        CHECK(covered > 20);  // the sample reaches both answers
    }
}

TEST_CASE("completeness of a shifted mesh adds the translation to world reference points") {
    const Vector3d translation(-7, 12.5, 0.25);  // mesh = world + translation
    const TriangleGrid grid = finishedGrid(unitTriangle(translation), 0.01, translation);
    CHECK(grid.covers({0.2, 0.2, 0.005}));
    CHECK_FALSE(grid.covers(Vector3d(0.2, 0.2, 0.005) + translation));
    const TriangleGrid wrongWay = finishedGrid(unitTriangle(translation), 0.01, -translation);
    CHECK_FALSE(wrongWay.covers({0.2, 0.2, 0.005}));
}

TEST_CASE("a reference scan counts returns inside the box every stride-th and skips pixels "
          "without a return") {
    rf::test::TempDir dir("mesh_accuracy");
    const float nan = std::numeric_limits<float>::quiet_NaN();
    // Covered: a, c, e, g. Not covered: b, f. Outside the box: d.
    const std::vector<float> pixels = {
        0.1f, 0.1f, 0.0f,    0, 0, 0,            0.2f, 0.2f, 0.5f,   nan, nan, nan,
        0.3f, 0.3f, 0.001f,                                            // row 0: a - b - c
        2.0f, 2.0f, 0.0f,    0.4f, 0.1f, 0.0f,   0.1f, 0.4f, 0.3f,   0.05f, 0.05f, 0.002f,
        0, 0, 0,                                                       // row 1: d e f g -
    };
    const auto path = dir / "noiseless.pfm";
    rf::PfmWriter writer(path, 5, 2);
    writer.writeRows(0, 2, pixels.data());
    writer.commit();

    const TriangleGrid grid = finishedGrid(unitTriangle(), 0.01);
    const rf::synth::Box box{Vector3d(-1, -1, -1), Vector3d(1, 1, 1)};
    struct Case {
        std::optional<rf::synth::Box> box;
        std::uint64_t stride, reference, covered;
    };
    const std::vector<Case> cases = {
        {std::nullopt, 1, 7, 4},  // a b c d e f g
        {std::nullopt, 2, 4, 4},  // a c e g
        {box, 1, 6, 4},           // a b c e f g
        {box, 2, 3, 2},           // a c f
        {box, 4, 2, 1},           // a f
    };
    for (const Case& c : cases) {
        for (int bandRows : {1, 64}) {
            INFO("box " << c.box.has_value() << ", stride " << c.stride << ", band " << bandRows);
            rf::CompletenessMeter meter(grid, ReferenceFilter{c.box, c.stride});
            meter.addReferenceScan(path, bandRows);
            const rf::Completeness r = meter.result();
            CHECK(r.referencePoints == c.reference);
            CHECK(r.covered == c.covered);
        }
    }
}

TEST_CASE("a missing reference scan fails naming the file") {
    const TriangleGrid grid = finishedGrid(unitTriangle(), 0.01);
    rf::CompletenessMeter meter(grid, ReferenceFilter{});
    CHECK_THROWS_WITH(meter.addReferenceScan("/nonexistent/scan.pfm"),
                      Catch::Contains("/nonexistent/scan.pfm"));
}

TEST_CASE("a triangle that would fill too many grid cells fails naming its mesh and face") {
    rf::PlyMesh mesh = unitTriangle();
    mesh.vertices.push_back({100, 0, 0});
    mesh.vertices.push_back({0, 100, 0});
    mesh.faces.push_back({0, 3, 4});  // 100 m at 2 cm cells: 25 million cells
    TriangleGrid grid(0.01, 0, Vector3d::Zero());
    CHECK_THROWS_WITH(grid.addMesh(mesh, "big.ply"),
                      Catch::StartsWith("big.ply: face 1: touches") &&
                          Catch::Contains("is the mesh in metres?"));
}

TEST_CASE("a face naming a missing vertex fails naming its mesh and face") {
    rf::PlyMesh mesh = unitTriangle();
    mesh.faces.push_back({0, 1, 3});
    TriangleGrid grid(0.01, 0, Vector3d::Zero());
    CHECK_THROWS_WITH(grid.addMesh(mesh, "bad.ply"),
                      Catch::StartsWith("bad.ply: face 1: names vertex 3, the mesh has 3"));
}

TEST_CASE("a grid refuses a radius that is not positive and a cell smaller than the radius") {
    CHECK_THROWS_AS(TriangleGrid(0, 0, Vector3d::Zero()), std::invalid_argument);
    CHECK_THROWS_AS(TriangleGrid(0.01, 0.005, Vector3d::Zero()), std::invalid_argument);
    CHECK_THROWS_AS(
        rf::CompletenessMeter(finishedGrid(unitTriangle(), 0.01), ReferenceFilter{std::nullopt, 0}),
        std::invalid_argument);
}
