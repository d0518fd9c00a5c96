/// @file
/// @brief stitch: spec, two voxels welded along a shared edge into one exact PLY, faces naming
/// earlier pieces remapped, seams that disagree or repeat refused, per-scan input refused,
/// nothing published on failure.
#include "operators/stitch.h"

#include "engine/errors.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/formats/ply_format.h"
#include "operators/voxels/voxel_shard.h"
#include "tests/support/operator_kit.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;
using rf::test::readFileBytes;
using rf::test::TempDir;

using Vertices = std::vector<std::array<float, 3>>;
using Faces = std::vector<std::array<std::uint32_t, 3>>;
using Seams = std::vector<SeamVertex>;

constexpr std::uint64_t kLowKey = 101, kHighKey = 102;  // the shared edge's two lattice edges

std::shared_ptr<const VoxelInfo> mergedVoxel(VoxelKey key) {
    auto info = std::make_shared<VoxelInfo>();
    info->voxel = key;
    info->scans = {"s1", "s2"};
    return info;
}

std::shared_ptr<const VoxelInfo> shardVoxel(VoxelKey key) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "s1";
    scan->width = 4;
    scan->height = 3;
    auto info = std::make_shared<VoxelInfo>();
    info->scan = std::move(scan);
    info->voxel = key;
    return info;
}

const auto kLeft = mergedVoxel({0, 0, 0});
const auto kRight = mergedVoxel({1, 0, 0});

/// The gathered stream stitch sees: members in ascending name order.
StreamInfo gathered(const std::vector<std::shared_ptr<const VoxelInfo>>& members) {
    StreamInfo stream;
    stream.name = "all";
    for (const auto& info : members) {
        stream.memberNames.push_back(info->voxel.name());
        stream.memberHeaders.push_back(info);
    }
    if (!members.empty()) stream.header = members.front();
    return stream;
}

Params stitchParams(const std::string& file, bool ascii = false, const std::string& level = "") {
    Params params;
    params.set("file", file);
    params.set("ascii", ascii);
    params.set("level", level);
    return params;
}

Chunk pieceChunk(const std::shared_ptr<const VoxelInfo>& info, std::uint64_t seq,
                 std::uint64_t firstVertex, Vertices vertices, Faces faces, Seams seams = {}) {
    return Chunk{0, seq,
                 std::make_shared<MeshPiece>(info, firstVertex, std::move(vertices),
                                             std::move(faces), std::move(seams))};
}

/// Unit square [0, 1]² at z = 0, its right edge (x = 1) on the seam; seams listed out of order.
Chunk leftSquare(std::uint64_t seq) {
    return pieceChunk(kLeft, seq, 0, {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}},
                      {{0, 1, 2}, {0, 2, 3}}, {{2, kHighKey}, {1, kLowKey}});
}

/// Unit square [1, 2] × [0, 1] at z = 0, its left edge (x = 1) on the seam.
Chunk rightSquare(std::uint64_t seq, std::array<float, 3> lowSeamVertex = {1, 0, 0}) {
    return pieceChunk(kRight, seq, 0, {lowSeamVertex, {2, 0, 0}, {2, 1, 0}, {1, 1, 0}},
                      {{0, 1, 2}, {0, 2, 3}}, {{0, kLowKey}, {3, kHighKey}});
}

std::vector<std::string> filesIn(const std::filesystem::path& dir) {
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(dir))
        names.push_back(entry.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
}

struct Run {
    CollectingEmitter out;
};

/// Stitches `pieces` as one gathered stream of `members` into `file`, closing it.
Run stitchAll(const std::string& file, const std::vector<std::shared_ptr<const VoxelInfo>>& members,
              const std::vector<Chunk>& pieces) {
    FakeContext ctx(rf::test::HoldBuffers::Forbidden);
    Run run;
    Stitch op(stitchParams(file));
    op.open(gathered(members), ctx);
    for (const Chunk& piece : pieces) op.process(piece, run.out);
    op.close(run.out);
    CHECK(run.out.emitted.empty());
    return run;
}

template <typename T> void appendRaw(std::string& bytes, const T& value) {
    char raw[sizeof(T)];
    std::memcpy(raw, &value, sizeof(T));
    bytes.append(raw, sizeof(T));
}

