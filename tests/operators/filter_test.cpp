/// @file
/// @brief filter: hand-checked weights, threshold, borders and hole filling; passes; streaming
/// with halos equal to the in-core result; parameters and bounds.
#include "operators/filter.h"

#include "engine/errors.h"
#include "tests/support/image_kit.h"
#include "tests/support/operator_kit.h"

#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>

namespace {

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;
using rf::test::HoldBuffers;

// A width × rows image, every pixel set to `fill` (no-return by default).
struct Image {
    int width, rows;
    std::vector<float> xyz;

    Image(int w, int r, std::array<float, 3> fill = {0, 0, 0})
        : width(w), rows(r), xyz(3 * static_cast<std::size_t>(w) * static_cast<std::size_t>(r)) {
        for (std::size_t k = 0; k < xyz.size(); k += 3)
            std::copy(fill.begin(), fill.end(), &xyz[k]);
    }
    static std::size_t indexOf(int width, int i, int j) {
        return 3 * (static_cast<std::size_t>(j) * static_cast<std::size_t>(width) +
                    static_cast<std::size_t>(i));
    }
    void set(int i, int j, std::array<float, 3> p) {
        std::copy(p.begin(), p.end(), &xyz[indexOf(width, i, j)]);
    }
};

std::array<float, 3> pixelOf(const std::vector<float>& xyz, int width, int i, int j) {
    const std::size_t k = Image::indexOf(width, i, j);
    return {xyz[k], xyz[k + 1], xyz[k + 2]};
}

FilterSettings settingsOf(double threshold, int passes, bool fillHoles = false,
                          int fillMinNeighbours = 3) {
    FilterSettings s;
    s.thresholdMeters = threshold;
    s.passes = passes;
    s.fillHoles = fillHoles;
    s.fillMinNeighbours = fillMinNeighbours;
    return s;
}

std::shared_ptr<const ScanInfo> makeScan(std::int64_t width, std::int64_t height) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "noisy";
    scan->width = width;
    scan->height = height;
    scan->scanner = {1.5, -2.0, 0.25};
    return scan;
}

// A sloped, noisy surface (±1.5 cm, as the seed's scans) with a 30 cm step at column 12, a 2×2
// hole, lone holes and single no-return pixels scattered over it.
Image noisyRamp(int width, int rows) {
    Image image(width, rows);
    std::uint32_t state = 12345;
    auto noise = [&state] {
        state = state * 1664525u + 1013904223u;
        return (static_cast<float>(state >> 8) / 16777216.0f - 0.5f) * 0.03f;
    };
    for (int j = 0; j < rows; ++j)
        for (int i = 0; i < width; ++i) {
            const float step = i >= 12 ? 0.3f : 0.0f;
            image.set(i, j, {0.02f * static_cast<float>(i) + noise(),
                             -0.02f * static_cast<float>(j) + noise(),
                             5.0f + 0.01f * static_cast<float>(i + j) + step + noise()});
            const bool isHole =
                (i * 7 + j * 3) % 11 == 0 || ((i == 4 || i == 5) && (j == 8 || j == 9));
            if (isHole) image.set(i, j, {0, 0, 0});
        }
    return image;
}

Params paramsOf(double threshold, std::int64_t passes, bool fillHoles, std::int64_t fillMin) {
    Params p;
    p.set("threshold", threshold);
    p.set("passes", passes);
    p.set("fill_holes", fillHoles);
    p.set("fill_min_neighbours", fillMin);
    return p;
}

StreamInfo streamOf(const std::shared_ptr<const ScanInfo>& scan) {
    StreamInfo info;
    info.id = 3;
    info.name = scan->name;
    info.header = scan;
    return info;
}

std::vector<std::shared_ptr<const ImageTile>> tilesOf(const std::shared_ptr<const ScanInfo>& scan,
                                                      const Image& image, int tileRows) {
    std::vector<std::shared_ptr<const ImageTile>> tiles;
    const auto rowFloats = 3 * static_cast<std::ptrdiff_t>(image.width);
    for (int first = 0; first < image.rows; first += tileRows) {
        const int rows = std::min(tileRows, image.rows - first);
        auto begin = image.xyz.begin() + rowFloats * first;
        std::vector<float> xyz(begin, begin + rowFloats * rows);
        tiles.push_back(std::make_shared<ImageTile>(scan, first, rows, 0, 0, std::move(xyz)));
    }
    return tiles;
}

