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

TEST_CASE("free space: a column sampled more sparsely than the bins is claimed around its "
          "samples, and a point agrees only with its own bin",
          "[registration]") {
    // A column 6 m out before the wall, with samples at elevations 0° and 2.9° only: the bin at
    // 1.2° between them holds the wall's sample at 10 m alone. Another scan's sample on the
    // column there lies where this scan saw through only if its bin is read alone.
    PointSamples seen = wall(10);
    for (Eigen::Vector3f& p : seen.points) p.y() += 0.05f; // off the bins' edge at azimuth 0
    for (const float z : {0.0f, 0.3f}) {
        seen.points.emplace_back(6.0f, 0.05f, z);
        seen.normals.emplace_back(-1.0f, 0.0f, 0.0f);
    }
    const PointSamples onColumn = pointsAt({{6.0f, 0.05f, 0.13f}}, {-1, 0, 0});
    FreeSpaceSettings alone;
    alone.neighbourBins = 0;
    const FreeSpaceTally readAlone = FreeSpacePanorama(seen, alone).test(onColumn, RigidMotion::Identity());
    CHECK(readAlone.tested == 1);
    CHECK(readAlone.violations == 1);
    const FreeSpaceTally readAround = FreeSpacePanorama(seen).test(onColumn, RigidMotion::Identity());
    CHECK(readAround.tested == 1);
    CHECK(readAround.violations == 0);
    // Its own bin saw the wall: the column point does not agree with what that bin saw.
    CHECK(readAround.agreements == 0);
    // On the wall in that bin: an agreement; and a wall moved 4 m out still violates.
    CHECK(FreeSpacePanorama(seen).test(pointsAt({{10.0f, 0.05f, 0.2f}}, {-1, 0, 0}),
                                       RigidMotion::Identity()).agreements == 1);
    RigidMotion towards = RigidMotion::Identity();
    towards(0, 3) = -4;
    CHECK(FreeSpacePanorama(seen).test(wall(10), towards).fraction() >= 0.9);
}

TEST_CASE("free space: samples near their own scanner neither claim nor are tested",
          "[registration]") {
    // Within minOwnRangeM (5 m) of its scanner a sample's normal is range noise: it claims
    // nothing in its scan's panorama and is not tested against another's.
    PointSamples seen = wall(10);
    seen.points.emplace_back(3.0f, 0.0f, 0.0f);
    seen.normals.emplace_back(-1.0f, 0.0f, 0.0f);
    const PointSamples between = pointsAt({{6.0f, 0.0f, 0.0f}}, {-1, 0, 0});
    const FreeSpaceTally claimedByWall = FreeSpacePanorama(seen).test(between, RigidMotion::Identity());
    CHECK(claimedByWall.tested == 1);
    CHECK(claimedByWall.violations == 1); // the wall's 10 m claims the bin, not the 3 m sample
    FreeSpaceSettings everyRange;
    everyRange.minOwnRangeM = 0;
    const FreeSpaceTally claimedNear =
        FreeSpacePanorama(seen, everyRange).test(between, RigidMotion::Identity());
    CHECK(claimedNear.tested == 1);
    CHECK(claimedNear.violations == 0);
    // A point 4 m from its own scanner (pointsAt's, at the origin) is not tested.
    const PointSamples near = pointsAt({{4.0f, 0.0f, 0.0f}}, {-1, 0, 0});
    CHECK(FreeSpacePanorama(wall(10)).test(near, RigidMotion::Identity()).tested == 0);
    CHECK(FreeSpacePanorama(wall(10), everyRange).test(near, RigidMotion::Identity()).violations == 1);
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
    bad = FreeSpaceSettings{};
    bad.neighbourBins = -1;
    CHECK_THROWS_AS(FreeSpacePanorama(wall(10), bad), std::invalid_argument);
    bad = FreeSpaceSettings{};
    bad.minOwnRangeM = -1;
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
    // Against the pair's gate (ScanRegistrationSettings::maxFreeSpaceViolation, 0.01): the
    // truth well below it, the wrong poses 3 times above it and more.
    CHECK(truth <= 0.002);
    CHECK(shifted >= 0.03);
    CHECK(turnedViolation >= 0.05);
}
