#include "operators/mesh/seam_holes.h"

#include "operators/mesh/seam_runs_payload.h"
#include "tests/support/split_surface.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>

using namespace rf;
using rf::test::splitSurface;
using rf::test::VoxelPart;

namespace {

/// A 2 × 1 m plate of 20 × 10 quads at z = 0 split at x = 1 into voxels 0 and 1, with a hole of
/// quads [8, 12) × [4, 6) across the split.
std::vector<VoxelPart> crossedPlate(bool withHole = true) {
    return splitSurface(
        20, 10, 2, [](int i, int j) { return Eigen::Vector3d(i / 10.0, j / 10.0, 0.0); },
        [withHole](int i, int j) { return withHole && i >= 8 && i < 12 && j >= 4 && j < 6; },
        [](int i, int) { return i < 10 ? 0 : 1; });
}

std::vector<VoxelSeamRuns> runsOf(const std::vector<VoxelPart>& parts, std::size_t maxEdges = 200,
                                  std::size_t maxBytes = 1u << 20) {
    std::vector<VoxelSeamRuns> runs;
    for (std::uint32_t v = 0; v < parts.size(); ++v)
        runs.push_back(extractSeamRuns(parts[v].mesh, parts[v].seamKeys, v, maxEdges, maxBytes));
    return runs;
}

/// The parts welded with the patches added to their owners, by key.
TriangleMesh weldWithPatches(const std::vector<VoxelPart>& parts,
                             const std::vector<SeamPatch>& patches) {
    TriangleMesh mesh;
    std::map<std::uint64_t, std::uint32_t> byKey;
    const auto vertexOf = [&](std::uint64_t key, const std::array<float, 3>& p) {
        const auto [it, isNew] = byKey.try_emplace(key, static_cast<std::uint32_t>(mesh.vertices.size()));
        if (isNew) mesh.vertices.push_back(p);
        return it->second;
    };
    for (std::uint32_t v = 0; v < parts.size(); ++v) {
        const auto& part = parts[v];
        std::vector<std::uint32_t> out;
        for (std::uint32_t r = 0; r < part.mesh.vertices.size(); ++r)
            out.push_back(vertexOf(part.seamKeys[r] ? part.seamKeys[r] : aliasKey(v, r),
                                   part.mesh.vertices[r]));
        for (const auto& f : part.mesh.faces) mesh.faces.push_back({out[f[0]], out[f[1]], out[f[2]]});
    }
    for (const SeamPatch& patch : patches) {
        std::vector<std::uint32_t> out;
        for (const KeyedVertex& k : patch.loop) out.push_back(vertexOf(k.key, k.position));
        for (const auto& p : patch.added) {
            out.push_back(static_cast<std::uint32_t>(mesh.vertices.size()));
            mesh.vertices.push_back(p);
        }
        for (const auto& f : patch.faces) mesh.faces.push_back({out[f[0]], out[f[1]], out[f[2]]});
    }
    return mesh;
}

} // namespace

TEST_CASE("a hole across a voxel face is joined from both voxels' runs and filled once",
          "[operators][seam_holes]") {
    const auto parts = crossedPlate();
    SeamHoleReport report;
    const auto patches = fillSeamHoles(runsOf(parts), {.maxEdges = 200, .maxDiameter = 0.6},
                                       report, 1u << 20);
    // The hole's 12-edge loop; the plate's border, 60 edges, is wider than 0.6 m.
    CHECK(report.loops == 2);
    CHECK(report.filled == 1);
    CHECK(report.tooLarge == 1);
    REQUIRE(patches.size() == 1);
    CHECK(patches[0].loop.size() == 12);
    // Six of the loop's edges in each voxel: the tie goes to voxel 0.
    CHECK(patches[0].owner == 0);
    const TriangleMesh welded = weldWithPatches(parts, patches);
    CHECK(test::boundaryEdgeCount(welded) == 60);
    CHECK(test::isOrientedManifold(welded));
    for (const auto& p : welded.vertices) CHECK(p[2] == 0.0f);
    // Unfilled, the union has the hole's loop too.
    CHECK(test::boundaryEdgeCount(weldWithPatches(parts, {})) == 72);
}