// Tile k with `halo` rows of context, assembled from its neighbours the way the engine does:
// the fewest bands before it (nearest last) and after it (nearest first) that cover the halo.
PayloadPtr withHaloAsEngine(const std::vector<std::shared_ptr<const ImageTile>>& tiles,
                            std::size_t k, int halo) {
    std::vector<const Payload*> above, below;
    int rows = 0;
    for (std::size_t a = k; a > 0 && rows < halo; --a) {
        above.insert(above.begin(), tiles[a - 1].get());
        rows += tiles[a - 1]->rowCount();
    }
    rows = 0;
    for (std::size_t b = k + 1; b < tiles.size() && rows < halo; ++b) {
        below.push_back(tiles[b].get());
        rows += tiles[b]->rowCount();
    }
    return tiles[k]->withHalo(above, below, halo);
}

} // namespace

TEST_CASE("filter leaves a flat patch exactly as it was, after every pass",
          "[operators][filter]") {
    const Image flat(5, 4, {1.5f, -2.25f, 7.0f});
    const int passes = GENERATE(1, 5);
    CHECK(filterImage(flat.xyz, 5, 4, settingsOf(0.05, passes)) == flat.xyz);
}

TEST_CASE("filter counts a neighbour exactly at the threshold and drops one just beyond it",
          "[operators][filter]") {
    const std::size_t axis = GENERATE(0u, 1u, 2u);
    const float offset = GENERATE(0.25f, -0.25f);
    INFO("axis " << axis << ", offset " << offset);
    Image image(3, 3, {1, 1, 1});
    std::array<float, 3> right = {1, 1, 1};

    right[axis] = 1.0f + offset;
    image.set(2, 1, right);
    auto atThreshold = pixelOf(filterImage(image.xyz, 3, 3, settingsOf(0.25, 1)), 3, 1, 1);
    // Weight 2 of 16 moved by the offset.
    CHECK(atThreshold[axis] == static_cast<float>((14.0 + 2.0 * (1.0 + offset)) / 16.0));
    CHECK(atThreshold[(axis + 1) % 3] == 1.0f);

    right[axis] = std::nextafter(1.0f + offset, offset > 0 ? 2.0f : 0.0f);
    image.set(2, 1, right);
    auto beyond = pixelOf(filterImage(image.xyz, 3, 3, settingsOf(0.25, 1)), 3, 1, 1);
    CHECK(beyond == std::array<float, 3>{1, 1, 1});
}

TEST_CASE("filter preserves a 10 cm step edge exactly on both sides with a 5 cm threshold, "
          "which a 1 m threshold blurs", "[operators][filter]") {
    Image image(8, 6);
    for (int j = 0; j < 6; ++j)
        for (int i = 0; i < 8; ++i) image.set(i, j, {0.5f, 3.0f, i < 4 ? 2.0f : 2.1f});

    CHECK(filterImage(image.xyz, 8, 6, settingsOf(0.05, 5)) == image.xyz);

    auto blurred = filterImage(image.xyz, 8, 6, settingsOf(1.0, 1));
    CHECK(pixelOf(blurred, 8, 3, 2)[2] > 2.0f);
    CHECK(pixelOf(blurred, 8, 4, 2)[2] < 2.1f);
}

TEST_CASE("filter gives a no-return neighbour weight 0 even when it is within the threshold",
          "[operators][filter]") {
    Image image(3, 3, {1, 1, 1});
    image.set(0, 0, {1, 1, 1.5f});
    image.set(2, 1, {0, 0, 0});  // |0 - 1| = 1 is within the 1 m threshold on every axis
    auto out = filterImage(image.xyz, 3, 3, settingsOf(1.0, 1));

    // Kernel weights 16, less 2 for the no-return: 13 pixels at z = 1 and one (weight 1) at 1.5.
    CHECK(pixelOf(out, 3, 1, 1) == std::array<float, 3>{1, 1, static_cast<float>(14.5 / 14.0)});
    CHECK(pixelOf(out, 3, 2, 1) == std::array<float, 3>{0, 0, 0});
}

