/// @file
/// @brief The synthetic scene (rays, exact surface distance, layout rules) and the scanner that
/// renders it row by row (noise, dropouts, determinism).
#include "operators/synth/scanner.h"
#include "operators/synth/scene.h"

#include <catch2/catch.hpp>
#include <oneapi/tbb/parallel_for.h>

#include <cmath>
#include <cstring>
#include <numbers>
#include <random>
#include <stdexcept>
#include <vector>

using namespace rf::synth;
using Eigen::Vector3d;

namespace {

Ray rayFrom(const Vector3d& origin, const Vector3d& towards) {
    return {origin, towards.normalized()};
}

// One box and one column on the ground, apart: every primitive hit at a known distance.
Scene makeSmallScene() {
    return Scene({Box{Vector3d(1, -1, 0), Vector3d(2, 1, 1)}}, {Cylinder{5, 0, 1.0, 0, 3}});
}

ScannerSetup smallScanner() {
    ScannerSetup s;
    s.position = Vector3d(-20, -12, 1.7);
    s.width = 3600;
    s.height = 640;
    return s;
}

std::vector<float> renderRow(const Scene& scene, const ScannerSetup& setup, std::int64_t row) {
    std::vector<float> xyz(3 * static_cast<std::size_t>(setup.width), -1.0f);
    scanRow(scene, setup, row, xyz.data());
    return xyz;
}

bool isZeroPixel(const float* p) {
    static const float kZero[3] = {0.0f, 0.0f, 0.0f};
    return std::memcmp(p, kZero, sizeof kZero) == 0;
}

double elevationDeg(const ScannerSetup& s, std::int64_t row) {
    return s.verticalFovDeg / 2 - (static_cast<double>(row) + 0.5) / s.height * s.verticalFovDeg;
}

} // namespace

TEST_CASE("a ray meets the ground where its descent reaches z = 0", "[operators][scene]") {
    const Scene scene = makeSmallScene();
    const auto hit = scene.intersect(rayFrom(Vector3d(0, -5, 2), Vector3d(-1, 0, -1)), 40);
    REQUIRE(hit);
    CHECK(hit->distanceM == Approx(2 * std::sqrt(2.0)));
    CHECK(hit->point.isApprox(Vector3d(-2, -5, 0), 1e-12));
    CHECK(hit->normal == Vector3d(0, 0, 1));
}

TEST_CASE("a ray meets a box face at the analytic distance with the face's outward normal",
          "[operators][scene]") {
    const Scene scene = makeSmallScene();
    const auto side = scene.intersect(rayFrom(Vector3d(-3, 0, 0.5), Vector3d(1, 0, 0)), 40);
    REQUIRE(side);
    CHECK(side->distanceM == Approx(4));
    CHECK(side->normal == Vector3d(-1, 0, 0));
    const auto top = scene.intersect(rayFrom(Vector3d(1.5, 0.2, 5), Vector3d(0, 0, -1)), 40);
    REQUIRE(top);
    CHECK(top->distanceM == Approx(4));
    CHECK(top->normal == Vector3d(0, 0, 1));
    const auto back = scene.intersect(rayFrom(Vector3d(1.5, 4, 0.5), Vector3d(0, -1, 0)), 40);
    REQUIRE(back);
    CHECK(back->distanceM == Approx(3));
    CHECK(back->normal == Vector3d(0, 1, 0));
}

