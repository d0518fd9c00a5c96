/// @file
/// @brief registerScans' bookkeeping on hand-made samples: a pair whose ICP does not converge is
/// reported and left out, and when leaving it out splits the scans, the error names the groups.
#include "operators/registration/scan_registration.h"

#include "engine/errors.h"
#include "operators/registration/overlap_graph.h"
#include "operators/registration/registration_report.h"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <limits>
#include <string>
#include <thread>
#include <vector>

using namespace rf;

namespace {

// Three faces of a 1 m cube's corner at `origin`, every 2 cm: constrains all six degrees of
// freedom, with normals facing +x, +y, +z (towards a scanner out there).
void addCorner(PointSamples& s, const Eigen::Vector3f& origin) {
    for (int a = 0; a < 50; ++a)
        for (int b = 0; b < 50; ++b) {
            const float u = 0.01f + 0.02f * float(a), v = 0.01f + 0.02f * float(b);
            s.points.push_back(origin + Eigen::Vector3f(0, u, v));
            s.normals.emplace_back(1.f, 0.f, 0.f);
            s.points.push_back(origin + Eigen::Vector3f(u, 0, v));
            s.normals.emplace_back(0.f, 1.f, 0.f);
            s.points.push_back(origin + Eigen::Vector3f(u, v, 0));
            s.normals.emplace_back(0.f, 0.f, 1.f);
        }
}

PointSamples corners(const std::string& name, std::vector<Eigen::Vector3f> origins,
                     const Eigen::Vector3f& shift = Eigen::Vector3f::Zero()) {
    PointSamples s;
    s.scan = name;
    s.scanner = {5, 5, 5};
    for (const auto& o : origins) addCorner(s, o + shift);
    return s;
}

// One occupancy for every scan: the pairs overlap by their cells whatever their samples hold.
CellSet sharedCells() {
    CellSet cells;
    for (int x = 0; x < 25; ++x) cells.push_back(cellKey(x + 0.5, 0.5, 0.5, 1.0));
    return cells;
}

const Eigen::Vector3f kHere(0, 0, 0), kThere(20, 0, 0);

} // namespace

TEST_CASE("a pair whose ICP does not converge is reported and not used", "[registration]") {
    // a sees the corner here, c the one there, b both: a–c share cells but no surface.
    const std::vector<PointSamples> scans{corners("a", {kHere}),
                                          corners("b", {kHere, kThere}, {0.01f, -0.005f, 0.f}),
                                          corners("c", {kThere})};
    ScanRegistrationSettings settings;
    const ScanRegistration r = registerScans(scans, {sharedCells(), sharedCells(), sharedCells()},
                                             settings);
    REQUIRE(r.pairs.size() == 3);
    CHECK((r.pairs[0].target == 0 && r.pairs[0].source == 1));
    CHECK(r.pairs[0].status == PairStatus::Kept);
    CHECK(r.pairs[1].status == PairStatus::NotConverged);  // a–c
    CHECK_FALSE(r.pairs[1].icp.converged);
    CHECK(r.pairs[2].status == PairStatus::Kept);
    CHECK(r.scans[r.identityScan] == "b");  // the centre of a–b–c
    // b was shifted by (1, -0.5, 0) cm: its pose takes it back into a's frame, and a's too.
    const RigidMotion aToB = r.poses[0], cToB = r.poses[2];
    CHECK((aToB.topRightCorner<3, 1>() - Eigen::Vector3d(0.01, -0.005, 0)).norm() < 1e-4);
    CHECK((cToB.topRightCorner<3, 1>() - Eigen::Vector3d(0.01, -0.005, 0)).norm() < 1e-4);
    // The report says which of ICP's gates a–c failed.
    const auto report = nlohmann::json::parse(registrationReportJson(r, settings, {}));
    CHECK(report["pairs"][0]["not_converged_because"].empty());
    const auto& why = report["pairs"][1]["not_converged_because"];
    REQUIRE(why.size() >= 1);
    CHECK_THAT(why[0].get<std::string>(), Catch::Contains("inlier fraction below"));
    // A kept pair's motion sigma, in metres; a pair without inliers has none (JSON null).
    CHECK(report["pairs"][0]["motion_sigma"].get<double>() == r.pairs[0].icp.motionSigma);
    CHECK(report["pairs"][0]["motion_sigma"].get<double>() <= settings.icp.maxMotionSigma);
    if (!std::isfinite(r.pairs[1].icp.motionSigma))
        CHECK(report["pairs"][1]["motion_sigma"].is_null());
}

