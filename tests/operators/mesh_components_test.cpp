/// @file
/// @brief mesh_components: a voxel's components by shared vertex ranks across pieces (numbered by
/// lowest rank, with triangles, boxes and seams), unused vertices in none, bad pieces refused;
/// voxels' components joined through seam keys; a random mesh against a breadth-first search.
#include "operators/mesh/mesh_components.h"

#include "operators/mesh/mesh_piece.h"
#include "operators/voxels/voxel_shard.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <memory>
#include <random>
#include <stdexcept>
#include <vector>

namespace {

using namespace rf;

using Vertices = std::vector<std::array<float, 3>>;
using Faces = std::vector<std::array<std::uint32_t, 3>>;

std::shared_ptr<const VoxelInfo> merged() {
    auto info = std::make_shared<VoxelInfo>();
    info->voxel = {0, 0, 0};
    return info;
}

MeshPiece piece(std::uint64_t firstVertex, Vertices vertices, Faces faces,
                std::vector<SeamVertex> seams = {}) {
    return MeshPiece(merged(), firstVertex, std::move(vertices), std::move(faces),
                     std::move(seams));
}

/// Vertex v at (v, 0, 0) for v in [first, first + count).
Vertices row(std::uint32_t first, std::uint32_t count) {
    Vertices out;
    for (std::uint32_t v = first; v < first + count; ++v) out.push_back({float(v), 0, 0});
    return out;
}

VoxelComponents voxelWith(std::vector<ComponentSummary> components,
                          std::vector<ComponentSeam> seams) {
    VoxelComponents voxel;
    voxel.components = std::move(components);
    voxel.seams = std::move(seams);
    return voxel;
}

ComponentSummary summaryOf(std::uint64_t triangles, std::array<float, 3> min,
                           std::array<float, 3> max) {
    ComponentSummary s;
    s.triangles = triangles;
    s.min = min;
    s.max = max;
    return s;
}

} // namespace

TEST_CASE("mesh components: a component's diameter is its box diagonal, 0 without vertices",
          "[operators][mesh_components]") {
    ComponentSummary s;
    CHECK(s.diameter() == 0.0);
    s.addVertex({1, 2, 3});
    CHECK(s.diameter() == 0.0);
    s.addVertex({4, 6, 3});
    CHECK(s.diameter() == Approx(5.0));
    ComponentSummary other;
    other.triangles = 2;
    other.addVertex({1, 2, 15});
    s.triangles = 3;
    s.merge(other);
    CHECK(s.triangles == 5);
    CHECK(s.min == std::array<float, 3>{1, 2, 3});
    CHECK(s.max == std::array<float, 3>{4, 6, 15});
    CHECK(s.diameter() == Approx(13.0));
}

TEST_CASE("mesh components: faces sharing vertex ranks are one component, numbered by lowest "
          "rank, with triangle counts, boxes and seams",
          "[operators][mesh_components]") {
    VoxelComponentLabeler labeler;
    // Ranks 0-3: a quad (two faces sharing an edge); 4-6: a triangle; 7-9 and 3: a fan that
    // touches the quad only at vertex 3; 10: a vertex no face names.
    labeler.addPiece(piece(0, row(0, 7), {{0, 1, 2}, {0, 2, 3}, {4, 5, 6}},
                           {{6, 600}, {1, 100}}));
    labeler.addPiece(piece(7, row(7, 4), {{3, 7, 8}, {3, 8, 9}}, {{3, 1000}, {1, 800}}));
    CHECK(labeler.vertexCount() == 11);
    CHECK(labeler.faceCount() == 5);
    CHECK(labeler.seamCount() == 4);
    const VoxelComponents voxel = labeler.finish();

    CHECK(voxel.vertexComponent ==
          std::vector<std::uint32_t>{0, 0, 0, 0, 1, 1, 1, 0, 0, 0, kNoComponent});
    REQUIRE(voxel.components.size() == 2);
    CHECK(voxel.components[0].triangles == 4);
    CHECK(voxel.components[0].min == std::array<float, 3>{0, 0, 0});
    CHECK(voxel.components[0].max == std::array<float, 3>{9, 0, 0});
    CHECK(voxel.components[1].triangles == 1);
    CHECK(voxel.components[1].min == std::array<float, 3>{4, 0, 0});
    CHECK(voxel.components[1].max == std::array<float, 3>{6, 0, 0});
    // In rank order; the seam at rank 10 belongs to no face, so to no component.
    CHECK(voxel.seams ==
          std::vector<ComponentSeam>{{100, 0}, {600, 1}, {800, 0}});
    // Finished: the next voxel starts at rank 0.
    CHECK(labeler.vertexCount() == 0);
    CHECK(labeler.faceCount() == 0);
}

