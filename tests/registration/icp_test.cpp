#include "operators/registration/icp.h"

#include "tests/registration/rendered_samples.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

using namespace rf;
using namespace rf::test;

namespace {

// Two scans of the temple 5 m apart (the south-west corner), each with its own noise, filtered
// as register.yaml filters them, at a resolution where ICP reaches 0.005 degrees: 3600 × 640
// subsampled by 4, about 70 k samples.
struct RenderedPair {
    PointSamples target;
    PointSamples source; // world frame; tests move it
};

RenderedPair renderedPair(int width = 3600, int height = 640, int stride = 4,
                          int filterPasses = RenderedScan{}.filterPasses) {
    RenderedScan a;
    a.filterPasses = filterPasses;
    a.name = "a";
    a.scanner = {-20, -12, 1.7};
    a.width = width;
    a.height = height;
    a.stride = stride;
    RenderedScan b = a;
    b.name = "b";
    b.scanner = {-16, -15, 1.7};
    b.seed = 2;
    return {renderedSamples(a), renderedSamples(b)};
}

// Moves `world` by `displacement` and aligns it back from the identity: the truth is the
// displacement's inverse.
struct Recovery {
    IcpResult result;
    double errorM = 0;
    double rotationErrorDeg = 0;
};

Recovery recover(const PointIndex& target, const PointSamples& world,
                 const RigidMotion& displacement, const IcpSettings& settings = {}) {
    const PointSamples source = transformed(world, displacement);
    const RigidMotion truth = displacement.inverse();
    Recovery r;
    r.result = alignPointToPlane(target, source, RigidMotion::Identity(), settings);
    r.errorM = motionDifferenceRms(source, r.result.motion, truth);
    r.rotationErrorDeg = rotationDifferenceDeg(r.result.motion, truth);
    return r;
}

void requireRecovered(const Recovery& r) {
    INFO("error " << r.errorM * 1000 << " mm, " << r.rotationErrorDeg << " deg; inliers "
                  << r.result.inlierFraction << ", conditioning " << r.result.conditioning
                  << ", iterations " << r.result.iterations << ", rms " << r.result.rmsBefore
                  << " -> " << r.result.rmsAfter);
    CHECK(r.result.converged);
    CHECK(r.errorM <= 0.002);
    CHECK(r.rotationErrorDeg <= 0.005);
    CHECK(r.result.rmsAfter < r.result.rmsBefore);
}

// Samples of the plane z = 0 on a 10 cm grid, normals up.
PointSamples planeSamples(int side) {
    PointSamples plane;
    plane.scan = "plane";
    plane.scanner = {0, 0, 1.7};
    for (int i = 0; i < side; ++i)
        for (int j = 0; j < side; ++j) {
            plane.points.emplace_back(0.1f * static_cast<float>(i - side / 2),
                                      0.1f * static_cast<float>(j - side / 2), 0.0f);
            plane.normals.emplace_back(0.0f, 0.0f, 1.0f);
        }
    return plane;
}

} // namespace

TEST_CASE("ICP recovers small motions of a rendered scan pair within 0.005 degrees and 2 mm",
          "[registration]") {
    const RenderedPair pair = renderedPair();
    const PointIndex target(pair.target);
    const std::vector<RigidMotion> displacements = {
        rigidMotion({0.3, -0.5, 1}, 0.8, {0.2, -0.25, 0.1}),
        rigidMotion({1, 0.2, 0}, 1.0, {-0.3, 0.1, -0.2}),
        rigidMotion({0, 1, -0.4}, -0.6, {0.05, 0.3, 0.3}),
    };
    for (std::size_t k = 0; k < displacements.size(); ++k) {
        INFO("displacement " << k);
        requireRecovered(recover(target, pair.source, displacements[k]));
    }
}

TEST_CASE("ICP with the Huber or the trimmed kernel recovers a small motion", "[registration]") {
    const RenderedPair pair = renderedPair();
    const PointIndex target(pair.target);
    const RigidMotion displacement = rigidMotion({0.3, -0.5, 1}, 0.8, {0.2, -0.25, 0.1});
    IcpSettings huber;
    huber.kernel = RobustKernel::Huber;
    IcpSettings trimmed;
    trimmed.kernel = RobustKernel::Trimmed;
    {
        INFO("Huber");
        requireRecovered(recover(target, pair.source, displacement, huber));
    }
    {
        INFO("trimmed");
        requireRecovered(recover(target, pair.source, displacement, trimmed));
    }
}

