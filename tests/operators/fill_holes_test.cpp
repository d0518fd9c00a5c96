#include "operators/fill_holes.h"

#include "engine/errors.h"
#include "engine/params.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/voxels/voxel_shard.h"
#include "tests/support/operator_kit.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <map>
#include <utility>

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;

namespace {

Params fillParams(std::map<std::string, ParamValue> given = {}) {
    Params p;
    for (const auto& spec : FillHoles::spec().params)
        if (spec.defaultValue) p.set(std::string(spec.name), *spec.defaultValue);
    for (auto& [k, v] : given) p.set(k, v);
    return p;
}

std::shared_ptr<const VoxelInfo> mergedVoxel() {
    auto info = std::make_shared<VoxelInfo>();
    info->voxel = {0, 0, 0};
    info->scans = {"s1"};
    return info;
}

/// A 1 m square voxel face of n × n quads at z = 0, with a hole of quads [4, 7) × [4, 6); its
/// x = 1 edge is on the voxel's face (seam vertices) and has a notch there, quads (n−1, 2..3)
/// missing: a hole that touches the seam. Sent as two pieces split at row `split`.
std::vector<Chunk> plateWithHoles(const std::shared_ptr<const VoxelInfo>& info, int n, int split) {
    std::vector<std::array<float, 3>> vertices;
    for (int j = 0; j <= n; ++j)
        for (int i = 0; i <= n; ++i)
            vertices.push_back({static_cast<float>(i) / static_cast<float>(n),
                                static_cast<float>(j) / static_cast<float>(n), 0.0f});
    const auto id = [n](int i, int j) { return static_cast<std::uint32_t>(j * (n + 1) + i); };
    std::vector<std::vector<std::array<std::uint32_t, 3>>> faces(2);
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
            if ((i >= 4 && i < 7 && j >= 4 && j < 6) || (i == n - 1 && j >= 2 && j < 4)) continue;
            // A face belongs to the piece holding its last vertex's row.
            auto& into = faces[j + 1 <= split ? 0 : 1];
            into.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
            into.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
        }
    const std::uint32_t firstOfSecond = id(0, split + 1);
    std::vector<Chunk> chunks;
    for (int part = 0; part < 2; ++part) {
        const std::uint32_t begin = part == 0 ? 0 : firstOfSecond;
        const std::uint32_t end = part == 0 ? firstOfSecond : static_cast<std::uint32_t>(vertices.size());
        std::vector<std::array<float, 3>> own(vertices.begin() + begin, vertices.begin() + end);
        std::vector<SeamVertex> seams;
        for (std::uint32_t v = begin; v < end; ++v)
            if (v % static_cast<std::uint32_t>(n + 1) == static_cast<std::uint32_t>(n))
                seams.push_back({v - begin, 1000 + v});
        chunks.push_back(Chunk{0, static_cast<std::uint64_t>(part),
                               std::make_shared<MeshPiece>(info, begin, std::move(own),
                                                           std::move(faces[part]), std::move(seams))});
    }
    return chunks;
}

struct Filled {
    CollectingEmitter out;
    std::uint64_t inputVertices = 0, inputFaces = 0;
};

Filled runFill(const Params& params, bool spill) {
    const auto info = mergedVoxel();
    FakeContext ctx;
    if (spill)
        ctx.spillHeldPayloads(kMeshPieceKind, [](std::span<const std::byte> b) { return MeshPiece::decode(b); });
    FillHoles op(params);
    StreamInfo stream;
    stream.name = "voxel_0_0_0";
    stream.header = info;
    op.open(stream, ctx);
    Filled filled;
    for (const Chunk& c : plateWithHoles(info, 10, 5)) {
        const auto& piece = c.as<MeshPiece>();
        filled.inputVertices += piece.vertices().size();
        filled.inputFaces += piece.faces().size();
        op.process(c, filled.out);
    }
    CHECK(op.closeWorkingBytes() >= filled.inputFaces * FillHoles::kMeshBytesPerFace);
    op.close(filled.out);
    return filled;
}

} // namespace