TEST_CASE("mesh components: a later piece's face joins two components of earlier pieces, and "
          "numbering follows the lowest rank, not the order faces came",
          "[operators][mesh_components]") {
    VoxelComponentLabeler labeler;
    labeler.addPiece(piece(0, row(0, 6), {{3, 4, 5}, {0, 1, 2}}));
    labeler.addPiece(piece(6, row(6, 3), {{6, 7, 8}}));
    labeler.addPiece(piece(9, {}, {{8, 5, 2}}));  // no vertices of its own
    const VoxelComponents joined = labeler.finish();
    CHECK(joined.components.size() == 1);
    CHECK(joined.components[0].triangles == 4);
    CHECK(joined.vertexComponent == std::vector<std::uint32_t>(9, 0));

    labeler.addPiece(piece(0, row(0, 6), {{3, 4, 5}, {0, 1, 2}}));
    const VoxelComponents apart = labeler.finish();
    REQUIRE(apart.components.size() == 2);
    CHECK(apart.vertexComponent == std::vector<std::uint32_t>{0, 0, 0, 1, 1, 1});
    CHECK(apart.components[0].max == std::array<float, 3>{2, 0, 0});
}

TEST_CASE("mesh components: a piece that does not continue the ranks, or names a rank not sent, "
          "is refused and adds nothing",
          "[operators][mesh_components]") {
    VoxelComponentLabeler labeler;
    labeler.addPiece(piece(0, row(0, 3), {{0, 1, 2}}));
    CHECK_THROWS_WITH(labeler.addPiece(piece(4, row(4, 3), {{4, 5, 6}})),
                      Catch::Contains("starts at vertex rank 4 but the voxel has 3 vertices"));
    CHECK_THROWS_WITH(labeler.addPiece(piece(3, row(3, 3), {{3, 4, 5}, {2, 5, 6}})),
                      Catch::Contains("face 1 names vertex rank 6 but the voxel has sent 6"));
    CHECK(labeler.vertexCount() == 3);
    CHECK(labeler.faceCount() == 1);
    CHECK(labeler.finish().components.size() == 1);
}

TEST_CASE("mesh components: components sharing a seam key join across voxels, the others stay "
          "whole in their voxel",
          "[operators][mesh_components]") {
    SeamComponentJoiner joiner;
    // Voxel A: component 0 touches keys 1 and 2, component 1 none, component 2 key 9.
    const auto a = joiner.addVoxel(voxelWith(
        {summaryOf(5, {0, 0, 0}, {1, 1, 0}), summaryOf(2, {0, 0, 1}, {0, 0, 1}),
         summaryOf(1, {0, 0, 5}, {0, 1, 5})},
        {{1, 0}, {2, 0}, {9, 2}}));
    REQUIRE(a.size() == 3);
    CHECK(a[1] == SeamComponentJoiner::kWithinVoxel);
    // Voxel B: component 0 has key 2 (joins A's 0), component 1 key 7 (nobody else).
    const auto b = joiner.addVoxel(
        voxelWith({summaryOf(4, {1, 0, 0}, {2, 1, 0}), summaryOf(3, {1, 0, 4}, {2, 0, 4})},
                  {{2, 0}, {7, 1}}));
    // Voxel C: one component with keys 7 and 9, which joins B's 1 and A's 2.
    const auto c =
        joiner.addVoxel(voxelWith({summaryOf(6, {2, 0, 4}, {3, 2, 5})}, {{7, 0}, {9, 0}}));
    CHECK(joiner.nodeCount() == 5);

    const std::uint32_t first = joiner.rootOf(a[0]);
    CHECK(first == a[0]);
    CHECK(joiner.rootOf(b[0]) == first);
    CHECK(joiner.summary(first).triangles == 9);
    CHECK(joiner.summary(first).max == std::array<float, 3>{2, 1, 0});

    const std::uint32_t second = joiner.rootOf(c[0]);
    CHECK(second == a[2]);  // the lowest node of the three
    CHECK(joiner.rootOf(b[1]) == second);
    CHECK(joiner.summary(second).triangles == 10);
    CHECK(joiner.summary(second).min == std::array<float, 3>{0, 0, 4});
    CHECK(joiner.summary(second).max == std::array<float, 3>{3, 2, 5});

    joiner.forgetSeams();
    CHECK(joiner.rootOf(b[1]) == second);  // the joins stay
    CHECK_THROWS_AS(joiner.addVoxel(VoxelComponents{}), std::logic_error);
    CHECK_THROWS_AS(joiner.rootOf(5), std::out_of_range);
}

