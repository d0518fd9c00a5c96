/// @file
/// @brief read_pfm: spec, tiling (every row once, in order, for tile rows 1, 3, 7 and from the
/// byte target), pixel counters, glob expansion and order, sidecars, and input errors.
#include "operators/read_pfm.h"

#include "engine/errors.h"
#include "operators/formats/pfm_format.h"
#include "operators/range_image/range_image.h"
#include "operators/formats/scan_sidecar.h"
#include "tests/support/operator_kit.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <limits>
#include <string>
#include <vector>

namespace {

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;
using rf::test::TempDir;

/// Pixel (i, j) = (i + 0.25, j + 0.5, 7), except every 5th pixel, which is no return.
std::vector<float> rampImage(std::int64_t width, std::int64_t height) {
    std::vector<float> xyz;
    for (std::int64_t j = 0; j < height; ++j)
        for (std::int64_t i = 0; i < width; ++i) {
            const bool noReturn = (i + j * width) % 5 == 0;
            xyz.push_back(noReturn ? 0.0f : static_cast<float>(i) + 0.25f);
            xyz.push_back(noReturn ? 0.0f : static_cast<float>(j) + 0.5f);
            xyz.push_back(noReturn ? 0.0f : 7.0f);
        }
    return xyz;
}

void writePfm(const std::filesystem::path& path, std::int64_t width, std::int64_t height,
              const std::vector<float>& xyz) {
    PfmWriter writer(path, width, height);
    writer.writeRows(0, static_cast<int>(height), xyz.data());
    writer.commit();
}

Params pathParams(std::vector<std::string> paths) {
    Params params;
    params.set("path", std::move(paths));
    return params;
}

std::vector<std::string> streamNames(const std::vector<StreamInfo>& streams) {
    std::vector<std::string> names;
    for (const auto& s : streams) names.push_back(s.name);
    return names;
}

/// Produces a whole stream, checking the producer's "more to come" answer as it goes.
CollectingEmitter produceAll(ReadPfm& source, const StreamInfo& stream, Context& ctx) {
    CollectingEmitter out;
    auto producer = source.openStream(stream, ctx);
    while (producer->produce(out)) REQUIRE(out.emitted.size() < 1000);
    CHECK_FALSE(producer->produce(out));
    return out;
}

} // namespace

TEST_CASE("read_pfm spec declares a source of image tiles with a required path list",
          "[operators][read_pfm]") {
    const OperatorSpec spec = ReadPfm::spec();
    CHECK(spec.op == "read_pfm");
    CHECK(spec.inputs.empty());
    REQUIRE(spec.outputs.size() == 1);
    CHECK(spec.outputs[0].name == "tiles");
    CHECK(spec.outputs[0].kind == kImageTileKind);
    REQUIRE(spec.params.size() == 1);
    CHECK(spec.params[0].name == "path");
    CHECK(spec.params[0].type == ParamType::StringList);
    CHECK_FALSE(spec.params[0].defaultValue.has_value());
    CHECK(std::string(spec.summary).find("NaN/inf") != std::string::npos);
    CHECK(std::string(spec.params[0].doc).find("NaN/inf") != std::string::npos);
}

TEST_CASE("read_pfm with tile rows 1, 3 and 7 emits every row exactly once, top to bottom",
          "[operators][read_pfm]") {
    const int tileRows = GENERATE(1, 3, 7);
    INFO("tileRows " << tileRows);
    TempDir dir("read_pfm");
    const std::int64_t width = 4, height = 10;
    const auto image = rampImage(width, height);
    writePfm(dir / "ramp.pfm", width, height, image);

    ReadPfm source(pathParams({(dir / "ramp.pfm").string()}));
    FakeContext ctx(tileRows, 1 << 20);
    const auto streams = source.discover(ctx);
    REQUIRE(streams.size() == 1);
    const StreamInfo& stream = streams[0];
    CHECK(stream.name == "ramp");
    CHECK(scanInfoOf(stream).width == width);
    CHECK(scanInfoOf(stream).height == height);
    CHECK(stream.expectedPoints == 40);
    CHECK(stream.expectedChunks == static_cast<std::uint64_t>((height + tileRows - 1) / tileRows));

    const CollectingEmitter out = produceAll(source, stream, ctx);
    CHECK(out.emitted.size() == stream.expectedChunks);
    std::vector<float> assembled;
    std::int64_t nextRow = 0;
    std::size_t largest = 0;
    for (const PayloadPtr& payload : out.emitted) {
        const auto& tile = dynamic_cast<const ImageTile&>(*payload);
        CHECK(tile.firstRow() == nextRow);
        CHECK(tile.rowCount() == std::min<std::int64_t>(tileRows, height - nextRow));
        CHECK(tile.haloAbove() == 0);
        CHECK(tile.haloBelow() == 0);
        CHECK(tile.scanPtr() == stream.header);
        nextRow += tile.rowCount();
        assembled.insert(assembled.end(), tile.xyz().begin(), tile.xyz().end());
        largest = std::max(largest, tile.bytes());
    }
    CHECK(nextRow == height);
    CHECK(assembled == image);
    CHECK(source.chunkBytesBound(stream, ctx) == largest);
    CHECK(out.counters.at("nonfinite_pixels") == 0);
    CHECK(out.counters.at("no_return_pixels") == 8);
}