TEST_CASE("filter corners and borders weigh only in-image neighbours, without wrap-around",
          "[operators][filter]") {
    // z = 1 + (i + 4 j) / 64: distinct, exact in float, all within the threshold.
    Image image(4, 3);
    auto z = [](int i, int j) { return 1.0 + (i + 4 * j) / 64.0; };
    for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 4; ++i) image.set(i, j, {0, 0, static_cast<float>(z(i, j))});
    auto out = filterImage(image.xyz, 4, 3, settingsOf(1.0, 1));

    const double corner = (4 * z(0, 0) + 2 * z(1, 0) + 2 * z(0, 1) + z(1, 1)) / 9;
    CHECK(pixelOf(out, 4, 0, 0)[2] == static_cast<float>(corner));
    const double farCorner = (4 * z(3, 2) + 2 * z(2, 2) + 2 * z(3, 1) + z(2, 1)) / 9;
    CHECK(pixelOf(out, 4, 3, 2)[2] == static_cast<float>(farCorner));
    const double top =
        (4 * z(1, 0) + 2 * z(0, 0) + 2 * z(2, 0) + z(0, 1) + 2 * z(1, 1) + z(2, 1)) / 12;
    CHECK(pixelOf(out, 4, 1, 0)[2] == static_cast<float>(top));
    const double left =
        (4 * z(0, 1) + 2 * z(0, 0) + 2 * z(0, 2) + z(1, 0) + 2 * z(1, 1) + z(1, 2)) / 12;
    CHECK(pixelOf(out, 4, 0, 1)[2] == static_cast<float>(left));
    const double inner = (4 * z(1, 1) + z(0, 0) + 2 * z(1, 0) + z(2, 0) + 2 * z(0, 1) +
                          2 * z(2, 1) + z(0, 2) + 2 * z(1, 2) + z(2, 2)) / 16;
    CHECK(pixelOf(out, 4, 1, 1)[2] == static_cast<float>(inner));
}

TEST_CASE("filter leaves every no-return pixel alone when fill_holes is off",
          "[operators][filter]") {
    Image image(3, 3, {1, 2, 3});
    image.set(1, 1, {0, 0, 0});
    auto out = filterImage(image.xyz, 3, 3, settingsOf(0.05, 5, false));
    CHECK(pixelOf(out, 3, 1, 1) == std::array<float, 3>{0, 0, 0});
    CHECK(pixelOf(out, 3, 0, 0) == std::array<float, 3>{1, 2, 3});
}

TEST_CASE("filter fills a hole with the weighted mean of its agreeing return neighbours",
          "[operators][filter]") {
    Image image(3, 3);
    auto z = [](int i, int j) { return 1.0 + (i + 3 * j) / 256.0; };
    for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i)
            if (i != 1 || j != 1) image.set(i, j, {0.5f, 0.25f, static_cast<float>(z(i, j))});
    auto out = filterImage(image.xyz, 3, 3, settingsOf(0.05, 1, true, 8));

    const double mean = (z(0, 0) + 2 * z(1, 0) + z(2, 0) + 2 * z(0, 1) + 2 * z(2, 1) + z(0, 2) +
                         2 * z(1, 2) + z(2, 2)) / 12;
    CHECK(pixelOf(out, 3, 1, 1) == std::array<float, 3>{0.5f, 0.25f, static_cast<float>(mean)});
}

TEST_CASE("filter fills a hole only when at least fill_min_neighbours of its neighbours are "
          "returns", "[operators][filter]") {
    Image image(3, 3);
    image.set(0, 0, {1, 1, 1});
    image.set(1, 0, {1, 1, 1.125f});
    auto centreWith = [&](int minNeighbours) {
        auto out = filterImage(image.xyz, 3, 3, settingsOf(0.5, 1, true, minNeighbours));
        return pixelOf(out, 3, 1, 1);
    };
    CHECK(centreWith(3) == std::array<float, 3>{0, 0, 0});
    CHECK(centreWith(2) == std::array<float, 3>{1, 1, static_cast<float>((1 + 2 * 1.125) / 3)});
    CHECK(centreWith(1) == centreWith(2));
}

TEST_CASE("filter does not fill a hole whose return neighbours lie on both sides of an edge",
          "[operators][filter]") {
    Image image(3, 3);
    for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i)
            if (i != 1 || j != 1) image.set(i, j, {0, 0, j == 0 ? 1.0f : 1.5f});
    CHECK(pixelOf(filterImage(image.xyz, 3, 3, settingsOf(0.05, 1, true, 3)), 3, 1, 1) ==
          std::array<float, 3>{0, 0, 0});
    // The same ring with a threshold wider than the step is one surface: filled.
    CHECK(pixelOf(filterImage(image.xyz, 3, 3, settingsOf(1.0, 1, true, 3)), 3, 1, 1)[2] > 1.0f);
}

TEST_CASE("filter with n passes equals the one-pass filter applied n times",
          "[operators][filter]") {
    const bool fillHoles = GENERATE(false, true);
    const int passes = GENERATE(2, 5);
    const Image image = noisyRamp(23, 17);
    std::vector<float> repeated = image.xyz;
    for (int k = 0; k < passes; ++k)
        repeated = filterImage(repeated, 23, 17, settingsOf(0.05, 1, fillHoles));
    auto direct = filterImage(image.xyz, 23, 17, settingsOf(0.05, passes, fillHoles));
    REQUIRE(direct.size() == repeated.size());
    CHECK(std::memcmp(direct.data(), repeated.data(), direct.size() * sizeof(float)) == 0);
    CHECK(direct != filterImage(image.xyz, 23, 17, settingsOf(0.05, 1, fillHoles)));
}