TEST_CASE("a ray meets a column's side and cap at the analytic distances", "[operators][scene]") {
    const Scene scene = makeSmallScene();
    // Passing 0.6 m off the axis, the side is met 0.8 m before the centre line.
    const auto side = scene.intersect(rayFrom(Vector3d(3, 0.6, 2), Vector3d(1, 0, 0)), 40);
    REQUIRE(side);
    CHECK(side->distanceM == Approx(2 - 0.8));
    CHECK(side->point.isApprox(Vector3d(4.2, 0.6, 2), 1e-12));
    CHECK(side->normal.isApprox(Vector3d(-0.8, 0.6, 0), 1e-12));
    const auto cap = scene.intersect(rayFrom(Vector3d(5.3, 0.2, 10), Vector3d(0, 0, -1)), 40);
    REQUIRE(cap);
    CHECK(cap->distanceM == Approx(7));
    CHECK(cap->normal == Vector3d(0, 0, 1));
    // Just past the rim it falls to the ground instead.
    const auto past = scene.intersect(rayFrom(Vector3d(6.01, 0, 10), Vector3d(0, 0, -1)), 40);
    REQUIRE(past);
    CHECK(past->distanceM == Approx(10));
}

TEST_CASE("the nearest of several solids on a ray is reported, within max range inclusive",
          "[operators][scene]") {
    const Scene scene = makeSmallScene();
    const Ray ray = rayFrom(Vector3d(-3, 0, 0.5), Vector3d(1, 0, 0)); // box at 4 m, column at 7 m
    CHECK(scene.intersect(ray, 40)->distanceM == Approx(4));
    CHECK(scene.intersect(ray, 4.0));
    CHECK_FALSE(scene.intersect(ray, 3.99));
}

TEST_CASE("rays into the sky give no return", "[operators][scene]") {
    const Scene scene = Scene::makeDefault();
    const Vector3d scanner(-20, -12, 1.7);
    CHECK_FALSE(scene.intersect({scanner, Vector3d(0, 0, 1)}, 1000));
    // 60° up, the ray is above the 9.5 m column tops before it is over the platform.
    for (int k = 0; k < 360; ++k) {
        const double az = k * std::numbers::pi / 180, el = std::numbers::pi / 3;
        const Vector3d d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
        CHECK_FALSE(scene.intersect({scanner, d}, 1000));
    }
}

TEST_CASE("the ray grid finds the same hits as testing every solid one by one",
          "[operators][scene]") {
    const Scene scene = Scene::makeDefault();
    // Reference: one scene per solid (each with the ground); the nearest of their hits.
    std::vector<Scene> single;
    for (const Box& b : scene.boxes())
        single.emplace_back(std::vector<Box>{b}, std::vector<Cylinder>{});
    for (const Cylinder& c : scene.cylinders())
        single.emplace_back(std::vector<Box>{}, std::vector<Cylinder>{c});
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> x(-30, 30), y(-25, 20), z(0.1, 12), dir(-1, 1);
    int hits = 0;
    for (int n = 0; n < 3000; ++n) {
        const Vector3d origin(x(rng), y(rng), z(rng));
        if (scene.isInsideSolid(origin)) continue;
        const Ray ray = rayFrom(origin, Vector3d(dir(rng), dir(rng), dir(rng)));
        std::optional<double> nearest;
        for (const Scene& s : single) {
            if (const auto h = s.intersect(ray, 40); h && (!nearest || h->distanceM < *nearest))
                nearest = h->distanceM;
        }
        const auto hit = scene.intersect(ray, 40);
        REQUIRE(hit.has_value() == nearest.has_value());
        if (hit) {
            ++hits;
            REQUIRE(hit->distanceM == Approx(*nearest).margin(1e-9));
            REQUIRE(scene.distanceToSurface(hit->point) < 1e-9);
        }
    }
    CHECK(hits > 1000);
}

TEST_CASE("distance to the surface is exact at known points outside the solids",
          "[operators][scene]") {
    const Scene scene = Scene::makeDefault();
    // Block x [-13, -11], y [-15, -13.5], z [0, 1.2]; column at (-16, -7), r 0.8, z [1.5, 9.5].
    CHECK(scene.distanceToSurface(Vector3d(30, 30, 2.5)) == Approx(2.5));
    CHECK(scene.distanceToSurface(Vector3d(-12, -14.25, 1.2)) == 0);
    CHECK(scene.distanceToSurface(Vector3d(-12, -14.25, 1.5)) == Approx(0.3));
    CHECK(scene.distanceToSurface(Vector3d(-13.2, -15.2, 1.3)) == Approx(0.3)); // at a corner
    CHECK(scene.distanceToSurface(Vector3d(-16.0 - 0.8 - 0.25, -7, 5)) == Approx(0.25));
    CHECK(scene.distanceToSurface(Vector3d(-16, -7, 9.9)) == Approx(0.4));
}

