/// @file
/// @brief write_ply: spec, file naming, pieces appended in order equal one whole mesh, wrong ranks
/// refused, normals and confidence written on request and refused when a piece lacks them, empty
/// shards skipped, the shared manifest sorted whatever the close order or thread, written once
/// when the run ends from the log in the work directory (a killed run's log merged by the next
/// run, a torn log line skipped), nothing left behind on failure.
#include "operators/write_ply.h"

#include "engine/errors.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/formats/ply_format.h"
#include "operators/voxels/voxel_shard.h"
#include "tests/support/operator_kit.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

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

std::vector<std::string> filesIn(const std::filesystem::path& dir) {
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(dir))
        names.push_back(entry.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
}

/// A run: a FakeContext whose work directory is a fresh folder of its own (outside the output
/// folders, so that listing them shows only what write_ply writes there).
struct Run {
    std::optional<TempDir> ownWork;
    FakeContext ctx;
    Run() : ownWork(std::in_place, "write_ply_work") { ctx.setWorkDir(ownWork->path()); }
    /// A run in a work directory of the caller's (a resume after a kill, in the same one).
    explicit Run(const std::filesystem::path& workDir) { ctx.setWorkDir(workDir); }
    const std::filesystem::path& work() const { return ctx.workDir(); }
};

/// Runs one write_ply stream over `pieces` in `ctx`'s run and closes it; the run goes on.
void writeStream(const Params& params, const std::shared_ptr<const VoxelInfo>& info,
                 const std::vector<Chunk>& pieces, FakeContext& ctx) {
    CollectingEmitter out;
    WritePly op(params);
    op.open(streamOf(info), ctx);
    for (const Chunk& piece : pieces) op.process(piece, out);
    op.close(out);
    CHECK(out.emitted.empty());
}

/// A run of one write_ply stream over `pieces`, to its end (the manifest is written then).
void writeStream(const Params& params, const std::shared_ptr<const VoxelInfo>& info,
                 const std::vector<Chunk>& pieces) {
    Run run;
    writeStream(params, info, pieces, run.ctx);
    run.ctx.endRun(WritePly::spec());
}

