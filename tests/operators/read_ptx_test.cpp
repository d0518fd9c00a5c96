/// @file
/// @brief read_ptx: grid layout (which pixel each point line lands in), missing points, the
/// header matrix in both frame modes, several scans per file, RGB lines, line endings, tiling
/// invariance, counters, every malformed case at its exact line, and files that change.
#include "operators/read_ptx.h"

#include "engine/errors.h"
#include "engine/file_identity.h"
#include "operators/formats/ptx_format.h"
#include "operators/range_image/range_image.h"
#include "tests/support/operator_kit.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <array>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace {

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;
using rf::test::HoldBuffers;
using rf::test::TempDir;
using rf::test::writeFileBytes;

constexpr const char* kIdentityRows = "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";

/// One scan's text: header (axes always the unit axes) then columns × rows point lines, column
/// by column, `point(c, k)` giving point k of column c (without its line end).
std::string ptxScan(int columns, int rows, const std::string& position,
                    const std::string& matrixRows,
                    const std::function<std::string(int, int)>& point) {
    std::string text = std::to_string(columns) + "\n" + std::to_string(rows) + "\n" + position +
                       "\n1 0 0\n0 1 0\n0 0 1\n" + matrixRows;
    for (int c = 0; c < columns; ++c)
        for (int k = 0; k < rows; ++k) text += point(c, k) + "\n";
    return text;
}

/// Point k of column c encodes where it came from: (c + 1, k + 1, 10); two are missing.
std::string layoutPoint(int c, int k) {
    if ((c == 1 && k == 0) || (c == 2 && k == 2)) return "0 0 0 0.5";
    return std::to_string(c + 1) + " " + std::to_string(k + 1) + " 10 0.25";
}

Params ptxParams(std::vector<std::string> paths, bool applyTransform = true,
                 bool intensity = true, std::vector<double> intensityRange = {0, 1}) {
    Params params;
    params.set("path", std::move(paths));
    params.set("apply_transform", applyTransform);
    params.set("intensity", intensity);
    params.set("intensity_range", std::move(intensityRange));
    return params;
}

struct Produced {
    std::vector<float> image; ///< whole scan, row 0 first
    std::vector<PayloadPtr> tiles;
    std::map<std::string, std::uint64_t> counters;
};

/// Produces a whole stream, checking that tiles follow each other from row 0 without halos.
Produced produceAll(ReadPtx& source, const StreamInfo& stream, Context& ctx) {
    CollectingEmitter out;
    auto producer = source.openStream(stream, ctx);
    while (producer->produce(out)) REQUIRE(out.emitted.size() < 1000);
    Produced produced;
    std::int64_t nextRow = 0;
    for (const PayloadPtr& payload : out.emitted) {
        const auto& tile = dynamic_cast<const ImageTile&>(*payload);
        CHECK(tile.firstRow() == nextRow);
        CHECK(tile.haloAbove() == 0);
        CHECK(tile.haloBelow() == 0);
        CHECK(tile.scanPtr() == stream.header);
        nextRow += tile.rowCount();
        produced.image.insert(produced.image.end(), tile.xyz().begin(), tile.xyz().end());
    }
    CHECK(nextRow == scanInfoOf(stream).height);
    produced.tiles = std::move(out.emitted);
    produced.counters = std::move(out.counters);
    return produced;
}

std::array<float, 3> pixel(const std::vector<float>& image, std::int64_t width, std::int64_t i,
                           std::int64_t j) {
    const auto at = static_cast<std::size_t>(3 * (j * width + i));
    return {image.at(at), image.at(at + 1), image.at(at + 2)};
}

std::vector<StreamInfo> discoverOne(ReadPtx& source, Context& ctx) {
    auto streams = source.discover(ctx);
    REQUIRE(streams.size() == 1);
    return streams;
}

} // namespace

TEST_CASE("read_ptx spec declares a tile source with a required path list and apply_transform",
          "[operators][ptx]") {
    const OperatorSpec spec = ReadPtx::spec();
    CHECK(spec.op == "read_ptx");
    CHECK(spec.inputs.empty());
    REQUIRE(spec.outputs.size() == 1);
    CHECK(spec.outputs[0].kind == kImageTileKind);
    REQUIRE(spec.params.size() == 4);
    CHECK(spec.params[0].name == "path");
    CHECK(spec.params[0].type == ParamType::StringList);
    CHECK_FALSE(spec.params[0].defaultValue.has_value());
    CHECK(spec.params[1].name == "apply_transform");
    CHECK(spec.params[1].type == ParamType::Bool);
    CHECK(spec.params[1].defaultValue == ParamValue{true});
    CHECK(spec.params[2].name == "intensity");
    CHECK(spec.params[2].defaultValue == ParamValue{true});
    CHECK(spec.params[3].name == "intensity_range");
    CHECK(spec.params[3].defaultValue == ParamValue{std::vector<double>{0, 1}});
    CHECK_THROWS_AS(ReadPtx(ptxParams({})), ParamError);
    CHECK_THROWS_AS(ReadPtx(ptxParams({"a.ptx"}, true, true, {1, 1})), ParamError);
    CHECK_THROWS_AS(ReadPtx(ptxParams({"a.ptx"}, true, true, {0})), ParamError);
}

