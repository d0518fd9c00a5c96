/// @file
/// @brief subsample: kept pixels, output size, tiling invariance, halo handling, bounds.
#include "operators/subsample.h"

#include "engine/errors.h"
#include "tests/support/image_kit.h"
#include "tests/support/operator_kit.h"

#include <catch2/catch.hpp>

#include <cstring>
#include <string>

namespace {

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;
using rf::test::HoldBuffers;
using rf::test::rampImage;
using rf::test::rowsOf;
using rf::test::tilesOf;

std::shared_ptr<const ScanInfo> makeScan(std::int64_t width, std::int64_t height) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "ramp";
    scan->width = width;
    scan->height = height;
    scan->scanner = {1.5, -2.0, 0.25};
    scan->transform = {1, 0, 0, 4, 0, 1, 0, 5, 0, 0, 1, 6, 0, 0, 0, 1};
    return scan;
}

// The in-core reference: the whole image, pixel by pixel.
std::vector<float> referenceSubsample(const std::vector<float>& image, std::int64_t width,
                                      std::int64_t height, int step) {
    std::vector<float> out;
    for (std::int64_t j = 0; j < height; j += step)
        for (std::int64_t i = 0; i < width; i += step)
            for (std::int64_t c = 0; c < 3; ++c)
                out.push_back(image[static_cast<std::size_t>(3 * (j * width + i) + c)]);
    return out;
}

Params stepParams(std::int64_t step) {
    Params p;
    p.set("step", step);
    return p;
}

StreamInfo streamOf(const std::shared_ptr<const ScanInfo>& scan, std::uint64_t chunks) {
    StreamInfo info;
    info.id = 7;
    info.name = scan->name;
    info.header = scan;
    info.expectedChunks = chunks;
    info.expectedPoints = static_cast<std::uint64_t>(scan->width * scan->height);
    return info;
}

} // namespace

TEST_CASE("subsample keeps exactly the pixels whose global i and j are multiples of step",
          "[operators][subsample]") {
    auto [width, height] = GENERATE(std::pair<std::int64_t, std::int64_t>{7, 5},
                                    std::pair<std::int64_t, std::int64_t>{10, 9});
    const int step = GENERATE(2, 3);
    auto scan = makeScan(width, height);
    auto image = rampImage(width, height);
    auto outScan = std::make_shared<ScanInfo>(*scan);
    outScan->width = subsampledSize(width, step);
    outScan->height = subsampledSize(height, step);

    ImageTile whole(scan, 0, static_cast<int>(height), 0, 0, image);
    auto out = subsampleTile(whole, step, outScan);

    REQUIRE(out);
    CHECK(out->firstRow() == 0);
    CHECK(out->rowCount() == outScan->height);
    CHECK(out->haloAbove() == 0);
    CHECK(out->haloBelow() == 0);
    CHECK(out->scanPtr() == outScan);
    for (std::int64_t j = 0; j < out->rowCount(); ++j)
        for (std::int64_t i = 0; i < outScan->width; ++i) {
            const float* p = out->row(static_cast<int>(j)) + 3 * i;
            bool noReturn = (i * step * 7 + j * step * 3) % 5 == 0;
            INFO("output pixel (" << i << ", " << j << ")");
            CHECK(p[0] == (noReturn ? 0.0f : static_cast<float>(i * step) + 0.25f));
            CHECK(p[1] == (noReturn ? 0.0f : static_cast<float>(j * step) + 0.5f));
            CHECK(p[2] == (noReturn ? 0.0f : static_cast<float>(100 * j * step + i * step + 1)));
        }
}