TEST_CASE("a pair that does not converge and splits the scans fails with the groups named",
          "[registration]") {
    const std::vector<PointSamples> scans{corners("a", {kHere}), corners("b", {kHere}),
                                          corners("c", {kThere}), corners("d", {kThere})};
    ScanRegistrationSettings settings;
    const CellSet cells = sharedCells();
    const ScanRegistration r = registerScans(scans, {cells, cells, cells, cells}, settings);
    CHECK_THAT(r.failure, Catch::Contains("{a, b} and {c, d}") &&
                              Catch::Contains("No pair across them that overlaps converged") &&
                              Catch::Contains("a–c") && Catch::Contains("b–d") &&
                              Catch::Contains("min_overlap"));
    CHECK(r.pairs.size() == 6);  // every pair overlaps: all were tried
}

TEST_CASE("registerScans refuses repeated names and no scans", "[registration]") {
    ScanRegistrationSettings settings;
    CHECK_THROWS_AS(registerScans({}, {}, settings), RuntimeError);
    CHECK_THROWS_WITH(registerScans({corners("a", {kHere}), corners("a", {kHere})}, {}, settings),
                      Catch::Contains("two scans are named 'a'"));
    // One scan is its own identity scan.
    const ScanRegistration one = registerScans({corners("a", {kHere})}, {}, settings);
    CHECK(one.poses.at(0) == RigidMotion::Identity());
    CHECK(one.pairs.empty());
}

TEST_CASE("registerScans refuses a negative or non-finite inlier weight exponent, naming it",
          "[registration]") {
    ScanRegistrationSettings settings;
    for (const double bad : {-1.0, std::numeric_limits<double>::quiet_NaN(),
                             std::numeric_limits<double>::infinity()}) {
        settings.inlierWeightExponent = bad;
        CHECK_THROWS_WITH(registerScans({corners("a", {kHere}), corners("b", {kHere})}, {},
                                        settings),
                          Catch::Contains("inlierWeightExponent must be a finite number >= 0"));
    }
}

namespace {

// Three 4 m faces of a corner at the origin, points every `step` from `offset` on each face.
PointSamples bigCorner(const std::string& name, float step, float offset,
                       const Eigen::Vector3f& shift = Eigen::Vector3f::Zero()) {
    PointSamples s;
    s.scan = name;
    s.scanner = {5, 5, 5};
    for (float u = offset; u < 4.0f; u += step)
        for (float v = offset; v < 4.0f; v += step) {
            s.points.push_back(Eigen::Vector3f(0, u, v) + shift);
            s.normals.emplace_back(1.f, 0.f, 0.f);
            s.points.push_back(Eigen::Vector3f(u, 0, v) + shift);
            s.normals.emplace_back(0.f, 1.f, 0.f);
            s.points.push_back(Eigen::Vector3f(u, v, 0) + shift);
            s.normals.emplace_back(0.f, 0.f, 1.f);
        }
    return s;
}

} // namespace

TEST_CASE("pairs align the source's samples to the target's dense target, loaded in scan order",
          "[registration]") {
    // Samples 0.7 m apart, the two scans' on different places: at the finest scales no sample
    // has a partner within reach on the other scan's samples, as at full resolution.
    const Eigen::Vector3f shift(0.01f, -0.005f, 0.f);
    const std::vector<PointSamples> scans{bigCorner("a", 0.7f, 0.05f),
                                          bigCorner("b", 0.7f, 0.4f, shift)};
    const std::vector<CellSet> cells{sharedCells(), sharedCells()};
    ScanRegistrationSettings settings;
    const ScanRegistration sparse = registerScans(scans, cells, settings);
    REQUIRE(sparse.pairs.size() == 1);
    CHECK(sparse.pairs[0].status == PairStatus::NotConverged);

    std::vector<std::size_t> loaded;
    const ScanRegistration dense = registerScans(scans, cells, settings, [&](std::size_t k) {
        loaded.push_back(k);
        return bigCorner(scans[k].scan, 0.02f, 0.01f, k == 1 ? shift : Eigen::Vector3f::Zero());
    });
    CHECK(loaded == std::vector<std::size_t>{0});  // the only target, once
    REQUIRE(dense.pairs.size() == 1);
    CHECK(dense.pairs[0].status == PairStatus::Kept);
    CHECK(dense.failure.empty());
    const RigidMotion bToA = rigidInverse(dense.poses[0]) * dense.poses[1];
    CHECK((bToA.topRightCorner<3, 1>() + shift.cast<double>()).norm() < 1e-3);
}

