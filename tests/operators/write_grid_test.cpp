/// @file
/// @brief write_grid: every scan's extent combined into the grid file, byte for byte what the
/// single gathering measure_extent wrote before the split (the expected files below are its
/// output for the same images, from `read_pfm → measure_extent` graphs), in any member order.
#include "operators/write_grid.h"

#include "engine/errors.h"
#include "operators/range_image/range_image.h"
#include "operators/measure_extent.h"
#include "tests/support/image_kit.h"
#include "tests/support/operator_kit.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

namespace {

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;
using rf::test::HoldBuffers;
using rf::test::rampImage;
using rf::test::readFileBytes;
using rf::test::TempDir;
using rf::test::tilesOf;

// What measure_extent (file, counts, size, margin on the one gathering node) wrote for these
// scans before the split.
const std::string kDefaultsA = R"({
  "origin": [
    0.24,
    0.49,
    1.99
  ],
  "size": 47.53058823529412,
  "counts": [
    1,
    1,
    17
  ],
  "extent": {
    "min": [
      0.25,
      0.5,
      2.0
    ],
    "max": [
      9.25,
      8.5,
      810.0
    ]
  },
  "returns": 72
}
)";
const std::string kCounts953AB = R"({
  "origin": [
    -2.76,
    0.49,
    -305.51
  ],
  "size": 371.84,
  "counts": [
    1,
    1,
    3
  ],
  "extent": {
    "min": [
      -2.75,
      0.5,
      -305.5
    ],
    "max": [
      9.25,
      23.5,
      810.0
    ]
  },
  "returns": 91
}
)";
const std::string kSize25AB = R"({
  "origin": [
    -2.75,
    0.5,
    -305.5
  ],
  "size": 2.5,
  "counts": [
    5,
    10,
    447
  ],
  "extent": {
    "min": [
      -2.75,
      0.5,
      -305.5
    ],
    "max": [
      9.25,
      23.5,
      810.0
    ]
  },
  "returns": 91
}
)";
const std::string kMargin025ABDark = R"({
  "origin": [
    -3.0,
    0.25,
    -305.75
  ],
  "size": 1116.0,
  "counts": [
    1,
    1,
    1
  ],
  "extent": {
    "min": [
      -2.75,
      0.5,
      -305.5
    ],
    "max": [
      9.25,
      23.5,
      810.0
    ]
  },
  "returns": 91
}
)";
const std::string kOnePoint = R"({
  "origin": [
    1.49,
    -2.26,
    2.99
  ],
  "size": 0.004,
  "counts": [
    5,
    5,
    5
  ],
  "extent": {
    "min": [
      1.5,
      -2.25,
      3.0
    ],
    "max": [
      1.5,
      -2.25,
      3.0
    ]
  },
  "returns": 1
}
)";

std::shared_ptr<const ScanInfo> makeScan(const std::string& name, std::int64_t width,
                                         std::int64_t height) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = name;
    scan->width = width;
    scan->height = height;
    return scan;
}

/// The test scans: "a", the 10 × 9 ramp; "b", a 6 × 4 ramp moved to (x - 3, y + 20, 0.5 - z);
/// "dark", 4 × 3 without a return; "one", 4 × 3 with one return, (1.5, -2.25, 3) at (2, 1).
std::vector<float> imageOf(const std::string& name) {
    if (name == "a") return rampImage(10, 9);
    std::vector<float> xyz;
    if (name == "b") {
        xyz = rampImage(6, 4);
        for (std::size_t p = 0; p < xyz.size(); p += 3) {
            if (xyz[p] == 0 && xyz[p + 1] == 0 && xyz[p + 2] == 0) continue;
            xyz[p] -= 3.0f;
            xyz[p + 1] += 20.0f;
            xyz[p + 2] = 0.5f - xyz[p + 2];
        }
        return xyz;
    }
    xyz.assign(3 * 4 * 3, 0.0f);
    if (name == "one") {
        xyz[3 * (4 + 2) + 0] = 1.5f;
        xyz[3 * (4 + 2) + 1] = -2.25f;
        xyz[3 * (4 + 2) + 2] = 3.0f;
    }
    return xyz;
}