TEST_CASE("ICP with plain point-to-plane is biased by the columns and the symmetric plane is not",
          "[registration]") {
    // Samples decimetres apart on 0.8 m columns: a source point lies inside the target
    // sample's tangent plane by up to a few millimetres, always on the same side. Plain
    // point-to-plane stays within 0.01 degrees here, the symmetric objective within 0.005.
    // The scanner's raw returns and both objectives at the coarse scales' normal gate: on
    // filtered samples, or at the finest scale's default 20°, plain point-to-plane walks 0.2 m
    // off (and says it did not converge).
    const RenderedPair pair = renderedPair(3600, 640, 4, 0);
    const PointIndex target(pair.target);
    const RigidMotion displacement = rigidMotion({0.3, -0.5, 1}, 0.8, {0.2, -0.25, 0.1});
    IcpSettings plain;
    plain.objective = IcpObjective::PointToPlane;
    plain.maxNormalAngleDeg = plain.coarseNormalAngleDeg;
    IcpSettings symmetricSettings;
    symmetricSettings.maxNormalAngleDeg = symmetricSettings.coarseNormalAngleDeg;
    const Recovery p = recover(target, pair.source, displacement, plain);
    const Recovery symmetric = recover(target, pair.source, displacement, symmetricSettings);
    INFO("plain " << p.errorM * 1000 << " mm, " << p.rotationErrorDeg << " deg; symmetric "
                  << symmetric.errorM * 1000 << " mm, " << symmetric.rotationErrorDeg << " deg");
    CHECK(p.result.converged);
    CHECK(p.errorM <= 0.002);
    CHECK(p.rotationErrorDeg <= 0.01);
    CHECK(symmetric.rotationErrorDeg < p.rotationErrorDeg);
}

TEST_CASE("ICP reports the pair's information and its result does not depend on the run",
          "[registration]") {
    const RenderedPair pair = renderedPair(1800, 320, 3);
    const PointIndex target(pair.target);
    const PointSamples source =
        transformed(pair.source, rigidMotion({0, 0, 1}, 0.5, {0.1, 0.1, 0}));
    const IcpResult first = alignPointToPlane(target, source, RigidMotion::Identity(), {});
    const IcpResult second = alignPointToPlane(target, source, RigidMotion::Identity(), {});
    CHECK(first.motion == second.motion);
    CHECK(first.information == second.information);
    CHECK(first.iterations == second.iterations);
    REQUIRE(first.converged);
    // The information is symmetric and positive definite: every direction is constrained.
    CHECK((first.information - first.information.transpose()).norm() == 0);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eigen(first.information);
    CHECK(eigen.eigenvalues()(0) > 0);
    CHECK(first.correspondences == static_cast<std::size_t>(std::lround(
                                       first.inlierFraction * static_cast<double>(source.size()))));
    // Its translation block counts the normals' squares over the residuals' variance: at most
    // one per correspondence and variance, which is at least the noise floor.
    CHECK(first.residualVariance >= 0.002 * 0.002);
    CHECK(first.information.bottomRightCorner<3, 3>().trace() <=
          static_cast<double>(first.correspondences) / first.residualVariance * (1 + 1e-9));
}

TEST_CASE("ICP's motion sigma is the spread its information leaves at the inliers, and gates the result",
          "[registration]") {
    const RenderedPair pair = renderedPair(1800, 320, 3);
    const PointIndex target(pair.target);
    const PointSamples source =
        transformed(pair.source, rigidMotion({0, 0, 1}, 0.5, {0.1, 0.1, 0}));
    const IcpResult r = alignPointToPlane(target, source, RigidMotion::Identity(), {});
    REQUIRE(r.converged);
    INFO("motion sigma " << r.motionSigma * 1000 << " mm");
    CHECK(r.motionSigma > 0);
    CHECK(r.motionSigma < 0.5e-3);
    // By definition: trace(information⁻¹ · leverage), the leverage a mean of JᵀJ (its
    // translation block the identity).
    CHECK((r.leverage.bottomRightCorner<3, 3>() - Eigen::Matrix3d::Identity()).norm() < 1e-12);
    const double expected = std::sqrt((r.information.inverse() * r.leverage).trace());
    CHECK(std::abs(r.motionSigma - expected) <= 1e-9 * expected);
    // The same pair held to a sigma below what its residuals allow is not converged.
    IcpSettings strict;
    strict.maxMotionSigma = r.motionSigma / 2;
    const IcpResult held = alignPointToPlane(target, source, RigidMotion::Identity(), strict);
    CHECK(held.motion == r.motion);
    CHECK_FALSE(held.converged);
}

