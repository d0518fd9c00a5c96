#include "operators/fill_holes.h"

#include "engine/errors.h"
#include "engine/params.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/voxels/voxel_shard.h"
#include "operators/mesh/seam_holes.h"
#include "operators/mesh/seam_runs_payload.h"
#include "tests/support/operator_kit.h"
#include "tests/support/split_surface.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <functional>
#include <map>
#include <set>
#include <utility>

using namespace rf;
using rf::test::FakeContext;
using rf::test::SubstreamCollectingEmitter;

namespace {

Params fillParams(std::map<std::string, ParamValue> given = {}) {
    Params p;
    for (const auto& spec : FillHoles::spec().params)
        if (spec.defaultValue) p.set(std::string(spec.name), *spec.defaultValue);
    for (auto& [k, v] : given) p.set(k, v);
    return p;
}

std::shared_ptr<const VoxelInfo> mergedVoxel(VoxelKey voxel = {0, 0, 0}) {
    auto info = std::make_shared<VoxelInfo>();
    info->voxel = voxel;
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
    SubstreamCollectingEmitter out;
    std::uint64_t inputVertices = 0, inputFaces = 0;
};

void spillBoth(FakeContext& ctx) {
    ctx.spillHeldPayloads(kMeshPieceKind, [](std::span<const std::byte> b) { return MeshPiece::decode(b); });
    ctx.spillHeldPayloads(kSeamRunsKind, [](std::span<const std::byte> b) { return SeamRunsPayload::decode(b); });
}

/// Runs fill_holes over `chunks` (voxel after voxel) as one gathered stream.
void runOver(const Params& params, const std::vector<Chunk>& chunks, bool spill, Filled& filled) {
    FakeContext ctx;
    if (spill) spillBoth(ctx);
    FillHoles op(params);
    StreamInfo stream;
    stream.name = "all";
    op.open(stream, ctx);
    for (const Chunk& c : chunks) {
        const auto& piece = c.as<MeshPiece>();
        filled.inputVertices += piece.vertices().size();
        filled.inputFaces += piece.faces().size();
        CHECK(op.workingBytes(c) >= FillHoles::kVoxelEntryBytes);
        op.process(c, filled.out);
    }
    CHECK(op.closeWorkingBytes() >= filled.inputFaces * FillHoles::kMeshBytesPerFace);
    op.close(filled.out);
    // The pieces and the seam runs, each held once: a voxel's pieces are read in place to
    // build its mesh, then popped when it is sent.
    CHECK(ctx.holdCounts().buffers == 2);
    CHECK(ctx.holdCounts().pushes == ctx.holdCounts().pops);
    CHECK(ctx.holdCounts().reads >= static_cast<int>(chunks.size()));
}

Filled runFill(const Params& params, bool spill) {
    Filled filled;
    runOver(params, plateWithHoles(mergedVoxel(), 10, 5), spill, filled);
    return filled;
}

const MeshPiece& pieceAt(const Filled& filled, std::size_t k) {
    return static_cast<const MeshPiece&>(*filled.out.substreams.at(k).payload);
}

} // namespace

TEST_CASE("fill_holes passes the voxel's pieces on and adds one patch piece",
          "[operators][fill_holes]") {
    const Filled filled = runFill(fillParams({{"max_diameter", 0.6}}), false);
    const auto& out = filled.out;
    REQUIRE(out.substreams.size() == 3);
    CHECK(out.emitted.empty());
    for (const auto& emission : out.substreams) CHECK(emission.name == "voxel_0_0_0");
    const auto input = plateWithHoles(mergedVoxel(), 10, 5);
    for (std::size_t k = 0; k < 2; ++k) {
        const auto& got = pieceAt(filled, k);
        const auto& want = input[k].as<MeshPiece>();
        CHECK(got.firstVertex() == want.firstVertex());
        CHECK(got.vertices() == want.vertices());
        CHECK(got.faces() == want.faces());
        CHECK(got.seams() == want.seams());
    }
    const auto& patch = pieceAt(filled, 2);
    CHECK(patch.firstVertex() == filled.inputVertices);
    CHECK(patch.seams().empty());
    // The 3 × 2 quad hole's 10-edge loop: 8 triangles, no larger than the grid's, so none split.
    CHECK(patch.faces().size() == 8);
    CHECK(patch.vertices().empty());
    for (const auto& v : patch.vertices()) CHECK(v[2] == 0.0f);
    // The notch on the seam has no neighbour to share it: with the border it runs into, it is
    // one loop of the model, too wide to fill.
    CHECK(out.counters.at("loops") == 2);  // the hole; the border runs into the notch
    CHECK(out.counters.at("holes_filled") == 1);
    CHECK(out.counters.at("holes_on_seams") == 1);
    CHECK(out.counters.at("seam_loops") == 1);
    CHECK(out.counters.at("seam_holes_too_large") == 1);
    CHECK(out.counters.at("seam_holes_filled") == 0);
    CHECK(out.counters.at("added_faces") == patch.faces().size());
    CHECK(out.counters.at("added_vertices") == patch.vertices().size());
}