TEST_CASE("filter streamed over tiles of {1, 3, 7} rows with {1, 2, 5} passes equals the "
          "in-core result bit for bit", "[operators][filter]") {
    const int tileRows = GENERATE(1, 3, 7);
    const std::int64_t passes = GENERATE(1, 2, 5);
    const bool fillHoles = GENERATE(true, false);
    INFO("tileRows " << tileRows << ", passes " << passes << ", fill_holes " << fillHoles);
    const Image image = noisyRamp(23, 17);
    auto scan = makeScan(23, 17);
    auto tiles = tilesOf(scan, image, tileRows);

    Filter op(paramsOf(0.05, passes, fillHoles, 3));
    REQUIRE(op.haloRows() == passes);
    FakeContext ctx(HoldBuffers::Forbidden);
    op.open(streamOf(scan), ctx);
    CollectingEmitter out;
    for (std::size_t k = 0; k < tiles.size(); ++k)
        op.process(Chunk{3, k, withHaloAsEngine(tiles, k, op.haloRows())}, out);
    op.close(out);

    std::vector<float> joined;
    std::int64_t nextRow = 0;
    REQUIRE(out.emitted.size() == tiles.size());
    for (const auto& payload : out.emitted) {
        const auto& tile = dynamic_cast<const ImageTile&>(*payload);
        CHECK(tile.firstRow() == nextRow);
        CHECK(tile.haloAbove() == 0);
        CHECK(tile.haloBelow() == 0);
        CHECK(tile.scanPtr() == scan);
        nextRow += tile.rowCount();
        joined.insert(joined.end(), tile.xyz().begin(), tile.xyz().end());
    }
    const auto inCore = filterImage(image.xyz, 23, 17, op.settings());
    REQUIRE(joined.size() == inCore.size());
    CHECK(std::memcmp(joined.data(), inCore.data(), inCore.size() * sizeof(float)) == 0);
    CHECK(inCore != image.xyz);
}

TEST_CASE("filterTile own rows equal filterImage of its stored rows, even with a short halo",
          "[operators][filter]") {
    const Image image = noisyRamp(23, 17);
    auto scan = makeScan(23, 17);
    const std::ptrdiff_t rowFloats = 3 * 23;
    // Rows 4..9 stored: one halo row above and below own rows 5..8.
    std::vector<float> stored(image.xyz.begin() + 4 * rowFloats,
                              image.xyz.begin() + 10 * rowFloats);
    ImageTile tile(scan, 5, 4, 1, 1, stored);

    const FilterSettings s = settingsOf(0.05, 3, true);
    auto out = filterTile(tile, s);
    auto reference = filterImage(stored, 23, 6, s);
    CHECK(out->firstRow() == 5);
    CHECK(out->rowCount() == 4);
    CHECK(out->xyz() ==
          std::vector<float>(reference.begin() + rowFloats, reference.end() - rowFloats));
}

TEST_CASE("filter process rejects a tile with fewer halo rows than its passes need",
          "[operators][filter]") {
    const Image image = noisyRamp(23, 17);
    auto scan = makeScan(23, 17);
    auto tiles = tilesOf(scan, image, 3);
    Filter op(paramsOf(0.05, 2, true, 3));
    CollectingEmitter out;

    CHECK_THROWS_WITH(op.process(Chunk{3, 2, withHaloAsEngine(tiles, 2, 1)}, out),
                      Catch::Contains("rows [6, 9)") && Catch::Contains("needs 2 and 2"));
    CHECK_THROWS_AS(op.process(Chunk{3, 2, tiles[2]}, out), std::logic_error);
    // At the image's top border, no halo above is all there is.
    CHECK_NOTHROW(op.process(Chunk{3, 0, withHaloAsEngine(tiles, 0, 2)}, out));
    CHECK(out.emitted.size() == 1);
}

TEST_CASE("filter process counts the own pixels it filled", "[operators][filter]") {
    const Image image = noisyRamp(23, 17);
    auto scan = makeScan(23, 17);
    auto tiles = tilesOf(scan, image, 7);
    const bool fillHoles = GENERATE(true, false);
    Filter op(paramsOf(0.05, 2, fillHoles, 3));
    CollectingEmitter out;
    op.process(Chunk{3, 1, withHaloAsEngine(tiles, 1, 2)}, out);
    REQUIRE(out.emitted.size() == 1);

    const auto& result = dynamic_cast<const ImageTile&>(*out.emitted[0]);
    std::uint64_t expected = 0;
    for (int j = 0; j < result.rowCount(); ++j)
        for (int i = 0; i < 23; ++i)
            if (!isReturn(tiles[1]->row(j) + 3 * i) && isReturn(result.row(j) + 3 * i)) ++expected;
    CHECK(out.counters["holes_filled"] == expected);
    CHECK((expected > 0) == fillHoles);
}

