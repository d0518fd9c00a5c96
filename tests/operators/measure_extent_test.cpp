/// @file
/// @brief measure_extent: one scan's exact extent from its tiles, holding no tile, and the
/// `extent` payload's wire format.
#include "operators/measure_extent.h"

#include "engine/errors.h"
#include "engine/registry.h"
#include "operators/all_operators.h"
#include "operators/range_image/range_image.h"
#include "tests/support/image_kit.h"
#include "tests/support/operator_kit.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

namespace {

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;
using rf::test::HoldBuffers;
using rf::test::rampImage;
using rf::test::tilesOf;

constexpr double kInf = std::numeric_limits<double>::infinity();

std::shared_ptr<const ScanInfo> makeScan(const std::string& name, std::int64_t width,
                                         std::int64_t height, bool hasIntensity = false) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = name;
    scan->width = width;
    scan->height = height;
    scan->hasIntensity = hasIntensity;
    return scan;
}

StreamInfo streamOf(const std::shared_ptr<const ScanInfo>& scan) {
    StreamInfo info;
    info.id = 3;
    info.name = scan->name;
    info.header = scan;
    return info;
}

/// The in-core reference: min and max over every return pixel of the whole image, and their count.
ScanExtent referenceExtent(const std::string& name, const std::vector<float>& xyz) {
    ScanExtent e;
    e.scan = name;
    for (std::size_t p = 0; p < xyz.size(); p += 3) {
        if (xyz[p] == 0 && xyz[p + 1] == 0 && xyz[p + 2] == 0) continue;
        ++e.returns;
        for (std::size_t a = 0; a < 3; ++a) {
            e.min[a] = std::min(e.min[a], static_cast<double>(xyz[p + a]));
            e.max[a] = std::max(e.max[a], static_cast<double>(xyz[p + a]));
        }
    }
    return e;
}

/// A ramp moved so that its extent is not the ramp's own: some coordinates negative, some not
/// whole. Every value stays exact in float.
std::vector<float> movedRamp(std::int64_t width, std::int64_t height) {
    auto xyz = rampImage(width, height);
    for (std::size_t p = 0; p < xyz.size(); p += 3) {
        if (xyz[p] == 0 && xyz[p + 1] == 0 && xyz[p + 2] == 0) continue;
        xyz[p] -= 3.0f;
        xyz[p + 1] += 20.0f;
        xyz[p + 2] = 0.5f - xyz[p + 2];
    }
    return xyz;
}

/// Runs measure_extent over `tiles` as the engine would (open, process in order, close) with a
/// context that refuses hold buffers. @return the one payload it emitted.
ScanExtent measure(const std::shared_ptr<const ScanInfo>& scan,
                   const std::vector<std::shared_ptr<const ImageTile>>& tiles,
                   std::uint64_t* countedReturns = nullptr) {
    MeasureExtent op{Params{}};
    FakeContext ctx(HoldBuffers::Forbidden);
    op.open(streamOf(scan), ctx);
    CollectingEmitter out;
    for (std::size_t k = 0; k < tiles.size(); ++k) {
        CHECK(op.workingBytes(Chunk{3, k, tiles[k]}) == 0);
        op.process(Chunk{3, k, tiles[k]}, out);
        CHECK(out.emitted.empty());
    }
    op.close(out);
    REQUIRE(out.emitted.size() == 1);
    REQUIRE(out.emitted[0]->kind() == kExtentKind);
    if (countedReturns) *countedReturns = out.counters["returns"];
    return dynamic_cast<const ScanExtent&>(*out.emitted[0]);
}

void checkSame(const ScanExtent& got, const ScanExtent& want) {
    CHECK(got.scan == want.scan);
    CHECK(got.returns == want.returns);
    for (std::size_t a = 0; a < 3; ++a) {
        INFO("axis " << a);
        CHECK(got.min[a] == want.min[a]);  // exact: each is one of the pixels' floats
        CHECK(got.max[a] == want.max[a]);
    }
}

std::vector<std::byte> bytesOf(const ScanExtent& e) {
    std::vector<std::byte> bytes;
    e.serialize(bytes);
    return bytes;
}

const Registry& registry() {
    static const Registry r = [] {
        Registry x;
        registerAllOperators(x);
        return x;
    }();
    return r;
}

} // namespace

