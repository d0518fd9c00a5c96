/// @file
/// @brief write_pfm: spec, exact output bytes from tiles (any order, halos ignored), the sidecar,
/// `{scan}` paths for many scans, a shared path refused, missing rows publish nothing.
#include "operators/write_pfm.h"

#include "engine/errors.h"
#include "operators/formats/pfm_format.h"
#include "operators/range_image/range_image.h"
#include "operators/formats/scan_sidecar.h"
#include "tests/support/operator_kit.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <string>
#include <vector>

namespace {

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;
using rf::test::readFileBytes;
using rf::test::TempDir;

std::shared_ptr<const ScanInfo> makeScan(std::string name, std::int64_t width,
                                         std::int64_t height) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = std::move(name);
    scan->width = width;
    scan->height = height;
    scan->scanner = {4.0, -0.5, 1.75};
    scan->transform = {1, 0, 0, 0.5, 0, 1, 0, -2, 0, 0, 1, 0.125, 0, 0, 0, 1};
    return scan;
}

std::vector<float> imageOf(const ScanInfo& scan) {
    std::vector<float> xyz;
    for (std::int64_t j = 0; j < scan.height; ++j)
        for (std::int64_t i = 0; i < 3 * scan.width; ++i)
            xyz.push_back(static_cast<float>(j) * 100.0f + static_cast<float>(i) + 0.5f +
                          static_cast<float>(scan.name.size()));
    return xyz;
}

/// Own rows [first, first + rows) of `image`, with halos of -9 (which must never be written).
Chunk tileChunk(const std::shared_ptr<const ScanInfo>& scan, const std::vector<float>& image,
                std::int64_t first, int rows, std::uint64_t seq) {
    const int above = first > 0 ? 1 : 0;
    const int below = first + rows < scan->height ? 1 : 0;
    const auto rowFloats = static_cast<std::size_t>(3 * scan->width);
    std::vector<float> xyz(rowFloats * static_cast<std::size_t>(above), -9.0f);
    xyz.insert(xyz.end(),
               image.begin() +
                   static_cast<std::ptrdiff_t>(rowFloats * static_cast<std::size_t>(first)),
               image.begin() +
                   static_cast<std::ptrdiff_t>(rowFloats * static_cast<std::size_t>(first + rows)));
    xyz.insert(xyz.end(), rowFloats * static_cast<std::size_t>(below), -9.0f);
    return Chunk{0, seq,
                 std::make_shared<ImageTile>(scan, first, rows, above, below, std::move(xyz))};
}

StreamInfo streamOf(const std::shared_ptr<const ScanInfo>& scan) {
    StreamInfo stream;
    stream.name = scan->name;
    stream.header = scan;
    return stream;
}

Params pathParam(const std::string& path) {
    Params params;
    params.set("path", path);
    return params;
}

/// The file PfmWriter makes from the whole image at once: what write_pfm must reproduce.
std::string referencePfm(const TempDir& dir, const ScanInfo& scan,
                         const std::vector<float>& image) {
    const auto path = dir / ("reference." + scan.name + ".pfm");
    PfmWriter writer(path, scan.width, scan.height);
    writer.writeRows(0, static_cast<int>(scan.height), image.data());
    writer.commit();
    return readFileBytes(path);
}

/// Runs one stream through a WritePfm node: open, the given bands in the given order, close.
void writeStream(WritePfm& op, const std::shared_ptr<const ScanInfo>& scan,
                 const std::vector<std::pair<std::int64_t, int>>& bands) {
    FakeContext ctx;
    CollectingEmitter out;
    op.open(streamOf(scan), ctx);
    const auto image = imageOf(*scan);
    std::uint64_t seq = 0;
    for (const auto& [first, rows] : bands) {
        const Chunk chunk = tileChunk(scan, image, first, rows, seq++);
        CHECK(op.workingBytes(chunk) == 0);
        op.process(chunk, out);
    }
    op.close(out);
    CHECK(out.emitted.empty());
}

} // namespace

TEST_CASE("write_pfm spec declares a serial sink of image tiles with a required path",
          "[operators][write_pfm]") {
    const OperatorSpec spec = WritePfm::spec();
    CHECK(spec.op == "write_pfm");
    REQUIRE(spec.inputs.size() == 1);
    CHECK(spec.inputs[0].kind == kImageTileKind);
    CHECK(spec.outputs.empty());
    CHECK(spec.concurrency == Concurrency::Serial);
    REQUIRE(spec.params.size() == 1);
    CHECK(spec.params[0].name == "path");
    CHECK(spec.params[0].type == ParamType::String);
    CHECK_FALSE(spec.params[0].defaultValue.has_value());
    CHECK(std::string(spec.params[0].doc).find("{scan}") != std::string::npos);
}

