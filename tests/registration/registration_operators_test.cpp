/// @file
/// @brief The sample_points and register operators on their own: parameters, the payload
/// sample_points sends, what register writes and records.
#include "operators/register.h"
#include "operators/sample_points.h"

#include "engine/errors.h"
#include "operators/formats/aln_format.h"
#include "operators/registration/point_samples_payload.h"
#include "tests/support/image_kit.h"
#include "tests/support/operator_kit.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <map>
#include <optional>

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;

namespace {

Params paramsOf(const OperatorSpec& spec, const std::map<std::string, ParamValue>& given) {
    return test::paramsWithDefaults(spec, given);
}

class RecordingEmitter final : public Emitter {
public:
    void emit(PayloadPtr payload) override { emitted.push_back(std::move(payload)); }
    void count(std::string_view counter, std::uint64_t n) override {
        counters[std::string(counter)] += n;
    }
    void recordOutput(const std::filesystem::path& path, std::optional<FileContent>) override {
        outputs.push_back(path);
    }
    std::vector<PayloadPtr> emitted;
    std::map<std::string, std::uint64_t> counters;
    std::vector<std::filesystem::path> outputs;
};

// Three faces of a 1 m cube's corner, every 2 cm, normals facing out of it.
PointSamples corner(const std::string& name, const Eigen::Vector3f& shift) {
    PointSamples s;
    s.scan = name;
    s.scanner = {5, 5, 5};
    for (int a = 0; a < 50; ++a)
        for (int b = 0; b < 50; ++b) {
            const float u = 0.01f + 0.02f * float(a), v = 0.01f + 0.02f * float(b);
            for (int axis = 0; axis < 3; ++axis) {
                Eigen::Vector3f p(u, v, v), n(0, 0, 0);
                p[axis] = 0, p[(axis + 1) % 3] = u, p[(axis + 2) % 3] = v;
                n[axis] = 1;
                s.points.push_back(p + shift);
                s.normals.push_back(n);
            }
        }
    return s;
}

// register's one gathered stream of scans "a" and "b".
StreamInfo scansAandB() {
    StreamInfo in;
    in.name = "all";
    for (const std::string name : {"a", "b"}) {
        auto scan = std::make_shared<ScanInfo>();
        scan->name = name;
        in.memberNames.push_back(name);
        in.memberHeaders.push_back(scan);
    }
    return in;
}

std::shared_ptr<const PointSamplesPayload> payloadOf(const PointSamples& s) {
    CellSet cells{cellKey(0.5, 0.5, 0.5, 1.0)};
    return std::make_shared<const PointSamplesPayload>(s, cells, 1.0);
}

} // namespace

namespace {

struct SampledScan {
    RecordingEmitter out;
    std::size_t mostWorkingBytes = 0;
    std::size_t heldBound = 0;
    std::size_t largestTile = 0;
};

// The cylinder panorama through sample_points in tiles of `tileRows`.
SampledScan sampleCylinder(const std::map<std::string, ParamValue>& params, int tileRows) {
    const OperatorSpec spec = SamplePoints::spec();
    SamplePoints op(paramsOf(spec, params));
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "cyl";
    scan->width = 360, scan->height = 40;
    scan->horizontalFovDeg = 360;
    StreamInfo in;
    in.name = "cyl";
    in.header = scan;
    FakeContext ctx;
    const StreamInfo sent = op.open(in, ctx);
    const auto image = test::cylinderPanorama(360, 40, 5.0, 0.05, 0.001);
    const auto tiles = test::tilesOf(scan, image, tileRows);
    SampledScan result;
    result.heldBound = op.heldBytesBound(in);
    for (std::size_t k = 0; k < tiles.size(); ++k) {
        std::vector<const Payload*> above, below;
        if (k > 0) above.push_back(tiles[k - 1].get());
        if (k + 1 < tiles.size()) below.push_back(tiles[k + 1].get());
        Chunk chunk;
        chunk.seq = k;
        chunk.payload = tiles[k]->withHalo(above, below, 1);
        result.mostWorkingBytes = std::max(result.mostWorkingBytes, op.workingBytes(chunk));
        result.largestTile = std::max(result.largestTile, chunk.bytes());
        op.process(chunk, result.out);
    }
    op.close(result.out);
    CHECK(sent.expectedChunks == result.out.emitted.size());
    return result;
}

} // namespace

