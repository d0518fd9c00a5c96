#include "operators/synth/sites.h"

#include <Eigen/Geometry>
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

using namespace rf::synth;
using Eigen::Vector3d;

namespace {

// Where the tests and bench/register-bench.sh put scanners: rings of 8, 12 and 16 on the
// 26 × 15 m ellipse, the 8 around the temple, 9 "uneven" ones 40° apart on 27 × 15.5 m, the
// facade line and synth's default.
std::vector<Vector3d> scannerPositions() {
    std::vector<Vector3d> at;
    for (const int n : {8, 12, 16})
        for (int k = 0; k < n; ++k) {
            const double a = 2 * std::numbers::pi * (k + 0.5) / n;
            at.emplace_back(26 * std::cos(a), 15 * std::sin(a), 1.7);
        }
    for (const auto& [x, y] : std::vector<std::pair<double, double>>{
             {-24, -13}, {0, -15}, {24, -13}, {27, 0}, {24, 13}, {0, 15}, {-24, 13}, {-27, 0}})
        at.emplace_back(x, y, 1.7);
    for (int k = 0; k < 9; ++k) {
        const double u = (10 + 40 * k) * std::numbers::pi / 180;
        at.emplace_back(27 * std::cos(u), 15.5 * std::sin(u), 1.7);
    }
    for (int x = -21; x <= 21; x += 6) at.emplace_back(x, -15, 1.7);
    at.emplace_back(-20, -12, 1.7);
    return at;
}

// Points on the site's surface: the first hits of random rays from a scanner.
std::vector<Vector3d> surfacePoints(const Scene& scene, const Vector3d& from, int count) {
    std::mt19937_64 random(5);
    std::uniform_real_distribution<double> azimuth(0, 2 * std::numbers::pi), elevation(-0.6, 0.6);
    std::vector<Vector3d> points;
    while (static_cast<int>(points.size()) < count) {
        const double a = azimuth(random), e = elevation(random);
        const Vector3d d(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
        if (const auto hit = scene.intersect({from, d}, 40); hit && hit->point.z() > 0.05)
            points.push_back(hit->point);
    }
    return points;
}

} // namespace

TEST_CASE("synth's sites are the temple and its ruin, by name", "[operators][scene]") {
    REQUIRE(makeSite("temple"));
    CHECK(makeSite("temple")->cylinders().size() == Scene::makeDefault().cylinders().size());
    REQUIRE(makeSite("ruins"));
    CHECK_FALSE(makeSite("Ruins"));
    CHECK_FALSE(makeSite(""));
    CHECK(isSite("temple"));
    CHECK(isSite("ruins"));
    CHECK_FALSE(isSite("Ruins"));
    CHECK(siteNames() == "temple, ruins");
}

TEST_CASE("the ruin has 38 columns, the neighbouring building and rubble, and every scanner "
          "position of the tests and bench in free space",
          "[operators][scene]") {
    const Scene ruins = makeRuins(); // its constructor checks the layout rules
    CHECK(ruins.cylinders().size() == 38);
    CHECK(ruins.bounds().min.x() == Approx(-31));
    CHECK(ruins.bounds().max.y() == Approx(21));
    for (const Vector3d& p : scannerPositions()) {
        INFO("scanner at " << p.transpose());
        CHECK_FALSE(ruins.isInsideSolid(p));
    }
}

TEST_CASE("the temple is itself turned by 180 degrees and the ruin is not", "[operators][scene]") {
    // Surface points turned about the temple's centre: on the temple they land on its surface
    // again; on the ruin many land in the open or inside a solid.
    const Eigen::Matrix3d half = Eigen::AngleAxisd(std::numbers::pi, Vector3d::UnitZ()).toRotationMatrix();
    const auto offSurface = [&](const Scene& scene) {
        int off = 0;
        const std::vector<Vector3d> points = surfacePoints(scene, {0, -15, 1.7}, 2000);
        for (const Vector3d& p : points) off += scene.distanceToSurface(half * p) > 0.05 ? 1 : 0;
        return static_cast<double>(off) / static_cast<double>(points.size());
    };
    CHECK(offSurface(Scene::makeDefault()) < 0.02); // the block's points, its one asymmetry
    CHECK(offSurface(makeRuins()) > 0.05);
}
