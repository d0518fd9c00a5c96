#include "operators/registration/scan_registration.h"

#include "operators/registration/overlap_graph.h"
#include "tests/registration/rendered_samples.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>
#include <string>

using namespace rf;
using namespace rf::test;

namespace {

// Scanners 40° apart on the 27 × 15.5 m ellipse around the ruin, as bench/register-bench.sh's
// `uneven` layout: k-th at 10° + 40° k.
PointSamples ruinScan(int k, int width = 1800, int height = 320) {
    const double a = (10.0 + 40.0 * k) * std::numbers::pi / 180;
    RenderedScan scan;
    scan.site = "ruins";
    scan.name = "s" + std::to_string(k);
    scan.scanner = {27 * std::cos(a), 15.5 * std::sin(a), 1.7};
    scan.seed = static_cast<std::uint64_t>(k + 1);
    scan.width = width;
    scan.height = height;
    scan.stride = 2;
    scan.normalReach = 0.3;
    return normalSpaceSubset(withinRange(renderedSamples(scan)), 50'000);
}

struct LevelPair {
    PairRegistration pair;
    std::vector<LevelTrial> trials;
    RigidMotion truth;
};

LevelPair alignMoved(int targetScan, int sourceScan, const RigidMotion& displacement,
                     int width = 1800, int height = 320) {
    const PointSamples target = ruinScan(targetScan, width, height);
    const PointSamples source = transformed(ruinScan(sourceScan, width, height), displacement);
    ScanRegistrationSettings settings;
    settings.initial = InitialPoses::Level;
    const PointIndex index(target);
    LevelPair r;
    r.truth = rigidInverse(displacement);
    r.pair = alignLevelPair(index, target, source,
                            occupiedCells(target, RigidMotion::Identity(), settings.overlapCell),
                            occupiedCells(source, RigidMotion::Identity(), settings.overlapCell),
                            settings, &r.trials);
    return r;
}

} // namespace

TEST_CASE("a level pair of the ruin 40 degrees apart is found from a yaw of 113 degrees and "
          "5 m, and judged by free space",
          "[registration]") {
    const LevelPair r = alignMoved(4, 5, levelMotion(-113, {0.1, -4.8, 0}));
    REQUIRE(r.pair.status == PairStatus::Kept);
    CHECK(r.pair.freeSpaceViolation <= 0.01);
    CHECK(rotationDifferenceDeg(r.pair.icp.motion, r.truth) <= 0.02);
    const PointSamples moved = transformed(ruinScan(5), levelMotion(-113, {0.1, -4.8, 0}));
    CHECK(motionDifferenceRms(moved, r.pair.icp.motion, r.truth) <= 0.005);
    // The refined candidates: the levelRefined least violating, in that order where they start.
    REQUIRE(r.trials.size() == static_cast<std::size_t>(ScanRegistrationSettings{}.levelRefined));
    for (std::size_t k = 1; k < r.trials.size(); ++k)
        if (r.trials[k - 1].startAgreement >= 0.05 && r.trials[k].startAgreement >= 0.05)
            CHECK(r.trials[k - 1].startViolation <= r.trials[k].startViolation);
}

TEST_CASE("a level pair of the ruin whose right candidate starts 3.6 degrees and 0.8 m off is "
          "screened in, refined and kept",
          "[registration]") {
    // bench/registration_pairs_main.cpp --level --site ruins ... --width 3600 --height 640, its
    // pair s7-s8, with its motion. With the result's free-space margins at the screening, the right candidate
    // ranked behind quarter turns and was never refined; a quarter turn converged, was refused,
    // and the pair was lost (bench/RESULTS.md, issue 13, session 15).
    const RigidMotion displacement = rigidInverse(levelMotion(17.6008, {0.9230, -2.9495, 0}));
    const LevelPair r = alignMoved(7, 8, displacement, 3600, 640);
    const double degrees = rotationDifferenceDeg(r.pair.icp.motion, r.truth);
    INFO(pairStatusName(r.pair.status) << ", " << degrees << " deg off; free-space violation "
                                       << r.pair.freeSpaceViolation);
    REQUIRE(r.pair.status == PairStatus::Kept);
    CHECK(degrees <= 0.05);
    const PointSamples moved = transformed(ruinScan(8, 3600, 640), displacement);
    CHECK(motionDifferenceRms(moved, r.pair.icp.motion, r.truth) <= 0.01);
    CHECK(r.pair.freeSpaceViolation <= 0.005);
}

TEST_CASE("a level pair of the ruin that ends wrong is not kept", "[registration]") {
    // s5 sees the west end, s6 the south side. From this yaw and offset (bench/
    // registration_pairs_main.cpp --level --site ruins, its pair s5-s6) the search has no right
    // candidate, and a quarter turn matches one side onto the other with 29 % of the source as
    // inliers and converges; it puts columns where the other scan saw through. Whatever the
    // search finds, a pose off the truth must not be kept.
    const LevelPair r = alignMoved(5, 6, rigidInverse(levelMotion(165.83, {1.94, 0.69, 0})));
    const double degrees = rotationDifferenceDeg(r.pair.icp.motion, r.truth);
    const double metres =
        (r.pair.icp.motion.topRightCorner<3, 1>() - r.truth.topRightCorner<3, 1>()).norm();
    INFO(pairStatusName(r.pair.status) << ", " << degrees << " deg, " << metres
                                       << " m off; free-space violation "
                                       << r.pair.freeSpaceViolation);
    if (degrees > 0.5 || metres > 0.1) CHECK(r.pair.status != PairStatus::Kept);
    if (r.pair.status == PairStatus::FreeSpaceConflict)
        CHECK(r.pair.freeSpaceViolation > ScanRegistrationSettings{}.maxFreeSpaceViolation);
    // Here it ends wrong (the case the gate is for): if the search improves, pick another.
    CHECK(degrees > 0.5);
}

TEST_CASE("register names the level pairs it refused for free space when the scans split",
          "[registration]") {
    std::vector<PointSamples> scans{ruinScan(5),
                                    transformed(ruinScan(6), rigidInverse(levelMotion(
                                                                 165.83, {1.94, 0.69, 0})))};
    ScanRegistrationSettings settings;
    settings.initial = InitialPoses::Level;
    const ScanRegistration r = registerScans(scans, {}, settings);
    REQUIRE(r.pairs.size() == 1);
    REQUIRE(r.pairs[0].status == PairStatus::FreeSpaceConflict);
    CHECK_THAT(r.failure, Catch::Contains("{s5} and {s6}") &&
                              Catch::Contains("the pairs s5–s6 converged but were refused") &&
                              Catch::Contains("where the other scan saw through") &&
                              Catch::Contains("0.01"));
}
