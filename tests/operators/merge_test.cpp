/// @file
/// @brief merge, called directly: a plane seen by two scanners becomes a mesh on the plane facing
/// them; slabs give the same pieces as one pass; the overlap check; voxel selection; headers; an
/// excluded box.
#include "operators/merge.h"

#include "engine/errors.h"
#include "operators/range_image/grid_normals.h"
#include "operators/mesh/mesh_piece.h"
#include "tests/support/operator_kit.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <set>

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;

namespace {

Params mergeParams(std::map<std::string, ParamValue> given = {}) {
    Params p;
    for (const auto& spec : Merge::spec().params)
        if (spec.defaultValue) p.set(std::string(spec.name), *spec.defaultValue);
    p.set("resolution", 0.05);
    p.set("truncation", 0.1);
    for (auto& [k, v] : given) p.set(k, v);
    return p;
}

std::shared_ptr<VoxelInfo> voxelInfo(const std::string& scanName, std::array<double, 3> scanner,
                                     double overlap = 0.3) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = scanName;
    scan->width = 200;
    scan->height = 200;
    scan->scanner = scanner;
    auto info = std::make_shared<VoxelInfo>();
    info->scan = scan;
    info->voxel = {0, 0, 0};
    info->ownBox = {{0, 0, 0}, {1, 1, 1}};
    info->extendedBox = {{-overlap, -overlap, -overlap}, {1 + overlap, 1 + overlap, 1 + overlap}};
    return info;
}

/// The tilted plane z = planeZ(x) on [-0.3, 1.3]², sampled every 1 cm, in row bands of 20 image
/// rows, as `scanner` sees it (every pixel a return).
double planeZ(double x) { return 0.2137 + 0.5 * x; }

std::vector<PayloadPtr> planeShards(const std::shared_ptr<VoxelInfo>& info) {
    std::vector<PayloadPtr> pieces;
    const int n = 160;
    const auto normal = packNormal({-0.5 / std::sqrt(1.25), 0, 1 / std::sqrt(1.25)});
    std::uint64_t rank = 0;
    for (int band = 0; band < n; band += 20) {
        std::vector<ShardPoint> points;
        for (int j = band; j < band + 20; ++j)
            for (int i = 0; i < n; ++i)
                points.push_back({i, j, static_cast<float>(-0.3 + 0.01 * i),
                                  static_cast<float>(-0.3 + 0.01 * j),
                                  static_cast<float>(planeZ(-0.3 + 0.01 * i)), normal[0],
                                  normal[1], normal[2], 0});
        const std::size_t count = points.size();
        pieces.push_back(std::make_shared<VoxelShard>(info, band, 20, rank, std::move(points), 0, 0));
        rank += count;
    }
    return pieces;
}

struct Merged {
    std::vector<std::array<float, 3>> vertices;
    std::vector<std::array<std::uint32_t, 3>> faces;
    std::vector<std::shared_ptr<const MeshPiece>> pieces;
    std::map<std::string, std::uint64_t> counters;
    StreamInfo out;
};

Merged runMerge(const Params& params, const std::vector<std::shared_ptr<VoxelInfo>>& scans,
                std::uint64_t budget = 1ull << 30) {
    Merge op(params);
    FakeContext ctx;
    ctx.setBudgetBytes(budget);
    StreamInfo in;
    in.name = "voxel_0_0_0";
    for (const auto& s : scans) {
        in.memberNames.push_back(s->scan->name + "/voxel_0_0_0");
        in.memberHeaders.push_back(s);
    }
    in.header = scans.front();
    Merged m;
    m.out = op.open(in, ctx);
    CollectingEmitter emitter;
    std::uint64_t seq = 0;
    for (const auto& s : scans)
        for (auto& piece : planeShards(s)) op.process(Chunk{0, seq++, piece}, emitter);
    op.close(emitter);
    // Each shard of a merged voxel held once, however many slabs read it; a voxel not
    // selected holds none.
    const std::uint64_t slabs = emitter.counters.count("slabs") ? emitter.counters.at("slabs") : 0;
    CHECK(ctx.holdCounts().pushes == static_cast<int>(slabs > 0 ? seq : 0));
    CHECK(ctx.holdCounts().reads >= static_cast<int>(seq * slabs));
    for (const auto& p : emitter.emitted) {
        auto piece = std::dynamic_pointer_cast<const MeshPiece>(p);
        REQUIRE(piece);
        REQUIRE(piece->firstVertex() == m.vertices.size());
        m.vertices.insert(m.vertices.end(), piece->vertices().begin(), piece->vertices().end());
        m.faces.insert(m.faces.end(), piece->faces().begin(), piece->faces().end());
        m.pieces.push_back(piece);
    }
    m.counters = emitter.counters;
    return m;
}

