/// @file
/// @brief write_ply: spec, file naming, pieces appended in order equal one whole mesh, wrong ranks
/// refused, normals and confidence written on request and refused when a piece lacks them, empty
/// shards skipped, the shared manifest sorted whatever the close order or thread,
/// nothing left behind on failure.
#include "operators/write_ply.h"

#include "engine/errors.h"
#include "operators/common/mesh_piece.h"
#include "operators/common/ply_format.h"
#include "operators/common/voxel_shard.h"
#include "tests/support/operator_kit.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace {

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;
using rf::test::readFileBytes;
using rf::test::TempDir;

using Vertices = std::vector<std::array<float, 3>>;
using Faces = std::vector<std::array<std::uint32_t, 3>>;

std::shared_ptr<const VoxelInfo> makeVoxel(const std::string& scanName, VoxelKey key) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = scanName;
    scan->width = 4;
    scan->height = 3;
    auto info = std::make_shared<VoxelInfo>();
    info->scan = std::move(scan);
    info->voxel = key;
    return info;
}

StreamInfo streamOf(const std::shared_ptr<const VoxelInfo>& info) {
    StreamInfo stream;
    stream.name = info->scan->name + "/" + info->voxel.name();
    stream.header = info;
    return stream;
}

Params plyParams(const std::string& dir, bool ascii = false, bool normals = false,
                 bool confidence = false) {
    Params params;
    params.set("dir", dir);
    params.set("ascii", ascii);
    params.set("normals", normals);
    params.set("confidence", confidence);
    return params;
}

Chunk pieceChunk(const std::shared_ptr<const VoxelInfo>& info, std::uint64_t seq,
                 std::uint64_t firstVertex, Vertices vertices, Faces faces) {
    return Chunk{0, seq,
                 std::make_shared<MeshPiece>(info, firstVertex, std::move(vertices),
                                             std::move(faces))};
}

/// A 2 x 3 grid of vertices (two rows) and its four triangles.
const Vertices kGrid = {{0.0f, 0.0f, 1.0f},  {0.5f, 0.0f, 1.25f}, {1.0f, 0.0f, 1.0f},
                        {0.0f, -2.0f, 1.5f}, {0.5f, -2.0f, 1.0f}, {1.0f, -2.0f, 3.0f}};
const Faces kGridFaces = {{0, 3, 1}, {1, 3, 4}, {1, 4, 2}, {2, 4, 5}};

/// Runs one write_ply stream over `pieces` and closes it.
void writeStream(const Params& params, const std::shared_ptr<const VoxelInfo>& info,
                 const std::vector<Chunk>& pieces) {
    FakeContext ctx;
    CollectingEmitter out;
    WritePly op(params);
    op.open(streamOf(info), ctx);
    for (const Chunk& piece : pieces) op.process(piece, out);
    op.close(out);
    CHECK(out.emitted.empty());
}

std::vector<std::string> filesIn(const std::filesystem::path& dir) {
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(dir))
        names.push_back(entry.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
}

/// The manifest two voxel meshes of scan "s1" give: entries sorted by file name.
const std::string kTwoEntryManifest = R"({
  "version": 1,
  "meshes": [
    {
      "file": "s1_voxel_0_1_2.ply",
      "scan": "s1",
      "voxel": [
        0,
        1,
        2
      ],
      "bounds": {
        "min": [
          0.0,
          -2.0,
          1.0
        ],
        "max": [
          1.0,
          0.0,
          3.0
        ]
      },
      "vertices": 6,
      "faces": 4
    },
    {
      "file": "s1_voxel_3_0_-1.ply",
      "scan": "s1",
      "voxel": [
        3,
        0,
        -1
      ],
      "bounds": {
        "min": [
          -0.5,
          0.25,
          7.0
        ],
        "max": [
          -0.5,
          0.25,
          7.0
        ]
      },
      "vertices": 1,
      "faces": 0
    }
  ]
}
)";

} // namespace