TEST_CASE("write_pfm output equals the whole image written at once, whatever the tile order",
          "[operators][write_pfm]") {
    TempDir dir("write_pfm");
    const auto scan = makeScan("scan_a", 3, 7);
    const auto expected = referencePfm(dir, *scan, imageOf(*scan));
    const auto order =
        GENERATE(std::vector<std::pair<std::int64_t, int>>{{0, 3}, {3, 3}, {6, 1}},
                 std::vector<std::pair<std::int64_t, int>>{{6, 1}, {0, 2}, {4, 2}, {2, 2}},
                 std::vector<std::pair<std::int64_t, int>>{{0, 7}});
    WritePfm op(pathParam((dir / "out.pfm").string()));
    writeStream(op, scan, order);
    CHECK(readFileBytes(dir / "out.pfm") == expected);

    const ScanInfo sidecar = readScanSidecar(dir / "out.pfm", 3, 7);
    CHECK(sidecar.name == "scan_a");
    CHECK(sidecar.scanner == scan->scanner);
    CHECK(sidecar.transform == scan->transform);
}

TEST_CASE("write_pfm replaces {scan} so one graph writes many scans, creating directories",
          "[operators][write_pfm]") {
    TempDir dir("write_pfm");
    const std::string pattern = (dir / "out/{scan}/{scan}.pfm").string();
    const auto a = makeScan("east", 2, 4), b = makeScan("west_02", 5, 1);
    {
        WritePfm opA(pathParam(pattern)), opB(pathParam(pattern));
        writeStream(opA, a, {{0, 4}});
        writeStream(opB, b, {{0, 1}});
    }
    CHECK(readFileBytes(dir / "out/east/east.pfm") == referencePfm(dir, *a, imageOf(*a)));
    CHECK(readFileBytes(dir / "out/west_02/west_02.pfm") == referencePfm(dir, *b, imageOf(*b)));
    CHECK(std::filesystem::exists(dir / "out/west_02/west_02.pfm.json"));
    CHECK(resolveOutputPath("{scan}", "x") == "x");
    CHECK(resolveOutputPath("a/{scan}_{scan}.pfm", "s1") == "a/s1_s1.pfm");
    CHECK(resolveOutputPath("plain.pfm", "s1") == "plain.pfm");
}

TEST_CASE("write_pfm refuses a second stream aiming at the same file while the first is open",
          "[operators][write_pfm]") {
    TempDir dir("write_pfm");
    FakeContext ctx;
    const std::string path = (dir / "single.pfm").string();
    auto first = std::make_unique<WritePfm>(pathParam(path));
    first->open(streamOf(makeScan("a", 1, 1)), ctx);
    {
        WritePfm second(pathParam((dir / "./single.pfm").string()));
        CHECK_THROWS_WITH(second.open(streamOf(makeScan("b", 1, 1)), ctx),
                          "parameter 'path': '" + path +
                              "' is already being written for scan 'a' (scan 'b' would overwrite "
                              "it); to write several scans, put {scan} in the path, e.g. "
                              "\"out/{scan}.pfm\"");
    }
    first.reset(); // releases the claim: a later run may write the file again
    WritePfm again(pathParam(path));
    CHECK_NOTHROW(again.open(streamOf(makeScan("b", 1, 1)), ctx));
}

TEST_CASE("write_pfm publishes no file when rows are missing at close",
          "[operators][write_pfm][malformed]") {
    TempDir dir("write_pfm");
    const auto scan = makeScan("gap", 2, 5);
    WritePfm op(pathParam((dir / "gap.pfm").string()));
    FakeContext ctx;
    CollectingEmitter out;
    op.open(streamOf(scan), ctx);
    const auto image = imageOf(*scan);
    op.process(tileChunk(scan, image, 0, 2, 0), out);
    op.process(tileChunk(scan, image, 3, 2, 1), out);
    CHECK_THROWS_WITH(
        op.close(out),
        Catch::Contains("received 4 of the 5 rows of scan 'gap'; the file was not written"));
    CHECK_FALSE(std::filesystem::exists(dir / "gap.pfm"));
    CHECK_FALSE(std::filesystem::exists(dir / "gap.pfm.json"));
}

TEST_CASE("write_pfm rejects a stream without a scan header and an empty path",
          "[operators][write_pfm][malformed]") {
    TempDir dir("write_pfm");
    FakeContext ctx;
    WritePfm op(pathParam((dir / "x.pfm").string()));
    StreamInfo bare;
    bare.name = "bare";
    CHECK_THROWS_AS(op.open(bare, ctx), RuntimeError);
    CHECK_THROWS_AS(WritePfm(pathParam("")), ParamError);
}

TEST_CASE("write_pfm rejects a tile from a grid of another size",
          "[operators][write_pfm][malformed]") {
    TempDir dir("write_pfm");
    FakeContext ctx;
    CollectingEmitter out;
    const auto scan = makeScan("s", 2, 3);
    WritePfm op(pathParam((dir / "s.pfm").string()));
    op.open(streamOf(scan), ctx);
    const auto other = makeScan("s", 2, 4);
    CHECK_THROWS_WITH(
        op.process(tileChunk(other, imageOf(*other), 0, 1, 0), out),
        Catch::Contains("a tile of a 2x4 grid arrived in the 2x3 stream of scan 's'"));
}