std::array<double, 3> normalOf(const Merged& m, const std::array<std::uint32_t, 3>& f) {
    const auto& a = m.vertices[f[0]];
    const auto& b = m.vertices[f[1]];
    const auto& c = m.vertices[f[2]];
    const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    const double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    return {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
}

} // namespace

TEST_CASE("merge turns a plane seen by two scanners into triangles on the plane facing them, "
          "only in the voxel's own box",
          "[operators][merge]") {
    auto a = voxelInfo("a", {0.2, 0.3, 3.0});
    auto b = voxelInfo("b", {0.9, 0.6, 2.5});
    Merged m = runMerge(mergeParams(), {a, b});
    REQUIRE(m.faces.size() > 500);
    const auto& header = dynamic_cast<const VoxelInfo&>(*m.out.header);
    CHECK(header.scan == nullptr);
    CHECK(header.scans == std::vector<std::string>{"a", "b"});
    for (const auto& v : m.vertices) {
        CHECK(std::abs(v[2] - planeZ(v[0])) < 0.005);
        // Owned cubes have their min corner in [0, 1): vertices stay within one cube of it.
        CHECK(v[0] >= 0.0f);
        CHECK(v[0] <= 1.05f);
        CHECK(v[1] >= 0.0f);
        CHECK(v[1] <= 1.05f);
    }
    for (const auto& f : m.faces) CHECK(normalOf(m, f)[2] > 0);  // towards the scanners, +z
    CHECK(m.counters["input_points"] == 2u * 160u * 160u);
    CHECK(m.counters["slabs"] == 1);
    CHECK(m.counters["faces"] == m.faces.size());
}

TEST_CASE("merge in slabs gives exactly the mesh of one pass", "[operators][merge]") {
    auto a = voxelInfo("a", {0.2, 0.3, 3.0});
    const auto fine = [](std::int64_t blockMemory) {
        return mergeParams({{"resolution", 0.01}, {"truncation", 0.05},
                            {"block_memory", blockMemory}});
    };
    const Merged whole = runMerge(fine(256ll << 20), {a});
    const Merged slabbed = runMerge(fine(1ll << 20), {a});
    CHECK(whole.counters.at("slabs") == 1);
    CHECK(slabbed.counters.at("slabs") > 1);
    CHECK(slabbed.vertices == whole.vertices);
    CHECK(slabbed.faces == whole.faces);
    REQUIRE(slabbed.pieces.size() == whole.pieces.size());
    for (std::size_t k = 0; k < whole.pieces.size(); ++k)
        CHECK(slabbed.pieces[k]->seams() == whole.pieces[k]->seams());
}

TEST_CASE("merge refuses an overlap too narrow for exact seams, naming both figures",
          "[operators][merge]") {
    Merge op(mergeParams());
    FakeContext ctx;
    StreamInfo in;
    in.name = "voxel_0_0_0";
    in.header = voxelInfo("a", {0, 0, 3}, 0.1);
    // needed: 0.1 + 0.05 * 1.866 = 0.1933 m
    CHECK_THROWS_WITH(op.open(in, ctx),
                      Catch::Contains("overlap is 0.1 m but merge needs at least 0.1933 m"));
}

TEST_CASE("merge takes only bin_to_voxel shards and checks the voxels parameter",
          "[operators][merge]") {
    Merge op(mergeParams());
    FakeContext ctx;
    StreamInfo in;
    in.name = "scan";
    in.header = std::make_shared<ScanInfo>();
    CHECK_THROWS_WITH(op.open(in, ctx), Catch::Contains("merge takes bin_to_voxel's output"));
    CHECK_THROWS_AS(Merge(mergeParams({{"voxels", std::vector<std::string>{"voxel_1_x"}}})),
                    ParamError);
    CHECK_THROWS_AS(Merge(mergeParams({{"truncation", 0.01}})), ParamError);
}

TEST_CASE("merge skips voxels not listed and merges listed ones, given as a list or with commas",
          "[operators][merge]") {
    auto a = voxelInfo("a", {0.2, 0.3, 3.0});
    CHECK(runMerge(mergeParams({{"voxels", std::vector<std::string>{"voxel_1_0_0"}}}), {a})
              .faces.empty());
    const Merged listed =
        runMerge(mergeParams({{"voxels", std::vector<std::string>{"voxel_2_0_0,voxel_0_0_0"}}}), {a});
    CHECK(listed.faces == runMerge(mergeParams(), {a}).faces);
}