TEST_CASE("read_ptx puts file column c in image column c and a column's first point at the "
          "bottom row",
          "[operators][ptx]") {
    TempDir dir("read_ptx");
    writeFileBytes(dir / "grid.ptx", ptxScan(4, 3, "0 0 0", kIdentityRows, layoutPoint));
    ReadPtx source(ptxParams({(dir / "grid.ptx").string()}));
    FakeContext ctx(2, 0, HoldBuffers::Forbidden);
    const auto streams = discoverOne(source, ctx);
    CHECK(streams[0].name == "grid");
    const ScanInfo& scan = scanInfoOf(streams[0]);
    CHECK(scan.width == 4);
    CHECK(scan.height == 3);
    CHECK(streams[0].expectedPoints == 12);
    CHECK(streams[0].expectedChunks == 2);

    const Produced got = produceAll(source, streams[0], ctx);
    CHECK(got.tiles.size() == 2);
    // The first point line is the bottom-left pixel, the last one the top-right pixel.
    CHECK(pixel(got.image, 4, 0, 2) == std::array<float, 3>{1, 1, 10});
    CHECK(pixel(got.image, 4, 3, 0) == std::array<float, 3>{4, 3, 10});
    for (int c = 0; c < 4; ++c)
        for (int k = 0; k < 3; ++k) {
            INFO("column " << c << ", point " << k << " of the column");
            const bool isMissing = (c == 1 && k == 0) || (c == 2 && k == 2);
            const std::array<float, 3> expected =
                isMissing ? std::array<float, 3>{0, 0, 0}
                          : std::array<float, 3>{float(c + 1), float(k + 1), 10};
            CHECK(pixel(got.image, 4, c, 2 - k) == expected);
        }
    CHECK(got.counters.at("no_return_pixels") == 2);
    CHECK(got.counters.at("nonfinite_pixels") == 0);
}

TEST_CASE("read_ptx applies the header matrix as p' = p M, with the translation in its last row",
          "[operators][ptx]") {
    TempDir dir("read_ptx");
    // A quarter turn about z, then (10, 20, 30): (1,0,0) -> (10,21,30), (0,1,0) -> (9,20,30).
    const std::string matrix = "0 1 0 0\n-1 0 0 0\n0 0 1 0\n10 20 30 1\n";
    const std::vector<std::string> points = {"1 0 0 0.5", "0 1 0 0.5", "0 0 2 0.5", "0 0 0 0.5"};
    writeFileBytes(dir / "moved.ptx", ptxScan(2, 2, "10 20 30", matrix, [&](int c, int k) {
                       return points[std::size_t(2 * c + k)];
                   }));
    FakeContext ctx(1, 0, HoldBuffers::Forbidden);

    SECTION("apply_transform true: registered points, scanner from line 3, the matrix recorded") {
        ReadPtx source(ptxParams({(dir / "moved.ptx").string()}, true));
        const auto streams = discoverOne(source, ctx);
        const ScanInfo& scan = scanInfoOf(streams[0]);
        CHECK(scan.scanner == std::array<double, 3>{10, 20, 30});
        // Issue 15: the header said identity although the matrix had been applied. Recorded in
        // the column-vector convention (p' = T p): the transpose of the file's rows.
        CHECK(scan.transform == Matrix4{0, -1, 0, 10, 1, 0, 0, 20, 0, 0, 1, 30, 0, 0, 0, 1});
        const Produced got = produceAll(source, streams[0], ctx);
        CHECK(pixel(got.image, 2, 0, 1) == std::array<float, 3>{10, 21, 30});
        CHECK(pixel(got.image, 2, 0, 0) == std::array<float, 3>{9, 20, 30});
        CHECK(pixel(got.image, 2, 1, 1) == std::array<float, 3>{10, 20, 32});
        CHECK(pixel(got.image, 2, 1, 0) == std::array<float, 3>{0, 0, 0}); // missing stays missing
        CHECK(got.counters.at("no_return_pixels") == 1);
    }
    SECTION("apply_transform false: scanner-frame points, nothing applied, identity header") {
        ReadPtx source(ptxParams({(dir / "moved.ptx").string()}, false));
        const auto streams = discoverOne(source, ctx);
        const ScanInfo& scan = scanInfoOf(streams[0]);
        CHECK(scan.scanner == std::array<double, 3>{0, 0, 0});
        CHECK(scan.transform == kIdentity4);
        const Produced got = produceAll(source, streams[0], ctx);
        CHECK(pixel(got.image, 2, 0, 1) == std::array<float, 3>{1, 0, 0});
        CHECK(pixel(got.image, 2, 0, 0) == std::array<float, 3>{0, 1, 0});
        CHECK(pixel(got.image, 2, 1, 1) == std::array<float, 3>{0, 0, 2});
    }
}

