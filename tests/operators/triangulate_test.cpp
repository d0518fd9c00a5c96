/// @file
/// @brief triangulate: the connectivity function, quad splitting and winding, MeshPiece's
/// encoding, pieces with one halo row below meshing exactly like the whole shard, and per-vertex
/// normals and viewing-angle confidence.
#include "operators/triangulate.h"

#include "engine/errors.h"
#include "tests/support/operator_kit.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <utility>

using namespace rf;

namespace {

using Face = std::array<std::uint32_t, 3>;

std::shared_ptr<const VoxelInfo> makeInfo(std::array<double, 3> scanner = {0, 0, 0}) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "scan";
    scan->width = 10;
    scan->height = 8;
    scan->scanner = scanner;
    auto info = std::make_shared<VoxelInfo>();
    info->scan = scan;
    info->voxel = {1, 2, 3};
    info->extendedBox = {{-1, -1, -1}, {1, 1, 1}};
    return info;
}

ShardPoint pt(std::int32_t i, std::int32_t j, float x, float y, float z) { return {i, j, x, y, z}; }

/// A shard of rows [0, 2) holding `points` (sorted), no halo, ranks from 0.
VoxelShard quadShard(std::vector<ShardPoint> points, std::array<double, 3> scanner = {0, 0, 0}) {
    return VoxelShard(makeInfo(scanner), 0, 2, 0, std::move(points), 0, 0);
}

/// The corners of quad (0, 0) as grid points spaced `step` metres at depth `z`.
std::vector<ShardPoint> squareQuad(float step, float z) {
    return {pt(0, 0, 0, 0, z), pt(1, 0, step, 0, z), pt(0, 1, 0, step, z), pt(1, 1, step, step, z)};
}

/// Faces with their indices sorted: which vertices are joined, whatever the winding.
std::vector<Face> joined(const std::vector<Face>& faces) {
    std::vector<Face> out = faces;
    for (Face& f : out) std::sort(f.begin(), f.end());
    return out;
}

TriangulateSettings onlyDistance(double maxEdgeMeters) {
    TriangulateSettings s;
    s.maxEdgeMeters = maxEdgeMeters;
    s.maxEdgeRatio = 0;
    return s;
}

/// n · (scanner − centroid) of a face whose ranks index `points`.
double facing(const Face& f, const std::vector<ShardPoint>& points, std::array<double, 3> s) {
    auto at = [&](std::uint32_t r) {
        const ShardPoint& p = points[r];
        return std::array<double, 3>{p.x, p.y, p.z};
    };
    const auto a = at(f[0]), b = at(f[1]), c = at(f[2]);
    const std::array<double, 3> u{b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    const std::array<double, 3> v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const std::array<double, 3> n{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                                  u[0] * v[1] - u[1] * v[0]};
    double d = 0;
    for (int k = 0; k < 3; ++k) d += n[k] * (s[k] - (a[k] + b[k] + c[k]) / 3);
    return d;
}

} // namespace

TEST_CASE("connectivity accepts an edge exactly at max_edge and rejects one a hair longer",
          "[operators][triangulate]") {
    const std::array<double, 3> scanner{0, 0, 0};
    REQUIRE(connects({0, 0, 100}, {3, 4, 100}, scanner, onlyDistance(5.0)));
    const TriangulateSettings hairShort = onlyDistance(std::nextafter(5.0, 0.0));
    REQUIRE_FALSE(connects({0, 0, 100}, {3, 4, 100}, scanner, hairShort));
}

TEST_CASE("a triangle whose longest edge equals max_edge is kept, and dropped for a hair less",
          "[operators][triangulate]") {
    // Legs 3 and 4, diagonal exactly 5: the longest edge decides.
    const VoxelShard shard =
        quadShard({pt(0, 0, 0, 0, 100), pt(1, 0, 3, 0, 100), pt(0, 1, 0, 4, 100)});
    REQUIRE(triangulateShard(shard, onlyDistance(5.0))->faces().size() == 1);
    REQUIRE(triangulateShard(shard, onlyDistance(std::nextafter(5.0, 0.0)))->faces().empty());
}