TEST_CASE("merge with an excluded box leaves it without surface and ends the mesh on its faces",
          "[operators][merge][exclude]") {
    auto a = voxelInfo("a", {0.2, 0.3, 3.0});
    const Merged whole = runMerge(mergeParams(), {a});
    // Faces on lattice planes of the 5 cm lattice, crossing the plane's whole extent in z.
    const std::vector<double> lo = {0.3, 0.25, -1.0}, hi = {0.7, 0.6, 2.0};
    const Merged holed =
        runMerge(mergeParams({{"exclude_min", lo}, {"exclude_max", hi}}), {a});
    // A float vertex on a face can read up to a float step (6e-8 m here) inside it.
    constexpr double kOnFace = 1e-6;
    const auto strictlyInside = [&](const std::array<float, 3>& v) {
        for (std::size_t k = 0; k < 3; ++k)
            if (!(v[k] > lo[k] + kOnFace && v[k] < hi[k] - kOnFace)) return false;
        return true;
    };
    const auto count = [](const Merged& m, const auto& predicate) {
        return std::count_if(m.vertices.begin(), m.vertices.end(), predicate);
    };
    CHECK(count(whole, strictlyInside) > 50);
    CHECK(count(holed, strictlyInside) == 0);
    // Outside the box the samples are the same, so the vertices are the whole mesh's, bit for bit.
    const std::set<std::array<float, 3>> wholeVertices(whole.vertices.begin(),
                                                       whole.vertices.end());
    for (const auto& v : holed.vertices) CHECK(wholeVertices.count(v) == 1);
    CHECK(holed.faces.size() < whole.faces.size());
    // And the mesh reaches the box: vertices on each of its four side faces.
    const auto onFace = [&](std::size_t axis, double at) {
        return [&, axis, at](const std::array<float, 3>& v) {
            const std::size_t other = 1 - axis;
            return std::abs(v[axis] - at) < kOnFace && v[other] > lo[other] && v[other] < hi[other];
        };
    };
    CHECK(count(holed, onFace(0, lo[0])) > 3);
    CHECK(count(holed, onFace(0, hi[0])) > 3);
    CHECK(count(holed, onFace(1, lo[1])) > 3);
    CHECK(count(holed, onFace(1, hi[1])) > 3);
}

TEST_CASE("the excluded cubes are those meeting the open box, faces on lattice planes up to "
          "rounding", "[operators][merge][exclude]") {
    // The structure's grid box on the terrain's 5 cm lattice: 37.8 / 0.05 is 755.99999999999989
    // in double, and 37.8 is a lattice plane.
    const LatticeBox grid = cubesMeetingBox(Box3{{0, 0, 0}, {37.8, 21.0, 12.6}}, 0.05);
    CHECK(grid.lo == LatticeIndex{0, 0, 0});
    CHECK(grid.hi == LatticeIndex{755, 419, 251});
    const LatticeBox beyond = cubesMeetingBox(Box3{{-37.8, 0.3, 0.1}, {0.3, 0.7, 0.45}}, 0.05);
    CHECK(beyond.lo == LatticeIndex{-756, 6, 2});
    CHECK(beyond.hi == LatticeIndex{5, 13, 8});
    // A face between planes: the cube across it meets the box.
    const LatticeBox between = cubesMeetingBox(Box3{{0.32, 0.32, 0.32}, {0.68, 0.68, 0.68}}, 0.05);
    CHECK(between.lo == LatticeIndex{6, 6, 6});
    CHECK(between.hi == LatticeIndex{13, 13, 13});
}

TEST_CASE("merge's excluded box needs both corners, three numbers each, min below max",
          "[operators][merge][exclude]") {
    const auto paramOf = [](std::vector<double> lo, std::vector<double> hi) {
        try {
            Merge op(mergeParams({{"exclude_min", lo}, {"exclude_max", hi}}));
        } catch (const ParamError& e) {
            return e.param() + ": " + e.what();
        }
        return std::string("accepted");
    };
    using Catch::Contains;
    CHECK_THAT(paramOf({0, 0, 0}, {}), Contains("exclude_max: ") && Contains("got 0"));
    CHECK_THAT(paramOf({}, {1, 1, 1}), Contains("exclude_min: ") && Contains("got 0"));
    CHECK_THAT(paramOf({0, 0, 0}, {1, 1, 0}),
               Contains("exclude_max: ") && Contains("z = 0 must be above exclude_min's z = 0"));
    CHECK(paramOf({}, {}) == "accepted");
    CHECK(paramOf({0, 0, 0}, {1, 1, 1}) == "accepted");
}