TEST_CASE("sample_points sends the samples with the occupancy, then the dense target",
          "[registration]") {
    const OperatorSpec spec = SamplePoints::spec();
    CHECK(spec.concurrency == Concurrency::Serial);
    CHECK(SamplePoints(paramsOf(spec, {})).haloRows() == 1);
    const std::map<std::string, ParamValue> params{{"max_points", std::int64_t{500}},
                                                   {"max_target_points", std::int64_t{2000}}};
    SampledScan sampled = sampleCylinder(params, 8);
    // Held: at most the bounds; per tile at most the held cells' merged copy and the tile's
    // candidates (88 bytes per point, a tile's points being 12 bytes each).
    CHECK(sampled.mostWorkingBytes <= 2 * sampled.heldBound + 8 * sampled.largestTile);
    RecordingEmitter& out = sampled.out;
    REQUIRE(out.emitted.size() == 2);
    const auto& payload = dynamic_cast<const PointSamplesPayload&>(*out.emitted[0]);
    CHECK(payload.role() == SampleRole::Source);
    CHECK(payload.samples().scan == "cyl");
    CHECK(payload.samples().size() == 500);
    CHECK(out.counters["samples"] == 500);
    CHECK(out.counters["sample_candidates"] > 500);
    // A cylinder of radius 5 m and 2 m high: its wall's cells, a ring of 1 m cells.
    CHECK(payload.cells().size() > 20);
    CHECK(payload.cells().size() < 200);
    CHECK(payload.cellSize() == 1.0);

    const auto& target = dynamic_cast<const PointSamplesPayload&>(*out.emitted[1]);
    CHECK(target.role() == SampleRole::Target);
    CHECK(target.samples().scan == "cyl");
    CHECK(target.cells().empty());
    // 31 m² of wall in 5 cm cells is 12,500 cells: coarsened to 10 cm (3,100) and then 20 cm
    // (about 800), within the 2,000 asked.
    CHECK(target.samples().size() <= 2000);
    CHECK(target.samples().size() >= 500);
    CHECK(out.counters["target_points"] == target.samples().size());
    for (std::size_t k = 0; k < target.samples().size(); ++k) {
        const Eigen::Vector3f& p = target.samples().points[k];
        CHECK(std::abs(std::hypot(p.x(), p.y()) - 5.0f) < 0.01f);
        CHECK(std::abs(target.samples().normals[k].norm() - 1.0f) < 1e-5f);
    }

    SECTION("the same target whatever the tiling") {
        SampledScan other = sampleCylinder(params, 5);
        REQUIRE(other.out.emitted.size() == 2);
        const auto& again = dynamic_cast<const PointSamplesPayload&>(*other.out.emitted[1]);
        CHECK(again.samples().points == target.samples().points);
        CHECK(again.samples().normals == target.samples().normals);
    }
    SECTION("samples that keep an eighth of the candidates or more are the target") {
        SampledScan dense = sampleCylinder({{"max_points", std::int64_t{5000}},
                                            {"max_target_points", std::int64_t{2000}}},
                                           8);
        REQUIRE(dense.out.emitted.size() == 2);
        CHECK(dense.out.counters["sample_candidates"] <= 8 * 5000);
        const auto& empty = dynamic_cast<const PointSamplesPayload&>(*dense.out.emitted[1]);
        CHECK(empty.role() == SampleRole::Target);
        CHECK(empty.samples().size() == 0);
    }
    SECTION("max_target_points 0: the samples only") {
        SampledScan only = sampleCylinder({{"max_points", std::int64_t{500}},
                                           {"max_target_points", std::int64_t{0}}},
                                          8);
        CHECK(only.out.emitted.size() == 1);
    }
}

TEST_CASE("sample_points refuses parameters out of range", "[registration]") {
    const OperatorSpec spec = SamplePoints::spec();
    CHECK_THROWS_AS(SamplePoints(paramsOf(spec, {{"max_points", std::int64_t{0}}})), ParamError);
    CHECK_THROWS_AS(SamplePoints(paramsOf(spec, {{"max_range", 0.0}})), ParamError);
    CHECK_THROWS_AS(SamplePoints(paramsOf(spec, {{"normal_reach", -1.0}})), ParamError);
    CHECK_THROWS_WITH(SamplePoints(paramsOf(spec, {{"occupancy_cell", 0.2}})),
                      Catch::Contains("at least 0.5 m"));
    CHECK_THROWS_WITH(SamplePoints(paramsOf(spec, {{"target_spacing", 0.0}})),
                      Catch::Contains("target_spacing"));
    CHECK_THROWS_AS(SamplePoints(paramsOf(spec, {{"max_target_points", std::int64_t{-1}}})),
                    ParamError);
}

TEST_CASE("register refuses parameters out of range", "[registration]") {
    const OperatorSpec spec = Register::spec();
    CHECK(spec.gather == Gather::All);
    CHECK(spec.outputs.empty());
    const std::map<std::string, ParamValue> base{{"aln", std::string("out/s.aln")}};
    CHECK_THROWS_AS(Register(paramsOf(spec, {{"aln", std::string()}})), ParamError);
    auto with = [&](const std::string& name, ParamValue value) {
        auto p = base;
        p[name] = std::move(value);
        return paramsOf(spec, p);
    };
    CHECK_THROWS_WITH(Register(with("icp_distances", std::vector<double>{0.1, 0.2})),
                      Catch::Contains("coarse to fine"));
    CHECK_THROWS_AS(Register(with("icp_distances", std::vector<double>{})), ParamError);
    CHECK_THROWS_AS(Register(with("min_overlap", 1.5)), ParamError);
    CHECK_THROWS_AS(Register(with("max_offset", 0.0)), ParamError);
    CHECK_THROWS_WITH(Register(with("report", std::string("out/./s.aln"))),
                      Catch::Contains("same file as aln"));
    CHECK(Register(with("initial", std::string("level"))).settings().initial ==
          InitialPoses::Level);
}