TEST_CASE("the ratio rule connects a long far edge that the distance rule rejects",
          "[operators][triangulate]") {
    TriangulateSettings settings;  // 0.03 m, 0.0002
    const std::array<double, 3> scanner{0, 0, 0};
    // 0.05 m at 1000 m is a ratio of 0.00005; at 5 m it is 0.01.
    REQUIRE(connects({0, 0, 1000}, {0.05, 0, 1000}, scanner, settings));
    REQUIRE_FALSE(connects({0, 0, 5}, {0.05, 0, 5}, scanner, settings));
    REQUIRE_FALSE(connects({0, 0, 1000}, {0.05, 0, 1000}, scanner, onlyDistance(0.03)));

    REQUIRE(triangulateShard(quadShard(squareQuad(0.05f, 1000)), settings)->faces().size() == 2);
    REQUIRE(triangulateShard(quadShard(squareQuad(0.05f, 5)), settings)->faces().empty());
}

TEST_CASE("a full quad of close points gives two triangles split along the shorter diagonal",
          "[operators][triangulate]") {
    TriangulateSettings settings;
    SECTION("p1-p4 shorter") {
        const VoxelShard shard = quadShard({pt(0, 0, 0, 0, 5), pt(1, 0, 0.012f, 0, 5),
                                            pt(0, 1, 0, 0.012f, 5), pt(1, 1, 0.01f, 0.01f, 5)});
        REQUIRE(joined(triangulateShard(shard, settings)->faces()) ==
                std::vector<Face>{{0, 1, 3}, {0, 2, 3}});
    }
    SECTION("p2-p3 shorter") {
        const VoxelShard shard = quadShard({pt(0, 0, -0.002f, -0.002f, 5), pt(1, 0, 0.01f, 0, 5),
                                            pt(0, 1, 0, 0.01f, 5), pt(1, 1, 0.012f, 0.012f, 5)});
        REQUIRE(joined(triangulateShard(shard, settings)->faces()) ==
                std::vector<Face>{{0, 1, 2}, {1, 2, 3}});
    }
    SECTION("a tie splits along p1-p4") {
        REQUIRE(joined(triangulateShard(quadShard(squareQuad(0.01f, 5)), settings)->faces()) ==
                std::vector<Face>{{0, 1, 3}, {0, 2, 3}});
    }
}

TEST_CASE("a full quad gives one triangle when one half spans a depth jump, none when all do",
          "[operators][triangulate]") {
    TriangulateSettings settings;
    // p4 lies 1 m deeper, so p2-p3 is the shorter diagonal and only (p1, p2, p3) connects.
    const VoxelShard oneJump = quadShard({pt(0, 0, 0, 0, 5), pt(1, 0, 0.01f, 0, 5),
                                          pt(0, 1, 0, 0.01f, 5), pt(1, 1, 0.01f, 0.01f, 6)});
    REQUIRE(joined(triangulateShard(oneJump, settings)->faces()) == std::vector<Face>{{0, 1, 2}});
    REQUIRE(triangulateShard(quadShard(squareQuad(0.1f, 5)), settings)->faces().empty());
}

TEST_CASE("a quad with one corner missing gives one triangle of the other three, with two none",
          "[operators][triangulate]") {
    TriangulateSettings settings;
    const int missing = GENERATE(0, 1, 2, 3);
    std::vector<ShardPoint> points = squareQuad(0.01f, 5);
    points.erase(points.begin() + missing);
    const auto faces = triangulateShard(quadShard(points), settings)->faces();
    REQUIRE(joined(faces) == std::vector<Face>{{0, 1, 2}});

    points.erase(points.begin());
    REQUIRE(triangulateShard(quadShard(points), settings)->faces().empty());
}

TEST_CASE("every triangle faces the scanner, whichever side of the surface it stands",
          "[operators][triangulate]") {
    TriangulateSettings settings;
    const std::array<double, 3> scanner = GENERATE(std::array<double, 3>{0, 0, 0},
                                                   std::array<double, 3>{0, 0, 10});
    std::vector<ShardPoint> full = squareQuad(0.01f, 5);
    std::vector<ShardPoint> three = full;
    three.erase(three.begin() + 1);
    for (const auto& points : {full, three}) {
        const auto faces = triangulateShard(quadShard(points, scanner), settings)->faces();
        REQUIRE(!faces.empty());
        for (const Face& f : faces) CHECK(facing(f, points, scanner) > 0);
    }
}