TEST_CASE("fill_holes gives the same pieces when its input spilled", "[operators][fill_holes]") {
    const Filled inMemory = runFill(fillParams(), false);
    const Filled spilled = runFill(fillParams(), true);
    REQUIRE(inMemory.out.substreams.size() == spilled.out.substreams.size());
    for (std::size_t k = 0; k < inMemory.out.substreams.size(); ++k) {
        std::vector<std::byte> a, b;
        inMemory.out.substreams[k].payload->serialize(a);
        spilled.out.substreams[k].payload->serialize(b);
        CHECK(a == b);
    }
}

TEST_CASE("fill_holes leaves holes wider than max_diameter open", "[operators][fill_holes]") {
    const Filled filled = runFill(fillParams({{"max_diameter", 0.2}}), false);
    CHECK(filled.out.substreams.size() == 2);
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

namespace {

/// crossedPlate of seam_holes_test as merge would send it: voxel_0_0_0 (x < 1) then voxel_1_0_0.
std::vector<Chunk> crossedPlateChunks(
    const std::function<bool(int, int)>& isHole = [](int i, int j) {
        return i >= 8 && i < 12 && j >= 4 && j < 6;
    }) {
    const auto parts = test::splitSurface(
        20, 10, 2, [](int i, int j) { return Eigen::Vector3d(i / 10.0, j / 10.0, 0.0); },
        isHole, [](int i, int) { return i < 10 ? 0 : 1; });
    return {Chunk{0, 0, test::pieceOf(parts[0], mergedVoxel({0, 0, 0}))},
            Chunk{0, 1, test::pieceOf(parts[1], mergedVoxel({1, 0, 0}))}};
}

/// Whether every seam vertex of each voxel's mesh has a boundary edge there (decimate needs it).
bool areSeamsOnBorders(const std::vector<std::vector<std::shared_ptr<const MeshPiece>>>& voxels) {
    for (const auto& pieces : voxels) {
        TriangleMesh mesh;
        std::vector<std::uint32_t> seams;
        for (const auto& piece : pieces) {
            for (const SeamVertex& s : piece->seams())
                seams.push_back(static_cast<std::uint32_t>(piece->firstVertex() + s.vertex));
            mesh.vertices.insert(mesh.vertices.end(), piece->vertices().begin(), piece->vertices().end());
            mesh.faces.insert(mesh.faces.end(), piece->faces().begin(), piece->faces().end());
        }
        std::set<std::uint32_t> onBorder;
        for (const BoundaryHalfEdge& e : boundaryHalfEdges(mesh)) {
            onBorder.insert(e.from);
            onBorder.insert(e.to);
        }
        for (std::uint32_t v : seams)
            if (!onBorder.count(v)) return false;
    }
    return true;
}

std::vector<std::vector<std::shared_ptr<const MeshPiece>>> byVoxel(const Filled& filled) {
    std::map<std::string, std::vector<std::shared_ptr<const MeshPiece>>> named;
    for (const auto& e : filled.out.substreams)
        named[e.name].push_back(std::static_pointer_cast<const MeshPiece>(e.payload));
    std::vector<std::vector<std::shared_ptr<const MeshPiece>>> voxels;
    for (auto& [name, pieces] : named) voxels.push_back(std::move(pieces));
    return voxels;
}

} // namespace

TEST_CASE("fill_holes fills a hole across a voxel face once, welded in by shared keys",
          "[operators][fill_holes]") {
    Filled filled;
    runOver(fillParams({{"max_diameter", 0.6}}), crossedPlateChunks(), false, filled);
    const auto& out = filled.out;
    CHECK(out.counters.at("seam_holes_filled") == 1);
    CHECK(out.counters.at("seam_loops") == 2);  // the hole and the plate's border
    CHECK(out.counters.at("holes_filled") == 0);
    const auto voxels = byVoxel(filled);
    REQUIRE(voxels.size() == 2);
    // voxel_0_0_0 takes the patch (a tie: six of the loop's edges each), with copies of
    // voxel_1_0_0's five rim vertices off the face; voxel_1_0_0 marks those five as shared.
    REQUIRE(voxels[0].size() == 2);
    REQUIRE(voxels[1].size() == 1);
    const auto& patch = *voxels[0][1];
    CHECK(patch.firstVertex() == voxels[0][0]->vertices().size());
    CHECK(patch.seams().size() == 5);
    const auto& marked = *voxels[1][0];
    std::size_t aliases = 0;
    for (const SeamVertex& s : marked.seams())
        if (isAliasKey(s.key)) ++aliases;
    CHECK(aliases == 5);
    for (const SeamVertex& s : patch.seams()) CHECK(isAliasKey(s.key));
    const TriangleMesh welded = test::weldBySeamKeys(voxels);
    CHECK(test::boundaryEdgeCount(welded) == 60);  // the plate's border only
    CHECK(test::isOrientedManifold(welded));
    CHECK(areSeamsOnBorders(voxels));
    // Without the patch the union still has the hole's 12 edges.
    auto unpatched = voxels;
    unpatched[0].pop_back();
    CHECK(test::boundaryEdgeCount(test::weldBySeamKeys(unpatched)) == 72);

    // The same bytes when every hold buffer spilled.
    Filled spilled;
    runOver(fillParams({{"max_diameter", 0.6}}), crossedPlateChunks(), true, spilled);
    REQUIRE(spilled.out.substreams.size() == out.substreams.size());
    for (std::size_t k = 0; k < out.substreams.size(); ++k) {
        std::vector<std::byte> a, b;
        out.substreams[k].payload->serialize(a);
        spilled.out.substreams[k].payload->serialize(b);
        CHECK(a == b);
        CHECK(out.substreams[k].name == spilled.out.substreams[k].name);
    }
}

TEST_CASE("fill_holes gives a hole that touches a voxel face from one side to the voxel it is "
          "in, so every seam vertex stays on its voxel's border",
          "[operators][fill_holes]") {
    // Quads [10, 12) × [4, 6): in voxel_1_0_0 only, along the face. Voxel_0_0_0's face edges
    // there are the loop's too, so the patch in voxel_0_0_0 would close its seam vertex (1, 0.5).
    Filled filled;
    runOver(fillParams({{"max_diameter", 0.6}}),
            crossedPlateChunks([](int i, int j) { return i >= 10 && i < 12 && j >= 4 && j < 6; }),
            false, filled);
    CHECK(filled.out.counters.at("seam_holes_filled") == 1);
    const auto voxels = byVoxel(filled);
    REQUIRE(voxels.size() == 2);
    CHECK(voxels[0].size() == 1);
    CHECK(voxels[1].size() == 2);  // its piece and the patch
    CHECK(areSeamsOnBorders(voxels));
    const TriangleMesh welded = test::weldBySeamKeys(voxels);
    CHECK(test::boundaryEdgeCount(welded) == 60);
    CHECK(test::isOrientedManifold(welded));
}

TEST_CASE("fill_holes leaves open a hole that no voxel can take without closing a seam vertex "
          "inside it",
          "[operators][fill_holes]") {
    // Quads [5, 10) × [5, 9) in voxel_0_0_0 and [10, 11) × [2, 6) in voxel_1_0_0: one hole, open
    // along the face where it overlaps (y 0.5 to 0.6). Each voxel's face edges beside the other
    // voxel's part are the loop's, two in a row, so either voxel taking the patch would close a
    // seam vertex inside its mesh.
    Filled filled;
    runOver(fillParams({{"max_diameter", 1.0}}),
            crossedPlateChunks([](int i, int j) {
                return (i >= 5 && i < 10 && j >= 5 && j < 9) || (i == 10 && j >= 2 && j < 6);
            }),
            false, filled);
    for (const auto& [name, n] : filled.out.counters) INFO(name << " " << n);
    CHECK(filled.out.counters.at("seam_loops") == 2);  // the hole and the plate's border
    CHECK(filled.out.counters.at("seam_holes_unowned") == 1);
    CHECK(filled.out.counters.at("seam_holes_filled") == 0);
    CHECK(areSeamsOnBorders(byVoxel(filled)));
}