TEST_CASE("read_ptx makes each scan of a multi-scan file its own stream with its own header",
          "[operators][ptx]") {
    TempDir dir("read_ptx");
    const std::string first = ptxScan(2, 3, "1 2 3", kIdentityRows, [](int c, int k) {
        return std::to_string(c) + " " + std::to_string(k) + " 1 0.5";
    });
    const std::string second =
        ptxScan(3, 1, "-4 5.5 6", "1 0 0 0\n0 1 0 0\n0 0 1 0\n100 0 0 1\n",
                [](int c, int) { return std::to_string(c + 1) + " 0 0 0.5"; });
    writeFileBytes(dir / "pair.ptx", first + "\n" + second); // a blank line between scans is fine
    writeFileBytes(dir / "solo.ptx", second);

    ReadPtx source(ptxParams({(dir / "pair.ptx").string(), (dir / "solo.ptx").string()}));
    FakeContext ctx(2, 0, HoldBuffers::Forbidden);
    const auto streams = source.discover(ctx);
    REQUIRE(streams.size() == 3);
    CHECK(streams[0].name == "pair_0");
    CHECK(streams[1].name == "pair_1");
    CHECK(streams[2].name == "solo");
    // What a rerun recognises the scans by: the file's path, size and time, and the scan's place.
    CHECK(streams[0].sourceIdentity == fileIdentity(dir / "pair.ptx") + " scan 0");
    CHECK(streams[1].sourceIdentity == fileIdentity(dir / "pair.ptx") + " scan 1");
    CHECK_THAT(streams[2].sourceIdentity, Catch::Contains("solo.ptx size="));
    CHECK(source.currentIdentity(streams[1]) == streams[1].sourceIdentity);
    CHECK(scanInfoOf(streams[0]).name == "pair_0");
    CHECK(scanInfoOf(streams[0]).width == 2);
    CHECK(scanInfoOf(streams[0]).height == 3);
    CHECK(scanInfoOf(streams[0]).scanner == std::array<double, 3>{1, 2, 3});
    CHECK(scanInfoOf(streams[1]).width == 3);
    CHECK(scanInfoOf(streams[1]).height == 1);
    CHECK(scanInfoOf(streams[1]).scanner == std::array<double, 3>{-4, 5.5, 6});

    const Produced a = produceAll(source, streams[0], ctx);
    CHECK(pixel(a.image, 2, 1, 0) == std::array<float, 3>{1, 2, 1});
    CHECK(pixel(a.image, 2, 0, 2) == std::array<float, 3>{0, 0, 1});
    const Produced b = produceAll(source, streams[1], ctx);
    CHECK(b.image == std::vector<float>{101, 0, 0, 102, 0, 0, 103, 0, 0});
    CHECK(produceAll(source, streams[2], ctx).image == b.image);
}

TEST_CASE("read_ptx accepts 7-field lines with RGB, mixed with 4-field lines", "[operators][ptx]") {
    TempDir dir("read_ptx");
    writeFileBytes(dir / "rgb.ptx", ptxScan(2, 2, "0 0 0", kIdentityRows, [](int c, int k) {
                       const std::string xyz =
                           std::to_string(c + 1) + " " + std::to_string(k + 1) + " 3 0.9";
                       return (c + k) % 2 == 0 ? xyz + " 255 0 17" : xyz;
                   }));
    ReadPtx source(ptxParams({(dir / "rgb.ptx").string()}));
    FakeContext ctx(0, 1 << 20, HoldBuffers::Forbidden);
    const auto streams = discoverOne(source, ctx);
    const Produced got = produceAll(source, streams[0], ctx);
    CHECK(got.image == std::vector<float>{1, 2, 3, 2, 2, 3, 1, 1, 3, 2, 1, 3});

    PtxPoint point;
    REQUIRE_FALSE(parsePtxPoint("1.5 -2 3e2 0.25 10 20 30", point).has_value());
    CHECK(point.xyz == std::array<double, 3>{1.5, -2, 300});
    CHECK(point.intensity == 0.25);
    CHECK(point.hasColor);
    CHECK(point.rgb == std::array<int, 3>{10, 20, 30});
}

