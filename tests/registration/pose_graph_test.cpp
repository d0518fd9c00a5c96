#include "operators/registration/pose_graph.h"

#include "tests/registration/rendered_samples.h"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

using namespace rf;
using namespace rf::test;

namespace {

using Matrix6 = Eigen::Matrix<double, 6, 6>;

// Points a scan sees: a ring 20 m around its scanner, at two heights, in its own frame.
PointSamples scanPoints() {
    PointSamples points;
    points.scanner = {0, 0, 0};
    for (int k = 0; k < 12; ++k) {
        const double a = 2 * 3.14159265358979 * k / 12;
        for (const double z : {-1.5, 6.0}) {
            points.points.emplace_back(static_cast<float>(20 * std::cos(a)),
                                       static_cast<float>(20 * std::sin(a)), static_cast<float>(z));
            points.normals.emplace_back(0.0f, 0.0f, 1.0f);
        }
    }
    return points;
}

// 16 level scanners on a circle of 25 m around the temple.
std::vector<RigidMotion> ringPoses(std::size_t count) {
    std::vector<RigidMotion> poses;
    for (std::size_t i = 0; i < count; ++i) {
        const double a = 360.0 * static_cast<double>(i) / static_cast<double>(count);
        const double r = a * 3.14159265358979 / 180;
        poses.push_back(levelMotion(a + 90, {25 * std::cos(r), 25 * std::sin(r), 0.1 * std::sin(3 * r)}));
    }
    return poses;
}

// A measurement off the truth by a rotation of `angleDeg` about a random axis and a
// translation of `offsetM` in a random direction: pairs as good as each other, as ICP's are.
RigidMotion noisy(const RigidMotion& truth, std::mt19937_64& random, double angleDeg,
                  double offsetM) {
    std::uniform_real_distribution<double> uniform(-1, 1);
    Eigen::Vector3d axis, direction;
    do axis = {uniform(random), uniform(random), uniform(random)};
    while (axis.norm() < 0.1 || axis.norm() > 1);
    do direction = {uniform(random), uniform(random), uniform(random)};
    while (direction.norm() < 0.1 || direction.norm() > 1);
    return rigidMotion(axis, angleDeg, offsetM * direction.normalized()) * truth;
}

Matrix6 informationFor(double angleDeg, double offsetM) {
    Matrix6 information = Matrix6::Zero();
    const double rad = angleDeg * 3.14159265358979 / 180;
    information.diagonal() << 1 / (rad * rad), 1 / (rad * rad), 1 / (rad * rad),
        1 / (offsetM * offsetM), 1 / (offsetM * offsetM), 1 / (offsetM * offsetM);
    return information;
}

struct Ring {
    std::vector<RigidMotion> truth;
    std::vector<PoseGraphEdge> edges;
    std::vector<RigidMotion> chained; // from scan 0 along the i → i + 1 edges
    double bestPairError = 1e9;
    double medianPairError = 0;
};

// Edges i ← i + 1, i + 2, i + 3 around the ring (scans overlap three neighbours on each side),
// each off by 0.003 degrees and 1 mm.
Ring noisyRing(std::size_t count, std::uint64_t seed) {
    Ring ring;
    ring.truth = ringPoses(count);
    std::mt19937_64 random(seed);
    const PointSamples points = scanPoints();
    std::vector<double> pairErrors;
    for (const std::size_t hop : {std::size_t{1}, std::size_t{2}, std::size_t{3}})
        for (std::size_t i = 0; i < count; ++i) {
            PoseGraphEdge edge;
            edge.target = i;
            edge.source = (i + hop) % count;
            const RigidMotion truth = ring.truth[edge.target].inverse() * ring.truth[edge.source];
            edge.relative = noisy(truth, random, 0.003, 0.001);
            edge.information = informationFor(0.003, 0.001);
            pairErrors.push_back(motionDifferenceRms(points, edge.relative, truth));
            ring.bestPairError = std::min(ring.bestPairError, pairErrors.back());
            ring.edges.push_back(edge);
        }
    std::sort(pairErrors.begin(), pairErrors.end());
    ring.medianPairError = pairErrors[pairErrors.size() / 2];
    ring.chained.push_back(RigidMotion::Identity());
    for (std::size_t i = 1; i < count; ++i)
        ring.chained.push_back(ring.chained.back() * ring.edges[i - 1].relative);
    return ring;
}

// The worst scan's RMS error over its points, both pose sets taken relative to `anchor`.
double worstPoseError(const std::vector<RigidMotion>& poses, const std::vector<RigidMotion>& truth,
                      std::size_t anchor) {
    const PointSamples points = scanPoints();
    double worst = 0;
    for (std::size_t i = 0; i < poses.size(); ++i)
        worst = std::max(worst, motionDifferenceRms(points, poses[anchor].inverse() * poses[i],
                                                    truth[anchor].inverse() * truth[i]));
    return worst;
}

} // namespace

