/// @file
/// @brief The overlap graph: occupied cells under a pose, overlap fractions, connected groups and
/// how they are named.
#include "operators/registration/overlap_graph.h"

#include <catch2/catch.hpp>

using namespace rf;

namespace {

// Points on a horizontal strip [x0, x1] × [0, 1] at z = 0.5, every 0.1 m.
PointSamples strip(double x0, double x1) {
    PointSamples s;
    for (double x = x0; x < x1; x += 0.1)
        for (double y = 0.05; y < 1; y += 0.1) {
            s.points.emplace_back(float(x), float(y), 0.5f);
            s.normals.emplace_back(0.f, 0.f, 1.f);
        }
    return s;
}

} // namespace

TEST_CASE("occupied cells follow the pose", "[registration]") {
    const PointSamples s = strip(0.05, 4);
    CHECK(occupiedCells(s, RigidMotion::Identity(), 1.0).size() == 4);
    CHECK(occupiedCells(s, RigidMotion::Identity(), 0.5).size() == 16);
    RigidMotion moved = RigidMotion::Identity();
    moved(0, 3) = 10;
    const CellSet a = occupiedCells(s, RigidMotion::Identity(), 1.0);
    const CellSet b = occupiedCells(s, moved, 1.0);
    CHECK(overlapFraction(a, b) == 0);
    // Cells x 0..3 against 2..5: x 1, 2 and 3 are or touch the other's.
    moved(0, 3) = 2;
    CHECK(overlapFraction(a, occupiedCells(s, moved, 1.0)) == Approx(0.75));
    moved(0, 3) = 3;
    CHECK(overlapFraction(a, occupiedCells(s, moved, 1.0)) == Approx(0.5));
    CHECK_THROWS_AS(occupiedCells(s, RigidMotion::Identity(), 0), std::invalid_argument);
}

TEST_CASE("overlap is the smaller scan's cells the other has or touches", "[registration]") {
    const auto row = [](int x0, int x1, double z) {
        CellSet cells;
        for (int x = x0; x <= x1; ++x) cells.push_back(cellKey(x + 0.5, 0.5, z, 1.0));
        return cells;
    };
    const CellSet big = row(0, 7, 0.5), small = row(7, 10, 0.5);  // x 7 and 8 count
    CHECK(overlapFraction(big, small) == Approx(0.5));
    CHECK(overlapFraction(small, big) == Approx(0.5));
    CHECK(overlapFraction(big, row(2, 3, 0.5)) == 1.0);
    // The same ground in the layer below (z = 0 on a cell boundary) is the same ground.
    CHECK(overlapFraction(big, row(0, 7, -0.5)) == 1.0);
    CHECK(overlapFraction(big, row(0, 7, 1.5)) == 1.0);
    CHECK(overlapFraction(big, row(0, 7, 2.5)) == 0);
    CHECK(overlapFraction(big, CellSet{}) == 0);
    CHECK((cellCentre(cellKey(-3.2, 4.7, 0.1, 0.5), 0.5) - Eigen::Vector3d(-3.25, 4.75, 0.25))
              .norm() < 1e-12);
}

TEST_CASE("overlapping pairs above min_overlap form the groups", "[registration]") {
    // Strips 0-4, 2-6, 4-8 m chain up; 30-34 and 32-36 m are a group far away.
    const std::vector<PointSamples> scans{strip(0.05, 4), strip(2.05, 6), strip(4.05, 8),
                                          strip(30.05, 34), strip(32.05, 36)};
    std::vector<CellSet> cells;
    for (const auto& s : scans) cells.push_back(occupiedCells(s, RigidMotion::Identity(), 1.0));
    const auto pairs = overlappingPairs(cells, 0.3);
    REQUIRE(pairs.size() == 3);
    CHECK((pairs[0].first == 0 && pairs[0].second == 1 && pairs[0].overlap == Approx(0.75)));
    CHECK((pairs[1].first == 1 && pairs[1].second == 2));
    CHECK((pairs[2].first == 3 && pairs[2].second == 4));
    CHECK(overlappingPairs(cells, 0.8).empty());

    std::vector<std::pair<std::size_t, std::size_t>> edges;
    for (const auto& p : pairs) edges.emplace_back(p.first, p.second);
    const auto groups = connectedGroups(scans.size(), edges);
    REQUIRE(groups.size() == 2);
    CHECK(groups[0] == std::vector<std::size_t>{0, 1, 2});
    CHECK(groups[1] == std::vector<std::size_t>{3, 4});
    CHECK(describeGroups(groups, {"a", "b", "c", "d", "e"}) == "{a, b, c} and {d, e}");
    CHECK(connectedGroups(3, {}).size() == 3);
    CHECK(describeGroups(connectedGroups(3, {}), {"a", "b", "c"}) == "{a}, {b} and {c}");
}