TEST_CASE("filter workingBytes covers the emitted tile and both pass buffers over the halo rows",
          "[operators][filter]") {
    const Image image = noisyRamp(23, 17);
    auto scan = makeScan(23, 17);
    auto tiles = tilesOf(scan, image, 3);
    Filter op(paramsOf(0.05, 5, true, 3));
    for (std::size_t k = 0; k < tiles.size(); ++k) {
        PayloadPtr haloed = withHaloAsEngine(tiles, k, 5);
        const auto storedRows =
            static_cast<std::size_t>(dynamic_cast<const ImageTile&>(*haloed).storedRows());
        CollectingEmitter out;
        op.process(Chunk{3, k, haloed}, out);
        REQUIRE(out.emitted.size() == 1);
        // The engine asks with the tile before it adds the halo.
        const std::size_t bound = op.workingBytes(Chunk{3, k, tiles[k]});
        CHECK(bound >= out.emitted[0]->bytes() + 2 * 3 * sizeof(float) * 23 * storedRows);
        CHECK(bound == op.workingBytes(Chunk{3, k, haloed}));
    }
}

TEST_CASE("filter open passes the stream through and needs a scan header",
          "[operators][filter]") {
    Filter op(paramsOf(0.05, 5, true, 3));
    FakeContext ctx(HoldBuffers::Forbidden);
    auto scan = makeScan(23, 17);
    StreamInfo in = streamOf(scan);
    StreamInfo opened = op.open(in, ctx);
    CHECK(opened.header == in.header);
    CHECK(opened.name == in.name);
    in.header = nullptr;
    CHECK_THROWS_AS(op.open(in, ctx), RuntimeError);
}

TEST_CASE("filter parameters outside their ranges are rejected naming the parameter",
          "[operators][filter]") {
    CHECK_THROWS_WITH(Filter(paramsOf(0.0, 5, true, 3)),
                      Catch::Contains("parameter 'threshold'") && Catch::Contains("1e-06"));
    CHECK_THROWS_WITH(Filter(paramsOf(std::nan(""), 5, true, 3)),
                      Catch::Contains("parameter 'threshold'"));
    CHECK_THROWS_WITH(Filter(paramsOf(0.05, 0, true, 3)),
                      Catch::Contains("parameter 'passes'") && Catch::Contains("1..50"));
    CHECK_THROWS_WITH(Filter(paramsOf(0.05, 51, true, 3)), Catch::Contains("parameter 'passes'"));
    CHECK_THROWS_WITH(Filter(paramsOf(0.05, 5, true, 9)),
                      Catch::Contains("parameter 'fill_min_neighbours'") &&
                          Catch::Contains("1..8"));
    CHECK_THROWS_WITH(Filter(paramsOf(0.05, 5, true, 0)),
                      Catch::Contains("parameter 'fill_min_neighbours'"));
    CHECK_NOTHROW(Filter(paramsOf(1e-6, 50, false, 8)));
    CHECK_NOTHROW(Filter(paramsOf(0.05, 1, true, 1)));
}

TEST_CASE("filter kernels reject a wrong image size and settings outside their ranges",
          "[operators][filter]") {
    const Image image(4, 3, {1, 1, 1});
    CHECK_THROWS_AS(filterImage(image.xyz, 4, 2, settingsOf(0.05, 1)), std::invalid_argument);
    CHECK_THROWS_AS(filterImage(image.xyz, -4, -3, settingsOf(0.05, 1)), std::invalid_argument);
    CHECK_THROWS_AS(filterImage(image.xyz, 4, 3, settingsOf(0.0, 1)), std::invalid_argument);
    CHECK_THROWS_AS(filterImage(image.xyz, 4, 3, settingsOf(0.05, 0)), std::invalid_argument);
    CHECK_THROWS_AS(filterImage(image.xyz, 4, 3, settingsOf(0.05, 1, true, 9)),
                    std::invalid_argument);
    ImageTile tile(makeScan(4, 3), 0, 3, 0, 0, image.xyz);
    CHECK_THROWS_AS(filterTile(tile, settingsOf(0.05, 51)), std::invalid_argument);
    CHECK(filterImage({}, 0, 0, settingsOf(0.05, 5)).empty());
}