TEST_CASE("distance from inside a solid is to the nearest free space, not to buried faces",
          "[operators][scene]") {
    const Scene scene = Scene::makeDefault();
    CHECK(scene.distanceToSurface(Vector3d(-16.0 - 0.7, -7, 5)) == Approx(0.1)); // column side
    CHECK(scene.distanceToSurface(Vector3d(-16, -7, 9.4)) == Approx(0.1));       // column top
    CHECK(scene.distanceToSurface(Vector3d(30, 30, -0.4)) == Approx(0.4));       // open ground
    // In the top step under a column's centre: its cap on the step is buried; the nearest free
    // space is the step's top face just beyond the column's rim.
    CHECK(scene.distanceToSurface(Vector3d(-16, -7, 1.45)) == Approx(std::hypot(0.8, 0.05)));
    // In the middle step under the top step, and in the ground under the platform: straight up
    // through the solids above to the open top of the platform.
    CHECK(scene.distanceToSurface(Vector3d(0, 0, 0.9)) == Approx(0.6));
    CHECK(scene.distanceToSurface(Vector3d(0, 0, -0.2)) == Approx(1.7));
    // In the ground under the block's edge: to the edge where block and ground meet.
    CHECK(scene.distanceToSurface(Vector3d(-12.9, -14.25, -0.1)) == Approx(std::hypot(0.1, 0.1)));
}

TEST_CASE("distance to the surface is a radius that free space and solids respect",
          "[operators][scene]") {
    const Scene scene = Scene::makeDefault();
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> x(-20, 20), y(-17, 11), z(-0.5, 10), unit(-1, 1);
    int inside = 0;
    for (int n = 0; n < 1000; ++n) {
        const Vector3d p(x(rng), y(rng), z(rng));
        const double d = scene.distanceToSurface(p);
        const bool pInside = scene.isInsideSolid(p);
        inside += pInside;
        for (int k = 0; k < 20; ++k) {
            const Vector3d dir = Vector3d(unit(rng), unit(rng), unit(rng)).normalized();
            // Everything strictly within the radius is on p's side of the surface...
            REQUIRE(scene.isInsideSolid(p + 0.999 * d * dir) == pInside);
            // ...and from free space, no ray meets the surface sooner.
            if (!pInside) {
                if (const auto hit = scene.intersect({p, dir}, 100))
                    REQUIRE(hit->distanceM >= d - 1e-9);
            }
            // 1-Lipschitz, as any distance function is.
            const Vector3d q = p + 0.05 * dir;
            REQUIRE(std::abs(scene.distanceToSurface(q) - d) <= 0.05 + 1e-6);
        }
    }
    CHECK(inside > 100);
}

TEST_CASE("points in solids and in free space are told apart", "[operators][scene]") {
    const Scene scene = Scene::makeDefault();
    CHECK(scene.isInsideSolid(Vector3d(0, 0, 0)));       // buried under the platform
    CHECK(scene.isInsideSolid(Vector3d(50, 50, -0.01))); // the ground
    CHECK(scene.isInsideSolid(Vector3d(-16, -7, 9.5)));  // a column's top cap (closed solids)
    CHECK(scene.isInsideSolid(Vector3d(0, 4.3, 7)));     // a cella wall
    CHECK_FALSE(scene.isInsideSolid(Vector3d(0, 0, 1.51)));
    CHECK_FALSE(scene.isInsideSolid(Vector3d(-20, -12, 1.7)));
    CHECK(scene.bounds().min.isApprox(Vector3d(-18, -15, 0)));
    CHECK(scene.bounds().max.isApprox(Vector3d(18, 9, 9.5)));
}