TEST_CASE("The pose graph of a noisy ring of 16 scans has no drift: the worst scan is within "
          "twice the median pair, where chaining the pairs drifts",
          "[registration]") {
    // Against the best pair (the measure) the worst scan is 1.05, 1.56 and 2.25 times
    // it for seeds 2, 3 and 1: pairs whose errors are as large as each other's in a random
    // direction leave one pair luckier than the rest. The median pair is the steadier yardstick;
    // chaining drifts past 8 times it.
    for (const std::uint64_t seed : {1u, 2u, 3u}) {
        const Ring ring = noisyRing(16, seed);
        const std::size_t anchor = graphCentre(16, ring.edges);
        const PoseGraphResult result = solvePoseGraph(anchor, ring.edges, ring.chained, {});
        const double solved = worstPoseError(result.poses, ring.truth, anchor);
        const double chained = worstPoseError(ring.chained, ring.truth, 0);
        INFO("seed " << seed << ": best pair " << ring.bestPairError * 1000 << " mm, median pair "
                     << ring.medianPairError * 1000 << " mm, solved worst "
                     << solved * 1000 << " mm, chained worst " << chained * 1000 << " mm");
        CHECK(solved <= 2 * ring.medianPairError);
        CHECK(solved <= 2.5 * ring.bestPairError);
        CHECK(chained > 4 * ring.medianPairError);
        CHECK(std::count(result.edgeKept.begin(), result.edgeKept.end(), true) == 48);
        CHECK(result.poses[anchor] == RigidMotion::Identity());
    }
}

TEST_CASE("The pose graph drops a wrong pair and keeps the others", "[registration]") {
    Ring ring = noisyRing(16, 7);
    const std::size_t wrong = 20; // 4 ← 6
    ring.edges[wrong].relative = levelMotion(2.0, {0.4, -0.3, 0.05}) * ring.edges[wrong].relative;
    const PoseGraphResult result = solvePoseGraph(0, ring.edges, ring.chained, {});
    CHECK_FALSE(result.edgeKept[wrong]);
    CHECK(std::count(result.edgeKept.begin(), result.edgeKept.end(), false) == 1);
    CHECK(worstPoseError(result.poses, ring.truth, 0) <= 2 * ring.medianPairError);
    REQUIRE(result.edgeResiduals.size() == ring.edges.size());
    CHECK(result.edgeResiduals[wrong] > 5 * result.edgeResiduals[0]);
}

