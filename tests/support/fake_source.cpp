/// @file
/// @brief The engine test kit.
#include "tests/support/fake_source.h"

#include "tests/support/collect_sink.h"

#include "engine/stream_table.h"

#include <algorithm>
#include <chrono>
#include <thread>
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
        {"identity", ParamType::String, ParamValue{std::string()}, "",
         "input identity of every stream (\"\" = none, never reused)", {}, {}, {}},
        {"identity_later", ParamType::String, ParamValue{std::string()}, "",
         "what currentIdentity() says after the stream (\"\" = unchanged): an input changing "
         "while it is read", {}, {}, {}},
    };
}

OperatorSpec FakeSource::spec() {
    return {"fake_source", "test source of byte blocks", {}, {{"blocks", kTestBlockKind}},
            fakeSourceParams(), Concurrency::Serial};
}

FakeSource::FakeSource(const Params& params)
    : mStreams(params.getInt("streams")), mChunks(params.getInt("chunks")),
      mChunkBytes(params.getInt("chunk_bytes")), mIdentity(params.getString("identity")),
      mIdentityLater(params.getString("identity_later")) {}

std::string FakeSource::currentIdentity(const StreamInfo& stream) const {
    return mIdentityLater.empty() ? stream.sourceIdentity : mIdentityLater;
}