TEST_CASE("read_ptx reads CRLF line ends, tabs, trailing blank lines and a last line without "
          "its line end",
          "[operators][ptx]") {
    TempDir dir("read_ptx");
    const std::string plain = ptxScan(3, 4, "0 0 0", kIdentityRows, [](int c, int k) {
        return std::to_string(c) + ".5 " + std::to_string(k) + " 2 0.5";
    });
    std::string crlf;
    for (char ch : plain)
        crlf += ch == '\n'  ? std::string("\r\n")
                : ch == ' ' ? std::string(" \t")
                            : std::string(1, ch);
    writeFileBytes(dir / "plain.ptx", plain);
    writeFileBytes(dir / "crlf.ptx", crlf + "\r\n\n");
    writeFileBytes(dir / "open.ptx", plain.substr(0, plain.size() - 1));

    const int tileRows = GENERATE(1, 3);
    FakeContext ctx(tileRows, 0, HoldBuffers::Forbidden);
    std::vector<std::vector<float>> images;
    for (const char* name : {"plain.ptx", "crlf.ptx", "open.ptx"}) {
        INFO(name << ", tile rows " << tileRows);
        ReadPtx source(ptxParams({(dir / name).string()}));
        const auto streams = discoverOne(source, ctx);
        images.push_back(produceAll(source, streams[0], ctx).image);
    }
    CHECK(pixel(images[0], 3, 2, 0) == std::array<float, 3>{2.5f, 3, 2});
    CHECK(images[1] == images[0]);
    CHECK(images[2] == images[0]);
}

TEST_CASE("read_ptx with tile rows 1, 3, 7 and from the byte target covers every row once and "
          "gives identical images",
          "[operators][ptx]") {
    TempDir dir("read_ptx");
    const int columns = 5, rows = 11;
    // Lines of very different lengths, so each column's backward reads cross ragged lines.
    const auto point = [](int c, int k) {
        if ((c * rows + k) % 4 == 1) return std::string("0 0 0 0.5");
        std::string x = std::to_string(c) + "." + std::string(std::size_t(k % 5), '0') + "1";
        return x + " " + std::to_string(k) + ".25 " + std::to_string(-c - k) + " 0.123456789";
    };
    writeFileBytes(dir / "ragged.ptx", ptxScan(columns, rows, "0 0 0", kIdentityRows, point));

    std::vector<float> expected(3 * columns * rows, 0.0f);
    int missing = 0;
    for (int c = 0; c < columns; ++c)
        for (int k = 0; k < rows; ++k) {
            PtxPoint p;
            REQUIRE_FALSE(parsePtxPoint(point(c, k), p).has_value());
            const auto at = std::size_t(3 * ((rows - 1 - k) * columns + c));
            for (std::size_t i = 0; i < 3; ++i) expected[at + i] = static_cast<float>(p.xyz[i]);
            missing += p.xyz == std::array<double, 3>{0, 0, 0} ? 1 : 0;
        }

    const int tileRows = GENERATE(1, 3, 7, 0);
    INFO("tile rows " << tileRows);
    ReadPtx source(ptxParams({(dir / "ragged.ptx").string()}));
    // the byte target gives 2 rows
    FakeContext ctx(tileRows, 2 * columns * 12, HoldBuffers::Forbidden);
    const auto streams = discoverOne(source, ctx);
    const int effectiveRows = tileRows > 0 ? tileRows : 2;
    CHECK(streams[0].expectedChunks == std::uint64_t((rows + effectiveRows - 1) / effectiveRows));
    const Produced got = produceAll(source, streams[0], ctx);
    CHECK(got.tiles.size() == streams[0].expectedChunks);
    std::size_t largest = 0;
    for (const auto& tile : got.tiles) {
        const auto& band = dynamic_cast<const ImageTile&>(*tile);
        CHECK(band.rowCount() == std::min<std::int64_t>(effectiveRows, rows - band.firstRow()));
        largest = std::max(largest, band.bytes());
    }
    CHECK(source.chunkBytesBound(streams[0], ctx) == largest);
    CHECK(got.image == expected);
    CHECK(got.counters.at("no_return_pixels") == std::uint64_t(missing));
}