TEST_CASE("write_ply spec: one serial mesh_piece input, a required dir and ascii off by default",
          "[operators][write_ply]") {
    const OperatorSpec spec = WritePly::spec();
    CHECK(spec.op == "write_ply");
    REQUIRE(spec.inputs.size() == 1);
    CHECK(spec.inputs[0].kind == kMeshPieceKind);
    CHECK(spec.outputs.empty());
    CHECK(spec.concurrency == Concurrency::Serial);
    REQUIRE(spec.params.size() == 4);
    CHECK(spec.params[0].name == "dir");
    CHECK_FALSE(spec.params[0].defaultValue.has_value());
    CHECK(spec.params[1].name == "ascii");
    CHECK(spec.params[1].defaultValue == ParamValue{false});
    CHECK(spec.params[2].name == "normals");
    CHECK(spec.params[3].name == "confidence");
    for (std::size_t k = 2; k < 4; ++k) {
        CHECK(spec.params[k].type == ParamType::Bool);
        CHECK(spec.params[k].defaultValue == ParamValue{false});
        CHECK_FALSE(spec.params[k].doc.empty());
    }
    CHECK_THROWS_AS(WritePly(plyParams("")), ParamError);
}

TEST_CASE("write_ply: two pieces appended in order give the same file as one piece, named "
          "<scan>_voxel_<x>_<y>_<z>.ply",
          "[operators][write_ply]") {
    TempDir dir("write_ply");
    const auto info = makeVoxel("s1", {0, 1, 2});
    writeStream(plyParams((dir / "one").string()), info,
                {pieceChunk(info, 0, 0, kGrid, kGridFaces)});
    // The first piece's faces name the second piece's vertices (the row below), as triangulate's
    // do.
    writeStream(plyParams((dir / "{scan}-two").string()), info,
                {pieceChunk(info, 0, 0, Vertices(kGrid.begin(), kGrid.begin() + 3), kGridFaces),
                 pieceChunk(info, 1, 3, Vertices(kGrid.begin() + 3, kGrid.end()), {})});

    const std::string one = readFileBytes(dir / "one" / "s1_voxel_0_1_2.ply");
    CHECK(one == readFileBytes(dir / "s1-two" / "s1_voxel_0_1_2.ply"));
    const PlyMesh mesh = readPly(dir / "one" / "s1_voxel_0_1_2.ply");
    CHECK(mesh.encoding == PlyEncoding::BinaryLittleEndian);
    CHECK(mesh.vertices == kGrid);
    CHECK(mesh.faces == kGridFaces);
    CHECK(filesIn(dir / "one") == std::vector<std::string>{"manifest.json", "s1_voxel_0_1_2.ply"});
}

TEST_CASE("write_ply with ascii: true writes the same mesh as ASCII PLY", "[operators][write_ply]") {
    TempDir dir("write_ply");
    const auto info = makeVoxel("s1", {0, 1, 2});
    writeStream(plyParams(dir.path().string(), true), info,
                {pieceChunk(info, 0, 0, kGrid, kGridFaces)});
    const PlyMesh mesh = readPly(dir / "s1_voxel_0_1_2.ply");
    CHECK(mesh.encoding == PlyEncoding::Ascii);
    CHECK(mesh.vertices == kGrid);
    CHECK(mesh.faces == kGridFaces);
}

TEST_CASE("write_ply refuses a piece that does not continue the vertex ranks",
          "[operators][write_ply]") {
    TempDir dir("write_ply");
    const auto info = makeVoxel("s1", {0, 1, 2});
    const std::uint64_t firstVertex = GENERATE(2u, 4u);
    FakeContext ctx;
    CollectingEmitter out;
    {
        WritePly op(plyParams(dir.path().string()));
        op.open(streamOf(info), ctx);
        op.process(pieceChunk(info, 0, 0, Vertices(kGrid.begin(), kGrid.begin() + 3), {}), out);
        CHECK_THROWS_MATCHES(
            op.process(pieceChunk(info, 1, firstVertex, Vertices(kGrid.begin() + 3, kGrid.end()),
                                  {}),
                       out),
            std::logic_error,
            Catch::Matchers::Message(
                "write_ply: '" + (dir / "s1_voxel_0_1_2.ply").string() + "': piece 1 starts at "
                "vertex rank " + std::to_string(firstVertex) +
                " but 3 vertices were written; pieces must arrive in order, each continuing the "
                "ranks of the one before"));
    }
    CHECK(filesIn(dir.path()).empty());
}

TEST_CASE("write_ply: two voxel streams give two files and a manifest listing both, sorted by "
          "file name",
          "[operators][write_ply]") {
    TempDir dir("write_ply");
    const auto first = makeVoxel("s1", {0, 1, 2});
    const auto second = makeVoxel("s1", {3, 0, -1});
    const Params params = plyParams(dir.path().string());
    // The later file name closes first: the manifest is sorted, not in close order.
    writeStream(params, second, {pieceChunk(second, 0, 0, {{-0.5f, 0.25f, 7.0f}}, {})});
    writeStream(params, first, {pieceChunk(first, 0, 0, kGrid, kGridFaces)});

    CHECK(filesIn(dir.path()) == std::vector<std::string>{"manifest.json", "s1_voxel_0_1_2.ply",
                                                          "s1_voxel_3_0_-1.ply"});
    CHECK(readFileBytes(dir / "manifest.json") == kTwoEntryManifest);
}