TEST_CASE("subsample output is tiling-invariant: tiles of 1, 3 and 7 rows give the whole-image "
          "result", "[operators][subsample]") {
    auto [width, height] = GENERATE(std::pair<std::int64_t, std::int64_t>{7, 5},
                                    std::pair<std::int64_t, std::int64_t>{10, 9});
    const int step = GENERATE(1, 2, 3, 4);
    const int tileRows = GENERATE(1, 3, 7);
    INFO(width << "x" << height << " step " << step << " tileRows " << tileRows);
    auto scan = makeScan(width, height);
    auto image = rampImage(width, height);
    auto tiles = tilesOf(scan, image, tileRows);

    Subsample op(stepParams(step));
    FakeContext ctx(HoldBuffers::Forbidden);
    StreamInfo opened = op.open(streamOf(scan, tiles.size()), ctx);
    CollectingEmitter out;
    for (std::size_t k = 0; k < tiles.size(); ++k) op.process(Chunk{7, k, tiles[k]}, out);
    op.close(out);

    std::vector<float> joined;
    std::int64_t nextRow = 0;
    for (const auto& payload : out.emitted) {
        const auto& tile = dynamic_cast<const ImageTile&>(*payload);
        CHECK(tile.firstRow() == nextRow);
        CHECK(tile.scanPtr() == opened.header);
        nextRow += tile.rowCount();
        joined.insert(joined.end(), tile.xyz().begin(), tile.xyz().end());
    }
    CHECK(nextRow == scanInfoOf(opened).height);
    CHECK(joined == referenceSubsample(image, width, height, step));
}

TEST_CASE("subsample by 1 returns every pixel unchanged", "[operators][subsample]") {
    auto scan = makeScan(7, 5);
    auto image = rampImage(7, 5);
    auto out = subsampleTile(ImageTile(scan, 2, 3, 0, 0, rowsOf(image, 7, 2, 3)), 1, scan);
    REQUIRE(out);
    CHECK(out->firstRow() == 2);
    CHECK(out->rowCount() == 3);
    REQUIRE(out->xyz().size() == 3 * 7 * 3);
    CHECK(std::memcmp(out->xyz().data(), image.data() + 3 * 7 * 2, 3 * 7 * 3 * sizeof(float)) == 0);
}

TEST_CASE("subsample rounds the output width and height up", "[operators][subsample]") {
    CHECK(subsampledSize(7, 2) == 4);
    CHECK(subsampledSize(5, 2) == 3);
    CHECK(subsampledSize(10, 4) == 3);
    CHECK(subsampledSize(9, 3) == 3);
    CHECK(subsampledSize(8, 2) == 4);
    CHECK(subsampledSize(1, 1000) == 1);
    CHECK(subsampledSize(0, 3) == 0);

    Subsample op(stepParams(2));
    FakeContext ctx(HoldBuffers::Forbidden);
    auto scan = makeScan(7, 5);
    StreamInfo opened = op.open(streamOf(scan, 2), ctx);
    const ScanInfo& outScan = scanInfoOf(opened);
    CHECK(outScan.width == 4);
    CHECK(outScan.height == 3);
    CHECK(opened.expectedPoints == 12);
}

TEST_CASE("subsample open keeps the scan's name, scanner and transform and leaves the input "
          "header alone", "[operators][subsample]") {
    Subsample op(stepParams(3));
    FakeContext ctx(HoldBuffers::Forbidden);
    auto scan = makeScan(10, 9);
    StreamInfo in = streamOf(scan, 4);
    StreamInfo opened = op.open(in, ctx);

    CHECK(opened.id == in.id);
    CHECK(opened.name == in.name);
    CHECK(opened.expectedChunks == 0);
    CHECK(opened.header != in.header);
    const ScanInfo& outScan = scanInfoOf(opened);
    CHECK(outScan.name == "ramp");
    CHECK(outScan.scanner == scan->scanner);
    CHECK(outScan.transform == scan->transform);
    CHECK(scan->width == 10);
    CHECK(scan->height == 9);
}

TEST_CASE("a tile none of whose rows is a multiple of step emits nothing",
          "[operators][subsample]") {
    auto scan = makeScan(7, 5);
    auto image = rampImage(7, 5);
    Subsample op(stepParams(3));
    FakeContext ctx(HoldBuffers::Forbidden);
    op.open(streamOf(scan, 5), ctx);
    CollectingEmitter out;

    Chunk rows1to2{7, 0, std::make_shared<ImageTile>(scan, 1, 2, 0, 0, rowsOf(image, 7, 1, 2))};
    op.process(rows1to2, out);
    CHECK(out.emitted.empty());
    CHECK(op.workingBytes(rows1to2) == 0);

    Chunk rows2to3{7, 1, std::make_shared<ImageTile>(scan, 2, 2, 0, 0, rowsOf(image, 7, 2, 2))};
    op.process(rows2to3, out);
    REQUIRE(out.emitted.size() == 1);
    const auto& tile = dynamic_cast<const ImageTile&>(*out.emitted[0]);
    CHECK(tile.firstRow() == 1);
    CHECK(tile.rowCount() == 1);
}