TEST_CASE("read_ptx reads a file larger than its 1 MiB read block, lines across block "
          "boundaries included",
          "[operators][ptx]") {
    TempDir dir("read_ptx");
    const int columns = 400, rows = 120; // about 1.1 MB of text
    const auto point = [](int c, int k) {
        return std::to_string(c) + ".0625 " + std::to_string(k) + ".5 " +
               std::string(std::size_t((c + k) % 7), '0') + "1 0.4" + std::to_string(k % 10);
    };
    const std::string text = ptxScan(columns, rows, "0 0 0", kIdentityRows, point);
    REQUIRE(text.size() > (std::size_t{1} << 20));
    writeFileBytes(dir / "big.ptx", text);
    ReadPtx source(ptxParams({(dir / "big.ptx").string()}));
    FakeContext ctx(7, 0, HoldBuffers::Forbidden);
    const auto streams = discoverOne(source, ctx);
    const Produced got = produceAll(source, streams[0], ctx);
    for (int c = 0; c < columns; c += 37)
        for (int k = 0; k < rows; k += 11) {
            INFO("column " << c << ", point " << k);
            CHECK(pixel(got.image, columns, c, rows - 1 - k) ==
                  std::array<float, 3>{float(c) + 0.0625f, float(k) + 0.5f, 1});
        }

    // The last point line, well past the first block, is reported at its own line number.
    const std::size_t lastLine = text.rfind('\n', text.size() - 2) + 1;
    writeFileBytes(dir / "big.ptx", text.substr(0, lastLine) + "1 2\n");
    ReadPtx bad(ptxParams({(dir / "big.ptx").string()}));
    CHECK_THROWS_WITH(bad.discover(ctx),
                      (dir / "big.ptx").string() + ":" + std::to_string(10 + columns * rows) +
                          ": scan 0: point line has 2 field(s); expected 4 (x y z intensity) or "
                          "7 (x y z intensity r g b)");
}

TEST_CASE("read_ptx reads nan, inf and float-overflowing points as no return and counts them",
          "[operators][ptx]") {
    TempDir dir("read_ptx");
    const std::vector<std::string> points = {"nan 1 1 0.5", "1 -inf 1 0.5", "1e39 0 0 0.5",
                                             "1 2 3 nan",   "0 0 0 0.5",    "4 5 6 0.5"};
    writeFileBytes(dir / "holes.ptx", ptxScan(2, 3, "0 0 0", kIdentityRows, [&](int c, int k) {
                       return points[std::size_t(3 * c + k)];
                   }));
    ReadPtx source(ptxParams({(dir / "holes.ptx").string()}, true, false));
    FakeContext ctx(1, 0, HoldBuffers::Forbidden);
    const auto streams = discoverOne(source, ctx);
    const Produced got = produceAll(source, streams[0], ctx);
    CHECK(got.counters.at("nonfinite_pixels") == 3);
    CHECK(got.counters.at("no_return_pixels") == 4);
    // Without intensity, a nan intensity leaves its point a return.
    CHECK(pixel(got.image, 2, 1, 2) == std::array<float, 3>{1, 2, 3});
    CHECK(pixel(got.image, 2, 1, 0) == std::array<float, 3>{4, 5, 6});
    // With intensity it is an error at its line (column 1, point 0: line 11 + 3), at discover.
    ReadPtx withIntensity(ptxParams({(dir / "holes.ptx").string()}));
    CHECK_THROWS_WITH(withIntensity.discover(ctx),
                      Catch::StartsWith((dir / "holes.ptx").string() + ":14: scan 0: intensity "
                                        "nan is not a finite number within read_ptx's "
                                        "intensity_range [0, 1]"));
}