TEST_CASE("columns wrap around at the seam of a full panorama only", "[operators][triangulate]") {
    // Columns 9 and 0 are close, but image neighbours only when the scan covers 360 degrees.
    const std::vector<ShardPoint> points = {pt(0, 0, 0, 0, 5), pt(9, 0, 0.01f, 0, 5),
                                            pt(0, 1, 0, 0.01f, 5), pt(9, 1, 0.01f, 0.01f, 5)};
    REQUIRE(triangulateShard(quadShard(points), TriangulateSettings{})->faces().empty());
    for (double fov : {180.0, 359.0, 360.0}) {
        INFO("field of view " << fov);
        auto info = std::make_shared<VoxelInfo>(*makeInfo());
        auto scan = std::make_shared<ScanInfo>(*info->scan);
        scan->horizontalFovDeg = fov;
        info->scan = scan;
        const auto faces = triangulateShard(VoxelShard(info, 0, 2, 0, points, 0, 0),
                                            TriangulateSettings{})->faces();
        // The wrap's quad: p1 = (9, 0), p2 = (0, 0), p3 = (9, 1), p4 = (0, 1), ranks 1, 0, 3, 2;
        // its diagonals tie, so the split is p1-p4: (p1, p2, p4) and (p1, p4, p3).
        if (fov == 360.0) CHECK(joined(faces) == std::vector<Face>{{0, 1, 2}, {1, 2, 3}});
        else CHECK(faces.empty());
    }
}

namespace {

/// A 10 × 8 image on a tilted plane, with a 0.5 m step at column 6, a few holes and an empty row.
std::vector<ShardPoint> tiltedImage() {
    std::vector<ShardPoint> points;
    for (std::int32_t j = 0; j < 8; ++j)
        for (std::int32_t i = 0; i < 10; ++i) {
            const bool hole = j == 5 || (i == 2 && j == 1) || (i == 7 && j == 3) ||
                              (i == 0 && j == 6) || (i == 4 && j == 7);
            if (hole) continue;
            const float step = i >= 6 ? 0.5f : 0.0f;
            points.push_back(pt(i, j, 0.01f * static_cast<float>(i), 0.01f * static_cast<float>(j),
                                5.0f + 0.004f * static_cast<float>(i) +
                                    0.002f * static_cast<float>(j) + step));
        }
    return points;
}

/// Rows [firstRow, firstRow + rows) of `image` as one piece, with `haloAbove` and `haloBelow`
/// halo rows (clipped at the grid border, as the engine attaches them).
VoxelShard pieceOf(const std::shared_ptr<const VoxelInfo>& info,
                   const std::vector<ShardPoint>& image, std::int64_t firstRow, int rows,
                   int haloAbove, int haloBelow) {
    std::vector<ShardPoint> stored;
    std::size_t above = 0, below = 0;
    std::uint64_t firstRank = 0;
    for (const ShardPoint& p : image) {
        if (p.j < firstRow) ++firstRank;
        if (p.j >= firstRow - haloAbove && p.j < firstRow + rows + haloBelow) {
            stored.push_back(p);
            above += p.j < firstRow ? 1 : 0;
            below += p.j >= firstRow + rows ? 1 : 0;
        }
    }
    return VoxelShard(info, firstRow, rows, firstRank, std::move(stored), above, below);
}

} // namespace