TEST_CASE("voxels that share a face without a hole there leave no loop on it",
          "[operators][seam_holes]") {
    const auto parts = crossedPlate(false);
    SeamHoleReport report;
    const auto patches = fillSeamHoles(runsOf(parts), {.maxEdges = 200, .maxDiameter = 0.6},
                                       report, 1u << 20);
    CHECK(patches.empty());
    CHECK(report.loops == 1);  // the border
    CHECK(report.tooLarge == 1);
}

TEST_CASE("a hole across a voxel face on a column is filled curved, within 2 mm",
          "[operators][seam_holes]") {
    // hole_filling_test's column (radius 0.5 m, 2 cm quads, a 24 × 20 cm hole), split at
    // z = 0.4 m through the hole.
    constexpr double kRadius = 0.5, kStep = 0.02;
    const auto column = [](int i, int j) {
        const double a = i * kStep / kRadius;
        return Eigen::Vector3d(kRadius * std::cos(a), kRadius * std::sin(a), j * kStep);
    };
    const auto isHole = [](int i, int j) { return i >= 14 && i < 26 && j >= 15 && j < 25; };
    const auto parts = splitSurface(40, 40, 2, column, isHole,
                                    [](int, int j) { return j < 20 ? 0 : 1; });
    SeamHoleReport report;
    const auto patches = fillSeamHoles(runsOf(parts), {.maxEdges = 100, .maxDiameter = 0.5},
                                       report, 1u << 20);
    REQUIRE(report.filled == 1);
    REQUIRE(patches.size() == 1);
    REQUIRE(!patches[0].added.empty());
    double sum = 0, most = 0;
    for (const auto& p : patches[0].added) {
        const double off = std::abs(std::hypot(p[0], p[1]) - kRadius);
        sum += off;
        most = std::max(most, off);
    }
    const double mean = sum / static_cast<double>(patches[0].added.size());
    INFO("mean " << mean * 1000 << " mm, max " << most * 1000 << " mm over "
                 << patches[0].added.size() << " new vertices");
    CHECK(mean < 0.002);
    // A flat patch over the 24 cm wide hole would sag 14 mm below the arc at its middle.
    CHECK(most < 0.005);
    const TriangleMesh welded = weldWithPatches(parts, patches);
    CHECK(test::isOrientedManifold(welded));
    // The hole's 44 edges are gone; the column's border stays.
    CHECK(test::boundaryEdgeCount(weldWithPatches(parts, {})) -
              test::boundaryEdgeCount(welded) == 44);
}

TEST_CASE("seam runs cap their geometry, and a capped hole stays open",
          "[operators][seam_holes]") {
    const auto parts = crossedPlate();
    // Too few bytes for any run with geometry.
    const auto capped = runsOf(parts, 200, 64);
    CHECK(capped[0].cappedRuns > 0);
    SeamHoleReport report;
    CHECK(fillSeamHoles(capped, {.maxEdges = 200, .maxDiameter = 0.6}, report, 1u << 20).empty());
    CHECK(report.capped == 2);  // the hole and the border: neither can be measured any more
    CHECK(report.filled == 0);
    // And a patch budget too small keeps nothing, counted the same way.
    SeamHoleReport small;
    CHECK(fillSeamHoles(runsOf(parts), {.maxEdges = 200, .maxDiameter = 0.6}, small, 16).empty());
    CHECK(small.capped == 1);
    CHECK(small.filled == 0);
}

TEST_CASE("seam runs survive serialization, and bad bytes are refused", "[operators][seam_holes]") {
    const auto runs = runsOf(crossedPlate());
    for (const auto& voxel : runs) {
        std::vector<std::byte> bytes;
        SeamRunsPayload(voxel).serialize(bytes);
        const auto back = SeamRunsPayload::decode(bytes);
        CHECK(static_cast<const SeamRunsPayload&>(*back).runs() == voxel);
        bytes.push_back(std::byte{0});
        CHECK_THROWS_WITH(SeamRunsPayload::decode(bytes), Catch::Contains("trailing bytes"));
        bytes.resize(bytes.size() / 2);
        CHECK_THROWS(SeamRunsPayload::decode(bytes));
    }
    CHECK_THROWS_AS(aliasKey(std::uint32_t{1} << 31, 0), std::invalid_argument);
    CHECK(isAliasKey(aliasKey(3, 7)));
    CHECK(aliasVoxel(aliasKey(3, 7)) == 3);
    CHECK(aliasRank(aliasKey(3, 7)) == 7);
}