TEST_CASE("read_ptx rejects every malformed line at discover, naming its exact line",
          "[operators][ptx][malformed]") {
    // A valid 2 x 2 scan: lines 1-10 header, 11-14 points.
    const std::vector<std::string> base = {
        "2",       "2",       "0 0 0",   "1 0 0",     "0 1 0",     "0 0 1",     "1 0 0 0",
        "0 1 0 0", "0 0 1 0", "0 0 0 1", "1 2 3 0.5", "4 5 6 0.5", "7 8 9 0.5", "1 1 1 0.5"};
    const auto withLine = [&](std::size_t line, const std::string& text) {
        std::vector<std::string> lines = base;
        lines.at(line - 1) = text;
        std::string out;
        for (const auto& l : lines) out += l + "\n";
        return out;
    };
    const auto firstLines = [&](std::size_t count) {
        std::string out;
        for (std::size_t i = 0; i < count; ++i) out += base[i] + "\n";
        return out;
    };
    const std::string valid = firstLines(base.size());
    struct Case {
        const char* what;
        std::string text;
        int line;
        std::string message;
    };
    const std::string range = "1..1000000";
    const std::string shape = " (x y z intensity) or 7 (x y z intensity r g b)";
    const std::vector<Case> cases = {
        {"two numbers for columns", withLine(1, "2 2"), 1,
         "scan 0: expected 1 number (the column count), found 2 field(s)"},
        {"non-numeric rows", withLine(2, "two"), 2,
         "scan 0: rows 'two' is not a whole number; expected " + range},
        {"fractional columns", withLine(1, "2.5"), 1,
         "scan 0: columns '2.5' is not a whole number; expected " + range},
        {"zero columns", withLine(1, "0"), 1, "scan 0: columns '0' must be " + range},
        {"negative rows", withLine(2, "-3"), 2, "scan 0: rows '-3' must be " + range},
        {"absurd columns", withLine(1, "2000000"), 1,
         "scan 0: columns '2000000' must be " + range + " (larger is taken as a corrupt header)"},
        {"scanner position with 2 numbers", withLine(3, "0 0"), 3,
         "scan 0: scanner position: expected 3 numbers (x y z), found 2 field(s)"},
        {"non-numeric axis", withLine(5, "0 1 x"), 5,
         "scan 0: scanner axis 2: 'x' is not a number"},
        {"matrix row with 3 numbers", withLine(8, "0 1 0"), 8,
         "scan 0: matrix row 2: expected 4 numbers, found 3 field(s)"},
        {"non-finite matrix entry", withLine(9, "0 0 nan 0"), 9,
         "scan 0: matrix row 3: 'nan' is not finite; header numbers must be finite"},
        {"point with 3 fields", withLine(12, "4 5 6"), 12,
         "scan 0: point line has 3 field(s); expected 4" + shape},
        {"point with 5 fields", withLine(13, "7 8 9 0.5 1"), 13,
         "scan 0: point line has 5 field(s); expected 4" + shape},
        {"point with 8 fields", withLine(14, "1 1 1 0.5 1 2 3 4"), 14,
         "scan 0: point line has 8 field(s); expected 4" + shape},
        {"blank point line", withLine(12, ""), 12,
         "scan 0: point line has 0 field(s); expected 4" + shape},
        {"non-numeric point", withLine(11, "1 2 abc 0.5"), 11, "scan 0: z 'abc' is not a number"},
        {"colour out of range", withLine(11, "1 2 3 0.5 256 0 0"), 11,
         "scan 0: r '256' must be a whole number 0..255"},
        {"file ends before the points", firstLines(13), 14,
         "scan 0: expected 4 point lines (2 columns x 2 rows), file ends after 3; the file is "
         "truncated"},
        {"file ends inside the header", firstLines(5), 6,
         "scan 0: file ends inside the scan header, expected scanner axis 3 (x y z) "
         "(header line 6 of 10); the file is truncated"},
        {"second scan ends early",
         valid + "3\n2\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n" + kIdentityRows +
             "1 1 1 1\n1 1 1 1\n1 1 1 1\n1 1 1 1\n1 1 1 1\n",
         30,
         "scan 1: expected 6 point lines (3 columns x 2 rows), file ends after 5; the file is "
         "truncated"},
        {"one point too many", valid + "5 5 5 0.5\n", 15,
         "scan 1: expected 1 number (the column count), found 4 field(s) (this looks like a point "
         "line: does scan 0 hold more than its columns x rows points?)"},
        {"scaled matrix", withLine(7, "2 0 0 0"), 7,
         "scan 0: the 4x4 matrix (this line and the next 3) is not rigid: |R^T R - I| = 3, "
         "|det R - 1| = 1 (each must be <= 0.0001; R is its upper-left 3x3)"},
        {"translation in the last column", withLine(7, "1 0 0 5"), 7,
         "scan 0: the 4x4 matrix (this line and the next 3) has last column 5 0 0 1; PTX puts the "
         "translation in the last row, so the last column must be 0 0 0 1 (within 0.0001)"},
        {"empty file", "", 1,
         "file is empty; expected a PTX scan (a header starting with the column count)"},
        {"line too long", withLine(12, std::string(5000, '1')), 12,
         "line is longer than 4096 bytes; a PTX line holds at most 10 numbers, so this is not a "
         "PTX file"},
    };
    TempDir dir("read_ptx");
    FakeContext ctx(1, 0, HoldBuffers::Forbidden);
    for (const Case& c : cases) {
        INFO(c.what);
        const std::string file = (dir / "bad.ptx").string();
        writeFileBytes(file, c.text);
        ReadPtx source(ptxParams({file}));
        try {
            source.discover(ctx);
            FAIL("discover accepted a malformed file");
        } catch (const InputError& e) {
            CHECK(std::string(e.what()) == file + ":" + std::to_string(c.line) + ": " + c.message);
            CHECK(e.file() == file);
        }
    }
}