TEST_CASE("filter spec declares threshold, passes, fill_holes and fill_min_neighbours with the "
          "seed's defaults", "[operators][filter]") {
    OperatorSpec spec = Filter::spec();
    CHECK(spec.op == "filter");
    CHECK(spec.concurrency == Concurrency::Parallel);
    REQUIRE(spec.inputs.size() == 1);
    CHECK(spec.inputs[0].kind == kImageTileKind);
    REQUIRE(spec.outputs.size() == 1);
    CHECK(spec.outputs[0].kind == kImageTileKind);
    REQUIRE(spec.params.size() == 4);

    const ParamSpec& threshold = spec.params[0];
    CHECK(threshold.name == "threshold");
    CHECK(threshold.type == ParamType::Double);
    CHECK(std::get<double>(*threshold.defaultValue) == 0.05);
    CHECK(threshold.unit == "m");
    CHECK(threshold.min == 1e-6);

    const ParamSpec& passes = spec.params[1];
    CHECK(passes.name == "passes");
    CHECK(passes.type == ParamType::Int);
    CHECK(std::get<std::int64_t>(*passes.defaultValue) == 5);
    CHECK(passes.min == 1.0);
    CHECK(passes.max == 50.0);

    const ParamSpec& fillHoles = spec.params[2];
    CHECK(fillHoles.name == "fill_holes");
    CHECK(fillHoles.type == ParamType::Bool);
    CHECK(std::get<bool>(*fillHoles.defaultValue));

    const ParamSpec& fillMin = spec.params[3];
    CHECK(fillMin.name == "fill_min_neighbours");
    CHECK(fillMin.type == ParamType::Int);
    CHECK(std::get<std::int64_t>(*fillMin.defaultValue) == 3);
    CHECK(fillMin.min == 1.0);
    CHECK(fillMin.max == 8.0);

    // Constructed from the defaults, it is the seed's filter.
    Params defaults;
    for (const ParamSpec& p : spec.params) defaults.set(std::string(p.name), *p.defaultValue);
    Filter op(defaults);
    CHECK(op.settings().passes == 5);
    CHECK(op.haloRows() == 5);
    CHECK(op.settings().thresholdMeters == 0.05);
    CHECK(op.settings().fillHoles);
    CHECK(op.settings().fillMinNeighbours == 3);
}

TEST_CASE("filter keeps each return's intensity, gives filled pixels 0, and moves points exactly "
          "as without intensity, streamed over tiles of {1, 3, 7} rows",
          "[operators][filter][intensity]") {
    const int tileRows = GENERATE(1, 3, 7);
    INFO("tileRows " << tileRows);
    const Image image = noisyRamp(23, 17);
    auto levelsScan = std::make_shared<ScanInfo>(*makeScan(23, 17));
    levelsScan->hasIntensity = true;
    const std::shared_ptr<const ScanInfo> scan = levelsScan;
    std::vector<float> levels(23 * 17);
    for (std::size_t k = 0; k < levels.size(); ++k)
        levels[k] = (image.xyz[3 * k] != 0 || image.xyz[3 * k + 1] != 0 || image.xyz[3 * k + 2] != 0)
                        ? static_cast<float>(k % 97) / 96.0f
                        : 0.0f;
    std::vector<std::shared_ptr<const ImageTile>> tiles;
    for (int first = 0; first < 17; first += tileRows) {
        const int rows = std::min(tileRows, 17 - first);
        std::vector<float> xyz(image.xyz.begin() + 3 * 23 * first,
                               image.xyz.begin() + 3 * 23 * (first + rows));
        std::vector<float> level(levels.begin() + 23 * first, levels.begin() + 23 * (first + rows));
        tiles.push_back(
            std::make_shared<ImageTile>(scan, first, rows, 0, 0, std::move(xyz), std::move(level)));
    }
    Filter op(paramsOf(0.05, 5, true, 3));
    FakeContext ctx(HoldBuffers::Forbidden);
    op.open(streamOf(scan), ctx);
    CollectingEmitter out;
    for (std::size_t k = 0; k < tiles.size(); ++k) {
        const Chunk chunk{3, k, withHaloAsEngine(tiles, k, op.haloRows())};
        const std::size_t bound = op.workingBytes(chunk);
        op.process(chunk, out);
        CHECK(out.emitted.back()->bytes() <= bound);
    }
    std::vector<float> xyz, got;
    for (const auto& payload : out.emitted) {
        const auto& tile = dynamic_cast<const ImageTile&>(*payload);
        xyz.insert(xyz.end(), tile.xyz().begin(), tile.xyz().end());
        got.insert(got.end(), tile.intensity().begin(), tile.intensity().end());
    }
    CHECK(xyz == filterImage(image.xyz, 23, 17, op.settings()));
    REQUIRE(got.size() == levels.size());
    std::size_t filled = 0;
    for (std::size_t k = 0; k < levels.size(); ++k) {
        const bool wasReturn = levels[k] != 0 || image.xyz[3 * k + 2] != 0;
        const bool isReturnNow = xyz[3 * k] != 0 || xyz[3 * k + 1] != 0 || xyz[3 * k + 2] != 0;
        if (!wasReturn && isReturnNow) ++filled;
        CHECK(got[k] == (wasReturn && isReturnNow ? levels[k] : 0.0f));
    }
    CHECK(filled > 0);  // the test would not see the rule otherwise
}

