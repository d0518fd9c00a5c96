/// @file
/// @brief `collect_sink`: a Serial sink that records what reaches it, per stream and in order,
/// under a `key` param, so a test can compare runs exactly.
#pragma once

#include "engine/operator.h"

#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace rf::test {

/// What a sink saw: per stream, the serialized bytes of each chunk in arrival order.
struct Collected {
    std::map<std::uint32_t, std::vector<std::vector<std::byte>>> byStream;
    std::map<std::uint32_t, std::string> streamNames;
    std::map<std::uint32_t, int> closes;  ///< close() calls per stream (must be exactly 1)
};

/// Process-wide store keyed by the sink's `key` param. Thread-safe.
Collected takeCollected(const std::string& key);

class CollectSink final : public Operator {
public:
    static OperatorSpec spec();
    explicit CollectSink(const Params& params);
    StreamInfo open(const StreamInfo& in, Context& ctx) override;
    std::size_t workingBytes(const Chunk&) const override { return 0; }
    void process(const Chunk& in, Emitter& out) override;
    void close(Emitter& out) override;

private:
    std::string mKey;
    std::uint32_t mStream = 0;
};

/// `collect_bands`: the same sink for test_band chunks.
class CollectBandSink final : public Operator {
public:
    static OperatorSpec spec();
    explicit CollectBandSink(const Params& params) : mSink(params) {}
    StreamInfo open(const StreamInfo& in, Context& ctx) override { return mSink.open(in, ctx); }
    std::size_t workingBytes(const Chunk&) const override { return 0; }
    void process(const Chunk& in, Emitter& out) override { mSink.process(in, out); }
    void close(Emitter& out) override { mSink.close(out); }

private:
    CollectSink mSink;
};

} // namespace rf::test