TEST_CASE("pieces of 1, 2 and 3 rows with a halo row below mesh exactly like the whole shard",
          "[operators][triangulate]") {
    TriangulateSettings settings;
    const auto info = makeInfo({0.1, -0.2, 0});
    const std::vector<ShardPoint> image = tiltedImage();
    const auto whole = triangulateShard(VoxelShard(info, 0, 8, 0, image, 0, 0), settings);
    REQUIRE(whole->vertices().size() == image.size());
    REQUIRE(whole->faces().size() > 60);  // the plane meshes, not just a few quads

    const int pieceRows = GENERATE(1, 2, 3);
    // Halo made by hand as the contract says (without and with the unused row above), or by
    // VoxelShard::withHalo from the neighbouring pieces, as the engine does.
    const int haloSource = GENERATE(0, 1, 2);
    std::vector<VoxelShard> bare;
    for (std::int64_t first = 0; first < 8; first += pieceRows) {
        const int rows = static_cast<int>(std::min<std::int64_t>(pieceRows, 8 - first));
        bare.push_back(pieceOf(info, image, first, rows, 0, 0));
    }
    std::vector<std::array<float, 3>> vertices;
    std::vector<Face> faces;
    for (std::size_t k = 0; k < bare.size(); ++k) {
        std::shared_ptr<const VoxelShard> haloed;
        if (haloSource < 2) {
            haloed = std::make_shared<VoxelShard>(
                pieceOf(info, image, bare[k].firstRow(), bare[k].rowCount(), haloSource, 1));
        } else {
            std::vector<const Payload*> above, below;
            for (std::size_t n = 0; n < k; ++n) above.push_back(&bare[n]);
            for (std::size_t n = k + 1; n < bare.size(); ++n) below.push_back(&bare[n]);
            haloed = std::dynamic_pointer_cast<const VoxelShard>(bare[k].withHalo(above, below, 1));
            REQUIRE(haloed);
        }
        const auto piece = triangulateShard(*haloed, settings);
        REQUIRE(piece->firstVertex() == vertices.size());
        vertices.insert(vertices.end(), piece->vertices().begin(), piece->vertices().end());
        faces.insert(faces.end(), piece->faces().begin(), piece->faces().end());
    }
    REQUIRE(vertices == whole->vertices());
    REQUIRE(faces == whole->faces());
    for (const Face& f : faces) REQUIRE((f[0] != f[1] && f[1] != f[2] && f[0] != f[2]));
    for (const Face& f : faces) CHECK(facing(f, image, info->scan->scanner) > 0);
}

TEST_CASE("the depth step at column 6 is never bridged", "[operators][triangulate]") {
    const std::vector<ShardPoint> image = tiltedImage();
    const auto mesh =
        triangulateShard(VoxelShard(makeInfo(), 0, 8, 0, image, 0, 0), TriangulateSettings{});
    for (const Face& f : mesh->faces()) {
        const bool deep = image[f[0]].i >= 6;
        CHECK((image[f[1]].i >= 6) == deep);
        CHECK((image[f[2]].i >= 6) == deep);
    }
}

TEST_CASE("process emits one mesh piece per shard piece and counts its faces",
          "[operators][triangulate]") {
    Params params;
    params.set("max_edge", 0.03);
    params.set("max_edge_ratio", 0.0002);
    Triangulate op(params);
    REQUIRE(op.haloRows() == 1);
    test::FakeContext ctx(test::HoldBuffers::Forbidden);
    StreamInfo stream;
    stream.name = "scan/voxel_1_2_3";
    stream.header = makeInfo();
    REQUIRE(op.open(stream, ctx).header == stream.header);

    auto shard = std::make_shared<VoxelShard>(quadShard(squareQuad(0.01f, 5)));
    Chunk chunk{0, 0, shard};
    test::CollectingEmitter out;
    op.process(chunk, out);
    REQUIRE(out.emitted.size() == 1);
    const auto& piece = dynamic_cast<const MeshPiece&>(*out.emitted[0]);
    REQUIRE(piece.faces() == triangulateShard(*shard, op.settings())->faces());
    REQUIRE(out.counters["faces"] == 2);
    REQUIRE(op.workingBytes(chunk) >= piece.bytes());
}

TEST_CASE("triangulate rejects a stream without a voxel header and negative thresholds",
          "[operators][triangulate]") {
    Params params;
    params.set("max_edge", 0.03);
    params.set("max_edge_ratio", 0.0002);
    Triangulate op(params);
    test::FakeContext ctx;
    StreamInfo stream;
    stream.name = "scan";
    stream.header = makeInfo()->scan;
    REQUIRE_THROWS_WITH(op.open(stream, ctx), Catch::Contains("stream 'scan'") &&
                                                  Catch::Contains("voxel_info"));

    params.set("max_edge", -0.01);
    REQUIRE_THROWS_AS(Triangulate(params), ParamError);
    params.set("max_edge", 0.03);
    params.set("max_edge_ratio", -1.0);
    REQUIRE_THROWS_AS(Triangulate(params), ParamError);
}