/// The welded pair, byte for byte: the left square's vertices 0-3, the right square's two own
/// vertices 4-5, and the right square's faces through its seam vertices 1 and 2.
std::string weldedPairBytes() {
    std::string bytes = "ply\n"
                        "format binary_little_endian 1.0\n"
                        "comment rangeflow                  \n"
                        "element vertex 6\n"
                        "property float x\n"
                        "property float y\n"
                        "property float z\n"
                        "element face 4\n"
                        "property list uchar int vertex_indices\n"
                        "end_header\n";
    const Vertices vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {2, 0, 0}, {2, 1, 0}};
    for (const auto& v : vertices)
        for (float c : v) appendRaw(bytes, c);
    const std::vector<std::array<std::int32_t, 3>> faces = {
        {0, 1, 2}, {0, 2, 3}, {1, 4, 5}, {1, 5, 2}};
    for (const auto& f : faces) {
        appendRaw(bytes, std::uint8_t{3});
        for (std::int32_t i : f) appendRaw(bytes, i);
    }
    return bytes;
}

} // namespace

TEST_CASE("stitch spec: one serial mesh_piece input gathered whole, a required file, ascii off "
          "and no level by default",
          "[operators][stitch]") {
    const OperatorSpec spec = Stitch::spec();
    CHECK(spec.op == "stitch");
    REQUIRE(spec.inputs.size() == 1);
    CHECK(spec.inputs[0].name == "mesh");
    CHECK(spec.inputs[0].kind == kMeshPieceKind);
    CHECK(spec.outputs.empty());
    CHECK(spec.concurrency == Concurrency::Serial);
    CHECK(spec.gather == Gather::All);
    REQUIRE(spec.params.size() == 3);
    CHECK(spec.params[0].name == "file");
    CHECK_FALSE(spec.params[0].defaultValue.has_value());
    CHECK(spec.params[1].name == "ascii");
    CHECK(spec.params[1].defaultValue == ParamValue{false});
    CHECK(spec.params[2].name == "level");
    CHECK(spec.params[2].defaultValue == ParamValue{std::string()});
}

TEST_CASE("stitch refuses an empty file or one containing {scan}", "[operators][stitch]") {
    CHECK_THROWS_AS(Stitch(stitchParams("")), ParamError);
    try {
        Stitch op(stitchParams("out/{scan}.ply"));
        FAIL("{scan} was accepted");
    } catch (const ParamError& e) {
        CHECK(e.param() == "file");
        CHECK_THAT(e.what(), Catch::Contains("'out/{scan}.ply' contains {scan}, but stitch writes "
                                             "the union of all merged voxels, which belongs to "
                                             "no scan"));
    }
}

TEST_CASE("stitch welds two squares sharing an edge into one PLY of 6 vertices and 4 faces",
          "[operators][stitch]") {
    TempDir dir("stitch");
    const Run run = stitchAll((dir / "model.ply").string(), {kLeft, kRight},
                              {leftSquare(0), rightSquare(1)});
    CHECK(filesIn(dir.path()) == std::vector<std::string>{"model.ply"});
    CHECK(readFileBytes(dir / "model.ply") == weldedPairBytes());
    CHECK(run.out.counters.at("welded_vertices") == 2);
    CHECK(run.out.counters.at("faces") == 4);
}

TEST_CASE("stitch remaps faces that name vertices of an earlier piece of the same voxel",
          "[operators][stitch]") {
    TempDir dir("stitch");
    // The right square in two pieces: the second one's faces name ranks 0 and 1 of the first,
    // and its seam vertex is its own vertex 1 (voxel rank 3).
    const Chunk first = pieceChunk(kRight, 1, 0, {{1, 0, 0}, {2, 0, 0}}, {}, {{0, kLowKey}});
    const Chunk second = pieceChunk(kRight, 2, 2, {{2, 1, 0}, {1, 1, 0}}, {{0, 1, 2}, {0, 2, 3}},
                                    {{1, kHighKey}});
    stitchAll((dir / "model.ply").string(), {kLeft, kRight}, {leftSquare(0), first, second});
    CHECK(readFileBytes(dir / "model.ply") == weldedPairBytes());
}

TEST_CASE("stitch refuses a seam key whose coordinates differ by even a bit, and publishes "
          "nothing",
          "[operators][stitch]") {
    TempDir dir("stitch");
    const std::string file = (dir / "model.ply").string();
    FakeContext ctx;
    CollectingEmitter out;
    {
        Stitch op(stitchParams(file));
        op.open(gathered({kLeft, kRight}), ctx);
        op.process(leftSquare(0), out);
        // -0 equals 0 as a float but not as bits: the voxels did not share their samples.
        CHECK_THROWS_MATCHES(
            op.process(rightSquare(1, {1, 0, -0.0f}), out), RuntimeError,
            Catch::Matchers::Message(
                "stitch: '" + file + "': seam key 101 is at (1, 0, 0) in voxel_0_0_0 but at "
                "(1, 0, -0) in voxel_1_0_0 (vertex rank 0); seam vertices must be bit-identical, "
                "so the voxels were not merged on one lattice"));
        CHECK(filesIn(dir.path()).size() == 2);  // the PLY writer's two temporaries
    }
    CHECK(filesIn(dir.path()).empty());
}