TEST_CASE("write_ply: closing the streams in the other order or on two threads gives a "
          "byte-identical manifest",
          "[operators][write_ply]") {
    const auto first = makeVoxel("s1", {0, 1, 2});
    const auto second = makeVoxel("s1", {3, 0, -1});
    const std::vector<Chunk> firstPieces = {pieceChunk(first, 0, 0, kGrid, kGridFaces)};
    const std::vector<Chunk> secondPieces = {
        pieceChunk(second, 0, 0, {{-0.5f, 0.25f, 7.0f}}, {})};

    TempDir inOrder("write_ply"), reversed("write_ply"), threaded("write_ply");
    writeStream(plyParams(inOrder.path().string()), first, firstPieces);
    writeStream(plyParams(inOrder.path().string()), second, secondPieces);
    writeStream(plyParams(reversed.path().string()), second, secondPieces);
    writeStream(plyParams(reversed.path().string()), first, firstPieces);
    {
        std::jthread a([&] { writeStream(plyParams(threaded.path().string()), first, firstPieces); });
        std::jthread b(
            [&] { writeStream(plyParams(threaded.path().string()), second, secondPieces); });
    }

    const std::string manifest = readFileBytes(inOrder / "manifest.json");
    CHECK(manifest == kTwoEntryManifest);
    CHECK(readFileBytes(reversed / "manifest.json") == manifest);
    CHECK(readFileBytes(threaded / "manifest.json") == manifest);
    CHECK(readFileBytes(reversed / "s1_voxel_0_1_2.ply") ==
          readFileBytes(inOrder / "s1_voxel_0_1_2.ply"));
}

TEST_CASE("write_ply writes no file and no manifest entry for an empty shard",
          "[operators][write_ply]") {
    TempDir dir("write_ply");
    const auto empty = makeVoxel("s1", {5, 5, 5});
    writeStream(plyParams(dir.path().string()), empty, {pieceChunk(empty, 0, 0, {}, {})});
    CHECK(filesIn(dir.path()).empty());

    const auto first = makeVoxel("s1", {0, 1, 2});
    const auto second = makeVoxel("s1", {3, 0, -1});
    writeStream(plyParams(dir.path().string()), first, {pieceChunk(first, 0, 0, kGrid, kGridFaces)});
    writeStream(plyParams(dir.path().string()), empty, {});
    writeStream(plyParams(dir.path().string()), second,
                {pieceChunk(second, 0, 0, {{-0.5f, 0.25f, 7.0f}}, {})});
    CHECK(readFileBytes(dir / "manifest.json") == kTwoEntryManifest);
}

TEST_CASE("write_ply leaves no file, final or temporary, when the stream fails before close",
          "[operators][write_ply]") {
    TempDir dir("write_ply");
    const auto info = makeVoxel("s1", {0, 1, 2});
    FakeContext ctx;
    CollectingEmitter out;
    {
        WritePly op(plyParams(dir.path().string()));
        op.open(streamOf(info), ctx);
        op.process(pieceChunk(info, 0, 0, kGrid, kGridFaces), out);
        CHECK(filesIn(dir.path()).size() == 2);  // the PLY writer's two temporaries
    }
    CHECK(filesIn(dir.path()).empty());
}

TEST_CASE("write_ply publishes nothing when a face names a vertex that never arrived",
          "[operators][write_ply]") {
    TempDir dir("write_ply");
    const auto info = makeVoxel("s1", {0, 1, 2});
    FakeContext ctx;
    CollectingEmitter out;
    {
        WritePly op(plyParams(dir.path().string()));
        op.open(streamOf(info), ctx);
        op.process(
            pieceChunk(info, 0, 0, Vertices(kGrid.begin(), kGrid.begin() + 3), kGridFaces), out);
        CHECK_THROWS_WITH(op.close(out), Catch::Contains("a face names vertex 5 but only 3 "
                                                         "vertices were written; the file was "
                                                         "not written"));
    }
    CHECK(filesIn(dir.path()).empty());
}