TEST_CASE("read_pfm sizes tiles from the byte target when tile rows are left to it",
          "[operators][read_pfm]") {
    CHECK(pfmTileRows(10, 100, 0, 10 * 12 * 4) == 4);
    CHECK(pfmTileRows(10, 100, 0, 10 * 12 * 4 + 119) == 4);
    CHECK(pfmTileRows(10, 100, 0, 1) == 1);
    CHECK(pfmTileRows(10, 100, 0, 1 << 30) == 100);
    CHECK(pfmTileRows(10, 100, 5, 1) == 5);
    CHECK(pfmTileRows(10, 100, 500, 1) == 100);
    CHECK(pfmTileRows(18000, 3200, 0, 4 << 20) == 19);
}

TEST_CASE("read_pfm reads NaN and inf pixels as no return and counts both kinds",
          "[operators][read_pfm]") {
    TempDir dir("read_pfm");
    std::vector<float> image(3 * 3 * 2, 1.0f);
    image[0] = std::numeric_limits<float>::quiet_NaN(); // pixel 0
    image[7] = std::numeric_limits<float>::infinity();  // pixel 2
    image[9] = image[10] = image[11] = 0.0f;            // pixel 3: a real no return
    writePfm(dir / "holes.pfm", 3, 2, image);

    ReadPfm source(pathParams({(dir / "holes.pfm").string()}));
    FakeContext ctx(1, 0);
    const auto streams = source.discover(ctx);
    const CollectingEmitter out = produceAll(source, streams.at(0), ctx);
    CHECK(out.counters.at("nonfinite_pixels") == 2);
    CHECK(out.counters.at("no_return_pixels") == 3);
    const auto& first = dynamic_cast<const ImageTile&>(*out.emitted.at(0));
    CHECK_FALSE(isReturn(first.row(0) + 0));
    CHECK(isReturn(first.row(0) + 3));
    CHECK_FALSE(isReturn(first.row(0) + 6));
}

TEST_CASE("read_pfm expands glob patterns and reads the matches in byte-wise sorted order",
          "[operators][read_pfm]") {
    TempDir dir("read_pfm");
    for (const char* name : {"b.pfm", "a10.pfm", "C.pfm", "a2.pfm", "a.pfm"})
        writePfm(dir / name, 1, 1, {1, 2, 3});
    writePfm(dir / "other.txt", 1, 1, {1, 2, 3});

    ReadPfm source(pathParams({(dir / "*.pfm").string()}));
    FakeContext ctx(0, 1 << 20);
    CHECK(streamNames(source.discover(ctx)) ==
          std::vector<std::string>{"C", "a", "a10", "a2", "b"});

    // Patterns keep their order; a file named twice is read once.
    const auto files = expandPathPatterns(
        {(dir / "b.pfm").string(), (dir / "a?.pfm").string(), (dir / "[ab].pfm").string()});
    CHECK(files ==
          std::vector<std::filesystem::path>{dir / "b.pfm", dir / "a2.pfm", dir / "a.pfm"});
}

TEST_CASE("read_pfm names a pattern that matches nothing and a file that is missing",
          "[operators][read_pfm][malformed]") {
    TempDir dir("read_pfm");
    FakeContext ctx(1, 0);
    const std::string pattern = (dir / "scans/*.pfm").string();
    ReadPfm byPattern(pathParams({pattern}));
    CHECK_THROWS_WITH(byPattern.discover(ctx),
                      "parameter 'path': pattern '" + pattern + "' matches no file");

    const std::string missing = (dir / "gone.pfm").string();
    ReadPfm byName(pathParams({missing}));
    CHECK_THROWS_WITH(byName.discover(ctx),
                      missing + ": offset 0: cannot open: No such file or directory");

    CHECK_THROWS_AS(ReadPfm(pathParams({})), ParamError);
}