std::vector<StreamInfo> FakeSource::discover(Context&) {
    std::vector<StreamInfo> out;
    for (std::int64_t s = 0; s < mStreams; ++s) {
        StreamInfo info;
        info.name = "stream" + std::to_string(s);
        info.expectedChunks = static_cast<std::uint64_t>(mChunks);
        info.sourceIdentity = mIdentity;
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

void TestBand::serialize(std::vector<std::byte>& out) const {
    ByteWriter w(out);
    w.u64(static_cast<std::uint64_t>(first));
    w.u64(static_cast<std::uint64_t>(grid));
    w.u32(static_cast<std::uint32_t>(rows));
    w.u32(static_cast<std::uint32_t>(haloAbove));
    w.u32(static_cast<std::uint32_t>(haloBelow));
    w.u32(static_cast<std::uint32_t>(width));
    w.u64(data.size());
    w.raw(data.data(), data.size());
}

PayloadPtr TestBand::decode(std::span<const std::byte> bytes) {
    ByteReader r(bytes);
    auto b = std::make_shared<TestBand>();
    b->first = static_cast<std::int64_t>(r.u64());
    b->grid = static_cast<std::int64_t>(r.u64());
    b->rows = static_cast<int>(r.u32());
    b->haloAbove = static_cast<int>(r.u32());
    b->haloBelow = static_cast<int>(r.u32());
    b->width = static_cast<int>(r.u32());
    b->data.resize(r.u64());
    r.raw(b->data.data(), b->data.size());
    return b;
}

PayloadPtr TestBand::withHalo(const std::vector<const Payload*>& above,
                              const std::vector<const Payload*>& below, int halo) const {
    // Gather own rows of the neighbours, nearest last above and nearest first below.
    std::vector<std::vector<std::uint8_t>> up, down;
    for (auto it = above.rbegin(); it != above.rend() && int(up.size()) < halo; ++it) {
        const auto& b = static_cast<const TestBand&>(**it);
        for (int r = b.rows - 1; r >= 0 && int(up.size()) < halo; --r) {
            auto start = b.data.begin() + (b.haloAbove + r) * b.width;
            up.emplace_back(start, start + b.width);
        }
    }
    for (auto* p : below) {
        const auto& b = static_cast<const TestBand&>(*p);
        for (int r = 0; r < b.rows && int(down.size()) < halo; ++r) {
            auto start = b.data.begin() + (b.haloAbove + r) * b.width;
            down.emplace_back(start, start + b.width);
        }
    }
    auto out = std::make_shared<TestBand>();
    out->first = first;
    out->grid = grid;
    out->rows = rows;
    out->width = width;
    out->haloAbove = static_cast<int>(up.size());
    out->haloBelow = static_cast<int>(down.size());
    for (auto it = up.rbegin(); it != up.rend(); ++it) out->data.insert(out->data.end(), it->begin(), it->end());
    auto own = data.begin() + haloAbove * width;
    out->data.insert(out->data.end(), own, own + rows * width);
    for (auto& d : down) out->data.insert(out->data.end(), d.begin(), d.end());
    return out;
}

std::uint8_t bandByte(std::uint32_t stream, std::int64_t row, int column) {
    return static_cast<std::uint8_t>((row * 37 + column * 11 + stream * 101 + (row * column) % 7) & 0xff);
}

OperatorSpec FakeBands::spec() {
    return {"fake_bands",
            "test source of row bands",
            {},
            {{"bands", kTestBandKind}},
            {{"streams", ParamType::Int, ParamValue{std::int64_t{1}}, "", "streams", 1, 100, {}},
             {"rows", ParamType::Int, ParamValue{std::int64_t{20}}, "", "grid rows", 0, 1e6, {}},
             {"width", ParamType::Int, ParamValue{std::int64_t{8}}, "", "grid width", 1, 1e6, {}},
             {"band_rows", ParamType::Int, ParamValue{std::int64_t{3}}, "", "rows per band", 1, 1e6, {}}},
            Concurrency::Serial};
}

FakeBands::FakeBands(const Params& p)
    : mStreams(p.getInt("streams")), mRows(p.getInt("rows")), mWidth(p.getInt("width")),
      mBandRows(p.getInt("band_rows")) {}

std::vector<StreamInfo> FakeBands::discover(Context&) {
    std::vector<StreamInfo> out;
    for (std::int64_t s = 0; s < mStreams; ++s) {
        StreamInfo info;
        info.name = "bands" + std::to_string(s);
        out.push_back(info);
    }
    return out;
}

std::size_t FakeBands::chunkBytesBound(const StreamInfo&, Context&) const {
    return sizeof(TestBand) + static_cast<std::size_t>(mBandRows * mWidth);
}

namespace {
class BandProducer final : public StreamProducer {
public:
    BandProducer(std::uint32_t stream, std::int64_t rows, std::int64_t width, std::int64_t bandRows)
        : mStream(stream), mRows(rows), mWidth(width), mBandRows(bandRows) {}
    bool produce(Emitter& out) override {
        if (mNext >= mRows) return false;
        auto b = std::make_shared<TestBand>();
        b->first = mNext;
        b->grid = mRows;
        b->rows = static_cast<int>(std::min(mBandRows, mRows - mNext));
        b->width = static_cast<int>(mWidth);
        for (int r = 0; r < b->rows; ++r)
            for (int c = 0; c < b->width; ++c) b->data.push_back(bandByte(mStream, mNext + r, c));
        mNext += b->rows;
        out.emit(std::move(b));
        return mNext < mRows;
    }

private:
    std::uint32_t mStream;
    std::int64_t mRows, mWidth, mBandRows, mNext = 0;
};
} // namespace

std::unique_ptr<StreamProducer> FakeBands::openStream(const StreamInfo& stream, Context&) {
    return std::make_unique<BandProducer>(stream.id, mRows, mWidth, mBandRows);
}

OperatorSpec TestWindowSum::spec() {
    return {"test_window_sum",
            "per column, sum of rows r-halo..r+halo",
            {{"in", kTestBandKind}},
            {{"out", kTestBandKind}},
            {{"halo", ParamType::Int, ParamValue{std::int64_t{1}}, "", "rows", 0, 100, {}}},
            Concurrency::Parallel};
}

TestWindowSum::TestWindowSum(const Params& p) : mHalo(static_cast<int>(p.getInt("halo"))) {}

void TestWindowSum::process(const Chunk& in, Emitter& out) {
    const auto& b = in.as<TestBand>();
    auto o = std::make_shared<TestBand>();
    o->first = b.first;
    o->grid = b.grid;
    o->rows = b.rows;
    o->width = b.width;
    const int stored = b.haloAbove + b.rows + b.haloBelow;
    for (int r = 0; r < b.rows; ++r)
        for (int c = 0; c < b.width; ++c) {
            unsigned sum = 0;
            for (int k = -mHalo; k <= mHalo; ++k) {
                int sr = b.haloAbove + r + k;
                if (sr >= 0 && sr < stored) sum += b.data[static_cast<std::size_t>(sr * b.width + c)];
            }
            o->data.push_back(static_cast<std::uint8_t>(sum & 0xff));
        }
    out.emit(std::move(o));
}

std::vector<std::uint8_t> windowSumReference(std::uint32_t stream, std::int64_t rows, int width,
                                             int halo) {
    std::vector<std::uint8_t> out;
    for (std::int64_t r = 0; r < rows; ++r)
        for (int c = 0; c < width; ++c) {
            unsigned sum = 0;
            for (std::int64_t k = std::max<std::int64_t>(0, r - halo); k <= std::min(rows - 1, r + halo); ++k)
                sum += bandByte(stream, k, c);
            out.push_back(static_cast<std::uint8_t>(sum & 0xff));
        }
    return out;
}

OperatorSpec TestSplit::spec() {
    return {"test_split",
            "block i goes to sub-stream part<i % parts>",
            {{"in", kTestBlockKind}},
            {{"out", kTestBlockKind}},
            {{"parts", ParamType::Int, ParamValue{std::int64_t{3}}, "", "sub-streams", 1, 1000, {}}},
            Concurrency::Serial};
}
TestSplit::TestSplit(const Params& params) : mParts(params.getInt("parts")) {}
void TestSplit::process(const Chunk& in, Emitter& out) {
    const auto& block = in.as<TestBlock>();
    out.emitToSubstream("part" + std::to_string(block.index % static_cast<std::uint64_t>(mParts)),
                        nullptr, in.payload);
}

OperatorSpec TestOrderedSplit::spec() {
    return {"test_ordered_split",
            "block i becomes i % 3 copies (+1 + copy per byte), numbered over the stream and sent "
            "to sub-stream part<rank % parts>",
            {{"in", kTestBlockKind}},
            {{"out", kTestBlockKind}},
            {{"parts", ParamType::Int, ParamValue{std::int64_t{3}}, "", "sub-streams", 1, 1000, {}}},
            Concurrency::ParallelOrdered};
}
TestOrderedSplit::TestOrderedSplit(const Params& params) : mParts(params.getInt("parts")) {}
void TestOrderedSplit::process(const Chunk& in, Emitter& out) {
    const auto& block = in.as<TestBlock>();
    // Uneven, seeded durations: with several threads, chunks finish out of input order.
    std::this_thread::sleep_for(std::chrono::microseconds((block.index * 7919u) % 300u));
    for (std::uint64_t copy = 0; copy < block.index % 3; ++copy) {
        auto c = copyOf(block);
        for (auto& b : c->data) b = static_cast<std::uint8_t>(b + 1 + copy);
        out.emit(std::move(c));
    }
}
void TestOrderedSplit::release(PayloadPtr partial, Emitter& out) {
    auto numbered = copyOf(dynamic_cast<const TestBlock&>(*partial));
    numbered->index = mReleased++;
    const std::uint64_t part = numbered->index % static_cast<std::uint64_t>(mParts);
    out.emitToSubstream("part" + std::to_string(part), nullptr, std::move(numbered));
}

OperatorSpec TestRoute::spec() {
    return {"test_route",
            "even blocks stay, odd ones go to sub-stream 'odd' on port 'odd'",
            {{"in", kTestBlockKind}},
            {{"out", kTestBlockKind}, {"odd", kTestBlockKind}},
            {},
            Concurrency::Serial};
}
StreamInfo TestRoute::open(const StreamInfo& in, Context& ctx) {
    mSendsOdd = ctx.isOutputConnected(1);
    return in;
}
void TestRoute::process(const Chunk& in, Emitter& out) {
    const auto& block = in.as<TestBlock>();
    if (block.index % 2 == 0)
        out.emit(in.payload);
    else if (mSendsOdd)
        out.emitToSubstreamOn(1, "odd", nullptr, in.payload);
    else
        out.count("dropped", 1);
}

OperatorSpec TestGather::spec() {
    return {"test_gather",
            "blocks of every stream's sub-stream of one name, as one stream per name",
            {{"in", kTestBlockKind}},
            {{"out", kTestBlockKind}},
            {},
            Concurrency::Serial,
            Gather::BySubstreamName};
}
StreamInfo TestGather::open(const StreamInfo& in, Context& ctx) {
    (void)ctx;
    mMembers = in.memberNames;
    if (in.memberHeaders.size() != mMembers.size())
        throw std::logic_error("test_gather: member names and headers differ in number");
    return in;
}
void TestGather::process(const Chunk& in, Emitter& out) {
    if (in.seq != mSeen) throw std::logic_error("test_gather: sequence numbers are not 0, 1, 2...");
    ++mSeen;
    out.emit(in.payload);
}
void TestGather::close(Emitter& out) {
    auto summary = std::make_shared<TestBlock>();
    summary->stream = 999999;
    summary->index = mSeen;
    std::string names;
    for (const auto& m : mMembers) names += m + "\n";
    for (char c : names) summary->data.push_back(static_cast<std::uint8_t>(c));
    out.emit(summary);
}
OperatorSpec TestGatherAll::spec() {
    OperatorSpec spec = TestGather::spec();
    spec.op = "test_gather_all";
    spec.summary = "blocks of every stream, as one stream";
    spec.gather = Gather::All;
    return spec;
}

Registry& testRegistry() {
    static Registry registry = [] {
        Registry r;
        registerTestOperators(r);
        return r;
    }();
    return registry;
}

NodeSpec testNode(const std::string& id, const std::string& op, std::vector<std::string> inputs,
                  std::map<std::string, ParamValue> given) {
    NodeSpec n;
    n.id = id;
    n.op = op;
    for (const auto& ref : inputs) {
        auto [upstream, port] = splitInputRef(ref);
        n.inputs.push_back(std::move(upstream));
        n.inputPorts.push_back(std::move(port));
    }
    for (const auto& p : testRegistry().find(op)->spec.params)
        if (p.defaultValue) n.params.set(std::string(p.name), *p.defaultValue);
    for (auto& [k, v] : given) n.params.set(k, v);
    return n;
}

void registerTestOperators(Registry& registry) {
    registry.codecs().add(kTestBlockKind, [](auto bytes) { return TestBlock::decode(bytes); });
    registry.codecs().add(kTestBandKind, [](auto bytes) { return TestBand::decode(bytes); });
    registry.add<FakeBands>();
    registry.add<TestWindowSum>();
    registry.add<FakeSource>();
    registry.add<TestAdd>();
    registry.add<TestExpand>();
    registry.add<TestHold>();
    registry.add<TestFail>();
    registry.add<TestSplit>();
    registry.add<TestRoute>();
    registry.add<TestOrderedSplit>();
    registry.add<TestGather>();
    registry.add<TestGatherAll>();
    registry.add<CollectSink>();
    registry.add<CollectBandSink>();
}

std::uint64_t memoryWithBookkeeping(std::uint64_t dataBytes, std::uint64_t liveStates) {
    // The engine accounts 7/8 of --memory.
    return dataBytes + liveStates * kStreamStateBytes * 8 / 7;
}

} // namespace rf::test
