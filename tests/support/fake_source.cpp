/// @file
/// @brief The engine test kit.
#include "tests/support/fake_source.h"

#include "tests/support/collect_sink.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace rf::test {

void TestBlock::serialize(std::vector<std::byte>& out) const {
    ByteWriter w(out);
    w.u32(stream);
    w.u64(index);
    w.u64(data.size());
    w.raw(data.data(), data.size());
}

PayloadPtr TestBlock::decode(std::span<const std::byte> bytes) {
    ByteReader r(bytes);
    auto block = std::make_shared<TestBlock>();
    block->stream = r.u32();
    block->index = r.u64();
    block->data.resize(r.u64());
    r.raw(block->data.data(), block->data.size());
    return block;
}

std::uint8_t patternByte(std::uint32_t stream, std::uint64_t index, std::size_t k) {
    return static_cast<std::uint8_t>((stream * 131u + index * 31u + k * 7u + (k >> 5)) & 0xffu);
}

static std::vector<ParamSpec> fakeSourceParams() {
    return {
        {"streams", ParamType::Int, ParamValue{std::int64_t{1}}, "", "streams to make", 1, 1000, {}},
        {"chunks", ParamType::Int, ParamValue{std::int64_t{10}}, "", "blocks per stream", 0, 1e9, {}},
        {"chunk_bytes", ParamType::Int, ParamValue{std::int64_t{1000}}, "bytes", "bytes per block",
         3, 1e9, {}},
    };
}

OperatorSpec FakeSource::spec() {
    return {"fake_source", "test source of byte blocks", {}, {{"blocks", kTestBlockKind}},
            fakeSourceParams(), Concurrency::Serial};
}

FakeSource::FakeSource(const Params& params)
    : mStreams(params.getInt("streams")), mChunks(params.getInt("chunks")),
      mChunkBytes(params.getInt("chunk_bytes")) {}

std::vector<StreamInfo> FakeSource::discover(Context&) {
    std::vector<StreamInfo> out;
    for (std::int64_t s = 0; s < mStreams; ++s) {
        StreamInfo info;
        info.name = "stream" + std::to_string(s);
        info.expectedChunks = static_cast<std::uint64_t>(mChunks);
        out.push_back(info);
    }
    return out;
}

std::size_t FakeSource::chunkBytesBound(const StreamInfo&, Context&) const {
    return sizeof(TestBlock) + static_cast<std::size_t>(mChunkBytes);
}

namespace {
class FakeProducer final : public StreamProducer {
public:
    FakeProducer(std::uint32_t stream, std::int64_t chunks, std::int64_t chunkBytes)
        : mStream(stream), mChunks(chunks), mChunkBytes(chunkBytes) {}
    bool produce(Emitter& out) override {
        if (mNext >= mChunks) return false;
        auto block = std::make_shared<TestBlock>();
        block->stream = mStream;
        block->index = static_cast<std::uint64_t>(mNext);
        block->data.resize(static_cast<std::size_t>(mChunkBytes - mNext % 3));
        for (std::size_t k = 0; k < block->data.size(); ++k)
            block->data[k] = patternByte(mStream, block->index, k);
        out.emit(std::move(block));
        out.count("blocks_made", 1);
        return ++mNext < mChunks;
    }

private:
    std::uint32_t mStream;
    std::int64_t mChunks, mChunkBytes, mNext = 0;
};
} // namespace

std::unique_ptr<StreamProducer> FakeSource::openStream(const StreamInfo& stream, Context&) {
    return std::make_unique<FakeProducer>(stream.id, mChunks, mChunkBytes);
}

static std::shared_ptr<TestBlock> copyOf(const TestBlock& in) {
    auto out = std::make_shared<TestBlock>();
    out->stream = in.stream;
    out->index = in.index;
    out->data = in.data;
    return out;
}

OperatorSpec TestAdd::spec() {
    return {"test_add",
            "adds to every byte",
            {{"in", kTestBlockKind}},
            {{"out", kTestBlockKind}},
            {{"amount", ParamType::Int, ParamValue{std::int64_t{1}}, "", "added to each byte", 0, 255, {}}},
            Concurrency::Parallel};
}
TestAdd::TestAdd(const Params& params) : mAmount(static_cast<int>(params.getInt("amount"))) {}
void TestAdd::process(const Chunk& in, Emitter& out) {
    auto block = copyOf(in.as<TestBlock>());
    for (auto& b : block->data) b = static_cast<std::uint8_t>(b + mAmount);
    out.emit(std::move(block));
}

OperatorSpec TestExpand::spec() {
    return {"test_expand", "block i becomes i % 3 copies", {{"in", kTestBlockKind}},
            {{"out", kTestBlockKind}}, {}, Concurrency::Parallel};
}
TestExpand::TestExpand(const Params&) {}
void TestExpand::process(const Chunk& in, Emitter& out) {
    const auto& block = in.as<TestBlock>();
    for (std::uint64_t copy = 0; copy < block.index % 3; ++copy) {
        auto c = copyOf(block);
        for (auto& b : c->data) b = static_cast<std::uint8_t>(b + copy + 1);
        out.emit(std::move(c));
    }
}

OperatorSpec TestHold::spec() {
    return {"test_hold", "holds a stream, emits it at close", {{"in", kTestBlockKind}},
            {{"out", kTestBlockKind}}, {}, Concurrency::Serial};
}
TestHold::TestHold(const Params&) {}
StreamInfo TestHold::open(const StreamInfo& in, Context& ctx) {
    mHeld = ctx.makeHoldBuffer();
    return in;
}
void TestHold::process(const Chunk& in, Emitter&) { mHeld->push(in.payload); }
void TestHold::close(Emitter& out) {
    while (PayloadPtr p = mHeld->pop()) {
        auto c = copyOf(static_cast<const TestBlock&>(*p));
        std::reverse(c->data.begin(), c->data.end());
        out.emit(std::move(c));
    }
}

OperatorSpec TestFail::spec() {
    return {"test_fail", "fails on one block", {{"in", kTestBlockKind}}, {{"out", kTestBlockKind}},
            {{"at", ParamType::Int, ParamValue{std::int64_t{0}}, "", "block index that fails", 0, 1e9, {}}},
            Concurrency::Parallel};
}
TestFail::TestFail(const Params& params) : mAt(params.getInt("at")) {}
void TestFail::process(const Chunk& in, Emitter& out) {
    const auto& block = in.as<TestBlock>();
    if (static_cast<std::int64_t>(block.index) == mAt)
        throw std::runtime_error("boom at block " + std::to_string(block.index));
    out.emit(in.payload);
}

void registerTestOperators(Registry& registry) {
    registry.codecs().add(kTestBlockKind, [](auto bytes) { return TestBlock::decode(bytes); });
    registry.add<FakeSource>();
    registry.add<TestAdd>();
    registry.add<TestExpand>();
    registry.add<TestHold>();
    registry.add<TestFail>();
    registry.add<CollectSink>();
}

} // namespace rf::test