/// The manifest logs in a work directory (file names).
std::vector<std::string> logsIn(const std::filesystem::path& work) {
    if (!std::filesystem::exists(work / "manifests")) return {};
    return filesIn(work / "manifests");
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
    Run run;
    // The later file name closes first: the manifest is sorted, not in close order.
    writeStream(params, second, {pieceChunk(second, 0, 0, {{-0.5f, 0.25f, 7.0f}}, {})}, run.ctx);
    writeStream(params, first, {pieceChunk(first, 0, 0, kGrid, kGridFaces)}, run.ctx);
    run.ctx.endRun(WritePly::spec());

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
    {
        Run run;
        writeStream(plyParams(inOrder.path().string()), first, firstPieces, run.ctx);
        writeStream(plyParams(inOrder.path().string()), second, secondPieces, run.ctx);
        run.ctx.endRun(WritePly::spec());
    }
    {
        Run run;
        writeStream(plyParams(reversed.path().string()), second, secondPieces, run.ctx);
        writeStream(plyParams(reversed.path().string()), first, firstPieces, run.ctx);
        run.ctx.endRun(WritePly::spec());
    }
    {
        // One run, two threads: each its own context (the fake one is not thread-safe), one work
        // directory, so both lines go to one log; ending the run once writes both.
        Run a;
        Run b(a.work());
        {
            std::jthread one(
                [&] { writeStream(plyParams(threaded.path().string()), first, firstPieces, a.ctx); });
            std::jthread two([&] {
                writeStream(plyParams(threaded.path().string()), second, secondPieces, b.ctx);
            });
        }
        CHECK_FALSE(std::filesystem::exists(threaded / "manifest.json"));
        a.ctx.endRun(WritePly::spec());
        b.ctx.endRun(WritePly::spec());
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
    Run run;
    writeStream(plyParams(dir.path().string()), first, {pieceChunk(first, 0, 0, kGrid, kGridFaces)},
                run.ctx);
    writeStream(plyParams(dir.path().string()), empty, {}, run.ctx);
    writeStream(plyParams(dir.path().string()), second,
                {pieceChunk(second, 0, 0, {{-0.5f, 0.25f, 7.0f}}, {})}, run.ctx);
    run.ctx.endRun(WritePly::spec());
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
        // The file's temporary; its faces wait in the hold buffer, so there is no other.
        CHECK(filesIn(dir.path()) ==
              std::vector<std::string>{".s1_voxel_0_1_2.ply.rf-tmp." + std::to_string(::getpid())});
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
    Run run;
    CollectingEmitter out;
    {
        WritePly op(plyParams(dir.path().string(), true));
        op.open(mergedStreamOf(info), run.ctx);
        op.process(
            pieceChunk(info, 0, 0, Vertices(kGrid.begin(), kGrid.begin() + 3), kGridFaces), out);
        op.process(pieceChunk(info, 1, 3, Vertices(kGrid.begin() + 3, kGrid.end()), {}), out);
        op.close(out);
    }
    run.ctx.endRun(WritePly::spec());
    CHECK(filesIn(dir.path()) == std::vector<std::string>{"manifest.json", "voxel_1_2_3.ply"});
    CHECK(readFileBytes(dir / "voxel_1_2_3.ply") == "ply\n"
                                                    "format ascii 1.0\n"
                                                    "comment rangeflow                  \n"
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

namespace {

const Chunk& firstPiece() {
    static const auto info = makeVoxel("s1", {0, 1, 2});
    static const Chunk piece = pieceChunk(info, 0, 0, kGrid, kGridFaces);
    return piece;
}

const Chunk& secondPiece() {
    static const auto info = makeVoxel("s1", {3, 0, -1});
    static const Chunk piece = pieceChunk(info, 0, 0, {{-0.5f, 0.25f, 7.0f}}, {});
    return piece;
}

std::shared_ptr<const VoxelInfo> infoOf(const Chunk& piece) {
    const VoxelInfo& info = static_cast<const MeshPiece&>(*piece.payload).info();
    return makeVoxel(info.scan->name, info.voxel);
}

std::size_t entriesIn(const std::string& manifest) {
    std::size_t n = 0;
    for (std::size_t at = 0; (at = manifest.find("\"file\": ", at)) != std::string::npos; ++at) ++n;
    return n;
}

} // namespace

TEST_CASE("write_ply writes the manifest once, when the run ends: until then each closed stream "
          "is one line of a log in the work directory",
          "[operators][write_ply][manifest]") {
    TempDir dir("write_ply");
    Run run;
    const Params params = plyParams(dir.path().string());
    writeStream(params, infoOf(secondPiece()), {secondPiece()}, run.ctx);
    writeStream(params, infoOf(firstPiece()), {firstPiece()}, run.ctx);

    CHECK(filesIn(dir.path()) ==
          std::vector<std::string>{"s1_voxel_0_1_2.ply", "s1_voxel_3_0_-1.ply"});
    const auto logs = logsIn(run.work());
    REQUIRE(logs.size() == 1);
    CHECK(logs[0].size() == 8 + 6);  // <crc32c, hex>.jsonl
    const std::string log = readFileBytes(run.work() / "manifests" / logs[0]);
    CHECK(std::count(log.begin(), log.end(), '\n') == 2);
    const auto manifest = std::filesystem::absolute(dir / "manifest.json").lexically_normal();
    CHECK(log.rfind("{\"manifest\":\"" + manifest.string() + "\",\"entry\":{\"file\":\"s1_voxel_3_0_-1.ply\"", 0) == 0);

    run.ctx.endRun(WritePly::spec());
    CHECK(readFileBytes(dir / "manifest.json") == kTwoEntryManifest);
    CHECK(filesIn(dir.path()) == std::vector<std::string>{"manifest.json", "s1_voxel_0_1_2.ply",
                                                          "s1_voxel_3_0_-1.ply"});
    // The log is merged and gone, and its folder with it.
    CHECK_FALSE(std::filesystem::exists(run.work() / "manifests"));

    // A later run in the folder that writes nothing new leaves the manifest as it is.
    const auto written = std::filesystem::last_write_time(dir / "manifest.json");
    Run later(run.work());
    writeStream(params, makeVoxel("s1", {5, 5, 5}), {}, later.ctx);  // an empty shard
    later.ctx.endRun(WritePly::spec());
    CHECK(readFileBytes(dir / "manifest.json") == kTwoEntryManifest);
    CHECK(std::filesystem::last_write_time(dir / "manifest.json") == written);
}

TEST_CASE("write_ply: the log of a run killed before its end is merged by the next run in the "
          "same work directory, also for a folder that run writes nothing to",
          "[operators][write_ply][manifest]") {
    TempDir dir("write_ply"), other("write_ply");
    TempDir work("write_ply_work");
    const Params params = plyParams(dir.path().string());
    {
        // Killed: its streams closed (their units journaled), its run never ended.
        Run killed(work.path());
        writeStream(params, infoOf(firstPiece()), {firstPiece()}, killed.ctx);
        writeStream(plyParams(other.path().string()), infoOf(firstPiece()), {firstPiece()},
                    killed.ctx);
    }
    CHECK_FALSE(std::filesystem::exists(dir / "manifest.json"));
    CHECK(logsIn(work.path()).size() == 2);

    // The resumed run skips the first file (done) and writes the second, in `dir` only.
    Run resumed(work.path());
    writeStream(params, infoOf(secondPiece()), {secondPiece()}, resumed.ctx);
    resumed.ctx.endRun(WritePly::spec());
    CHECK(readFileBytes(dir / "manifest.json") == kTwoEntryManifest);
    const std::string otherManifest = readFileBytes(other / "manifest.json");
    CHECK(entriesIn(otherManifest) == 1);
    CHECK(otherManifest.find("\"file\": \"s1_voxel_0_1_2.ply\"") != std::string::npos);
    CHECK(logsIn(work.path()).empty());
}

TEST_CASE("write_ply: a resumed run that opens no write_ply stream (every file was journaled "
          "before the kill) still merges the killed run's log into the manifest",
          "[operators][write_ply][manifest]") {
    TempDir dir("write_ply");
    TempDir work("write_ply_work");
    const Params params = plyParams(dir.path().string());
    {
        Run killed(work.path());
        writeStream(params, infoOf(secondPiece()), {secondPiece()}, killed.ctx);
        writeStream(params, infoOf(firstPiece()), {firstPiece()}, killed.ctx);
    }
    CHECK_FALSE(std::filesystem::exists(dir / "manifest.json"));
    REQUIRE(logsIn(work.path()).size() == 1);

    // What the engine does at the end of a run whose graph has a write_ply node, with no stream.
    Run resumed(work.path());
    resumed.ctx.endRun(WritePly::spec());
    CHECK(readFileBytes(dir / "manifest.json") == kTwoEntryManifest);
    CHECK(logsIn(work.path()).empty());
}

TEST_CASE("write_ply skips a torn log line (a kill during its write), and the next line starts "
          "on a line of its own",
          "[operators][write_ply][manifest]") {
    TempDir dir("write_ply");
    TempDir work("write_ply_work");
    const Params params = plyParams(dir.path().string());
    const bool isTornLast = GENERATE(false, true);
    {
        Run killed(work.path());
        writeStream(params, infoOf(firstPiece()), {firstPiece()}, killed.ctx);
        if (isTornLast) writeStream(params, infoOf(secondPiece()), {secondPiece()}, killed.ctx);
    }
    const auto logs = logsIn(work.path());
    REQUIRE(logs.size() == 1);
    const auto log = work / "manifests" / logs[0];
    const std::string lines = readFileBytes(log);
    // The start of another file's line, cut off: no "\n".
    const std::string torn = lines.substr(0, lines.find('\n') / 2);
    REQUIRE(torn.size() > 10);
    rf::test::writeFileBytes(log, lines + torn);

    Run resumed(work.path());
    if (isTornLast) {
        // The resumed run appends nothing to the log (an empty shard): the torn line stays last.
        writeStream(params, makeVoxel("s1", {5, 5, 5}), {}, resumed.ctx);
        CHECK(readFileBytes(log) == lines + torn);
    } else {
        writeStream(params, infoOf(secondPiece()), {secondPiece()}, resumed.ctx);
        CHECK(readFileBytes(log).rfind(lines + torn + "\n{", 0) == 0);
    }
    resumed.ctx.endRun(WritePly::spec());
    CHECK(readFileBytes(dir / "manifest.json") == kTwoEntryManifest);
    CHECK(logsIn(work.path()).empty());
}

TEST_CASE("write_ply's manifest keeps the entries of an earlier run's manifest whose files are "
          "still there, and a file written again replaces its entry",
          "[operators][write_ply][manifest]") {
    TempDir dir("write_ply");
    const Params params = plyParams(dir.path().string());
    {
        Run run;
        writeStream(params, infoOf(firstPiece()), {firstPiece()}, run.ctx);
        writeStream(params, makeVoxel("s1", {9, 9, 9}),
                    {pieceChunk(makeVoxel("s1", {9, 9, 9}), 0, 0, kGrid, {})}, run.ctx);
        run.ctx.endRun(WritePly::spec());
    }
    std::filesystem::remove(dir / "s1_voxel_9_9_9.ply");
    {
        // Another first file (different bounds) first, then the right one: the later line wins.
        Run run;
        writeStream(params, infoOf(firstPiece()),
                    {pieceChunk(infoOf(firstPiece()), 0, 0, {{5, 5, 5}}, {})}, run.ctx);
        writeStream(params, infoOf(firstPiece()), {firstPiece()}, run.ctx);
        writeStream(params, infoOf(secondPiece()), {secondPiece()}, run.ctx);
        run.ctx.endRun(WritePly::spec());
    }
    CHECK(readFileBytes(dir / "manifest.json") == kTwoEntryManifest);
}

TEST_CASE("write_ply removes the temporaries a dead process left in its folder when the run ends",
          "[operators][write_ply][manifest]") {
    TempDir dir("write_ply");
    // No process has pid 999999999: Linux's pid_max is at most 2^22.
    const std::vector<std::string> stale = {".s1_voxel_5_5_5.ply.vertices.rf-tmp.999999999",
                                            ".s1_voxel_5_5_5.ply.faces.rf-tmp.999999999",
                                            ".s1_voxel_5_5_5.ply.rf-tmp.999999999",
                                            ".manifest.json.rf-tmp.999999999"};
    for (const auto& name : stale) rf::test::writeFileBytes(dir / name, "x");
    const std::string live = ".other.ply.rf-tmp." + std::to_string(::getpid());
    rf::test::writeFileBytes(dir / live, "x");
    // The empty shard that was in flight, redone: nothing is committed, nothing would sweep them.
    writeStream(plyParams(dir.path().string()), makeVoxel("s1", {5, 5, 5}), {});
    CHECK(filesIn(dir.path()) == std::vector<std::string>{live});
}

namespace {

std::shared_ptr<const VoxelInfo> makeLevel(VoxelKey key, const std::string& level, double error) {
    auto info = std::make_shared<VoxelInfo>(*makeMergedVoxel(key));
    info->level = level;
    info->levelErrorM = error;
    return info;
}

} // namespace

TEST_CASE("write_ply writes each level of a merged voxel into the level's folder, and one "
          "manifest lists every level's files with their errors and totals per level",
          "[operators][write_ply][manifest]") {
    TempDir dir("write_ply");
    Run run;
    const Params params = plyParams(dir.path().string());
    const auto full = makeLevel({1, 2, 3}, "full", 0.0025);
    const auto low = makeLevel({1, 2, 3}, "5pct", 0.0075);
    const auto lowOther = makeLevel({0, 0, 0}, "5pct", 0.005);
    const auto write = [&](const std::shared_ptr<const VoxelInfo>& info, Vertices vertices,
                           Faces faces) {
        CollectingEmitter out;
        WritePly op(params);
        op.open(mergedStreamOf(info), run.ctx);
        op.process(pieceChunk(info, 0, 0, std::move(vertices), std::move(faces)), out);
        op.close(out);
    };
    write(full, kGrid, kGridFaces);
    write(low, Vertices(kGrid.begin(), kGrid.begin() + 3), {{0, 1, 2}});
    write(lowOther, Vertices(kGrid.begin() + 3, kGrid.end()), {{0, 1, 2}});
    run.ctx.endRun(WritePly::spec());

    CHECK(filesIn(dir.path()) == std::vector<std::string>{"5pct", "full", "manifest.json"});
    CHECK(filesIn(dir / "5pct") == std::vector<std::string>{"voxel_0_0_0.ply", "voxel_1_2_3.ply"});
    CHECK(filesIn(dir / "full") == std::vector<std::string>{"voxel_1_2_3.ply"});
    CHECK(readPly(dir / "full" / "voxel_1_2_3.ply").faces == kGridFaces);

    const auto manifest = nlohmann::json::parse(readFileBytes(dir / "manifest.json"));
    CHECK(manifest["levels"] == nlohmann::json::parse(R"({
        "5pct": {"files": 2, "vertices": 6, "faces": 2, "max_error": 0.0075},
        "full": {"files": 1, "vertices": 6, "faces": 4, "max_error": 0.0025}})"));
    std::vector<std::string> files, levels;
    for (const auto& m : manifest["meshes"]) {
        files.push_back(m["file"]);
        levels.push_back(m["level"]);
        CHECK(m["scans"] == nlohmann::json::array({"s1", "s2"}));
    }
    CHECK(files == std::vector<std::string>{"5pct/voxel_0_0_0.ply", "5pct/voxel_1_2_3.ply",
                                            "full/voxel_1_2_3.ply"});
    CHECK(levels == std::vector<std::string>{"5pct", "5pct", "full"});
    CHECK(manifest["meshes"][1]["error"] == 0.0075);
    CHECK(manifest["meshes"][2]["voxel"] == nlohmann::json::array({1, 2, 3}));
}

TEST_CASE("write_ply refuses a level that is not a plain folder name", "[operators][write_ply]") {
    TempDir dir("write_ply");
    FakeContext ctx;
    WritePly op(plyParams(dir.path().string()));
    CHECK_THROWS_WITH(op.open(mergedStreamOf(makeLevel({1, 2, 3}, "../up", 0)), ctx),
                      Catch::Contains("is level '../up', which is not a plain folder name"));
    CHECK(filesIn(dir.path()).empty());
}

TEST_CASE("write_ply keeps up to 1 MiB (1/1024 of a smaller budget) of a file's faces in memory",
          "[operators][write_ply]") {
    CHECK(WritePly::faceMemoryBytes(std::uint64_t{4} << 30) == std::size_t{1} << 20);
    CHECK(WritePly::faceMemoryBytes(std::uint64_t{1} << 30) == std::size_t{1} << 20);
    CHECK(WritePly::faceMemoryBytes(std::uint64_t{896} << 20) == std::size_t{896} << 10);
    CHECK(WritePly::faceMemoryBytes(0) == 0);
}

TEST_CASE("write_ply: a file with more faces than it keeps in memory puts the rest in a "
          "temporary, removed at close, and has the bytes of one kept in memory whole",
          "[operators][write_ply]") {
    Vertices vertices;
    Faces faces;
    for (std::uint32_t v = 0; v < 20002; ++v)
        vertices.push_back({0.5f * static_cast<float>(v / 2), static_cast<float>(v % 2), 1.0f});
    for (std::uint32_t f = 0; f < 20000; ++f) faces.push_back({f, f + 1, f + 2});
    const auto info = makeVoxel("s1", {0, 1, 2});
    const auto write = [&](const std::filesystem::path& dir, std::uint64_t budget) {
        Run run;
        run.ctx.setBudgetBytes(budget);
        CollectingEmitter out;
        WritePly op(plyParams(dir.string()));
        op.open(streamOf(info), run.ctx);
        // Two pieces: the faces come with the first, ahead of half their vertices.
        op.process(pieceChunk(info, 0, 0, Vertices(vertices.begin(), vertices.begin() + 10001),
                              faces),
                   out);
        op.process(pieceChunk(info, 1, 10001, Vertices(vertices.begin() + 10001, vertices.end()),
                              {}),
                   out);
        op.close(out);
        run.ctx.endRun(WritePly::spec());
        return out.counters;
    };
    TempDir dir("write_ply");
    const auto whole = write(dir / "whole", std::uint64_t{1} << 30);
    CHECK(whole.at("face_bytes_in_memory") == 13 * 20000);
    CHECK(whole.at("face_bytes_in_temporaries") == 0);
    // 128 KiB in memory: one batch of faces (64 KiB and a record) fits, two do not.
    const auto split = write(dir / "split", std::uint64_t{128} << 20);
    CHECK(split.at("face_bytes_in_memory") > 0);
    CHECK(split.at("face_bytes_in_memory") <= 128 << 10);
    CHECK(split.at("face_bytes_in_temporaries") ==
          13 * 20000 - split.at("face_bytes_in_memory"));
    CHECK(filesIn(dir / "split") ==
          std::vector<std::string>{"manifest.json", "s1_voxel_0_1_2.ply"});
    CHECK(readFileBytes(dir / "split" / "s1_voxel_0_1_2.ply") ==
          readFileBytes(dir / "whole" / "s1_voxel_0_1_2.ply"));
    const PlyMesh mesh = readPly(dir / "split" / "s1_voxel_0_1_2.ply");
    CHECK(mesh.vertices == vertices);
    CHECK(mesh.faces == faces);
}