TEST_CASE("stitch refuses a voxel that names one seam key on two of its vertices",
          "[operators][stitch]") {
    TempDir dir("stitch");
    FakeContext ctx;
    CollectingEmitter out;
    Stitch op(stitchParams((dir / "model.ply").string()));
    op.open(gathered({kLeft}), ctx);
    op.process(pieceChunk(kLeft, 0, 0, {{1, 0, 0}}, {}, {{0, kLowKey}}), out);
    CHECK_THROWS_WITH(op.process(pieceChunk(kLeft, 1, 1, {{1, 0, 0}}, {}, {{0, kLowKey}}), out),
                      Catch::Contains("voxel_0_0_0 names seam key 101 twice (again at vertex "
                                      "rank 1); a lattice edge holds one vertex per voxel"));
}

TEST_CASE("stitch refuses a face naming a rank its voxel has not sent", "[operators][stitch]") {
    TempDir dir("stitch");
    FakeContext ctx;
    CollectingEmitter out;
    Stitch op(stitchParams((dir / "model.ply").string()));
    op.open(gathered({kLeft}), ctx);
    CHECK_THROWS_WITH(
        op.process(pieceChunk(kLeft, 0, 0, {{0, 0, 0}, {1, 0, 0}}, {{0, 1, 2}}), out),
        Catch::Contains("piece 0 of voxel_0_0_0: face 0 names vertex rank 2 but the voxel has "
                        "sent 2 vertices; a face may name only vertices of its own or earlier "
                        "pieces"));
}

TEST_CASE("stitch refuses pieces that skip ranks and a voxel that comes back",
          "[operators][stitch]") {
    TempDir dir("stitch");
    FakeContext ctx;
    CollectingEmitter out;
    Stitch op(stitchParams((dir / "model.ply").string()));
    op.open(gathered({kLeft, kRight}), ctx);
    op.process(pieceChunk(kLeft, 0, 0, {{0, 0, 0}}, {}), out);
    CHECK_THROWS_AS(op.process(pieceChunk(kLeft, 1, 2, {{0, 0, 0}}, {}), out), std::logic_error);
    CHECK_THROWS_AS(op.process(pieceChunk(kRight, 1, 1, {{0, 0, 0}}, {}), out), std::logic_error);
    op.process(pieceChunk(kRight, 2, 0, {{0, 0, 0}}, {}), out);
    CHECK_THROWS_WITH(op.process(pieceChunk(kLeft, 3, 0, {{0, 0, 0}}, {}), out),
                      Catch::Contains("piece 3 starts voxel_0_0_0 again, after it was stitched"));
}

TEST_CASE("stitch refuses per-scan mesh streams: it takes merge output", "[operators][stitch]") {
    TempDir dir("stitch");
    FakeContext ctx;
    CollectingEmitter out;
    const auto shard = shardVoxel({0, 0, 0});
    {
        Stitch op(stitchParams((dir / "model.ply").string()));
        StreamInfo stream = gathered({kLeft, shard});
        stream.memberNames[1] = "s1/voxel_0_0_0";
        CHECK_THROWS_MATCHES(op.open(stream, ctx), RuntimeError,
                             Catch::Matchers::Message(
                                 "stream 's1/voxel_0_0_0' is the mesh of scan 's1' in "
                                 "voxel_0_0_0; stitch takes merge output, not per-scan meshes "
                                 "(write those with write_ply)"));
    }
    {
        Stitch op(stitchParams((dir / "model.ply").string()));
        op.open(gathered({kLeft}), ctx);
        CHECK_THROWS_WITH(op.process(pieceChunk(shard, 0, 0, {{0, 0, 0}}, {}), out),
                          Catch::Contains("stitch takes merge output, not per-scan meshes"));
    }
    CHECK(filesIn(dir.path()).empty());
}

TEST_CASE("stitch with ascii: true writes the same welded mesh as ASCII PLY",
          "[operators][stitch]") {
    TempDir dir("stitch");
    FakeContext ctx;
    CollectingEmitter out;
    Stitch op(stitchParams((dir / "model.ply").string(), true));
    op.open(gathered({kLeft, kRight}), ctx);
    op.process(leftSquare(0), out);
    op.process(rightSquare(1), out);
    op.close(out);
    const PlyMesh mesh = readPly(dir / "model.ply");
    CHECK(mesh.encoding == PlyEncoding::Ascii);
    CHECK(mesh.vertices ==
          Vertices{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {2, 0, 0}, {2, 1, 0}});
    CHECK(mesh.faces == Faces{{0, 1, 2}, {0, 2, 3}, {1, 4, 5}, {1, 5, 2}});
}