TEST_CASE("read_ptx on every prefix of a valid file either reads it or names file and line",
          "[operators][ptx][malformed]") {
    const std::string first = ptxScan(2, 2, "0 0 0", kIdentityRows, [](int c, int k) {
        return std::to_string(c + k) + " 1 2 0.5 1 2 3";
    });
    const std::string text = first + ptxScan(1, 2, "1 1 1", kIdentityRows, [](int, int k) {
                                 return std::to_string(k) + " 1 2 0.25";
                             });
    // A cut inside a scan's last line can leave a valid line ("2 1 2 0.5 1 2 3" -> "2 1 2 0.5").
    const auto lastLineStart = [](const std::string& scan) {
        return scan.rfind('\n', scan.size() - 2) + 1;
    };
    TempDir dir("read_ptx");
    const std::string file = (dir / "cut.ptx").string();
    FakeContext ctx(1, 0, HoldBuffers::Forbidden);
    for (std::size_t size = 0; size < text.size(); ++size) {
        INFO("prefix of " << size << " bytes");
        writeFileBytes(file, text.substr(0, size));
        ReadPtx source(ptxParams({file}));
        try {
            const auto streams = source.discover(ctx);
            REQUIRE((streams.size() == 1 || streams.size() == 2));
            const std::string& complete = streams.size() == 1 ? first : text;
            CHECK(size > lastLineStart(complete));
            CHECK(size <= complete.size());
            for (const auto& stream : streams) produceAll(source, stream, ctx);
        } catch (const InputError& e) {
            CHECK_THAT(e.what(), Catch::StartsWith(file + ":"));
        }
    }
}

TEST_CASE("read_ptx expands glob patterns in sorted order and rejects two scans with one name",
          "[operators][ptx]") {
    TempDir dir("read_ptx");
    const std::string scan =
        ptxScan(1, 1, "0 0 0", kIdentityRows, [](int, int) { return "1 1 1 0.5"; });
    writeFileBytes(dir / "b.ptx", scan);
    writeFileBytes(dir / "a.ptx", scan + scan);
    FakeContext ctx(1, 0, HoldBuffers::Forbidden);
    ReadPtx sorted(ptxParams({(dir / "*.ptx").string()}));
    std::vector<std::string> names;
    for (const auto& s : sorted.discover(ctx)) names.push_back(s.name);
    CHECK(names == std::vector<std::string>{"a_0", "a_1", "b"});

    writeFileBytes(dir / "a_1.ptx", scan);
    ReadPtx clash(ptxParams({(dir / "*.ptx").string()}));
    CHECK_THROWS_WITH(clash.discover(ctx),
                      "parameter 'path': '" + (dir / "a.ptx").string() + "' and '" +
                          (dir / "a_1.ptx").string() +
                          "' both give a scan named 'a_1'; stream names (file stem, plus _k for "
                          "the k-th of several scans in a file) must be unique");
}

TEST_CASE("read_ptx reports a file that changed between discover and reading",
          "[operators][ptx][malformed]") {
    TempDir dir("read_ptx");
    const std::string file = (dir / "s.ptx").string();
    const auto point = [](int c, int k) {
        return std::to_string(c) + " " + std::to_string(k) + " 1 0.5";
    };
    const std::string original = ptxScan(2, 3, "0 0 0", kIdentityRows, point);
    writeFileBytes(file, original);
    ReadPtx source(ptxParams({file}));
    FakeContext ctx(1, 0, HoldBuffers::Forbidden);
    const auto streams = discoverOne(source, ctx);

    SECTION("a different size is refused when the stream opens") {
        writeFileBytes(file, original + "\n");
        CHECK_THROWS_WITH(source.openStream(streams[0], ctx),
                          file + ": offset 0: is now " + std::to_string(original.size() + 1) +
                              " bytes but was " + std::to_string(original.size()) +
                              " when the run started; the file changed during the run");
    }
    SECTION("same size, different text is refused at the line that changed") {
        // Point 1 of column 1 is file line 10 + 3 + 2 = 15; it is read in the second band.
        writeFileBytes(file, ptxScan(2, 3, "0 0 0", kIdentityRows, [&](int c, int k) {
                           return c == 1 && k == 1 ? std::string("1 1 x 0.5") : point(c, k);
                       }));
        CollectingEmitter out;
        auto producer = source.openStream(streams[0], ctx);
        CHECK(producer->produce(out));
        CHECK_THROWS_WITH(producer->produce(out),
                          file + ":15: scan 0: z 'x' is not a number; the file changed since it "
                                 "was indexed");
    }
}