TEST_CASE("triangulate spec declares the seed's full-resolution thresholds",
          "[operators][triangulate]") {
    const OperatorSpec spec = Triangulate::spec();
    REQUIRE(spec.op == "triangulate");
    REQUIRE(spec.inputs[0].kind == kVoxelShardKind);
    REQUIRE(spec.outputs[0].kind == kMeshPieceKind);
    std::map<std::string_view, ParamValue> defaults;
    for (const ParamSpec& p : spec.params) defaults[p.name] = *p.defaultValue;
    REQUIRE(defaults == std::map<std::string_view, ParamValue>{
                            {"max_edge", 0.03},
                            {"max_edge_ratio", 0.0002},
                            {"confidence", std::string("angle")}});
}

TEST_CASE("mesh piece survives serialize and decode, and every truncation is rejected",
          "[operators][triangulate]") {
    const MeshPiece piece(makeInfo({1, 2, 3}), 7, {{0.5f, 1, 2}, {3, 4, 5.25f}},
                          {{7, 8, 6}, {9, 7, 8}});
    std::vector<std::byte> bytes;
    piece.serialize(bytes);
    const auto back = std::dynamic_pointer_cast<const MeshPiece>(MeshPiece::decode(bytes));
    REQUIRE(back);
    REQUIRE(back->firstVertex() == 7);
    REQUIRE(back->vertices() == piece.vertices());
    REQUIRE(back->faces() == piece.faces());
    REQUIRE(back->info().scan->scanner == piece.info().scan->scanner);
    REQUIRE(back->info().voxel == piece.info().voxel);
    std::vector<std::byte> again;
    back->serialize(again);
    REQUIRE(again == bytes);

    for (std::size_t n = 0; n < bytes.size(); ++n)
        REQUIRE_THROWS_AS(MeshPiece::decode(std::span(bytes).first(n)), RuntimeError);
    bytes.push_back(std::byte{0});
    REQUIRE_THROWS_AS(MeshPiece::decode(bytes), RuntimeError);
}

TEST_CASE("mesh piece rejects a face that repeats a vertex", "[operators][triangulate]") {
    REQUIRE_THROWS_AS(MeshPiece(makeInfo(), 0, {{0, 0, 0}, {1, 0, 0}}, {{0, 1, 1}}),
                      std::invalid_argument);
    REQUIRE_THROWS_AS(MeshPiece(nullptr, 0, {}, {}), std::invalid_argument);
}

namespace {

ShardPoint withNormal(ShardPoint p, std::int16_t nx, std::int16_t ny, std::int16_t nz) {
    p.nx = nx;
    p.ny = ny;
    p.nz = nz;
    return p;
}

} // namespace

TEST_CASE("triangulate gives each vertex its unpacked unit normal and the cosine of its viewing "
          "angle as confidence",
          "[operators][triangulate]") {
    // The plane z = 0 seen from (0, 0, 2).
    const std::array<double, 3> scanner{0, 0, 2};
    const std::vector<ShardPoint> points = {
        withNormal(pt(0, 0, 0, 0, 0), 0, 0, 32767),       // straight below: cos 0° = 1
        withNormal(pt(1, 0, 2, 0, 0), 0, 0, 32767),       // view (-2, 0, 2) / √8: cos 45° = √½
        withNormal(pt(2, 0, -2, 0, 0), 23170, 0, 23170),  // tilted 45° towards the scanner: 1
        withNormal(pt(0, 1, 0, 2, 0), 0, 0, 16000),       // short: renormalized to (0, 0, 1)
        withNormal(pt(1, 1, 2, 2, 0), 0, 0, 0),           // unknown
        withNormal(pt(2, 1, 0, 0, 1), 0, 0, -32767),      // facing away: clamped to 0
    };
    const auto piece = triangulateShard(quadShard(points, scanner), TriangulateSettings{});
    REQUIRE(piece->vertices().size() == 6);
    REQUIRE(piece->normals().size() == 6);
    REQUIRE(piece->confidence().size() == 6);

    using N = std::array<float, 3>;
    CHECK(piece->normals()[0] == N{0, 0, 1});
    CHECK(piece->normals()[1] == N{0, 0, 1});
    CHECK(piece->normals()[2][0] == Approx(std::sqrt(0.5)).margin(1e-7));
    CHECK(piece->normals()[2][1] == 0.0f);
    CHECK(piece->normals()[2][2] == Approx(std::sqrt(0.5)).margin(1e-7));
    CHECK(piece->normals()[3] == N{0, 0, 1});
    CHECK(piece->normals()[4] == N{0, 0, 0});
    CHECK(piece->normals()[5] == N{0, 0, -1});

    CHECK(piece->confidence()[0] == 1.0f);
    CHECK(piece->confidence()[1] == static_cast<float>(std::sqrt(0.5)));
    CHECK(piece->confidence()[2] == Approx(1.0).margin(1e-7));
    CHECK(piece->confidence()[2] <= 1.0f);
    CHECK(piece->confidence()[3] == static_cast<float>(std::sqrt(0.5)));
    CHECK(piece->confidence()[4] == 0.0f);
    CHECK(piece->confidence()[5] == 0.0f);
}

