/// @file
/// @brief Engine-level test kit: a payload that is just bytes, a source that makes streams of
/// them with a known pattern, and small operators (parallel, serial, holding, expanding,
/// failing) that exercise every scheduler path without any range-scan code.
#pragma once

#include "engine/chunk.h"
#include "engine/graph.h"
#include "engine/operator.h"
#include "engine/registry.h"

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace rf::test {

inline constexpr ChunkKind kTestBlockKind = "test_block";

/// A block of bytes tagged with where it came from.
struct TestBlock final : Payload {
    std::uint32_t stream = 0;
    std::uint64_t index = 0;  ///< position in its stream as the source made it
    std::vector<std::uint8_t> data;

    ChunkKind kind() const override { return kTestBlockKind; }
    std::size_t bytes() const override { return sizeof(TestBlock) + data.size(); }
    std::uint64_t points() const override { return data.size(); }
    void serialize(std::vector<std::byte>& out) const override;
    static PayloadPtr decode(std::span<const std::byte> bytes);
};

inline constexpr ChunkKind kTestBandKind = "test_band";

/// A band of rows of a `gridRows` × `width` grid of bytes, optionally with halo rows.
struct TestBand final : Payload, RowBand {
    std::int64_t first = 0, grid = 0;
    int rows = 0, haloAbove = 0, haloBelow = 0, width = 0;
    std::vector<std::uint8_t> data;  ///< (haloAbove + rows + haloBelow) * width

    ChunkKind kind() const override { return kTestBandKind; }
    std::size_t bytes() const override { return sizeof(TestBand) + data.size(); }
    std::uint64_t points() const override { return static_cast<std::uint64_t>(rows) * width; }
    void serialize(std::vector<std::byte>& out) const override;
    static PayloadPtr decode(std::span<const std::byte> bytes);
    std::int64_t firstRow() const override { return first; }
    int rowCount() const override { return rows; }
    std::int64_t gridRows() const override { return grid; }
    PayloadPtr withHalo(const std::vector<const Payload*>& above,
                        const std::vector<const Payload*>& below, int halo) const override;
};

/// Value of grid cell (row, column) of stream s in `fake_bands`.
std::uint8_t bandByte(std::uint32_t stream, std::int64_t row, int column);

/// `fake_bands`: params streams, rows (grid rows), width, band_rows. Emits TestBand chunks.
class FakeBands final : public Source {
public:
    static OperatorSpec spec();
    explicit FakeBands(const Params& params);
    std::vector<StreamInfo> discover(Context& ctx) override;
    std::size_t chunkBytesBound(const StreamInfo& stream, Context& ctx) const override;
    std::unique_ptr<StreamProducer> openStream(const StreamInfo& stream, Context& ctx) override;

private:
    std::int64_t mStreams, mRows, mWidth, mBandRows;
};

/// `test_window_sum` (Parallel, haloRows = `halo`): own row r becomes, per column, the sum mod
/// 256 of rows r-halo..r+halo that exist in the grid. Its output equals windowSumReference only if
/// the engine supplied exactly the right halo rows.
class TestWindowSum final : public Operator {
public:
    static OperatorSpec spec();
    explicit TestWindowSum(const Params& params);
    int haloRows() const override { return mHalo; }
    void process(const Chunk& in, Emitter& out) override;

private:
    int mHalo;
};

/// The in-core reference of test_window_sum over a whole grid of fake_bands: row-major bytes.
std::vector<std::uint8_t> windowSumReference(std::uint32_t stream, std::int64_t rows, int width,
                                             int halo);

/// Byte k of block `index` of stream `stream`: a pattern that differs per block and position.
std::uint8_t patternByte(std::uint32_t stream, std::uint64_t index, std::size_t k);

/// `fake_source`: params streams (Int), chunks (Int), chunk_bytes (Int). Stream s has `chunks`
/// blocks of `chunk_bytes` bytes (block i of stream s is shorter by (i % 3) bytes, so sizes vary).
class FakeSource final : public Source {
public:
    static OperatorSpec spec();
    explicit FakeSource(const Params& params);
    std::vector<StreamInfo> discover(Context& ctx) override;
    std::size_t chunkBytesBound(const StreamInfo& stream, Context& ctx) const override;
    std::unique_ptr<StreamProducer> openStream(const StreamInfo& stream, Context& ctx) override;
    std::string currentIdentity(const StreamInfo& stream) const override;

private:
    std::int64_t mStreams, mChunks, mChunkBytes;
    std::string mIdentity, mIdentityLater;
};

/// `test_add` (Parallel): adds `amount` to every byte.
class TestAdd final : public Operator {
public:
    static OperatorSpec spec();
    explicit TestAdd(const Params& params);
    void process(const Chunk& in, Emitter& out) override;

private:
    int mAmount;
};

/// `test_expand` (Parallel): block i becomes i % 3 blocks (0, 1 or 2), each a copy with its
/// copy number added to every byte: exercises reordering of a variable number of outputs.
class TestExpand final : public Operator {
public:
    static OperatorSpec spec();
    explicit TestExpand(const Params& params);
    std::size_t workingBytes(const Chunk& in) const override { return 2 * in.bytes(); }
    void process(const Chunk& in, Emitter& out) override;
};

/// `test_hold` (Serial): holds every block in a HoldBuffer and emits them at close, reversed
/// byte order within each block (so the output proves it went through the buffer).
class TestHold final : public Operator {
public:
    static OperatorSpec spec();
    explicit TestHold(const Params& params);
    StreamInfo open(const StreamInfo& in, Context& ctx) override;
    std::size_t workingBytes(const Chunk&) const override { return 0; }
    void process(const Chunk& in, Emitter& out) override;
    void close(Emitter& out) override;

private:
    std::unique_ptr<HoldBuffer> mHeld;
};

/// `test_fail` (Parallel): throws std::runtime_error("boom at block N") on block `at`.
class TestFail final : public Operator {
public:
    static OperatorSpec spec();
    explicit TestFail(const Params& params);
    void process(const Chunk& in, Emitter& out) override;

private:
    std::int64_t mAt;
};

/// `test_split` (Serial): block i goes to sub-stream "part<i % parts>" of its stream.
class TestSplit final : public Operator {
public:
    static OperatorSpec spec();
    explicit TestSplit(const Params& params);
    std::size_t workingBytes(const Chunk&) const override { return 0; }
    void process(const Chunk& in, Emitter& out) override;

private:
    std::int64_t mParts;
};

/// `test_ordered_split` (ParallelOrdered): process() turns block i into i % 3 copies with every
/// byte + 1 + copy (concurrently); release() numbers the copies over the stream (index = running
/// rank, from 0) and sends copy k to sub-stream part<k % parts>.
class TestOrderedSplit final : public Operator {
public:
    static OperatorSpec spec();
    explicit TestOrderedSplit(const Params& params);
    std::size_t workingBytes(const Chunk& in) const override { return 3 * in.bytes(); }
    void process(const Chunk& in, Emitter& out) override;
    void release(PayloadPtr partial, Emitter& out) override;

private:
    std::int64_t mParts;
    std::uint64_t mReleased = 0;
};

/// `test_route` (Serial, two output ports "out" and "odd"): blocks with an even index stay on the
/// stream (port "out"); odd ones go to its sub-stream "odd" on port "odd" when a node takes that
/// port, else they are dropped and counted ("dropped").
class TestRoute final : public Operator {
public:
    static OperatorSpec spec();
    explicit TestRoute(const Params&) {}
    StreamInfo open(const StreamInfo& in, Context& ctx) override;
    std::size_t workingBytes(const Chunk&) const override { return 0; }
    void process(const Chunk& in, Emitter& out) override;

private:
    bool mSendsOdd = false;
};

/// `test_gather` (Serial, Gather::BySubstreamName) and `test_gather_all` (Gather::All): pass every
/// block on unchanged, then at close one block with stream 999999, index = blocks seen, and data
/// = the member names joined by '\n', so a test sees both the order and the grouping.
class TestGather final : public Operator {
public:
    static OperatorSpec spec();
    explicit TestGather(const Params&) {}
    StreamInfo open(const StreamInfo& in, Context& ctx) override;
    std::size_t workingBytes(const Chunk&) const override { return 0; }
    void process(const Chunk& in, Emitter& out) override;
    void close(Emitter& out) override;

private:
    std::vector<std::string> mMembers;
    std::uint64_t mSeen = 0;
};
class TestGatherAll final : public Operator {
public:
    static OperatorSpec spec();
    explicit TestGatherAll(const Params& params) : mGather(params) {}
    StreamInfo open(const StreamInfo& in, Context& ctx) override { return mGather.open(in, ctx); }
    std::size_t workingBytes(const Chunk&) const override { return 0; }
    void process(const Chunk& in, Emitter& out) override { mGather.process(in, out); }
    void close(Emitter& out) override { mGather.close(out); }

private:
    TestGather mGather;
};

/// Registers the codec, fake_source, the test operators and collect_sink.
void registerTestOperators(Registry& registry);

/// One registry with registerTestOperators, built once.
Registry& testRegistry();

/// --memory for a test that means `dataBytes` for chunks: the engine also accounts every live
/// stream state (kStreamStateBytes), so a tiny budget gets room for `liveStates` of them on top
/// and its data share stays as tiny as the test intends.
std::uint64_t memoryWithBookkeeping(std::uint64_t dataBytes, std::uint64_t liveStates = 48);

/// A node of the test registry with every declared param at its default, then `given` on top.
NodeSpec testNode(const std::string& id, const std::string& op, std::vector<std::string> inputs,
                  std::map<std::string, ParamValue> given = {});

} // namespace rf::test