namespace {

// The filter as Filter's class comment states it, one pixel at a time with (i, j) arithmetic
// rather than a padded buffer: around a panorama a neighbour's column is taken modulo the width.
// A neighbour that does not count is skipped (the kernel adds it with weight 0, the same sums).
std::vector<float> referenceFilter(const std::vector<float>& xyz, int width, int rows,
                                   const FilterSettings& s, bool wrapsAround) {
    static constexpr std::array<int, 8> kDi = {-1, 0, 1, -1, 1, -1, 0, 1};
    static constexpr std::array<int, 8> kDj = {-1, -1, -1, 0, 0, 1, 1, 1};
    static constexpr std::array<double, 8> kWeight = {1, 2, 1, 2, 2, 1, 2, 1};
    std::vector<float> current = xyz;
    for (int pass = 0; pass < s.passes; ++pass) {
        std::vector<float> next(current.size(), 0.0f);
        // The return at (i, j), or null for a no-return pixel or one outside the image.
        auto returnAt = [&](int i, int j) -> const float* {
            if (j < 0 || j >= rows) return nullptr;
            if (i < 0 || i >= width) {
                if (!wrapsAround) return nullptr;
                i = (i + width) % width;
            }
            const float* p = &current[Image::indexOf(width, i, j)];
            return isReturn(p) ? p : nullptr;
        };
        for (int j = 0; j < rows; ++j)
            for (int i = 0; i < width; ++i) {
                const float* c = &current[Image::indexOf(width, i, j)];
                double sx = 0, sy = 0, sz = 0, sw = 0;
                bool becomesReturn = false;
                if (isReturn(c)) {
                    const double cx = c[0], cy = c[1], cz = c[2];
                    sx = 4 * cx, sy = 4 * cy, sz = 4 * cz, sw = 4;
                    for (std::size_t k = 0; k < 8; ++k) {
                        const float* n = returnAt(i + kDi[k], j + kDj[k]);
                        if (!n || std::abs(n[0] - cx) > s.thresholdMeters ||
                            std::abs(n[1] - cy) > s.thresholdMeters ||
                            std::abs(n[2] - cz) > s.thresholdMeters)
                            continue;
                        sx += kWeight[k] * n[0], sy += kWeight[k] * n[1], sz += kWeight[k] * n[2];
                        sw += kWeight[k];
                    }
                    becomesReturn = true;
                } else if (s.fillHoles) {
                    int returns = 0;
                    for (std::size_t k = 0; k < 8; ++k)
                        if (const float* n = returnAt(i + kDi[k], j + kDj[k])) {
                            sx += kWeight[k] * n[0], sy += kWeight[k] * n[1];
                            sz += kWeight[k] * n[2], sw += kWeight[k];
                            ++returns;
                        }
                    becomesReturn = returns >= s.fillMinNeighbours;
                    const double mx = sx / sw, my = sy / sw, mz = sz / sw;
                    for (std::size_t k = 0; k < 8 && becomesReturn; ++k)
                        if (const float* n = returnAt(i + kDi[k], j + kDj[k]))
                            becomesReturn = std::abs(n[0] - mx) <= s.thresholdMeters &&
                                            std::abs(n[1] - my) <= s.thresholdMeters &&
                                            std::abs(n[2] - mz) <= s.thresholdMeters;
                }
                if (!becomesReturn) continue;
                float* o = &next[Image::indexOf(width, i, j)];
                o[0] = static_cast<float>(sx / sw);
                o[1] = static_cast<float>(sy / sw);
                o[2] = static_cast<float>(sz / sw);
            }
        current = std::move(next);
    }
    return current;
}

bool sameBits(const std::vector<float>& a, const std::vector<float>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

// Columns of a row-major image moved `shift` places to the right, the last ones coming round
// to the front: the same panorama, its wrap elsewhere.
std::vector<float> rotatedColumns(const std::vector<float>& xyz, int width, int rows, int shift) {
    std::vector<float> out(xyz.size());
    for (int j = 0; j < rows; ++j)
        for (int i = 0; i < width; ++i)
            std::copy_n(&xyz[Image::indexOf(width, i, j)], 3,
                        &out[Image::indexOf(width, (i + shift) % width, j)]);
    return out;
}

constexpr int kPanoramaWidth = 24, kPanoramaRows = 13;

// A cylinder of 8 cm radius: neighbouring columns 2.1 cm apart, so with 1.5 cm of noise some
// neighbours count and some do not, on both sides of the wrap.
std::vector<float> smallPanorama() {
    return rf::test::cylinderPanorama(kPanoramaWidth, kPanoramaRows, 0.08, 0.02, 0.015);
}

} // namespace

TEST_CASE("filter around a full panorama equals an in-core reference that wraps the columns, "
          "over 1, 2 and 5 passes, and only the columns within reach of the wrap change",
          "[operators][filter][wrap]") {
    const int passes = GENERATE(1, 2, 5);
    const bool fillHoles = GENERATE(true, false);
    INFO("passes " << passes << ", fill_holes " << fillHoles);
    const std::vector<float> image = smallPanorama();
    const FilterSettings s = settingsOf(0.05, passes, fillHoles);
    const auto wrapped = filterImage(image, kPanoramaWidth, kPanoramaRows, s, true);
    const auto bordered = filterImage(image, kPanoramaWidth, kPanoramaRows, s, false);
    CHECK(sameBits(wrapped, referenceFilter(image, kPanoramaWidth, kPanoramaRows, s, true)));
    CHECK(sameBits(bordered, referenceFilter(image, kPanoramaWidth, kPanoramaRows, s, false)));
    CHECK(sameBits(bordered, filterImage(image, kPanoramaWidth, kPanoramaRows, s)));
    int changedEdgeColumns = 0;
    for (int i = 0; i < kPanoramaWidth; ++i) {
        bool same = true;
        for (int j = 0; j < kPanoramaRows; ++j)
            same = same && pixelOf(wrapped, kPanoramaWidth, i, j) ==
                               pixelOf(bordered, kPanoramaWidth, i, j);
        const bool withinReach = i < passes || i >= kPanoramaWidth - passes;
        if (!withinReach) CHECK(same);
        if (!same && (i == 0 || i == kPanoramaWidth - 1)) ++changedEdgeColumns;
    }
    CHECK(changedEdgeColumns == 2);
}

TEST_CASE("filter around a full panorama gives the same pixels wherever its wrap falls",
          "[operators][filter][wrap]") {
    const int shift = GENERATE(1, 5, 23);
    const std::vector<float> image = smallPanorama();
    const FilterSettings s = settingsOf(0.05, 5, true);
    const auto filtered = filterImage(image, kPanoramaWidth, kPanoramaRows, s, true);
    const auto rotated = rotatedColumns(image, kPanoramaWidth, kPanoramaRows, shift);
    CHECK(sameBits(filterImage(rotated, kPanoramaWidth, kPanoramaRows, s, true),
                   rotatedColumns(filtered, kPanoramaWidth, kPanoramaRows, shift)));
}

TEST_CASE("filter streamed over tiles of {1, 4, 13} rows with halos wraps a scan whose sidecar "
          "says 360 degrees, and only that one, like the in-core reference",
          "[operators][filter][wrap]") {
    const int tileRows = GENERATE(1, 4, 13);
    const std::int64_t passes = GENERATE(1, 5);
    const double fov = GENERATE(0.0, 180.0, 360.0);
    INFO("tile rows " << tileRows << ", passes " << passes << ", field of view " << fov);
    const std::vector<float> pixels = smallPanorama();
    Image image(kPanoramaWidth, kPanoramaRows);
    image.xyz = pixels;
    auto scan = std::make_shared<ScanInfo>(*makeScan(kPanoramaWidth, kPanoramaRows));
    scan->horizontalFovDeg = fov;
    auto tiles = tilesOf(scan, image, tileRows);

    Filter op(paramsOf(0.05, passes, true, 3));
    FakeContext ctx(HoldBuffers::Forbidden);
    op.open(streamOf(scan), ctx);
    CollectingEmitter out;
    for (std::size_t k = 0; k < tiles.size(); ++k)
        op.process(Chunk{3, k, withHaloAsEngine(tiles, k, op.haloRows())}, out);
    std::vector<float> joined;
    for (const auto& payload : out.emitted) {
        const auto& tile = dynamic_cast<const ImageTile&>(*payload);
        joined.insert(joined.end(), tile.xyz().begin(), tile.xyz().end());
    }
    CHECK(sameBits(joined, referenceFilter(pixels, kPanoramaWidth, kPanoramaRows, op.settings(),
                                           fov == 360.0)));
}
