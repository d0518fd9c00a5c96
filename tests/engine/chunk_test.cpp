/// @file
/// @brief Chunks, payload codecs and the byte helpers.
#include "engine/chunk.h"
#include "engine/errors.h"
#include "tests/support/fake_source.h"

#include <catch2/catch.hpp>

using namespace rf;
using namespace rf::test;

TEST_CASE("a payload survives serialize and decode through its codec", "[engine][chunk]") {
    PayloadCodecs codecs;
    codecs.add(kTestBlockKind, [](auto bytes) { return TestBlock::decode(bytes); });
    TestBlock block;
    block.stream = 3;
    block.index = 41;
    block.data = {1, 2, 3, 250};
    std::vector<std::byte> bytes;
    block.serialize(bytes);
    auto back = codecs.decode(kTestBlockKind, bytes);
    Chunk chunk{3, 0, back};
    const auto& typed = chunk.as<TestBlock>();
    CHECK(typed.stream == 3);
    CHECK(typed.index == 41);
    CHECK(typed.data == block.data);
    CHECK(chunk.bytes() == block.bytes());
}

TEST_CASE("decoding an unknown kind or truncated bytes is an error, not a crash", "[engine][chunk]") {
    PayloadCodecs codecs;
    codecs.add(kTestBlockKind, [](auto bytes) { return TestBlock::decode(bytes); });
    CHECK_THROWS_AS(codecs.decode("nope", {}), RuntimeError);
    CHECK_THROWS_AS(codecs.add(kTestBlockKind, [](auto) { return PayloadPtr{}; }), std::logic_error);
    TestBlock block;
    block.data = std::vector<std::uint8_t>(100, 7);
    std::vector<std::byte> bytes;
    block.serialize(bytes);
    for (std::size_t n = 0; n < bytes.size(); ++n) {
        std::vector<std::byte> prefix(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(n));
        CHECK_THROWS_AS(codecs.decode(kTestBlockKind, prefix), RuntimeError);
    }
}

TEST_CASE("asking a chunk for the wrong payload type is a logic error", "[engine][chunk]") {
    struct Other final : Payload {
        ChunkKind kind() const override { return "other"; }
        std::size_t bytes() const override { return 0; }
        void serialize(std::vector<std::byte>&) const override {}
    };
    Chunk chunk{0, 0, std::make_shared<Other>()};
    CHECK_THROWS_AS(chunk.as<TestBlock>(), std::logic_error);
}

TEST_CASE("byte writer and reader round-trip fixed-width fields and strings", "[engine][chunk]") {
    std::vector<std::byte> out;
    ByteWriter w(out);
    w.u32(0xdeadbeef);
    w.u64(1ull << 40);
    w.f64(-2.5);
    w.str("scan_a");
    ByteReader r(out);
    CHECK(r.u32() == 0xdeadbeef);
    CHECK(r.u64() == 1ull << 40);
    CHECK(r.f64() == -2.5);
    CHECK(r.str() == "scan_a");
    CHECK(r.remaining() == 0);
    CHECK_THROWS_AS(r.u32(), RuntimeError);
}
