#include "operators/registration/level_alignment.h"

#include "operators/registration/icp.h"
#include "tests/registration/rendered_samples.h"

#include <Eigen/LU>
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

using namespace rf;
using namespace rf::test;

namespace {

struct LevelRecovery {
    std::optional<IcpResult> best;
    std::size_t candidates = 0;
    double errorM = 0;
    double rotationErrorDeg = 0;
};

// ICP from every candidate, the converged result with the largest inlier fraction (then the
// smaller RMS) wins: enough for scanners 5 m apart. Registration itself also weighs free space
// (free_space_test.cpp, register_graph_test.cpp).
std::optional<IcpResult> bestRefinement(const PointIndex& target, const PointSamples& source,
                                        const std::vector<LevelCandidate>& candidates) {
    std::optional<IcpResult> best;
    for (const LevelCandidate& candidate : candidates) {
        const IcpResult r = alignPointToPlane(target, source, candidate.motion, IcpSettings{});
        if (!r.converged) continue;
        if (!best || r.inlierFraction > best->inlierFraction ||
            (r.inlierFraction == best->inlierFraction && r.rmsAfter < best->rmsAfter))
            best = r;
    }
    return best;
}

LevelRecovery recoverLevel(const PointSamples& target, const PointIndex& index,
                           const PointSamples& world, const RigidMotion& displacement) {
    const PointSamples source = transformed(world, displacement);
    const RigidMotion truth = displacement.inverse();
    LevelRecovery r;
    const std::vector<LevelCandidate> candidates =
        levelAlignmentCandidates(target, source, LevelAlignmentSettings{});
    r.candidates = candidates.size();
    r.best = bestRefinement(index, source, candidates);
    if (r.best) {
        r.errorM = motionDifferenceRms(source, r.best->motion, truth);
        r.rotationErrorDeg = rotationDifferenceDeg(r.best->motion, truth);
    }
    return r;
}

RenderedScan scanAt(const std::string& name, const Eigen::Vector3d& scanner, std::uint64_t seed) {
    RenderedScan scan;
    scan.name = name;
    scan.scanner = scanner;
    scan.seed = seed;
    scan.width = 3600;
    scan.height = 640;
    scan.stride = 4;
    return scan;
}

} // namespace

void requireLevelRecovered(const std::vector<RigidMotion>& displacements) {
    const PointSamples target = renderedSamples(scanAt("a", {-20, -12, 1.7}, 1));
    const PointSamples world = renderedSamples(scanAt("b", {-16, -15, 1.7}, 2));
    const PointIndex index(target);
    for (std::size_t k = 0; k < displacements.size(); ++k) {
        const LevelRecovery r = recoverLevel(target, index, world, displacements[k]);
        INFO("displacement " << k << ": " << r.candidates << " candidates; error "
                             << r.errorM * 1000 << " mm, " << r.rotationErrorDeg << " deg");
        REQUIRE(r.best.has_value());
        CHECK(r.errorM <= 0.002);
        CHECK(r.rotationErrorDeg <= 0.005);
    }
}

TEST_CASE("The level search and ICP recover a half turn and a yaw near 0 degrees with offsets "
          "of 5 m within 0.005 degrees and 2 mm",
          "[registration]") {
    requireLevelRecovered({levelMotion(180, {3.0, -4.0, 0.6}), levelMotion(0.4, {-5.0, 5.0, -0.8})});
}

TEST_CASE("The level search and ICP recover a yaw near 360 degrees and a quarter turn with "
          "offsets of up to 5 m within 0.005 degrees and 2 mm",
          "[registration]") {
    requireLevelRecovered({levelMotion(359.3, {4.5, 2.0, 1.0}), levelMotion(97, {-2.0, -5.0, 0.3})});
}

TEST_CASE("The level search and ICP recover a yaw of 233 degrees with offsets of 5 m within "
          "0.005 degrees and 2 mm",
          "[registration]") {
    requireLevelRecovered({levelMotion(233, {5.0, 5.0, -1.0})});
}

TEST_CASE("The level search's candidates hold one within 2 degrees and half a metre of the "
          "truth, and shifts by the colonnade's pitch",
          "[registration]") {
    // At 1800 × 320 / 3 (30 k samples) the footprints' peak near the truth is 1.7 degrees off
    // here, and shifts by one column (2 m) score higher; ICP's coarse scales take the first from
    // there, and registration judges every candidate (free space, then inliers), so the truth
    // needs to be among them, not first.
    RenderedScan a = scanAt("a", {-20, -12, 1.7}, 1);
    a.width = 1800;
    a.height = 320;
    a.stride = 3;
    RenderedScan b = a;
    b.name = "b";
    b.scanner = {-16, -15, 1.7};
    b.seed = 2;
    const PointSamples target = renderedSamples(a);
    const RigidMotion displacement = levelMotion(123.4, {-3.5, 4.0, 0.7});
    const PointSamples source = transformed(renderedSamples(b), displacement);
    const RigidMotion truth = displacement.inverse();
    const std::vector<LevelCandidate> candidates =
        levelAlignmentCandidates(target, source, LevelAlignmentSettings{});
    REQUIRE(candidates.size() == 6);
    for (std::size_t k = 1; k < candidates.size(); ++k)
        CHECK(candidates[k - 1].score >= candidates[k].score);
    const auto near = std::find_if(candidates.begin(), candidates.end(), [&](const LevelCandidate& c) {
        return rotationDifferenceDeg(c.motion, truth) <= 2.0 &&
               (c.motion.topRightCorner<3, 1>() - truth.topRightCorner<3, 1>()).head<2>().norm() <= 0.5;
    });
    REQUIRE(near != candidates.end());
    const RigidMotion& best = near->motion;
    CHECK(std::abs(best(2, 3) - truth(2, 3)) <= 0.05);
    // Level: a rotation about z only.
    CHECK(best(2, 2) == Approx(1.0).margin(1e-12));
    CHECK(best(0, 2) == 0.0);
    CHECK(best(2, 0) == 0.0);
    SECTION("and the same inputs give the same candidates") {
        const std::vector<LevelCandidate> again =
            levelAlignmentCandidates(target, source, LevelAlignmentSettings{});
        REQUIRE(again.size() == candidates.size());
        for (std::size_t k = 0; k < again.size(); ++k) CHECK(again[k].motion == candidates[k].motion);
    }
}

TEST_CASE("The level search gives no candidate without vertical surfaces", "[registration]") {
    PointSamples ground;
    for (int i = 0; i < 100; ++i) {
        ground.points.emplace_back(0.1f * static_cast<float>(i), 0.0f, 0.0f);
        ground.normals.emplace_back(0.0f, 0.0f, 1.0f);
    }
    CHECK(levelAlignmentCandidates(ground, ground, LevelAlignmentSettings{}).empty());
}

TEST_CASE("Level search settings out of range are refused with the setting's name",
          "[registration]") {
    const PointSamples none;
    const auto refuses = [&](LevelAlignmentSettings settings, const std::string& name) {
        CHECK_THROWS_WITH(levelAlignmentCandidates(none, none, settings), Catch::Contains(name));
    };
    LevelAlignmentSettings s;
    s.cellSize = 0;
    refuses(s, "cellSize");
    s = {};
    s.yawStepDeg = 100;
    refuses(s, "yawStepDeg");
    s = {};
    s.refineYawStepDeg = 2;
    refuses(s, "refineYawStepDeg");
    s = {};
    s.candidates = 0;
    refuses(s, "candidates");
    s = {};
    s.maxOffset = -1;
    refuses(s, "maxOffset");
}