TEST_CASE("scene layouts that would make buried faces ambiguous are rejected",
          "[operators][scene]") {
    const Box base{Vector3d(0, 0, 0), Vector3d(4, 4, 1)};
    CHECK_NOTHROW(Scene({base, Box{Vector3d(1, 1, 1), Vector3d(3, 3, 2)}}, {}));
    CHECK_NOTHROW(Scene({base}, {Cylinder{2, 2, 1, 1, 5}}));
    CHECK_THROWS_WITH(Scene({base, Box{Vector3d(3, 3, 0.5), Vector3d(5, 5, 2)}}, {}),
                      Catch::Contains("box 0 and box 1 share interior points"));
    CHECK_THROWS_WITH(Scene({base, Box{Vector3d(3, 3, 1), Vector3d(5, 5, 2)}}, {}),
                      Catch::Contains("box 0 and box 1 touch"));
    CHECK_THROWS_WITH(Scene({base}, {Cylinder{3.5, 2, 1, 1, 5}}),
                      Catch::Contains("box 0 and cylinder 0 touch"));
    CHECK_THROWS_WITH(Scene({base}, {Cylinder{5, 2, 1, 0, 1}}),
                      Catch::Contains("box 0 and cylinder 0 touch"));
    CHECK_THROWS_WITH(Scene({Box{Vector3d(0, 0, -1), Vector3d(1, 1, 1)}}, {}),
                      Catch::Contains("min z >= 0"));
    CHECK_THROWS_AS(Scene({}, {Cylinder{0, 0, 1, 0, 1}, Cylinder{1.5, 0, 1, 0.5, 2}}),
                    std::invalid_argument);
}

TEST_CASE("scanned returns lie on their rays within six sigma of the true surface",
          "[operators][scanner]") {
    const Scene scene = Scene::makeDefault();
    const ScannerSetup setup = smallScanner();
    std::int64_t returns = 0;
    for (const std::int64_t row : {0, 50, 200, 320, 450, 639}) {
        const std::vector<float> xyz = renderRow(scene, setup, row);
        for (std::int64_t i = 0; i < setup.width; ++i) {
            const float* p = &xyz[static_cast<std::size_t>(3 * i)];
            const Vector3d dir = pixelDirection(setup, row, i);
            const auto hit = scene.intersect({setup.position, dir}, setup.maxRangeM);
            if (isZeroPixel(p)) continue;
            REQUIRE(hit);
            ++returns;
            const Vector3d point(p[0], p[1], p[2]);
            const double sigma = noiseSigmaM(setup, hit->distanceM);
            const double rangeM = (point - setup.position).norm();
            REQUIRE(std::abs(rangeM - hit->distanceM) <= 6 * sigma);
            REQUIRE((point - setup.position - rangeM * dir).norm() < 1e-5); // float32 rounding
            REQUIRE(scene.distanceToSurface(point) <= 6 * sigma + 1e-5);
        }
    }
    CHECK(returns > 6000);
}

TEST_CASE("range noise is Gaussian with the configured, range-dependent sigma",
          "[operators][scanner]") {
    const Scene scene = Scene::makeDefault();
    const ScannerSetup setup = smallScanner();
    double sum = 0, sumSquares = 0;
    int n = 0;
    for (std::int64_t row = 300; row < 640; row += 20) {
        const std::vector<float> xyz = renderRow(scene, setup, row);
        for (std::int64_t i = 0; i < setup.width; ++i) {
            const float* p = &xyz[static_cast<std::size_t>(3 * i)];
            if (isZeroPixel(p)) continue;
            const auto hit = scene.intersect({setup.position, pixelDirection(setup, row, i)}, 40);
            const double z =
                ((Vector3d(p[0], p[1], p[2]) - setup.position).norm() - hit->distanceM) /
                noiseSigmaM(setup, hit->distanceM);
            sum += z;
            sumSquares += z * z;
            ++n;
        }
    }
    REQUIRE(n > 20000);
    const double mean = sum / n;
    CHECK(std::abs(mean) < 0.03);
    CHECK(std::sqrt(sumSquares / n - mean * mean) == Approx(1.0).margin(0.03));
    CHECK(noiseSigmaM(setup, 0) == Approx(0.005));
    CHECK(noiseSigmaM(setup, 20) == Approx(0.0175));
    CHECK(noiseSigmaM(setup, 40) == Approx(0.03));
}