TEST_CASE("subsample first output row is ceil(firstRow / step)", "[operators][subsample]") {
    CHECK(keptRows(0, 1, 2).firstOutRow == 0);
    CHECK(keptRows(0, 1, 2).count == 1);
    CHECK(keptRows(1, 1, 2).count == 0);
    CHECK(keptRows(1, 2, 2).firstOutRow == 1);
    CHECK(keptRows(1, 2, 2).count == 1);
    CHECK(keptRows(4, 7, 3).firstOutRow == 2);
    CHECK(keptRows(4, 7, 3).count == 2);  // rows 6 and 9
    CHECK(keptRows(5, 0, 1).count == 0);
}

TEST_CASE("subsample workingBytes equals the bytes of the tile it emits",
          "[operators][subsample]") {
    const int step = GENERATE(1, 2, 3, 7);
    const int tileRows = GENERATE(1, 3, 7);
    auto scan = makeScan(10, 9);
    Subsample op(stepParams(step));
    FakeContext ctx(HoldBuffers::Forbidden);
    op.open(streamOf(scan, 0), ctx);
    auto tiles = tilesOf(scan, rampImage(10, 9), tileRows);
    for (std::size_t k = 0; k < tiles.size(); ++k) {
        Chunk chunk{7, k, tiles[k]};
        CollectingEmitter out;
        op.process(chunk, out);
        std::size_t emittedBytes = out.emitted.empty() ? 0 : out.emitted[0]->bytes();
        CHECK(op.workingBytes(chunk) == emittedBytes);
    }
}

TEST_CASE("subsample ignores its input's halo rows", "[operators][subsample]") {
    auto scan = makeScan(7, 5);
    auto image = rampImage(7, 5);
    std::vector<float> withHalo(3 * 7, -9.0f);  // one halo row above, of junk
    auto own = rowsOf(image, 7, 2, 2);
    withHalo.insert(withHalo.end(), own.begin(), own.end());
    withHalo.insert(withHalo.end(), 3 * 7, -9.0f);  // one below
    auto outScan = std::make_shared<ScanInfo>(*scan);
    outScan->width = 4;
    outScan->height = 3;

    auto out = subsampleTile(ImageTile(scan, 2, 2, 1, 1, withHalo), 2, outScan);
    REQUIRE(out);
    CHECK(out->firstRow() == 1);
    CHECK(out->rowCount() == 1);
    CHECK(out->haloAbove() == 0);
    CHECK(out->haloBelow() == 0);
    std::vector<float> expected = referenceSubsample(image, 7, 5, 2);
    CHECK(out->xyz() == std::vector<float>(expected.begin() + 3 * 4, expected.begin() + 3 * 4 * 2));
}

TEST_CASE("subsample kernel rejects an output scan of the wrong size", "[operators][subsample]") {
    auto scan = makeScan(7, 5);
    ImageTile tile(scan, 0, 5, 0, 0, rampImage(7, 5));
    CHECK_THROWS_AS(subsampleTile(tile, 2, scan), std::invalid_argument);
    CHECK_THROWS_AS(subsampleTile(tile, 2, nullptr), std::invalid_argument);
    CHECK_THROWS_AS(subsampleTile(tile, 0, scan), std::invalid_argument);
}

TEST_CASE("subsample step outside 1..1000 is rejected naming the parameter",
          "[operators][subsample]") {
    const std::int64_t step = GENERATE(0, -1, 1001);
    CHECK_THROWS_WITH(Subsample(stepParams(step)),
                      Catch::Contains("parameter 'step'") && Catch::Contains("1..1000"));
    CHECK_NOTHROW(Subsample(stepParams(1)));
    CHECK_NOTHROW(Subsample(stepParams(1000)));
}

