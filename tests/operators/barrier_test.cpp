/// @file
/// @brief barrier: holds a whole scan in the engine's hold buffer, emits it in order at close.
#include "operators/barrier.h"

#include "engine/errors.h"
#include "operators/range_image/range_image.h"
#include "tests/support/image_kit.h"
#include "tests/support/operator_kit.h"

#include <catch2/catch.hpp>

#include <string>

namespace {

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;
using rf::test::rampImage;
using rf::test::tilesOf;

std::shared_ptr<const ScanInfo> makeScan(std::int64_t width, std::int64_t height) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "ramp";
    scan->width = width;
    scan->height = height;
    return scan;
}

/// The ramp image of `scan` in tiles of `tileRows` own rows.
std::vector<std::shared_ptr<const ImageTile>> rampTiles(const std::shared_ptr<const ScanInfo>& scan,
                                                        int tileRows) {
    return tilesOf(scan, rampImage(scan->width, scan->height), tileRows);
}

StreamInfo streamOf(const std::shared_ptr<const ScanInfo>& scan) {
    StreamInfo info;
    info.id = 2;
    info.name = scan->name;
    info.header = scan;
    return info;
}

} // namespace

TEST_CASE("barrier emits nothing until close, then every tile in order", "[operators][barrier]") {
    const int tileRows = GENERATE(1, 3, 7);
    auto scan = makeScan(10, 9);
    auto tiles = rampTiles(scan, tileRows);
    Barrier barrier{Params{}};
    FakeContext ctx;
    StreamInfo in = streamOf(scan);
    StreamInfo opened = barrier.open(in, ctx);
    CHECK(opened.header == in.header);
    CHECK(ctx.holdCounts().buffers == 1);

    CollectingEmitter out;
    for (std::size_t k = 0; k < tiles.size(); ++k) {
        barrier.process(Chunk{2, k, tiles[k]}, out);
        CHECK(out.emitted.empty());
    }
    CHECK(ctx.holdCounts().pops == 0);
    barrier.close(out);

    REQUIRE(out.emitted.size() == tiles.size());
    for (std::size_t k = 0; k < tiles.size(); ++k) CHECK(out.emitted[k] == tiles[k]);
}

TEST_CASE("barrier keeps no tile itself: every tile goes through the hold buffer",
          "[operators][barrier]") {
    auto scan = makeScan(7, 5);
    auto tiles = rampTiles(scan, 2);
    std::vector<std::vector<float>> originals;
    for (const auto& tile : tiles) originals.push_back(tile->xyz());
    Barrier barrier{Params{}};
    FakeContext ctx;
    ctx.spillHeldPayloads(kImageTileKind, ImageTile::decode);
    barrier.open(streamOf(scan), ctx);

    CollectingEmitter out;
    for (std::size_t k = 0; k < tiles.size(); ++k) {
        std::weak_ptr<const ImageTile> watched = tiles[k];
        barrier.process(Chunk{2, k, std::move(tiles[k])}, out);
        INFO("tile " << k);
        CHECK(watched.expired());
        CHECK(ctx.holdCounts().pushes == static_cast<int>(k) + 1);
    }
    CHECK(out.emitted.empty());
    barrier.close(out);

    REQUIRE(out.emitted.size() == originals.size());
    for (std::size_t k = 0; k < originals.size(); ++k) {
        const auto& tile = dynamic_cast<const ImageTile&>(*out.emitted[k]);
        CHECK(tile.firstRow() == static_cast<std::int64_t>(2 * k));
        CHECK(tile.xyz() == originals[k]);
    }
}

TEST_CASE("barrier of an empty stream emits nothing at close", "[operators][barrier]") {
    auto scan = makeScan(7, 0);
    Barrier barrier{Params{}};
    FakeContext ctx;
    barrier.open(streamOf(scan), ctx);
    CollectingEmitter out;
    barrier.close(out);
    CHECK(out.emitted.empty());
    CHECK(ctx.holdCounts().pushes == 0);
}

TEST_CASE("barrier held-bytes bound covers a whole scan cut into one-row tiles",
          "[operators][barrier]") {
    auto scan = makeScan(10, 9);
    Barrier barrier{Params{}};
    StreamInfo in = streamOf(scan);
    const std::size_t bound = barrier.heldBytesBound(in);
    CHECK(bound >= 10 * 9 * 12);
    CHECK(bound < 10 * 9 * 12 + 9 * 1024);
    std::size_t held = 0;
    for (const auto& tile : rampTiles(scan, 1)) held += tile->bytes();
    CHECK(held <= bound);

    Chunk any{2, 0, rampTiles(scan, 9)[0]};
    CHECK(barrier.workingBytes(any) == 0);
}

TEST_CASE("barrier held-bytes bound needs the scan header", "[operators][barrier]") {
    Barrier barrier{Params{}};
    StreamInfo headerless;
    headerless.name = "ramp";
    CHECK_THROWS_AS(barrier.heldBytesBound(headerless), RuntimeError);
}

TEST_CASE("barrier process before open is a programming error", "[operators][barrier]") {
    auto scan = makeScan(7, 5);
    Barrier barrier{Params{}};
    CollectingEmitter out;
    CHECK_THROWS_AS(barrier.process(Chunk{2, 0, rampTiles(scan, 5)[0]}, out), std::logic_error);
}

TEST_CASE("barrier spec is serial, without parameters, tiles in and out", "[operators][barrier]") {
    OperatorSpec spec = Barrier::spec();
    CHECK(spec.op == "barrier");
    CHECK(spec.concurrency == Concurrency::Serial);
    CHECK(spec.params.empty());
    REQUIRE(spec.inputs.size() == 1);
    CHECK(spec.inputs[0].kind == kImageTileKind);
    REQUIRE(spec.outputs.size() == 1);
    CHECK(spec.outputs[0].kind == kImageTileKind);
}