TEST_CASE("read_ptx carries each point's intensity, mapped from intensity_range onto 0..1, in "
          "the tiles' intensity plane, 0 for missing points, whatever the tile rows",
          "[operators][ptx]") {
    TempDir dir("read_ptx");
    // Point k of column c has intensity 100 c + 10 k + 5 on a -2048..2047 scale; two are missing.
    writeFileBytes(dir / "levels.ptx", ptxScan(4, 3, "0 0 0", kIdentityRows, [](int c, int k) {
        if ((c == 1 && k == 0) || (c == 2 && k == 2)) return std::string("0 0 0 0.5");
        return std::to_string(c + 1) + " " + std::to_string(k + 1) + " 10 " +
               std::to_string(100 * c + 10 * k + 5);
    }));
    const int tileRows = GENERATE(1, 2, 3);
    ReadPtx source(ptxParams({(dir / "levels.ptx").string()}, true, true, {-2048, 2047}));
    FakeContext ctx(tileRows, 0, HoldBuffers::Forbidden);
    const auto streams = discoverOne(source, ctx);
    CHECK(scanInfoOf(streams[0]).hasIntensity);
    const Produced got = produceAll(source, streams[0], ctx);
    std::vector<float> levels;
    for (const PayloadPtr& payload : got.tiles) {
        const auto& tile = dynamic_cast<const ImageTile&>(*payload);
        REQUIRE(tile.intensity().size() == 4 * static_cast<std::size_t>(tile.rowCount()));
        CHECK(tile.bytes() == sizeof(ImageTile) + 16 * tile.intensity().size());
        levels.insert(levels.end(), tile.intensity().begin(), tile.intensity().end());
    }
    for (int c = 0; c < 4; ++c)
        for (int k = 0; k < 3; ++k) {
            INFO("column " << c << ", point " << k);
            const bool isMissing = (c == 1 && k == 0) || (c == 2 && k == 2);
            const float expected =
                isMissing ? 0.0f : static_cast<float>((100.0 * c + 10.0 * k + 5 + 2048) / 4095.0);
            CHECK(levels.at(static_cast<std::size_t>((2 - k) * 4 + c)) == expected);
        }
}

TEST_CASE("read_ptx with intensity: false carries no intensity plane", "[operators][ptx]") {
    TempDir dir("read_ptx");
    writeFileBytes(dir / "grid.ptx", ptxScan(4, 3, "0 0 0", kIdentityRows, layoutPoint));
    ReadPtx source(ptxParams({(dir / "grid.ptx").string()}, true, false));
    FakeContext ctx(3, 0, HoldBuffers::Forbidden);
    const auto streams = discoverOne(source, ctx);
    CHECK_FALSE(scanInfoOf(streams[0]).hasIntensity);
    const Produced got = produceAll(source, streams[0], ctx);
    REQUIRE(got.tiles.size() == 1);
    const auto& tile = dynamic_cast<const ImageTile&>(*got.tiles[0]);
    CHECK(tile.intensity().empty());
    CHECK(tile.intensityRow(0) == nullptr);
}

TEST_CASE("read_ptx names the file and line of an intensity outside intensity_range, at discover",
          "[operators][ptx]") {
    TempDir dir("read_ptx");
    // Column 1, point 2 (file line 10 + 1 * 3 + 2 + 1 = 16) has intensity 1.5.
    writeFileBytes(dir / "bright.ptx", ptxScan(3, 3, "0 0 0", kIdentityRows, [](int c, int k) {
        return std::to_string(c + 1) + " " + std::to_string(k + 1) + " 10 " +
               (c == 1 && k == 2 ? "1.5" : "0.5");
    }));
    ReadPtx source(ptxParams({(dir / "bright.ptx").string()}));
    FakeContext ctx(3, 0, HoldBuffers::Forbidden);
    CHECK_THROWS_WITH(source.discover(ctx),
                      Catch::StartsWith((dir / "bright.ptx").string() + ":16: scan 0: intensity "
                                        "1.5 lies outside read_ptx's intensity_range [0, 1]") &&
                          Catch::Contains("intensity: false"));
}

TEST_CASE("PtxBandReader checks intensities itself too, at their line, for files indexed without "
          "a range",
          "[operators][ptx]") {
    TempDir dir("read_ptx");
    writeFileBytes(dir / "bright.ptx", ptxScan(3, 3, "0 0 0", kIdentityRows, [](int c, int k) {
        return std::to_string(c + 1) + " " + std::to_string(k + 1) + " 10 " +
               (c == 2 && k == 1 ? "-0.5" : "0.5");
    }));
    const PtxFileIndex index = indexPtxFile(dir / "bright.ptx");
    PtxBandReader reader(index, index.scans.at(0), true);
    std::vector<float> xyz(27), levels(9);
    // Column 2, point 1: line 11 + 2 * 3 + 1 = 18.
    CHECK_THROWS_WITH(reader.readRows(0, 3, xyz.data(), levels.data(), PtxIntensityRange{0, 1}),
                      Catch::StartsWith((dir / "bright.ptx").string() + ":18: scan 0: intensity "
                                        "-0.5 lies outside read_ptx's intensity_range [0, 1]"));
    PtxBandReader wide(index, index.scans.at(0), true);
    CHECK(wide.readRows(0, 3, xyz.data(), levels.data(), PtxIntensityRange{-1, 1}) == 0);
    CHECK(levels[0] == 0.75f);  // top-left pixel: column 0, point 2, intensity 0.5 on [-1, 1]
}