TEST_CASE("measure_extent gives a scan's exact extent and return count, whatever the tiling",
          "[operators][measure_extent]") {
    const int tileRows = GENERATE(1, 3, 9, 20);
    for (const bool moved : {false, true}) {
        INFO("tile rows " << tileRows << (moved ? ", moved ramp" : ", ramp"));
        auto scan = makeScan(moved ? "moved" : "ramp", 10, 9);
        const auto xyz = moved ? movedRamp(10, 9) : rampImage(10, 9);
        std::uint64_t counted = 0;
        const ScanExtent got = measure(scan, tilesOf(scan, xyz, tileRows), &counted);
        const ScanExtent want = referenceExtent(scan->name, xyz);
        checkSame(got, want);
        CHECK(counted == want.returns);
    }
    // The ramp's own figures, so the reference itself is checked: 72 of 90 pixels are returns.
    auto scan = makeScan("ramp", 10, 9);
    const ScanExtent got = measure(scan, tilesOf(scan, rampImage(10, 9), tileRows));
    CHECK(got.returns == 72);
    CHECK(got.min == std::array<double, 3>{0.25, 0.5, 2});
    CHECK(got.max == std::array<double, 3>{9.25, 8.5, 810});
}

TEST_CASE("measure_extent reads own rows only: halo rows and intensity do not count",
          "[operators][measure_extent]") {
    auto scan = makeScan("halo", 4, 3, true);
    // Stored rows 0..2: row 0 is halo above, row 1 the tile's only own row, row 2 halo below.
    std::vector<float> xyz(3 * 4 * 3, 0.0f);
    for (int i = 0; i < 4; ++i) {
        xyz[3 * i + 0] = -1000.0f;  // halo above: far away
        xyz[3 * (8 + i) + 2] = 1000.0f;  // halo below: far away
    }
    xyz[3 * (4 + 1) + 0] = 1.5f;
    xyz[3 * (4 + 1) + 1] = -2.0f;
    xyz[3 * (4 + 1) + 2] = 0.25f;
    xyz[3 * (4 + 3) + 2] = -7.0f;  // (0, 0, -7): a return, though x and y are 0
    std::vector<float> intensity(4 * 3, 0.5f);
    auto tile = std::make_shared<ImageTile>(scan, 1, 1, 1, 1, xyz, intensity);
    const ScanExtent got = measure(scan, {tile});
    CHECK(got.returns == 2);
    CHECK(got.min == std::array<double, 3>{0, -2, -7});
    CHECK(got.max == std::array<double, 3>{1.5, 0, 0.25});
}

TEST_CASE("measure_extent emits an empty extent for a scan without returns",
          "[operators][measure_extent]") {
    auto scan = makeScan("dark", 5, 4);
    std::uint64_t counted = 7;
    const ScanExtent got =
        measure(scan, tilesOf(scan, std::vector<float>(3 * 5 * 4, 0.0f), 2), &counted);
    CHECK(got.scan == "dark");
    CHECK(got.returns == 0);
    CHECK(counted == 0);
    CHECK(got.min == std::array<double, 3>{kInf, kInf, kInf});
    CHECK(got.max == std::array<double, 3>{-kInf, -kInf, -kInf});
    // And a stream that ends without any tile at all.
    const ScanExtent none = measure(scan, {});
    CHECK(none.returns == 0);
    CHECK(none.min[0] == kInf);
}

TEST_CASE("measure_extent's extents combine in any order to the same bits",
          "[operators][measure_extent]") {
    auto a = makeScan("a", 10, 9), b = makeScan("b", 6, 4), dark = makeScan("dark", 3, 2);
    const ScanExtent ea = measure(a, tilesOf(a, rampImage(10, 9), 4));
    const ScanExtent eb = measure(b, tilesOf(b, movedRamp(6, 4), 4));
    const ScanExtent ed = measure(dark, tilesOf(dark, std::vector<float>(3 * 3 * 2, 0.0f), 4));
    std::vector<const ScanExtent*> order{&ea, &eb, &ed};
    std::sort(order.begin(), order.end());
    std::vector<std::vector<std::byte>> results;
    do {
        ScanExtent all;
        for (const auto* e : order) all.combine(*e);
        results.push_back(bytesOf(all));
    } while (std::next_permutation(order.begin(), order.end()));
    for (const auto& r : results) CHECK(r == results.front());
    ScanExtent all;
    for (const auto* e : {&ea, &eb, &ed}) all.combine(*e);
    CHECK(all.returns == 91);
    CHECK(all.min == std::array<double, 3>{-2.75, 0.5, -305.5});
    CHECK(all.max == std::array<double, 3>{9.25, 23.5, 810});
}