TEST_CASE("write_ply refuses a stream without a voxel header", "[operators][write_ply]") {
    TempDir dir("write_ply");
    FakeContext ctx;
    WritePly op(plyParams(dir.path().string()));
    StreamInfo stream;
    stream.name = "s1";
    stream.header = std::make_shared<ScanInfo>();
    CHECK_THROWS_MATCHES(op.open(stream, ctx), RuntimeError,
                         Catch::Matchers::Message(
                             "stream 's1' carries a 'scan_info' header, but write_ply needs a "
                             "(scan, voxel) stream with a 'voxel_info' header (the mesh pieces "
                             "of triangulate)"));
    stream.header = nullptr;
    CHECK_THROWS_WITH(op.open(stream, ctx), Catch::StartsWith("stream 's1' carries no header"));
}

TEST_CASE("write_ply refuses a second stream writing the same file while the first is open",
          "[operators][write_ply]") {
    TempDir dir("write_ply");
    const auto info = makeVoxel("s1", {0, 1, 2});
    FakeContext ctx;
    WritePly first(plyParams(dir.path().string()));
    first.open(streamOf(info), ctx);
    WritePly second(plyParams(dir.path().string() + "/."));
    CHECK_THROWS_AS(second.open(streamOf(info), ctx), ParamError);
}

namespace {

std::shared_ptr<const VoxelInfo> makeMergedVoxel(VoxelKey key) {
    auto info = std::make_shared<VoxelInfo>();
    info->voxel = key;
    info->scans = {"s1", "s2"};
    return info;
}

StreamInfo mergedStreamOf(const std::shared_ptr<const VoxelInfo>& info) {
    StreamInfo stream;
    stream.name = info->voxel.name();
    stream.header = info;
    return stream;
}

} // namespace

TEST_CASE("write_ply writes a merged voxel as voxel_<x>_<y>_<z>.ply, listed with its scans and no "
          "scan",
          "[operators][write_ply]") {
    TempDir dir("write_ply");
    const auto info = makeMergedVoxel({1, 2, 3});
    FakeContext ctx;
    CollectingEmitter out;
    {
        WritePly op(plyParams(dir.path().string(), true));
        op.open(mergedStreamOf(info), ctx);
        op.process(
            pieceChunk(info, 0, 0, Vertices(kGrid.begin(), kGrid.begin() + 3), kGridFaces), out);
        op.process(pieceChunk(info, 1, 3, Vertices(kGrid.begin() + 3, kGrid.end()), {}), out);
        op.close(out);
    }
    CHECK(filesIn(dir.path()) == std::vector<std::string>{"manifest.json", "voxel_1_2_3.ply"});
    CHECK(readFileBytes(dir / "voxel_1_2_3.ply") == "ply\n"
                                                    "format ascii 1.0\n"
                                                    "comment rangeflow\n"
                                                    "element vertex 6\n"
                                                    "property float x\n"
                                                    "property float y\n"
                                                    "property float z\n"
                                                    "element face 4\n"
                                                    "property list uchar int vertex_indices\n"
                                                    "end_header\n"
                                                    "0 0 1\n"
                                                    "0.5 0 1.25\n"
                                                    "1 0 1\n"
                                                    "0 -2 1.5\n"
                                                    "0.5 -2 1\n"
                                                    "1 -2 3\n"
                                                    "3 0 3 1\n"
                                                    "3 1 3 4\n"
                                                    "3 1 4 2\n"
                                                    "3 2 4 5\n");
    CHECK(readFileBytes(dir / "manifest.json") == R"({
  "version": 1,
  "meshes": [
    {
      "file": "voxel_1_2_3.ply",
      "voxel": [
        1,
        2,
        3
      ],
      "scans": [
        "s1",
        "s2"
      ],
      "bounds": {
        "min": [
          0.0,
          -2.0,
          1.0
        ],
        "max": [
          1.0,
          0.0,
          3.0
        ]
      },
      "vertices": 6,
      "faces": 4
    }
  ]
}
)");
}

TEST_CASE("write_ply refuses {scan} in dir for a merged voxel, which belongs to no scan",
          "[operators][write_ply]") {
    TempDir dir("write_ply");
    const auto info = makeMergedVoxel({1, 2, 3});
    FakeContext ctx;
    const std::string pattern = (dir / "{scan}").string();
    WritePly op(plyParams(pattern));
    try {
        op.open(mergedStreamOf(info), ctx);
        FAIL("open() accepted {scan} for a merged voxel");
    } catch (const ParamError& e) {
        CHECK(e.param() == "dir");
        CHECK_THAT(e.what(), Catch::Contains("'" + pattern + "' contains {scan}, but stream "
                                             "'voxel_1_2_3' is a merged voxel, which belongs to "
                                             "no scan"));
    }
    CHECK(filesIn(dir.path()).empty());
}