TEST_CASE("register refuses a stream that is not a scan's samples", "[registration]") {
    Register op(paramsOf(Register::spec(), {{"aln", std::string("out/s.aln")}}));
    StreamInfo in;
    in.name = "all";
    in.memberNames = {"voxel_1_2_3"};
    in.memberHeaders = {std::make_shared<PointSamplesPayload>(PointSamples{})};
    FakeContext ctx;
    CHECK_THROWS_WITH(op.open(in, ctx), Catch::Contains("'voxel_1_2_3' is not a scan's samples"));
}

TEST_CASE("register writes the .aln and the report and records both", "[registration]") {
    test::TempDir dir("rfregisterop");
    const auto aln = dir / "out" / "s.aln", report = dir / "out" / "s.json";
    Register op(paramsOf(Register::spec(), {{"aln", aln.string()}, {"report", report.string()}}));
    FakeContext ctx;
    op.open(scansAandB(), ctx);
    RecordingEmitter out;
    const std::vector<PointSamples> scans{corner("a", {0, 0, 0}), corner("b", {0.004f, -0.003f, 0.002f})};
    for (std::size_t k = 0; k < scans.size(); ++k) {
        Chunk chunk;
        chunk.seq = k;
        chunk.payload = payloadOf(scans[k]);
        op.process(chunk, out);
    }
    CHECK(op.closeWorkingBytes() >= 2 * scans[0].size() * Register::kCloseBytesPerSample);
    op.close(out);
    CHECK(out.outputs == std::vector<std::filesystem::path>{aln, report});
    CHECK(out.counters["scans"] == 2);
    CHECK(out.counters["pairs"] == 1);
    CHECK(out.counters["pairs_kept"] == 1);
    const auto entries = readAln(aln);
    REQUIRE(entries.size() == 2);
    CHECK(entries[0].written == "a.ply");
    CHECK(entries[1].written == "b.ply");
    const auto json = nlohmann::json::parse(rf::test::readFileBytes(report));
    CHECK(json["scans"].size() == 2);
    CHECK(json["pairs"].size() == 1);
    CHECK(json["pairs"][0]["status"] == "kept");
    // b is a moved by (4, -3, 2) mm: the one not the identity scan maps its corner onto the other's.
    const std::size_t moved = json["identity_scan"] == "a" ? 1 : 0;
    const double tx = entries[moved].matrix[3];
    CHECK(std::abs(std::abs(tx) - 0.004) < 1e-4);
}

TEST_CASE("register aligns to the dense targets it holds, and refuses targets for some scans only",
          "[registration]") {
    test::TempDir dir("rfregistertargets");
    const auto aln = dir / "out" / "s.aln";
    const std::vector<PointSamples> scans{corner("a", {0, 0, 0}),
                                          corner("b", {0.004f, -0.003f, 0.002f})};
    const auto run = [&](std::size_t targets) {
        Register op(paramsOf(Register::spec(), {{"aln", aln.string()}}));
        FakeContext ctx;
        op.open(scansAandB(), ctx);
        RecordingEmitter out;
        std::uint64_t seq = 0;
        for (std::size_t k = 0; k < scans.size(); ++k) {
            Chunk chunk;
            chunk.seq = seq++;
            chunk.payload = payloadOf(scans[k]);
            op.process(chunk, out);
            if (k >= targets) continue;
            // Its own samples as a dense target: the pair must come out as from the samples.
            chunk.seq = seq++;
            chunk.payload = std::make_shared<const PointSamplesPayload>(
                scans[k], CellSet{}, 1.0, SampleRole::Target);
            op.process(chunk, out);
        }
        const std::size_t working = op.closeWorkingBytes();
        op.close(out);
        return std::pair{working, rf::test::readFileBytes(aln)};
    };
    const auto [samplesOnly, fromSamples] = run(0);
    const auto [withTargets, fromTargets] = run(2);
    CHECK(fromTargets == fromSamples);
    // The largest target and its tree are reserved at close.
    CHECK(withTargets >= samplesOnly + scans[0].size() * Register::kCloseBytesPerSample);
    CHECK_THROWS_WITH(run(1), Catch::Contains("1 of 2 scans have a dense target") &&
                                  Catch::Contains("max_target_points"));
}