TEST_CASE("measure_extent's extent payload survives its codec, and its size is honest",
          "[operators][measure_extent]") {
    ScanExtent e;
    e.scan = "scan with a long name, longer than any short-string buffer";
    e.min = {-1.25, 0.1, -305.5};
    e.max = {9.25, 23.5, 810};
    e.returns = 1ull << 40;
    ScanExtent empty;
    empty.scan = "";
    for (const ScanExtent* original : {&e, &empty}) {
        const auto bytes = bytesOf(*original);
        CHECK(bytes.size() == 4 + original->scan.size() + 6 * 8 + 8);
        const auto back = registry().codecs().decode(kExtentKind, bytes);
        REQUIRE(back->kind() == kExtentKind);
        checkSame(dynamic_cast<const ScanExtent&>(*back), *original);
        CHECK(bytesOf(dynamic_cast<const ScanExtent&>(*back)) == bytes);
        CHECK(back->bytes() == sizeof(ScanExtent) + original->scan.size());
        CHECK(back->points() == 0);
    }
    CHECK(e.bytes() < 200);  // what waits for write_grid: tiny, whatever the scan's size
}

TEST_CASE("measure_extent: malformed extent bytes are rejected", "[operators][measure_extent]") {
    ScanExtent e;
    e.scan = "s";
    e.min = {0, 1, 2};
    e.max = {3, 4, 5};
    e.returns = 12;
    const auto good = bytesOf(e);
    for (std::size_t cut = 0; cut < good.size(); ++cut) {
        INFO("cut at " << cut);
        CHECK_THROWS_AS(ScanExtent::decode(std::span(good).first(cut)), RuntimeError);
    }
    auto trailing = good;
    trailing.push_back(std::byte{0});
    CHECK_THROWS_WITH(ScanExtent::decode(trailing), Catch::Contains("trailing"));

    const auto withBounds = [&](std::array<double, 3> lo, std::array<double, 3> hi,
                                std::uint64_t returns) {
        ScanExtent x = e;
        x.min = lo;
        x.max = hi;
        x.returns = returns;
        return bytesOf(x);
    };
    const double nan = std::numeric_limits<double>::quiet_NaN();
    CHECK_THROWS_WITH(ScanExtent::decode(withBounds({0, 5, 2}, {3, 4, 5}, 12)),
                      Catch::Contains("malformed extent") && Catch::Contains("axis 1"));
    CHECK_THROWS_AS(ScanExtent::decode(withBounds({0, 1, nan}, {3, 4, 5}, 12)), RuntimeError);
    CHECK_THROWS_AS(ScanExtent::decode(withBounds({0, 1, 2}, {kInf, 4, 5}, 12)), RuntimeError);
    CHECK_THROWS_AS(ScanExtent::decode(withBounds({0, 1, 2}, {3, 4, 5}, 0)), RuntimeError);
    CHECK_NOTHROW(ScanExtent::decode(withBounds({kInf, kInf, kInf}, {-kInf, -kInf, -kInf}, 0)));
    CHECK_NOTHROW(ScanExtent::decode(withBounds({1, 1, 1}, {1, 1, 1}, 1)));
}

TEST_CASE("measure_extent's spec: per stream, serial, image tiles in, one extent out",
          "[operators][measure_extent]") {
    const OperatorSpec spec = MeasureExtent::spec();
    CHECK(spec.op == "measure_extent");
    CHECK(spec.gather == Gather::PerStream);
    CHECK(spec.concurrency == Concurrency::Serial);
    REQUIRE(spec.inputs.size() == 1);
    CHECK(spec.inputs[0].kind == kImageTileKind);
    REQUIRE(spec.outputs.size() == 1);
    CHECK(spec.outputs[0].kind == kExtentKind);
    CHECK(spec.params.empty());
}