namespace {

const Vertices kGridNormals = {{0, 0, -1}, {0, 0.6f, -0.8f}, {0, 0, -1},
                               {0, 0, -1}, {0, 0, 0},        {1, 0, 0}};
const std::vector<float> kGridConfidence = {1.0f, 0.75f, 0.5f, 0.25f, 0.0f, 0.125f};

Chunk normalChunk(const std::shared_ptr<const VoxelInfo>& info, std::uint64_t seq,
                  std::size_t first, std::size_t count, Faces faces) {
    const auto from = static_cast<std::ptrdiff_t>(first);
    const auto to = static_cast<std::ptrdiff_t>(first + count);
    return Chunk{0, seq,
                 std::make_shared<MeshPiece>(
                     info, first, Vertices(kGrid.begin() + from, kGrid.begin() + to),
                     std::move(faces), std::vector<SeamVertex>{},
                     Vertices(kGridNormals.begin() + from, kGridNormals.begin() + to),
                     std::vector<float>(kGridConfidence.begin() + from,
                                        kGridConfidence.begin() + to))};
}

} // namespace

TEST_CASE("write_ply with normals: true and confidence: true writes both per vertex, in binary and "
          "ascii",
          "[operators][write_ply]") {
    const bool ascii = GENERATE(false, true);
    TempDir dir("write_ply");
    const auto info = makeVoxel("s1", {0, 1, 2});
    writeStream(plyParams(dir.path().string(), ascii, true, true), info,
                {normalChunk(info, 0, 0, 3, kGridFaces), normalChunk(info, 1, 3, 3, {})});
    const std::string bytes = readFileBytes(dir / "s1_voxel_0_1_2.ply");
    CHECK(bytes.find("property float z\nproperty float nx\nproperty float ny\nproperty float "
                     "nz\nproperty float confidence\nelement face 4\n") != std::string::npos);
    const PlyMesh mesh = readPly(dir / "s1_voxel_0_1_2.ply");
    CHECK(mesh.vertices == kGrid);
    CHECK(mesh.normals == kGridNormals);
    CHECK(mesh.confidence == kGridConfidence);
    CHECK(mesh.faces == kGridFaces);
}

TEST_CASE("write_ply with normals: true alone writes normals and no confidence",
          "[operators][write_ply]") {
    TempDir dir("write_ply");
    const auto info = makeVoxel("s1", {0, 1, 2});
    writeStream(plyParams(dir.path().string(), false, true, false), info,
                {normalChunk(info, 0, 0, 6, kGridFaces)});
    const PlyMesh mesh = readPly(dir / "s1_voxel_0_1_2.ply");
    CHECK(mesh.normals == kGridNormals);
    CHECK(mesh.confidence.empty());
    CHECK(readFileBytes(dir / "s1_voxel_0_1_2.ply").find("confidence") == std::string::npos);
}

TEST_CASE("write_ply refuses a piece without the normals or confidence it was asked for, and "
          "leaves no file",
          "[operators][write_ply]") {
    const bool wantNormals = GENERATE(true, false);
    TempDir dir("write_ply");
    const auto info = makeVoxel("s1", {0, 1, 2});
    const auto path = dir / "s1_voxel_0_1_2.ply";
    FakeContext ctx;
    CollectingEmitter out;
    {
        WritePly op(plyParams(dir.path().string(), false, wantNormals, !wantNormals));
        op.open(streamOf(info), ctx);
        op.process(normalChunk(info, 0, 0, 3, kGridFaces), out);
        const std::string what = wantNormals ? "normals" : "confidence";
        CHECK_THROWS_MATCHES(
            op.process(pieceChunk(info, 1, 3, Vertices(kGrid.begin() + 3, kGrid.end()), {}), out),
            RuntimeError,
            Catch::Matchers::Message(path.string() + ": piece 1 carries no " + what +
                                     ", but write_ply was given " + what +
                                     ": true; this input carries no " + what +
                                     " (triangulate's pieces do, merge's do not): set " + what +
                                     ": false for it"));
    }
    CHECK(filesIn(dir.path()).empty());
}
