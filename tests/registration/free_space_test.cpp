#include "operators/registration/free_space.h"

#include "tests/registration/rendered_samples.h"

#include <catch2/catch.hpp>

#include <stdexcept>

using namespace rf;
using namespace rf::test;

namespace {

// A wall x = 10 facing a scanner at the origin: a grid of samples with normals (-1, 0, 0).
PointSamples wall(double x) {
    PointSamples s;
    s.scan = "wall";
    for (int i = -20; i <= 20; ++i)
        for (int j = -10; j <= 10; ++j) {
            s.points.emplace_back(static_cast<float>(x), 0.25f * static_cast<float>(i),
                                  0.25f * static_cast<float>(j));
            s.normals.emplace_back(-1.0f, 0.0f, 0.0f);
        }
    return s;
}

PointSamples pointsAt(const std::vector<Eigen::Vector3f>& at, const Eigen::Vector3f& normal) {
    PointSamples s;
    s.scan = "points";
    for (const Eigen::Vector3f& p : at) {
        s.points.push_back(p);
        s.normals.push_back(normal);
    }
    return s;
}

} // namespace

TEST_CASE("free space: a point before a seen wall violates it, one behind it or beside it does "
          "not, and a grazing one is not tested",
          "[registration]") {
    const FreeSpacePanorama seen(wall(10));
    const Eigen::Vector3f facing(-1, 0, 0);
    // 5 m before the wall, on the wall, 3 m behind it.
    const FreeSpaceTally before = seen.test(pointsAt({{5, 0.1f, 0.1f}}, facing), RigidMotion::Identity());
    CHECK(before.tested == 1);
    CHECK(before.violations == 1);
    const FreeSpaceTally on = seen.test(pointsAt({{10, 1, 1}, {13, 0, 0}}, facing), RigidMotion::Identity());
    CHECK(on.tested == 2);
    CHECK(on.violations == 0);
    // Off to the side, where no ray of the scanner returned: nothing is claimed.
    CHECK(seen.test(pointsAt({{0, 8, 0}}, {0, -1, 0}), RigidMotion::Identity()).tested == 0);
    // A surface seen edge-on from the scanner (its normal across the ray) is not tested.
    CHECK(seen.test(pointsAt({{5, 0, 0}}, {0, 1, 0}), RigidMotion::Identity()).tested == 0);
    // The motion applies: the wall's own samples moved 4 m towards the scanner violate it.
    RigidMotion towards = RigidMotion::Identity();
    towards(0, 3) = -4;
    const FreeSpaceTally moved = seen.test(wall(10), towards);
    CHECK(moved.tested > 0);
    CHECK(moved.fraction() == Approx(1.0));
}

TEST_CASE("free space: settings out of range are refused", "[registration]") {
    FreeSpaceSettings bad;
    bad.binDeg = 0;
    CHECK_THROWS_AS(FreeSpacePanorama(wall(10), bad), std::invalid_argument);
    bad = FreeSpaceSettings{};
    bad.maxIncidenceDeg = 95;
    CHECK_THROWS_AS(FreeSpacePanorama(wall(10), bad), std::invalid_argument);
    bad = FreeSpaceSettings{};
    bad.marginM = -1;
    CHECK_THROWS_AS(FreeSpacePanorama(wall(10), bad), std::invalid_argument);
}

TEST_CASE("free space tells the ruin's true pose from a shift by the colonnade's pitch and a "
          "quarter turn",
          "[registration]") {
    RenderedScan a;
    a.site = "ruins";
    a.name = "a";
    a.scanner = {-9.2, -14.6, 1.7};
    a.seed = 1;
    RenderedScan b = a;
    b.name = "b";
    b.scanner = {9.2, -14.6, 1.7};
    b.seed = 2;
    const PointSamples target = withinRange(renderedSamples(a));
    const PointSamples source = withinRange(renderedSamples(b));
    const FreeSpacePanorama targetSpace(target), sourceSpace(source);
    const auto violation = [&](const RigidMotion& m) {
        return std::max(targetSpace.test(source, m).fraction(),
                        sourceSpace.test(target, rigidInverse(m)).fraction());
    };
    const double truth = violation(RigidMotion::Identity());
    const double shifted = violation(levelMotion(0, {4, 0, 0}));
    // The wrong poses the level search finds put both scanners together, so their dense near
    // ground agrees: b turned by 90° about its scanner and set down on a's.
    const Eigen::Vector3d at(-9.2, -14.6, 0), from(9.2, -14.6, 0);
    const RigidMotion turn = levelMotion(90, {0, 0, 0});
    const RigidMotion turned =
        levelMotion(0, at) * turn * levelMotion(0, -from);
    const double turnedViolation = violation(turned);
    INFO("truth " << truth << ", shifted by 4 m " << shifted << ", turned " << turnedViolation);
    CHECK(truth <= 0.02);
    CHECK(shifted >= 0.05);
    CHECK(turnedViolation >= 0.05);
}