TEST_CASE("fill_holes passes the voxel's pieces on and adds one patch piece",
          "[operators][fill_holes]") {
    const Filled filled = runFill(fillParams({{"max_diameter", 0.6}}), false);
    const auto& out = filled.out;
    REQUIRE(out.emitted.size() == 3);
    const auto input = plateWithHoles(mergedVoxel(), 10, 5);
    for (std::size_t k = 0; k < 2; ++k) {
        const auto& got = static_cast<const MeshPiece&>(*out.emitted[k]);
        const auto& want = input[k].as<MeshPiece>();
        CHECK(got.firstVertex() == want.firstVertex());
        CHECK(got.vertices() == want.vertices());
        CHECK(got.faces() == want.faces());
        CHECK(got.seams() == want.seams());
    }
    const auto& patch = static_cast<const MeshPiece&>(*out.emitted[2]);
    CHECK(patch.firstVertex() == filled.inputVertices);
    CHECK(patch.seams().empty());
    // The 3 × 2 quad hole's 10-edge loop: 8 triangles, no larger than the grid's, so none split.
    CHECK(patch.faces().size() == 8);
    CHECK(patch.vertices().empty());
    for (const auto& v : patch.vertices()) CHECK(v[2] == 0.0f);
    // The notch on the seam is left open; the outer border too.
    CHECK(out.counters.at("loops") == 2);  // the hole; the border runs into the notch
    CHECK(out.counters.at("holes_filled") == 1);
    CHECK(out.counters.at("holes_on_seams") == 1);
    CHECK(out.counters.at("added_faces") == patch.faces().size());
    CHECK(out.counters.at("added_vertices") == patch.vertices().size());
}

TEST_CASE("fill_holes gives the same pieces when its input spilled", "[operators][fill_holes]") {
    const Filled inMemory = runFill(fillParams(), false);
    const Filled spilled = runFill(fillParams(), true);
    REQUIRE(inMemory.out.emitted.size() == spilled.out.emitted.size());
    for (std::size_t k = 0; k < inMemory.out.emitted.size(); ++k) {
        std::vector<std::byte> a, b;
        inMemory.out.emitted[k]->serialize(a);
        spilled.out.emitted[k]->serialize(b);
        CHECK(a == b);
    }
}

TEST_CASE("fill_holes leaves holes wider than max_diameter open", "[operators][fill_holes]") {
    const Filled filled = runFill(fillParams({{"max_diameter", 0.2}}), false);
    CHECK(filled.out.emitted.size() == 2);
    CHECK(filled.out.counters.at("holes_filled") == 0);
    CHECK(filled.out.counters.at("holes_too_large") == 1);
}

TEST_CASE("fill_holes refuses per-scan meshes and bad parameters", "[operators][fill_holes]") {
    FillHoles op(fillParams());
    FakeContext ctx;
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "s1";
    auto shard = std::make_shared<VoxelInfo>();
    shard->scan = scan;
    StreamInfo stream;
    stream.name = "s1/voxel_0_0_0";
    stream.header = shard;
    CHECK_THROWS_WITH(op.open(stream, ctx),
                      "stream 's1/voxel_0_0_0' is the mesh of scan 's1' in voxel_0_0_0; "
                      "fill_holes takes merge output, whose seam vertices it keeps, not per-scan "
                      "meshes");
    stream.header = scan;
    CHECK_THROWS_WITH(op.open(stream, ctx),
                      Catch::Contains("stream 's1/voxel_0_0_0' carries a '") &&
                          Catch::Contains("but fill_holes needs merged voxel meshes"));
    CHECK_THROWS_AS(FillHoles(fillParams({{"refine", false}})), ParamError);
    CHECK_NOTHROW(FillHoles(fillParams({{"refine", false}, {"fair", false}})));
}