TEST_CASE("ICP from a far-off start or without overlap is not converged", "[registration]") {
    const RenderedPair pair = renderedPair(1800, 320, 3);
    const PointIndex target(pair.target);
    const PointSamples& source = pair.source; // the truth is the identity
    SECTION("a start 20 degrees and 2.8 m off") {
        const IcpResult r =
            alignPointToPlane(target, source, levelMotion(20, {2, 2, 0}), IcpSettings{});
        INFO("inliers " << r.inlierFraction << ", conditioning " << r.conditioning
                        << ", iterations " << r.iterations);
        CHECK_FALSE(r.converged);
        CHECK(motionDifferenceRms(source, r.motion, RigidMotion::Identity()) > 1.0);
    }
    SECTION("a start turned half a turn") {
        const IcpResult r =
            alignPointToPlane(target, source, levelMotion(180, {0, 0, 0}), IcpSettings{});
        CHECK_FALSE(r.converged);
    }
    SECTION("a source 500 m away") {
        const IcpResult r = alignPointToPlane(
            target, transformed(source, levelMotion(0, {500, 0, 0})), RigidMotion::Identity(), {});
        CHECK_FALSE(r.converged);
        CHECK(r.correspondences == 0);
        CHECK(r.inlierFraction == 0);
    }
}

TEST_CASE("ICP on a plane alone is not converged: three directions of motion are free",
          "[registration]") {
    const PointSamples plane = planeSamples(60);
    const PointIndex target(plane);
    const PointSamples source = transformed(plane, levelMotion(2, {0.03, 0.02, 0.05}));
    const IcpResult r = alignPointToPlane(target, source, RigidMotion::Identity(), {});
    CHECK(r.inlierFraction > 0.9);
    CHECK(r.conditioning < 1e-6);
    // The free directions leave the points free to slide: far beyond the gate, if finite.
    CHECK_FALSE(r.motionSigma <= IcpSettings{}.maxMotionSigma);
    CHECK_FALSE(r.converged);
    // The direction it does constrain, the height, is recovered.
    CHECK(std::abs(r.motion(2, 3) + 0.05) < 1e-4);
}

TEST_CASE("PointIndex finds the nearest sample within the distance, or none", "[registration]") {
    PointSamples s;
    s.points = {{0, 0, 0}, {1, 0, 0}, {0, 2, 0}};
    s.normals = {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}};
    const PointIndex index(s);
    CHECK(index.nearest({0.9f, 0.1f, 0}, 0.5) == 1);
    CHECK(index.nearest({0.1f, 1.7f, 0}, 0.5) == 2);
    CHECK(index.nearest({0.5f, 1.0f, 0}, 0.5) == -1);
    CHECK(index.samples().size() == 3);
    const PointIndex empty(PointSamples{});
    CHECK(empty.nearest({0, 0, 0}, 10) == -1);
    s.normals.pop_back();
    CHECK_THROWS_WITH(PointIndex(s), Catch::Contains("3 points but 2 normals"));
}

TEST_CASE("ICP settings out of range are refused with the setting's name", "[registration]") {
    const PointSamples plane = planeSamples(4);
    const PointIndex target(plane);
    const auto refuses = [&](IcpSettings settings, const std::string& name) {
        CHECK_THROWS_WITH(alignPointToPlane(target, plane, RigidMotion::Identity(), settings),
                          Catch::Contains(name));
    };
    IcpSettings s;
    s.maxDistances = {};
    refuses(s, "maxDistances is empty");
    s.maxDistances = {0.1, 0.2};
    refuses(s, "must not increase");
    s.maxDistances = {0.1, -1};
    refuses(s, "maxDistances[1]");
    s = {};
    s.neighbourReach = 0;
    refuses(s, "neighbourReach");
    s = {};
    s.trimmedFraction = 1.5;
    refuses(s, "trimmedFraction");
    s = {};
    s.maxIterationsPerScale = 0;
    refuses(s, "maxIterationsPerScale");
    s = {};
    s.maxNormalAngleDeg = 0;
    refuses(s, "maxNormalAngleDeg");
    s = IcpSettings{};
    s.coarseNormalAngleDeg = 181;
    refuses(s, "coarseNormalAngleDeg");
    s = IcpSettings{};
    s.maxMotionSigma = 0;
    refuses(s, "maxMotionSigma");
}

