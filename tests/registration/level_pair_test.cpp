#include "operators/registration/scan_registration.h"

#include "operators/range_image/range_image.h"
#include "operators/register.h"
#include "operators/registration/overlap_graph.h"
#include "operators/registration/point_samples_payload.h"
#include "tests/registration/rendered_samples.h"
#include "tests/support/image_kit.h"
#include "tests/support/operator_kit.h"
#include "tests/support/temp_dir.h"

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

namespace {

// Scanners 6 m apart along the ruin's south side, each moved by its own level motion.
struct SouthSide {
    std::vector<PointSamples> scans;
    std::vector<RigidMotion> truth;  ///< per scan: its moved frame → the world
};

SouthSide southSide() {
    const RigidMotion moves[4] = {levelMotion(0, {0, 0, 0}), levelMotion(131, {2.5, -3.1, 0}),
                                  levelMotion(-77, {-4.2, 1.3, 0}), levelMotion(205, {3.7, 4.4, 0})};
    SouthSide side;
    for (int k = 0; k < 4; ++k) {
        RenderedScan scan;
        scan.site = "ruins";
        scan.name = "s" + std::to_string(k);
        scan.scanner = {-21 + 6.0 * k, -15, 1.7};
        scan.seed = static_cast<std::uint64_t>(k + 31);
        scan.stride = 2;
        scan.normalReach = 0.3;
        side.scans.push_back(
            transformed(normalSpaceSubset(withinRange(renderedSamples(scan)), 50'000), moves[k]));
        side.truth.push_back(rigidInverse(moves[k]));
    }
    return side;
}

} // namespace

TEST_CASE("level registration aligns, from the solved poses, the overlapping pairs the search did "
          "not try, and solves again with them",
          "[registration]") {
    const SouthSide side = southSide();
    ScanRegistrationSettings settings;
    settings.initial = InitialPoses::Level;
    settings.levelPartners = 1;  // searched: s0–s1, s1–s2, s2–s3 and, around, s0–s3
    settings.closeLoops = false;
    const ScanRegistration open = registerScans(side.scans, {}, settings);
    INFO(open.failure);
    REQUIRE(open.failure.empty());
    CHECK(open.pairs.size() == 4);
    settings.closeLoops = true;
    const ScanRegistration closed = registerScans(side.scans, {}, settings);
    INFO(closed.failure);
    REQUIRE(closed.failure.empty());
    std::size_t fromPoses = 0;
    for (const PairRegistration& p : closed.pairs) {
        INFO("s" << p.target << "–s" << p.source << " " << pairStatusName(p.status));
        const bool searched = p.source - p.target == 1 || (p.target == 0 && p.source == 3);
        if (!searched) {
            CHECK(p.fromPoses);
            CHECK(p.candidates == 0);
            CHECK(p.status == PairStatus::Kept);
        }
        fromPoses += p.fromPoses;
        if (p.status == PairStatus::Kept) {
            const RigidMotion truth = rigidInverse(side.truth[p.target]) * side.truth[p.source];
            CHECK(rotationDifferenceDeg(p.icp.motion, truth) <= 0.05);
            CHECK(motionDifferenceRms(side.scans[p.source], p.icp.motion, truth) <= 0.01);
        }
    }
    // s0–s2 and s1–s3, 12 m apart, overlap; s0–s3, 18 m apart, is tried again from the poses
    // only if the search's result was not kept (here it does not converge either way).
    CHECK(fromPoses >= 2);
    CHECK(closed.pairs.size() == 6);
    for (std::size_t k = 0; k < 4; ++k) {
        const RigidMotion truth =
            rigidInverse(side.truth[closed.identityScan]) * side.truth[k];
        CHECK(motionDifferenceRms(side.scans[k], closed.poses[k], truth) <= 0.01);
    }
}

TEST_CASE("register reads the dense targets again for the pairs it aligns from the solved "
          "poses, without holding them twice",
          "[registration]") {
    const SouthSide side = southSide();
    test::TempDir dir("rfregisterloops");
    const auto aln = dir / "s.aln";
    const auto run = [&](bool withTargets) {
        Register op(test::paramsWithDefaults(
            Register::spec(), {{"aln", aln.string()},
                               {"initial", std::string("level")},
                               {"level_partners", std::int64_t{1}}}));
        StreamInfo in;
        in.name = "all";
        for (const PointSamples& scan : side.scans) {
            auto info = std::make_shared<ScanInfo>();
            info->name = scan.scan;
            in.memberNames.push_back(scan.scan);
            in.memberHeaders.push_back(info);
        }
        test::FakeContext ctx;
        // Held as bytes only, as under memory pressure: a target read again is decoded again.
        ctx.spillHeldPayloads(kPointSamplesKind, &PointSamplesPayload::decode);
        op.open(in, ctx);
        test::CollectingEmitter out;
        std::uint64_t seq = 0;
        for (const PointSamples& scan : side.scans) {
            const CellSet cells = occupiedCells(scan, RigidMotion::Identity(), 1.0);
            Chunk chunk;
            chunk.seq = seq++;
            chunk.payload = std::make_shared<const PointSamplesPayload>(scan, cells, 1.0);
            op.process(chunk, out);
            if (!withTargets) continue;
            // Its own samples as its dense target: the result must be the same as without.
            chunk.seq = seq++;
            chunk.payload = std::make_shared<const PointSamplesPayload>(scan, CellSet{}, 1.0,
                                                                        SampleRole::Target);
            op.process(chunk, out);
        }
        op.close(out);
        CHECK(out.counters["pairs"] == 6);
        CHECK(out.counters["pairs_kept_from_poses"] >= 2);
        // Each payload pushed once; the targets read in place by both passes, the closures'
        // from a lower index than the search's last.
        const std::size_t scans = side.scans.size();
        CHECK(ctx.holdCounts().buffers == 2);
        CHECK(ctx.holdCounts().pushes == static_cast<int>((withTargets ? 2 : 1) * scans));
        if (withTargets) CHECK(ctx.holdCounts().reads > static_cast<int>(scans));
        return test::readFileBytes(aln);
    };
    CHECK(run(true) == run(false));
}