TEST_CASE("read_pfm rejects a malformed file at discover, before any tile",
          "[operators][read_pfm][malformed]") {
    TempDir dir("read_pfm");
    writePfm(dir / "good.pfm", 2, 2, std::vector<float>(12, 1.0f));
    rf::test::writeFileBytes(dir / "bad.pfm", "Pf\n2 2\n-1.0\n" + std::string(16, '\0'));
    ReadPfm source(pathParams({(dir / "*.pfm").string()}));
    FakeContext ctx(1, 0);
    CHECK_THROWS_WITH(
        source.discover(ctx),
        Catch::StartsWith((dir / "bad.pfm").string() + ": offset 0: 'Pf' is a greyscale PFM"));
}

TEST_CASE("read_pfm takes the scan name, scanner and transform from the sidecar",
          "[operators][read_pfm][sidecar]") {
    TempDir dir("read_pfm");
    writePfm(dir / "raw_0001.pfm", 2, 3, std::vector<float>(18, 1.0f));
    ScanInfo scan;
    scan.name = "north";
    scan.width = 2;
    scan.height = 3;
    scan.scanner = {1.25, -2.5, 3.0};
    scan.transform = {0, -1, 0, 10, 1, 0, 0, 20, 0, 0, 1, 30, 0, 0, 0, 1};
    writeScanSidecar(dir / "raw_0001.pfm", scan);

    ReadPfm source(pathParams({(dir / "raw_0001.pfm").string()}));
    FakeContext ctx(2, 0);
    const auto streams = source.discover(ctx);
    REQUIRE(streams.size() == 1);
    CHECK(streams[0].name == "north");
    const ScanInfo& header = scanInfoOf(streams[0]);
    CHECK(header.scanner == scan.scanner);
    CHECK(header.transform == scan.transform);
    const CollectingEmitter out = produceAll(source, streams[0], ctx);
    CHECK(dynamic_cast<const ImageTile&>(*out.emitted.at(1)).scan().name == "north");
}

TEST_CASE("read_pfm rejects two files that would be the same scan", "[operators][read_pfm]") {
    TempDir dir("read_pfm");
    std::filesystem::create_directories(dir / "a");
    std::filesystem::create_directories(dir / "b");
    writePfm(dir / "a/scan.pfm", 1, 1, {1, 2, 3});
    writePfm(dir / "b/scan.pfm", 1, 1, {1, 2, 3});
    ReadPfm source(pathParams({(dir / "*/scan.pfm").string()}));
    FakeContext ctx(1, 0);
    CHECK_THROWS_WITH(source.discover(ctx),
                      Catch::Contains("are both scan 'scan'; scan names must be unique"));
}

TEST_CASE("read_pfm reports a file that changed size between discover and reading",
          "[operators][read_pfm][malformed]") {
    TempDir dir("read_pfm");
    writePfm(dir / "s.pfm", 2, 2, std::vector<float>(12, 1.0f));
    ReadPfm source(pathParams({(dir / "s.pfm").string()}));
    FakeContext ctx(1, 0);
    const auto streams = source.discover(ctx);
    writePfm(dir / "s.pfm", 2, 3, std::vector<float>(18, 1.0f));
    CHECK_THROWS_WITH(
        source.openStream(streams.at(0), ctx),
        Catch::EndsWith(
            "header now says 2x3, but 2x2 when the run started; the file changed during the run"));
}

TEST_CASE("read_pfm's current identity equals the discovered one until the file is rewritten",
          "[operators][read_pfm][resume]") {
    TempDir dir("read_pfm");
    std::vector<float> image(3 * 3 * 2, 1.0f);
    writePfm(dir / "scan.pfm", 3, 2, image);
    ReadPfm source(pathParams({(dir / "scan.pfm").string()}));
    FakeContext ctx(1, 0);
    const auto streams = source.discover(ctx);
    REQUIRE_FALSE(streams.at(0).sourceIdentity.empty());
    CHECK(source.currentIdentity(streams.at(0)) == streams.at(0).sourceIdentity);
    image.push_back(1.0f);
    image.resize(3 * 3 * 3, 1.0f);
    writePfm(dir / "scan.pfm", 3, 3, image);
    CHECK(source.currentIdentity(streams.at(0)) != streams.at(0).sourceIdentity);
}