TEST_CASE("With the pairs' leverage, the pose graph judges outliers in metres at their data, above outlierMinDistance",
          "[registration]") {
    Ring ring = noisyRing(16, 7);
    // Every pair's data about 20 m from its frame's origin: eᵀ L e ≈ |t|² + (20 m · θ)².
    Matrix6 leverage = Matrix6::Identity();
    leverage.topLeftCorner<3, 3>() *= 400;
    for (PoseGraphEdge& edge : ring.edges) edge.leverage = leverage;
    // Pair 4 ← 6 is 12 mm off at its data (1 cm and 0.02°): ten times what the others miss by.
    const std::size_t off = 20;
    ring.edges[off].relative = levelMotion(0.02, {0.01, 0, 0}) * ring.edges[off].relative;
    PoseGraphSettings settings;
    const PoseGraphResult result = solvePoseGraph(0, ring.edges, ring.chained, settings);
    CHECK_FALSE(result.edgeKept[off]);
    CHECK(std::count(result.edgeKept.begin(), result.edgeKept.end(), false) == 1);
    CHECK(worstPoseError(result.poses, ring.truth, 0) <= 2 * ring.medianPairError);
    // Held to 2 cm at the data, a pair 12 mm off is no outlier.
    settings.outlierMinDistance = 0.02;
    const PoseGraphResult tolerant = solvePoseGraph(0, ring.edges, ring.chained, settings);
    CHECK(std::count(tolerant.edgeKept.begin(), tolerant.edgeKept.end(), false) == 0);
    settings.outlierMinDistance = -1;
    CHECK_THROWS_WITH(solvePoseGraph(0, ring.edges, ring.chained, settings),
                      Catch::Contains("outlierMinDistance"));
}

TEST_CASE("The pose graph keeps an outlier whose removal would disconnect a scan",
          "[registration]") {
    // A chain: every edge is a bridge, and an inconsistent one cannot be judged anyway.
    std::vector<PoseGraphEdge> edges(3);
    for (std::size_t i = 0; i < 3; ++i) {
        edges[i].target = i;
        edges[i].source = i + 1;
        edges[i].relative = levelMotion(10, {5, 0, 0});
    }
    const std::vector<RigidMotion> initial(4, RigidMotion::Identity());
    const PoseGraphResult result = solvePoseGraph(1, edges, initial, {});
    CHECK(std::count(result.edgeKept.begin(), result.edgeKept.end(), true) == 3);
    // Consistent measurements are met exactly.
    const RigidMotion expected = edges[1].relative * edges[2].relative;
    CHECK((result.poses[3] - expected).norm() < 1e-9);
    CHECK((result.poses[0] - edges[0].relative.inverse()).norm() < 1e-9);
}

TEST_CASE("The graph's centre is a chain's middle, ties going to the better informed scan",
          "[registration]") {
    const auto chain = [](std::size_t scans) {
        std::vector<PoseGraphEdge> edges;
        for (std::size_t i = 0; i + 1 < scans; ++i) {
            PoseGraphEdge edge;
            edge.target = i;
            edge.source = i + 1;
            edges.push_back(edge);
        }
        return edges;
    };
    CHECK(graphCentre(7, chain(7)) == 3);
    CHECK(graphCentre(1, {}) == 0);
    std::vector<PoseGraphEdge> even = chain(6); // 2 and 3 are both centres
    CHECK(graphCentre(6, even) == 2);
    even[3].information *= 10; // 3 ← 4
    CHECK(graphCentre(6, even) == 3);
}

TEST_CASE("The pose graph refuses disconnected graphs and bad edges with what is wrong",
          "[registration]") {
    std::vector<PoseGraphEdge> edges(1);
    edges[0].target = 0;
    edges[0].source = 1;
    CHECK_THROWS_WITH(graphCentre(3, edges), Catch::Contains("not connected"));
    CHECK_THROWS_WITH(solvePoseGraph(0, edges, std::vector<RigidMotion>(3, RigidMotion::Identity()), {}),
                      Catch::Contains("not connected"));
    edges[0].source = 5;
    CHECK_THROWS_WITH(graphCentre(2, edges), Catch::Contains("edge 0"));
    edges[0].source = 0;
    CHECK_THROWS_WITH(graphCentre(2, edges), Catch::Contains("two different"));
    edges[0].source = 1;
    CHECK_THROWS_WITH(solvePoseGraph(4, edges, std::vector<RigidMotion>(2, RigidMotion::Identity()), {}),
                      Catch::Contains("anchor 4"));
}