TEST_CASE("triangulate's normals and confidence belong to the own points only, and leave "
          "positions and faces as they were",
          "[operators][triangulate]") {
    const std::array<double, 3> scanner{0, 0, 0};
    std::vector<ShardPoint> points;
    for (std::int32_t j = 0; j < 3; ++j)
        for (std::int32_t i = 0; i < 2; ++i)
            points.push_back(withNormal(pt(i, j, 0.01f * static_cast<float>(i),
                                           0.01f * static_cast<float>(j), 5),
                                        0, 0, static_cast<std::int16_t>(-1000 * (j + 1))));
    // Row 1 is own; rows 0 and 2 are halo.
    const VoxelShard shard(makeInfo(scanner), 1, 1, 2, points, 2, 2);
    const auto piece = triangulateShard(shard, TriangulateSettings{});

    std::vector<ShardPoint> bare = points;
    for (ShardPoint& p : bare) p.nx = p.ny = p.nz = 0;
    const auto unknown = triangulateShard(VoxelShard(makeInfo(scanner), 1, 1, 2, bare, 2, 2),
                                          TriangulateSettings{});
    CHECK(piece->vertices() == unknown->vertices());
    CHECK(piece->faces() == unknown->faces());
    CHECK(piece->faces().size() == 2);

    using N = std::array<float, 3>;
    CHECK(piece->normals() == std::vector<N>{{0, 0, -1}, {0, 0, -1}});
    // Normal -z seen from the origin: cos = 5 / |p| for p = (0, d, 5) and (d, d, 5).
    const double d = 0.01f;
    CHECK(piece->confidence()[0] == static_cast<float>(5 / std::sqrt(d * d + 25.0)));
    CHECK(piece->confidence()[1] == static_cast<float>(5 / std::sqrt(d * d + d * d + 25.0)));
    CHECK(piece->confidence()[1] < piece->confidence()[0]);
    CHECK(unknown->normals() == std::vector<N>{{0, 0, 0}, {0, 0, 0}});
    CHECK(unknown->confidence() == std::vector<float>{0, 0});
}

TEST_CASE("triangulate's confidence is the viewing angle, the point's intensity or their product, "
          "as its confidence parameter says",
          "[operators][triangulate][intensity]") {
    // The plane z = 0 seen from (2, 0, 2): every normal (0, 0, 1) sees the scanner at 45°.
    const std::array<double, 3> scanner{0, 0, 2};
    std::vector<ShardPoint> points = {pt(0, 0, 0, 0, 0), pt(1, 0, 2, 0, 0), pt(0, 1, 0, 2, 0),
                                      pt(1, 1, 2, 2, 0)};
    const std::uint16_t levels[] = {65535, packIntensity(0.5f), 0, packIntensity(0.25f)};
    for (std::size_t k = 0; k < points.size(); ++k) {
        points[k].nz = 32767;
        points[k].intensity = levels[k];
    }
    CHECK(packIntensity(0.5f) == 32768);
    CHECK(packIntensity(-1.0f) == 0);
    CHECK(packIntensity(2.0f) == 65535);
    CHECK(std::abs(unpackIntensity(packIntensity(0.3f)) - 0.3f) <= 1.0f / 131070);

    auto confidenceWith = [&](ConfidenceSource source) {
        TriangulateSettings settings;
        settings.confidence = source;
        return triangulateShard(quadShard(points, scanner), settings)->confidence();
    };
    const auto angle = confidenceWith(ConfidenceSource::ViewingAngle);
    const auto intensity = confidenceWith(ConfidenceSource::Intensity);
    const auto both = confidenceWith(ConfidenceSource::ViewingAngleIntensity);
    REQUIRE(angle.size() == 4);
    CHECK(angle[0] == 1.0f);
    CHECK(angle[1] == static_cast<float>(std::sqrt(0.5)));
    CHECK(intensity == std::vector<float>{1.0f, static_cast<float>(32768.0 / 65535), 0.0f,
                                          static_cast<float>(packIntensity(0.25f) / 65535.0)});
    for (std::size_t k = 0; k < 4; ++k) {
        const double cosine = vertexConfidence(points[k], scanner, ConfidenceSource::ViewingAngle);
        CHECK(both[k] == Approx(cosine * levels[k] / 65535.0).margin(1e-7));
    }
}

