/// @file
/// @brief barrier: holds a whole scan in the engine's hold buffer, emits it in order at close.
#include "operators/barrier.h"

#include "engine/errors.h"
#include "operators/common/range_image.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <deque>
#include <map>
#include <string>

namespace {

using namespace rf;

class CollectingEmitter final : public Emitter {
public:
    void emit(PayloadPtr payload) override { emitted.push_back(std::move(payload)); }
    void count(std::string_view counter, std::uint64_t n) override {
        counters[std::string(counter)] += n;
    }
    std::vector<PayloadPtr> emitted;
    std::map<std::string, std::uint64_t> counters;
};

struct HoldStats {
    int buffers = 0;
    int pushes = 0;
    int pops = 0;
};

// In memory: keeps the pointers it is given.
class DequeHoldBuffer final : public HoldBuffer {
public:
    explicit DequeHoldBuffer(HoldStats& stats) : mStats(stats) {}
    void push(PayloadPtr payload) override {
        ++mStats.pushes;
        mHeld.push_back(std::move(payload));
    }
    PayloadPtr pop() override {
        ++mStats.pops;
        if (mHeld.empty()) return nullptr;
        PayloadPtr front = std::move(mHeld.front());
        mHeld.pop_front();
        return front;
    }
    std::size_t size() const override { return mHeld.size(); }

private:
    HoldStats& mStats;
    std::deque<PayloadPtr> mHeld;
};

// Spills everything: keeps only serialized bytes, as the engine's buffer does under pressure, so
// a payload outlives push() only if its caller keeps it.
class SpillingHoldBuffer final : public HoldBuffer {
public:
    explicit SpillingHoldBuffer(HoldStats& stats) : mStats(stats) {}
    void push(PayloadPtr payload) override {
        ++mStats.pushes;
        REQUIRE(payload->kind() == kImageTileKind);
        mHeld.emplace_back();
        payload->serialize(mHeld.back());
    }
    PayloadPtr pop() override {
        ++mStats.pops;
        if (mHeld.empty()) return nullptr;
        PayloadPtr front = ImageTile::decode(mHeld.front());
        mHeld.pop_front();
        return front;
    }
    std::size_t size() const override { return mHeld.size(); }

private:
    HoldStats& mStats;
    std::deque<std::vector<std::byte>> mHeld;
};

class FakeContext final : public Context {
public:
    explicit FakeContext(bool spills) : mSpills(spills) {}
    const std::string& nodeId() const override { return mNodeId; }
    int tileRows() const override { return 3; }
    std::size_t tileBytesTarget() const override { return 4096; }
    const std::filesystem::path& workDir() const override { return mWorkDir; }
    std::unique_ptr<HoldBuffer> makeHoldBuffer() override {
        ++stats.buffers;
        if (mSpills) return std::make_unique<SpillingHoldBuffer>(stats);
        return std::make_unique<DequeHoldBuffer>(stats);
    }
    HoldStats stats;

private:
    bool mSpills;
    std::string mNodeId = "gather";
    std::filesystem::path mWorkDir = "/nonexistent";
};

std::shared_ptr<const ScanInfo> makeScan(std::int64_t width, std::int64_t height) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "ramp";
    scan->width = width;
    scan->height = height;
    return scan;
}

std::vector<std::shared_ptr<const ImageTile>> rampTiles(const std::shared_ptr<const ScanInfo>& scan,
                                                        int tileRows) {
    std::vector<std::shared_ptr<const ImageTile>> tiles;
    for (std::int64_t first = 0; first < scan->height; first += tileRows) {
        int rows = static_cast<int>(std::min<std::int64_t>(tileRows, scan->height - first));
        std::vector<float> xyz;
        for (std::int64_t j = first; j < first + rows; ++j)
            for (std::int64_t i = 0; i < scan->width; ++i) {
                bool noReturn = (i * 7 + j * 3) % 5 == 0;
                xyz.push_back(noReturn ? 0.0f : static_cast<float>(i) + 0.25f);
                xyz.push_back(noReturn ? 0.0f : static_cast<float>(j) + 0.5f);
                xyz.push_back(noReturn ? 0.0f : static_cast<float>(100 * j + i + 1));
            }
        tiles.push_back(std::make_shared<ImageTile>(scan, first, rows, 0, 0, std::move(xyz)));
    }
    return tiles;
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
    FakeContext ctx(false);
    StreamInfo in = streamOf(scan);
    StreamInfo opened = barrier.open(in, ctx);
    CHECK(opened.header == in.header);
    CHECK(ctx.stats.buffers == 1);

    CollectingEmitter out;
    for (std::size_t k = 0; k < tiles.size(); ++k) {
        barrier.process(Chunk{2, k, tiles[k]}, out);
        CHECK(out.emitted.empty());
    }
    CHECK(ctx.stats.pops == 0);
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
    FakeContext ctx(true);
    barrier.open(streamOf(scan), ctx);

    CollectingEmitter out;
    for (std::size_t k = 0; k < tiles.size(); ++k) {
        std::weak_ptr<const ImageTile> watched = tiles[k];
        barrier.process(Chunk{2, k, std::move(tiles[k])}, out);
        INFO("tile " << k);
        CHECK(watched.expired());
        CHECK(ctx.stats.pushes == static_cast<int>(k) + 1);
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
    FakeContext ctx(false);
    barrier.open(streamOf(scan), ctx);
    CollectingEmitter out;
    barrier.close(out);
    CHECK(out.emitted.empty());
    CHECK(ctx.stats.pushes == 0);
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