TEST_CASE(
    "a row is bit-identical however often, in whatever order and on whatever thread it is made",
    "[operators][scanner]") {
    const Scene scene = Scene::makeDefault();
    const ScannerSetup setup = smallScanner();
    const std::vector<float> first = renderRow(scene, setup, 400);
    (void)renderRow(scene, setup, 12);
    CHECK(renderRow(scene, setup, 400) == first);

    constexpr int kRows = 16;
    std::vector<std::vector<float>> sequential, parallel(kRows);
    for (int r = 0; r < kRows; ++r) sequential.push_back(renderRow(scene, setup, 390 + r));
    tbb::parallel_for(0, kRows, [&](int r) {
        parallel[static_cast<std::size_t>(kRows - 1 - r)] =
            renderRow(scene, setup, 390 + kRows - 1 - r);
    });
    for (int r = 0; r < kRows; ++r) {
        const auto at = static_cast<std::size_t>(r);
        REQUIRE(std::memcmp(sequential[at].data(), parallel[at].data(),
                            sequential[at].size() * sizeof(float)) == 0);
    }

    ScannerSetup otherSeed = setup;
    otherSeed.seed = 2;
    CHECK(renderRow(scene, otherSeed, 400) != first);
}

TEST_CASE("no-return pixels are exactly (0,0,0) and the return count says how many are not",
          "[operators][scanner]") {
    const Scene scene = Scene::makeDefault();
    ScannerSetup setup = smallScanner();
    setup.dropoutFraction = 0;
    for (const std::int64_t row : {0, 100, 330, 600}) {
        std::vector<float> xyz(3 * static_cast<std::size_t>(setup.width), -1.0f);
        const std::int64_t returns = scanRow(scene, setup, row, xyz.data());
        std::int64_t zero = 0, hits = 0;
        for (std::int64_t i = 0; i < setup.width; ++i) {
            const float* p = &xyz[static_cast<std::size_t>(3 * i)];
            zero += isZeroPixel(p);
            hits +=
                scene.intersect({setup.position, pixelDirection(setup, row, i)}, 40).has_value();
            REQUIRE((isZeroPixel(p) || (p[0] != 0 || p[1] != 0 || p[2] != 0)));
        }
        CHECK(returns == setup.width - zero);
        CHECK(returns == hits); // without dropout, every hit is a return
    }
}

TEST_CASE("dropouts remove the configured fraction of returns and leave the rest untouched",
          "[operators][scanner]") {
    const Scene scene = Scene::makeDefault();
    ScannerSetup full = smallScanner();
    full.dropoutFraction = 0;
    for (const double fraction : {0.2, 0.003}) {
        ScannerSetup lossy = full;
        lossy.dropoutFraction = fraction;
        std::int64_t candidates = 0, dropped = 0;
        for (std::int64_t row = 320; row < 640; row += 16) {
            const std::vector<float> a = renderRow(scene, full, row),
                                     b = renderRow(scene, lossy, row);
            for (std::size_t i = 0; i < a.size(); i += 3) {
                if (isZeroPixel(&a[i])) {
                    REQUIRE(isZeroPixel(&b[i]));
                    continue;
                }
                ++candidates;
                if (isZeroPixel(&b[i]))
                    ++dropped;
                else
                    REQUIRE(std::memcmp(&a[i], &b[i], 3 * sizeof(float)) == 0);
            }
        }
        REQUIRE(candidates > 50000);
        const double expected = fraction * static_cast<double>(candidates);
        // Five binomial standard deviations.
        CHECK(std::abs(static_cast<double>(dropped) - expected) <=
              5 * std::sqrt(expected * (1 - fraction)));
    }
}