TEST_CASE("triangulate with confidence from the intensity refuses a scan that carries none",
          "[operators][triangulate][intensity]") {
    Params params;
    params.set("max_edge", 0.03);
    params.set("max_edge_ratio", 0.0002);
    params.set("confidence", std::string("angle_intensity"));
    Triangulate op(params);
    test::FakeContext ctx;
    StreamInfo stream;
    stream.name = "scan/voxel_1_2_3";
    stream.header = makeInfo();
    REQUIRE_THROWS_WITH(op.open(stream, ctx),
                        Catch::Contains("confidence: angle_intensity needs the scan's intensity, "
                                        "but scan 'scan' carries none") &&
                            Catch::Contains("use confidence: angle"));
    auto withLevels = std::make_shared<ScanInfo>(*makeInfo()->scan);
    withLevels->hasIntensity = true;
    auto info = std::make_shared<VoxelInfo>(*makeInfo());
    info->scan = withLevels;
    stream.header = info;
    CHECK_NOTHROW(op.open(stream, ctx));
    params.set("confidence", std::string("brightness"));
    CHECK_THROWS_AS(Triangulate(params), ParamError);
}

namespace {

/// A cylinder wall of radius 1 m around the scanner at the origin as a full panorama: `width`
/// columns over 360 degrees (2.1 cm apart for 300), `height` rows 1.5 cm apart, every pixel a
/// return except those `isHole` names. Sorted by (j, i).
std::vector<ShardPoint> cylinderShardPoints(std::int32_t width, std::int32_t height,
                                            bool (*isHole)(std::int32_t, std::int32_t)) {
    std::vector<ShardPoint> points;
    for (std::int32_t j = 0; j < height; ++j)
        for (std::int32_t i = 0; i < width; ++i) {
            if (isHole(i, j)) continue;
            const double azimuth = (i + 0.5) / width * 2 * std::numbers::pi;
            points.push_back(pt(i, j, static_cast<float>(std::cos(azimuth)),
                                static_cast<float>(std::sin(azimuth)),
                                0.015f * static_cast<float>(height - 1 - j)));
        }
    return points;
}

std::shared_ptr<const VoxelInfo> cylinderInfo(std::int64_t width, std::int64_t height,
                                              double fov) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "cylinder";
    scan->width = width;
    scan->height = height;
    scan->horizontalFovDeg = fov;
    auto info = std::make_shared<VoxelInfo>();
    info->scan = scan;
    info->extendedBox = {{-2, -2, -1}, {2, 2, 1}};
    return info;
}

/// A face as the (i, j) of its corners, in its winding: comparable across shards.
using GridFace = std::array<std::pair<std::int32_t, std::int32_t>, 3>;

std::vector<GridFace> gridFaces(const MeshPiece& mesh, const std::vector<ShardPoint>& points) {
    std::vector<GridFace> out;
    for (const Face& f : mesh.faces()) {
        GridFace g;
        for (std::size_t c = 0; c < 3; ++c) g[c] = {points[f[c]].i, points[f[c]].j};
        out.push_back(g);
    }
    return out;
}

/// Vertex pairs that only one face holds.
std::size_t boundaryEdges(const std::vector<Face>& faces) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> uses;
    for (const Face& f : faces)
        for (std::size_t c = 0; c < 3; ++c)
            ++uses[std::minmax(f[c], f[(c + 1) % 3])];
    return static_cast<std::size_t>(
        std::count_if(uses.begin(), uses.end(), [](const auto& e) { return e.second == 1; }));
}

bool noHoles(std::int32_t, std::int32_t) { return false; }

} // namespace