TEST_CASE("subsample spec declares step as an integer 1..1000 defaulting to 2",
          "[operators][subsample]") {
    OperatorSpec spec = Subsample::spec();
    CHECK(spec.op == "subsample");
    CHECK(spec.concurrency == Concurrency::Parallel);
    REQUIRE(spec.inputs.size() == 1);
    CHECK(spec.inputs[0].kind == kImageTileKind);
    REQUIRE(spec.outputs.size() == 1);
    CHECK(spec.outputs[0].kind == kImageTileKind);
    REQUIRE(spec.params.size() == 1);
    const ParamSpec& step = spec.params[0];
    CHECK(step.name == "step");
    CHECK(step.type == ParamType::Int);
    REQUIRE(step.defaultValue);
    CHECK(std::get<std::int64_t>(*step.defaultValue) == 2);
    CHECK(step.min == 1.0);
    CHECK(step.max == 1000.0);
}

TEST_CASE("subsample keeps the intensity of exactly the pixels it keeps, for tiles of 1, 3, 7 rows",
          "[operators][subsample][intensity]") {
    const int tileRows = GENERATE(1, 3, 7);
    const int step = GENERATE(2, 3);
    INFO("step " << step << " tileRows " << tileRows);
    auto withLevels = std::make_shared<ScanInfo>(*makeScan(10, 9));
    withLevels->hasIntensity = true;
    const std::shared_ptr<const ScanInfo> scan = withLevels;
    const auto image = rampImage(10, 9);
    const auto levels = rf::test::intensityOf(image);
    const auto tiles = tilesOf(scan, image, tileRows, levels);
    Subsample op(stepParams(step));
    FakeContext ctx(HoldBuffers::Forbidden);
    const StreamInfo opened = op.open(streamOf(scan, tiles.size()), ctx);
    CHECK(scanInfoOf(opened).hasIntensity);
    CollectingEmitter out;
    for (std::size_t k = 0; k < tiles.size(); ++k) {
        const Chunk chunk{7, k, tiles[k]};
        const std::size_t bound = op.workingBytes(chunk);
        const std::size_t before = out.emitted.size();
        op.process(chunk, out);
        if (out.emitted.size() > before) CHECK(out.emitted.back()->bytes() == bound);
    }
    std::vector<float> joined;
    for (const auto& payload : out.emitted) {
        const auto& tile = dynamic_cast<const ImageTile&>(*payload);
        joined.insert(joined.end(), tile.intensity().begin(), tile.intensity().end());
    }
    std::vector<float> expected;
    for (int j = 0; j < 9; j += step)
        for (int i = 0; i < 10; i += step) expected.push_back(levels[static_cast<std::size_t>(10 * j + i)]);
    CHECK(joined == expected);
}

TEST_CASE("subsample keeps a panorama's wrap when step divides its width, and otherwise drops it "
          "and counts the scan once, whatever the tiling",
          "[operators][subsample][wrap]") {
    const std::int64_t width = GENERATE(12, 13);
    const int step = GENERATE(2, 3);
    const int tileRows = GENERATE(1, 4);
    const double fov = GENERATE(360.0, 270.0);
    INFO(width << " columns, step " << step << ", tile rows " << tileRows << ", fov " << fov);
    auto scan = std::make_shared<ScanInfo>(*makeScan(width, 9));
    scan->horizontalFovDeg = fov;
    const auto tiles = tilesOf(scan, rampImage(width, 9), tileRows);

    Subsample op(stepParams(step));
    FakeContext ctx(HoldBuffers::Forbidden);
    const ScanInfo& out = scanInfoOf(op.open(streamOf(scan, tiles.size()), ctx));
    CollectingEmitter emitter;
    for (std::size_t k = 0; k < tiles.size(); ++k) op.process(Chunk{7, k, tiles[k]}, emitter);
    const bool divides = width % step == 0;
    if (fov != 360.0) {
        CHECK(out.horizontalFovDeg == fov);  // not a panorama: nothing to keep or drop
        CHECK(emitter.counters.count("panoramas_unwrapped") == 0);
    } else if (divides) {
        CHECK(out.wrapsAround());
        CHECK(emitter.counters.count("panoramas_unwrapped") == 0);
    } else {
        CHECK_FALSE(out.wrapsAround());
        CHECK(out.horizontalFovDeg == 0);
        CHECK(emitter.counters["panoramas_unwrapped"] == 1);
    }
}