TEST_CASE("registerScans gives the same result when the pairs of a target run in any order or at "
          "once",
          "[registration]") {
    // Four scans of the same corner, each a little off: every pair overlaps.
    std::vector<PointSamples> scans;
    for (int k = 0; k < 4; ++k)
        scans.push_back(corners("s" + std::to_string(k), {kHere},
                                {0.004f * float(k), -0.003f * float(k % 2), 0.002f * float(k)}));
    const std::vector<CellSet> cells(4, sharedCells());
    ScanRegistrationSettings settings;
    const ScanRegistration serial = registerScans(scans, cells, settings);
    INFO(serial.failure);
    REQUIRE(serial.failure.empty());

    std::vector<std::size_t> counts;
    const ForEachIndex backwards = [&](std::size_t count,
                                       const std::function<void(std::size_t)>& body) {
        counts.push_back(count);
        for (std::size_t k = count; k > 0; --k) body(k - 1);
    };
    const ForEachIndex threads = [](std::size_t count,
                                    const std::function<void(std::size_t)>& body) {
        std::vector<std::thread> running;
        for (std::size_t k = 0; k < count; ++k) running.emplace_back(body, k);
        for (std::thread& t : running) t.join();
    };
    for (const ForEachIndex& forEach : {backwards, threads}) {
        const ScanRegistration spread = registerScans(scans, cells, settings, {}, forEach);
        REQUIRE(spread.pairs.size() == serial.pairs.size());
        for (std::size_t p = 0; p < serial.pairs.size(); ++p) {
            CHECK(spread.pairs[p].target == serial.pairs[p].target);
            CHECK(spread.pairs[p].source == serial.pairs[p].source);
            CHECK(spread.pairs[p].icp.motion.isApprox(serial.pairs[p].icp.motion, 0.0));
            CHECK(spread.pairs[p].icp.iterations == serial.pairs[p].icp.iterations);
        }
        for (std::size_t k = 0; k < 4; ++k) CHECK(spread.poses[k].isApprox(serial.poses[k], 0.0));
    }
    // One call per target that has pairs: 3 sources for s0, 2 for s1, 1 for s2.
    CHECK(counts == std::vector<std::size_t>{3, 2, 1});
}

TEST_CASE("level registration pairs each scan with its level_partners neighbours in input order, "
          "around, and names the setting when the scans split",
          "[registration]") {
    // Seven scans of nothing alike (one corner each, far apart): no pair aligns, so the pairs
    // considered are what the setting chose.
    std::vector<PointSamples> scans;
    for (int k = 0; k < 7; ++k)
        scans.push_back(corners("s" + std::to_string(k), {Eigen::Vector3f(40.0f * float(k), 0, 0)}));
    ScanRegistrationSettings settings;
    settings.initial = InitialPoses::Level;
    settings.levelScreened = 2;
    settings.levelRefined = 1;
    const auto pairsOf = [](const ScanRegistration& r) {
        std::vector<std::pair<std::size_t, std::size_t>> pairs;
        for (const PairRegistration& p : r.pairs) pairs.emplace_back(p.target, p.source);
        return pairs;
    };
    settings.levelPartners = 1;
    const ScanRegistration one = registerScans(scans, {}, settings);
    using Pairs = std::vector<std::pair<std::size_t, std::size_t>>;
    CHECK(pairsOf(one) == Pairs{{0, 1}, {0, 6}, {1, 2}, {2, 3}, {3, 4}, {4, 5}, {5, 6}});
    CHECK_THAT(one.failure, Catch::Contains("level_partners 1 apart in name order") &&
                                Catch::Contains("raise level_partners (0: every pair)"));
    settings.levelPartners = 2;
    CHECK(registerScans(scans, {}, settings).pairs.size() == 14);
    settings.levelPartners = 3;  // 2 · 3 + 1 >= 7: every pair, and no advice to raise it
    const ScanRegistration all = registerScans(scans, {}, settings);
    CHECK(all.pairs.size() == 21);
    CHECK_THAT(all.failure, !Catch::Contains("level_partners"));
    settings.levelPartners = 0;
    CHECK(registerScans(scans, {}, settings).pairs.size() == 21);
    settings.levelPartners = -1;
    CHECK_THROWS_WITH(registerScans(scans, {}, settings),
                      Catch::Contains("levelPartners must be >= 0"));
}