TEST_CASE("stitch's memory bounds grow with seam vertices and the voxel's vertices",
          "[operators][stitch]") {
    TempDir dir("stitch");
    FakeContext ctx;
    CollectingEmitter out;
    Stitch op(stitchParams((dir / "model.ply").string()));
    StreamInfo stream = gathered({kLeft, kRight});
    stream.expectedPoints = 8;
    CHECK(op.heldBytesBound(stream) ==
          8 * (Stitch::kSeamEntryBytes + Stitch::kRankEntryBytes) + 2 * Stitch::kVoxelEntryBytes);
    op.open(stream, ctx);
    const Chunk left = leftSquare(0);
    const std::size_t before = op.workingBytes(left);
    CHECK(before >= 2 * Stitch::kSeamEntryBytes + 4 * Stitch::kRankEntryBytes);
    op.process(left, out);
    // The rank table now holds 4 entries that a next piece of the voxel may reallocate.
    CHECK(op.workingBytes(left) == before + 4 * Stitch::kRankEntryBytes);
}

namespace {

std::shared_ptr<const VoxelInfo> atLevel(const std::shared_ptr<const VoxelInfo>& voxel,
                                         const std::string& level) {
    auto info = std::make_shared<VoxelInfo>(*voxel);
    info->level = level;
    info->levelErrorM = 0.001;
    return info;
}

/// `square`'s piece again, as the voxel's mesh at another level.
Chunk withInfo(const Chunk& square, const std::shared_ptr<const VoxelInfo>& info,
               std::uint64_t seq) {
    const auto& piece = square.as<MeshPiece>();
    return Chunk{0, seq,
                 std::make_shared<MeshPiece>(info, piece.firstVertex(), piece.vertices(),
                                             piece.faces(), piece.seams())};
}

} // namespace

TEST_CASE("stitch with a level welds that level's streams and passes over the other levels",
          "[operators][stitch]") {
    TempDir dir("stitch");
    const auto leftFull = atLevel(kLeft, "full"), left5 = atLevel(kLeft, "5pct");
    const auto rightFull = atLevel(kRight, "full"), right5 = atLevel(kRight, "5pct");
    // Gathered in member-name order: voxel_0_0_0/5pct, voxel_0_0_0/full, voxel_1_0_0/5pct, ...
    // The other level's pieces are a unit square elsewhere, so welding them would show.
    const Chunk elsewhere = pieceChunk(kLeft, 0, 0, {{5, 5, 5}, {6, 5, 5}, {6, 6, 5}}, {{0, 1, 2}});
    FakeContext ctx(rf::test::HoldBuffers::Forbidden);
    CollectingEmitter out;
    Stitch op(stitchParams((dir / "model.ply").string(), false, "full"));
    op.open(gathered({left5, leftFull, right5, rightFull}), ctx);
    op.process(withInfo(elsewhere, left5, 0), out);
    op.process(withInfo(leftSquare(0), leftFull, 1), out);
    op.process(withInfo(elsewhere, right5, 2), out);
    op.process(withInfo(rightSquare(0), rightFull, 3), out);
    op.close(out);
    CHECK(readFileBytes(dir / "model.ply") == weldedPairBytes());
    CHECK(out.counters.at("faces") == 4);
}

TEST_CASE("stitch refuses levels it was not told to pick, a level on merge's output and a level "
          "no stream carries",
          "[operators][stitch]") {
    TempDir dir("stitch");
    const std::string file = (dir / "model.ply").string();
    FakeContext ctx(rf::test::HoldBuffers::Forbidden);
    const auto leftFull = atLevel(kLeft, "full"), left5 = atLevel(kLeft, "5pct");
    {
        Stitch op(stitchParams(file));
        CHECK_THROWS_MATCHES(
            op.open(gathered({left5, leftFull}), ctx), RuntimeError,
            Catch::Matchers::Message("stream 'voxel_0_0_0' is level '5pct' of voxel_0_0_0 "
                                     "(decimate's output), where every voxel comes once per "
                                     "level; give stitch a level to weld"));
    }
    {
        Stitch op(stitchParams(file, false, "full"));
        CHECK_THROWS_WITH(op.open(gathered({kLeft}), ctx),
                          Catch::Contains("stitch was given level 'full' but stream "
                                          "'voxel_0_0_0' carries no level (merge's output)"));
    }
    {
        Stitch op(stitchParams(file, false, "10pct"));
        CHECK_THROWS_WITH(op.open(gathered({left5, leftFull}), ctx),
                          Catch::Contains("stitch was given level '10pct' but no stream carries "
                                          "it; the levels here are 5pct, full"));
    }
    CHECK_THROWS_AS(Stitch(stitchParams(file, false, "../full")), ParamError);
    CHECK(filesIn(dir.path()).empty());
}