/// measure_extent's payload for scan `name`, from tiles of 2 rows.
PayloadPtr extentOf(const std::string& name) {
    const auto xyz = imageOf(name);
    const std::int64_t width = name == "a" ? 10 : name == "b" ? 6 : 4;
    auto scan = makeScan(name, width, static_cast<std::int64_t>(xyz.size() / 3 / width));
    MeasureExtent op{Params{}};
    FakeContext ctx(HoldBuffers::Forbidden);
    StreamInfo in;
    in.name = name;
    in.header = scan;
    op.open(in, ctx);
    CollectingEmitter out;
    const auto tiles = tilesOf(scan, xyz, 2);
    for (std::size_t k = 0; k < tiles.size(); ++k) op.process(Chunk{1, k, tiles[k]}, out);
    op.close(out);
    REQUIRE(out.emitted.size() == 1);
    return out.emitted[0];
}

struct GridParams {
    std::vector<double> counts{8, 5, 17};
    double size = 0;
    double margin = 0.01;
};

Params paramsOf(const std::filesystem::path& file, const GridParams& g) {
    Params p;
    p.set("file", file.string());
    p.set("counts", g.counts);
    p.set("size", g.size);
    p.set("margin", g.margin);
    return p;
}

/// Runs write_grid over the extents of `scans`, in that order, as one gathered stream; each
/// payload first goes through its codec when `spilled` (as the engine's spill or checkpoint
/// would). @return the returns it counted.
std::uint64_t writeGrid(const std::filesystem::path& file, const GridParams& g,
                        const std::vector<std::string>& scans, bool spilled = false) {
    WriteGrid op(paramsOf(file, g));
    FakeContext ctx(HoldBuffers::Forbidden);
    StreamInfo in;
    in.name = "all";
    in.memberNames = scans;
    op.open(in, ctx);
    CollectingEmitter out;
    for (std::size_t k = 0; k < scans.size(); ++k) {
        PayloadPtr extent = extentOf(scans[k]);
        if (spilled) {
            std::vector<std::byte> bytes;
            extent->serialize(bytes);
            extent = ScanExtent::decode(bytes);
        }
        const Chunk chunk{0, k, extent};
        CHECK(op.workingBytes(chunk) == 0);
        op.process(chunk, out);
    }
    CHECK(op.closeWorkingBytes() < 64 * 1024);
    op.close(out);
    CHECK(out.emitted.empty());
    return out.counters["returns"];
}

} // namespace

TEST_CASE("write_grid writes the grid file measure_extent wrote before, byte for byte",
          "[operators][write_grid]") {
    struct Case {
        const char* what;
        GridParams params;
        std::vector<std::string> scans;
        const std::string* expected;
        std::uint64_t returns;
    };
    const std::vector<Case> cases{
        {"defaults, one scan", {}, {"a"}, &kDefaultsA, 72},
        {"counts 9 x 5 x 3 (extent.yaml's), two scans", {{9, 5, 3}, 0, 0.01}, {"a", "b"},
         &kCounts953AB, 91},
        {"size 2.5, no margin", {{8, 5, 17}, 2.5, 0}, {"a", "b"}, &kSize25AB, 91},
        {"margin 0.25, one voxel, and a scan without returns", {{1, 1, 1}, 0, 0.25},
         {"a", "b", "dark"}, &kMargin025ABDark, 91},
        {"all returns at one point: the margin alone sets the size", {}, {"one"}, &kOnePoint, 1},
    };
    for (const bool spilled : {false, true})
        for (const Case& c : cases) {
            INFO(c.what << (spilled ? ", payloads through their codec" : ""));
            TempDir dir("rfwritegrid");
            const auto file = dir / "grid.json";
            CHECK(writeGrid(file, c.params, c.scans, spilled) == c.returns);
            CHECK(readFileBytes(file) == *c.expected);
            // Written atomically: nothing but the file is left in its folder.
            CHECK(std::distance(std::filesystem::directory_iterator(dir.path()),
                                std::filesystem::directory_iterator{}) == 1);
        }
}