TEST_CASE("triangulate of a full panorama of a cylinder wall closes the band: the faces without "
          "the wrap plus exactly the wrap quads', and no boundary edge but the top and bottom rows",
          "[operators][triangulate][wrap]") {
    const std::int32_t width = 300, height = 12;
    const std::vector<ShardPoint> points = cylinderShardPoints(width, height, noHoles);
    const auto plain = triangulateShard(
        VoxelShard(cylinderInfo(width, height, 0), 0, height, 0, points, 0, 0),
        TriangulateSettings{});
    const auto panorama = triangulateShard(
        VoxelShard(cylinderInfo(width, height, 360), 0, height, 0, points, 0, 0),
        TriangulateSettings{});
    REQUIRE(plain->faces().size() == 2 * static_cast<std::size_t>((width - 1) * (height - 1)));
    REQUIRE(panorama->faces().size() == plain->faces().size() + 2 * (height - 1));

    // Faces joining column width - 1 to column 0 are the wrap's; the rest, in order, are the
    // plain mesh's, and each row's wrap quad comes right after its row.
    std::vector<Face> rest;
    std::size_t wrapFaces = 0;
    for (const Face& f : panorama->faces()) {
        bool first = false, last = false;
        for (std::uint32_t k : f) {
            first = first || points[k].i == 0;
            last = last || points[k].i == width - 1;
        }
        if (first && last) {
            ++wrapFaces;
            const auto [low, high] = std::minmax({points[f[0]].j, points[f[1]].j, points[f[2]].j});
            CHECK(high == low + 1);
            continue;
        }
        rest.push_back(f);
    }
    CHECK(wrapFaces == 2 * static_cast<std::size_t>(height - 1));
    CHECK(rest == plain->faces());
    CHECK(boundaryEdges(plain->faces()) ==
          2 * static_cast<std::size_t>(width - 1) + 2 * static_cast<std::size_t>(height - 1));
    CHECK(boundaryEdges(panorama->faces()) == 2 * static_cast<std::size_t>(width));
}

TEST_CASE("a voxel shard holding both sides of a panorama's wrap meshes across it, whole or in "
          "pieces with a halo row, like the whole panorama",
          "[operators][triangulate][wrap]") {
    const std::int32_t width = 300, height = 10;
    // A hole on each side of the wrap, so some wrap quads have three corners.
    const auto holes = [](std::int32_t i, std::int32_t j) {
        return (i == 0 && j == 3) || (i == 299 && j == 6);
    };
    const std::vector<ShardPoint> all = cylinderShardPoints(width, height, holes);
    const auto info = cylinderInfo(width, height, 360);
    const auto nearWrap = [&](std::int32_t i) { return i < 4 || i >= width - 4; };
    std::vector<ShardPoint> voxel;
    for (const ShardPoint& p : all)
        if (nearWrap(p.i)) voxel.push_back(p);

    const auto whole = triangulateShard(VoxelShard(info, 0, height, 0, all, 0, 0), {});
    std::vector<GridFace> expected;
    for (const GridFace& f : gridFaces(*whole, all))
        if (nearWrap(f[0].first) && nearWrap(f[1].first) && nearWrap(f[2].first))
            expected.push_back(f);
    const auto mesh = triangulateShard(VoxelShard(info, 0, height, 0, voxel, 0, 0), {});
    CHECK(gridFaces(*mesh, voxel) == expected);
    // 2 per full wrap quad, 1 for each of the 4 quads with a hole's corner.
    std::size_t across = 0;
    for (const GridFace& f : expected) {
        bool first = false, last = false;
        for (const auto& [i, j] : f) {
            first = first || i == 0;
            last = last || i == width - 1;
        }
        across += first && last ? 1 : 0;
    }
    CHECK(across == 2 * static_cast<std::size_t>(height - 1) - 4);

    const int pieceRows = GENERATE(1, 3);
    std::vector<Face> faces;
    for (std::int64_t first = 0; first < height; first += pieceRows) {
        const int rows = static_cast<int>(std::min<std::int64_t>(pieceRows, height - first));
        const auto piece = triangulateShard(pieceOf(info, voxel, first, rows, 0, 1), {});
        faces.insert(faces.end(), piece->faces().begin(), piece->faces().end());
    }
    CHECK(faces == mesh->faces());
}