TEST_CASE("given registration aligns only each scan's max_partners largest overlaps, and still "
          "every scan",
          "[registration]") {
    // Ten scans of the same corner, each a little off, whose occupancies slide along a row of
    // cells: every pair overlaps, the nearer in order the more.
    const std::size_t n = 10;
    std::vector<PointSamples> scans;
    std::vector<CellSet> cells;
    for (std::size_t k = 0; k < n; ++k) {
        scans.push_back(corners("s" + std::to_string(k), {kHere},
                                {0.003f * float(k % 3), -0.002f * float(k % 2), 0.001f * float(k)}));
        CellSet row;
        for (std::size_t x = 0; x < 30; ++x) row.push_back(cellKey(double(x + 2 * k) + 0.5, 0.5, 0.5, 1.0));
        std::sort(row.begin(), row.end());
        cells.push_back(row);
    }
    ScanRegistrationSettings settings;
    settings.maxPartners = 0;
    const ScanRegistration every = registerScans(scans, cells, settings);
    REQUIRE(every.failure.empty());
    CHECK(every.pairs.size() == 45);
    settings.maxPartners = 2;
    std::vector<std::pair<std::size_t, std::size_t>> reported;
    const ScanRegistration strongest =
        registerScans(scans, cells, settings, {}, {},
                      [&](std::size_t aligned, std::size_t planned) {
                          reported.emplace_back(aligned, planned);
                      });
    INFO(strongest.failure);
    REQUIRE(strongest.failure.empty());
    CHECK(strongest.pairs.size() <= n * 2);
    CHECK(strongest.pairs.size() < 45);
    for (const PairRegistration& p : strongest.pairs) CHECK(p.source - p.target <= 2);
    // Progress: none aligned of all planned first, then one more after each pair.
    REQUIRE(reported.size() == strongest.pairs.size() + 1);
    for (std::size_t k = 0; k < reported.size(); ++k)
        CHECK(reported[k] == std::make_pair(k, strongest.pairs.size()));
    // The poses agree with those from every pair to well within the corners' offsets.
    for (std::size_t k = 0; k < n; ++k) {
        const RigidMotion a = rigidInverse(every.poses[0]) * every.poses[k];
        const RigidMotion b = rigidInverse(strongest.poses[0]) * strongest.poses[k];
        CHECK((a.topRightCorner<3, 1>() - b.topRightCorner<3, 1>()).norm() < 1e-4);
    }
    settings.maxPartners = -1;
    CHECK_THROWS_WITH(registerScans(scans, cells, settings),
                      Catch::Contains("maxPartners must be >= 0"));
}

TEST_CASE("level registration pairs neighbours in the order the names number the scans, s2 "
          "before s10",
          "[registration]") {
    // s1 … s12 as a directory lists them: s1, s10, s11, s12, s2, … s9. Far apart, so no pair
    // aligns and the pairs considered are those the order chose.
    const std::vector<int> listed{1, 10, 11, 12, 2, 3, 4, 5, 6, 7, 8, 9};
    std::vector<PointSamples> scans;
    for (const int k : listed)
        scans.push_back(corners("s" + std::to_string(k), {Eigen::Vector3f(40.0f * float(k), 0, 0)}));
    ScanRegistrationSettings settings;
    settings.initial = InitialPoses::Level;
    settings.levelScreened = 2;
    settings.levelRefined = 1;
    settings.levelPartners = 1;
    const ScanRegistration r = registerScans(scans, {}, settings);
    REQUIRE(r.pairs.size() == 12);
    for (const PairRegistration& p : r.pairs) {
        const int a = listed[p.target], b = listed[p.source];
        INFO("s" << a << "-s" << b);
        CHECK((std::abs(a - b) == 1 || std::abs(a - b) == 11));  // neighbours, s12 and s1 around
    }
}