TEST_CASE("transformed moves points, normals and the scanner", "[registration]") {
    PointSamples s;
    s.scan = "s";
    s.points = {{1, 0, 0}};
    s.normals = {{1, 0, 0}};
    s.scanner = {0, 0, 0};
    const PointSamples moved = transformed(s, levelMotion(90, {0, 0, 2}));
    CHECK(moved.scan == "s");
    CHECK((moved.points[0] - Eigen::Vector3f(0, 1, 2)).norm() < 1e-6f);
    CHECK((moved.normals[0] - Eigen::Vector3f(0, 1, 0)).norm() < 1e-6f);
    CHECK(moved.scanner[2] == 2.0);
}

TEST_CASE("ICP's information falls with the pair's residual variance, not only with its "
          "correspondences",
          "[registration]") {
    // The same pair twice, once with extra noise along the normals: about as many
    // correspondences, a far wider spread. The pose graph must trust the noisier pair less; JᵀWJ
    // alone (correspondences counted, residuals ignored) gave both the same weight.
    const RenderedPair pair = renderedPair(1800, 320, 3);
    const PointIndex target(pair.target);
    PointSamples noisy = pair.source;
    std::mt19937_64 random(13);
    std::normal_distribution<double> noise(0.0, 0.008);
    for (std::size_t k = 0; k < noisy.size(); ++k)
        noisy.points[k] += static_cast<float>(noise(random)) * noisy.normals[k];
    const IcpResult clean = alignPointToPlane(target, pair.source, RigidMotion::Identity(), {});
    const IcpResult spread = alignPointToPlane(target, noisy, RigidMotion::Identity(), {});
    REQUIRE(clean.converged);
    REQUIRE(spread.converged);
    INFO("correspondences " << clean.correspondences << " and " << spread.correspondences
                            << ", residual variance " << clean.residualVariance << " and "
                            << spread.residualVariance << " m²");
    CHECK(spread.residualVariance > 2 * clean.residualVariance);
    const double cleanTranslation = clean.information.bottomRightCorner<3, 3>().trace();
    const double spreadTranslation = spread.information.bottomRightCorner<3, 3>().trace();
    CHECK(spreadTranslation < 0.5 * cleanTranslation);
    // Per correspondence, the information is the inverse of the variance (within the kernel's
    // down-weighting): what makes pairs of different quality comparable.
    CHECK(cleanTranslation / static_cast<double>(clean.correspondences) <=
          1 / clean.residualVariance * (1 + 1e-9));
}

// This pair of the rendered ring (scanners 22.5° apart at the temple's north-west corner) ran
// out of the finest scale's 80 iterations, 0.7 mm from the truth, before the symmetric plane's
// turn was linearized and before a scale could settle over several steps (icp_settling.h);
// either alone lets it settle.
TEST_CASE("ICP settles on a rendered corner pair that used to run out of iterations",
          "[registration]") {
    const auto scannerAt = [](int k) {
        const double angle = 2 * std::numbers::pi * (k + 0.5) / 16;
        return Eigen::Vector3d(26 * std::cos(angle), 15 * std::sin(angle), 1.7);
    };
    RenderedScan a;
    a.name = "s5";
    a.scanner = scannerAt(5);
    a.width = 3600;
    a.height = 640;
    a.stride = 2;
    a.normalReach = 0.3;
    a.seed = 6;
    RenderedScan b = a;
    b.name = "s6";
    b.scanner = scannerAt(6);
    b.seed = 7;
    // As rangeflow-registration-pairs aligns them: every return within 40 m of the target, the
    // source's 50,000 normal-space samples.
    const PointSamples targetSamples = withinRange(renderedSamples(a));
    const PointSamples world = normalSpaceSubset(withinRange(renderedSamples(b)), 50'000);
    const PointIndex target(targetSamples);
    const Recovery r = recover(target, world, rigidMotion({0.4, -1, 0.2}, 1.0, {0.1, -0.15, 0.05}));
    INFO("iterations " << r.result.iterations << ", error " << r.errorM * 1000 << " mm, "
                       << r.rotationErrorDeg << " deg, inliers " << r.result.inlierFraction
                       << ", conditioning " << r.result.conditioning << ", motion sigma "
                       << r.result.motionSigma * 1000 << " mm");
    CHECK(r.result.converged);
    CHECK(r.result.iterations < 4 * IcpSettings{}.maxIterationsPerScale);
    CHECK(r.errorM <= 0.002);
}