TEST_CASE("write_grid's file does not depend on the order the scans come in",
          "[operators][write_grid]") {
    std::vector<std::string> scans{"a", "b", "dark", "one"};
    std::sort(scans.begin(), scans.end());
    TempDir dir("rfwritegrid");
    std::string first;
    do {
        INFO(scans[0] << " " << scans[1] << " " << scans[2] << " " << scans[3]);
        writeGrid(dir / "grid.json", {{9, 5, 3}, 0, 0.01}, scans);
        const std::string bytes = readFileBytes(dir / "grid.json");
        if (first.empty()) first = bytes;
        CHECK(bytes == first);
    } while (std::next_permutation(scans.begin(), scans.end()));
    CHECK(first.find("\"returns\": 92") != std::string::npos);
}

TEST_CASE("write_grid without any return, or with one point and nothing to size the grid by, "
          "is a clear error and writes nothing",
          "[operators][write_grid]") {
    TempDir dir("rfwritegrid");
    const auto file = dir / "grid.json";
    CHECK_THROWS_WITH(writeGrid(file, {}, {"dark"}),
                      Catch::Contains("write_grid") && Catch::Contains("no scan has a return") &&
                          Catch::Contains("no extent to grid"));
    CHECK_THROWS_WITH(writeGrid(file, {}, {}), Catch::Contains("no scan has a return"));
    CHECK_THROWS_WITH(writeGrid(file, {{8, 5, 17}, 0, 0}, {"one", "dark"}),
                      Catch::Contains("every return lies at one point") &&
                          Catch::Contains("give size or margin > 0"));
    CHECK_FALSE(std::filesystem::exists(file));
    // With a size, one point is a grid of one voxel per axis.
    CHECK_NOTHROW(writeGrid(file, {{8, 5, 17}, 0.5, 0}, {"one"}));
    CHECK(readFileBytes(file).find("\"counts\": [\n    1,\n    1,\n    1\n  ]") !=
          std::string::npos);
}

TEST_CASE("write_grid rejects bad parameters naming the parameter and the valid range",
          "[operators][write_grid]") {
    const std::filesystem::path file = "/nonexistent/grid.json";
    const auto make = [&](std::vector<double> counts) {
        GridParams g;
        g.counts = std::move(counts);
        return WriteGrid(paramsOf(file, g));
    };
    CHECK_THROWS_WITH(make({9, 5}), Catch::Contains("parameter 'counts'") &&
                                        Catch::Contains("expected 3 whole numbers") &&
                                        Catch::Contains("got 2"));
    CHECK_THROWS_WITH(make({9, 5, 3, 1}), Catch::Contains("got 4"));
    for (const double bad : {0.0, 0.5, -1.0, 4097.0, 2.5}) {
        INFO("count " << bad);
        CHECK_THROWS_AS(make({9, bad, 3}), ParamError);
        CHECK_THROWS_WITH(make({9, bad, 3}),
                          Catch::Contains("parameter 'counts'") && Catch::Contains("1..4096"));
    }
    CHECK_NOTHROW(make({1, 4096, 3}));
    CHECK_THROWS_WITH(WriteGrid(paramsOf("", {})),
                      Catch::Contains("parameter 'file'") && Catch::Contains("grid file"));

    // size and margin: the graph loader enforces the spec's minimum of 0.
    const OperatorSpec spec = WriteGrid::spec();
    CHECK(spec.op == "write_grid");
    CHECK(spec.gather == Gather::All);
    CHECK(spec.concurrency == Concurrency::Serial);
    REQUIRE(spec.inputs.size() == 1);
    CHECK(spec.inputs[0].kind == kExtentKind);
    CHECK(spec.outputs.empty());
    std::vector<std::string_view> names;
    for (const auto& p : spec.params) names.push_back(p.name);
    CHECK(names == std::vector<std::string_view>{"file", "counts", "size", "margin"});
    CHECK_FALSE(spec.params[0].defaultValue.has_value());
    CHECK(spec.params[1].defaultValue == ParamValue{std::vector<double>{8, 5, 17}});
    CHECK(spec.params[2].defaultValue == ParamValue{0.0});
    CHECK(spec.params[2].min == 0.0);
    CHECK(spec.params[3].defaultValue == ParamValue{0.01});
    CHECK(spec.params[3].min == 0.0);
}