TEST_CASE("above the horizon and beyond max range the scanner sees nothing",
          "[operators][scanner]") {
    const Scene scene = Scene::makeDefault();
    ScannerSetup setup = smallScanner();
    setup.position = Vector3d(300, 300, 1.7); // the temple is far out of range
    setup.dropoutFraction = 0;
    const double groundLimitDeg = -std::asin(1.7 / setup.maxRangeM) * 180 / std::numbers::pi;
    int skyRows = 0, farRows = 0, groundRows = 0;
    for (std::int64_t row = 0; row < setup.height; row += 16) {
        const double el = elevationDeg(setup, row);
        if (std::abs(el - groundLimitDeg) < 0.2) continue; // rows where range runs out mid-row
        const std::vector<float> xyz = renderRow(scene, setup, row);
        for (std::size_t i = 0; i < xyz.size(); i += 3) {
            if (el > groundLimitDeg) {
                REQUIRE(isZeroPixel(&xyz[i]));
            } else {
                REQUIRE_FALSE(isZeroPixel(&xyz[i]));
                REQUIRE(std::abs(xyz[i + 2]) < 6 * setup.maxNoiseM);
            }
        }
        (el > 0 ? skyRows : el > groundLimitDeg ? farRows : groundRows) += 1;
    }
    CHECK(skyRows > 10);
    CHECK(farRows > 0);
    CHECK(groundRows > 10);
}

TEST_CASE("pixel directions follow the documented azimuth and elevation", "[operators][scanner]") {
    ScannerSetup setup = smallScanner();
    const Vector3d topFirst = pixelDirection(setup, 0, 0);
    CHECK(std::asin(topFirst.z()) * 180 / std::numbers::pi == Approx(37.25 - 74.5 / 640 / 2));
    CHECK(std::atan2(topFirst.y(), topFirst.x()) * 180 / std::numbers::pi == Approx(0.05));
    const Vector3d bottomQuarter = pixelDirection(setup, 639, 900);
    CHECK(std::asin(bottomQuarter.z()) * 180 / std::numbers::pi == Approx(-37.25 + 74.5 / 640 / 2));
    CHECK(std::atan2(bottomQuarter.y(), bottomQuarter.x()) * 180 / std::numbers::pi ==
          Approx(90.05));
    CHECK(bottomQuarter.norm() == Approx(1.0));
}

TEST_CASE("a bad scanner setup or row is rejected with the field named", "[operators][scanner]") {
    const Scene scene = Scene::makeDefault();
    ScannerSetup setup = smallScanner();
    std::vector<float> xyz(3 * static_cast<std::size_t>(setup.width));
    CHECK_THROWS_WITH(scanRow(scene, setup, 640, xyz.data()),
                      Catch::Contains("row 640 is outside [0, 640)"));
    CHECK_THROWS_WITH(scanRow(scene, setup, -1, xyz.data()), Catch::Contains("row -1"));
    setup.dropoutFraction = 1.5;
    CHECK_THROWS_WITH(checkScannerSetup(setup), Catch::Contains("dropoutFraction"));
    setup = smallScanner();
    setup.maxNoiseM = 0.001;
    CHECK_THROWS_WITH(checkScannerSetup(setup), Catch::Contains("minNoiseM <= maxNoiseM"));
    setup = smallScanner();
    setup.width = 0;
    CHECK_THROWS_WITH(checkScannerSetup(setup), Catch::Contains("width must be >= 1"));
}