TEST_CASE("mesh components: random meshes in random pieces are labeled as a breadth-first search "
          "over shared vertices finds their components",
          "[operators][mesh_components]") {
    std::mt19937 engine(12);
    const auto random = [&](std::uint32_t below) {
        return static_cast<std::uint32_t>(engine() % below);
    };
    for (int trial = 0; trial < 20; ++trial) {
        const std::uint32_t n = 50 + random(200);
        Faces faces;
        const std::uint32_t faceCount = random(n / 2 + 1);
        // Faces on nearby ranks make many small components and a few large ones.
        for (std::uint32_t f = 0; f < faceCount; ++f) {
            const std::uint32_t a = random(n);
            std::uint32_t b = (a + 1 + random(6)) % n, c = (a + 7 + random(6)) % n;
            if (b == c) c = (c + 1) % n;
            faces.push_back({a, b, c});
        }
        // Reference: breadth-first search over the vertex-face graph.
        std::vector<std::vector<std::uint32_t>> facesOf(n);
        for (std::uint32_t f = 0; f < faces.size(); ++f)
            for (std::uint32_t v : faces[f]) facesOf[v].push_back(f);
        std::vector<std::uint32_t> reference(n, kNoComponent);
        std::uint32_t components = 0;
        for (std::uint32_t start = 0; start < n; ++start) {
            if (reference[start] != kNoComponent || facesOf[start].empty()) continue;
            std::vector<std::uint32_t> todo{start};
            reference[start] = components;
            while (!todo.empty()) {
                const std::uint32_t v = todo.back();
                todo.pop_back();
                for (std::uint32_t f : facesOf[v])
                    for (std::uint32_t w : faces[f])
                        if (reference[w] == kNoComponent) {
                            reference[w] = components;
                            todo.push_back(w);
                        }
            }
            ++components;
        }

        // Pieces cut at random ranks; each face goes to the piece of its highest rank.
        std::vector<std::uint32_t> cuts{0, n};
        for (int k = 0; k < 3; ++k) cuts.push_back(random(n));
        std::sort(cuts.begin(), cuts.end());
        VoxelComponentLabeler labeler;
        for (std::size_t p = 0; p + 1 < cuts.size(); ++p) {
            Faces own;
            for (const auto& f : faces) {
                const std::uint32_t top = std::max({f[0], f[1], f[2]});
                if (top >= cuts[p] && top < cuts[p + 1]) own.push_back(f);
            }
            labeler.addPiece(piece(cuts[p], row(cuts[p], cuts[p + 1] - cuts[p]), own));
        }
        const VoxelComponents voxel = labeler.finish();
        INFO("trial " << trial);
        CHECK(voxel.vertexComponent == reference);
        REQUIRE(voxel.components.size() == components);
        std::vector<std::uint64_t> triangles(components, 0);
        for (const auto& f : faces) ++triangles[reference[f[0]]];
        for (std::uint32_t c = 0; c < components; ++c)
            CHECK(voxel.components[c].triangles == triangles[c]);
    }
}
