/// @file
/// @brief Fakes for calling one operator directly, without the engine: a Context whose hold
/// buffers live in memory (or spill to bytes, or are refused) and an Emitter that records what
/// the operator sends. Engine types only, so every test executable can link it.
#pragma once

#include "engine/chunk.h"
#include "engine/operator.h"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace rf::test {

/// The spec's defaults, with `given` set over them: an operator's params as a graph would give.
Params paramsWithDefaults(const OperatorSpec& spec,
                          const std::map<std::string, ParamValue>& given = {});

/// What a FakeContext's hold buffers saw, over all of them.
struct HoldCounts {
    int buffers = 0;  ///< makeHoldBuffer() calls that returned a buffer
    int pushes = 0;
    int pops = 0;     ///< pop() calls, including those on an empty buffer
    int reads = 0;    ///< read() calls, including those past the end
};

/// Whether FakeContext::makeHoldBuffer() may be called.
enum class HoldBuffers {
    InMemory,   ///< returns an in-memory FIFO
    Forbidden,  ///< throws std::logic_error: for operators that must hold nothing
};

/// A Context for one node: tile rows 3 and a 4 KiB tile target unless told otherwise, a work
/// directory that does not exist, and hold buffers that are in-memory FIFOs counted in
/// holdCounts().
class FakeContext final : public Context {
public:
    explicit FakeContext(HoldBuffers holds = HoldBuffers::InMemory) : mHolds(holds) {}
    FakeContext(int tileRows, std::size_t tileBytesTarget,
                HoldBuffers holds = HoldBuffers::InMemory);

    const std::string& nodeId() const override { return mNodeId; }
    int tileRows() const override { return mTileRows; }
    std::size_t tileBytesTarget() const override { return mTileBytesTarget; }
    const std::filesystem::path& workDir() const override { return mWorkDir; }
    /// @throw std::logic_error if made with HoldBuffers::Forbidden.
    std::unique_ptr<HoldBuffer> makeHoldBuffer() override;
    /// 1 GiB unless set.
    std::uint64_t budgetBytes() const override { return mBudgetBytes; }
    void setBudgetBytes(std::uint64_t bytes) { mBudgetBytes = bytes; }

    void setNodeId(std::string nodeId) { mNodeId = std::move(nodeId); }
    void setTileRows(int rows) { mTileRows = rows; }
    void setTileBytesTarget(std::size_t bytes) { mTileBytesTarget = bytes; }
    void setWorkDir(std::filesystem::path dir) { mWorkDir = std::move(dir); }
    /// Port 0 is connected unless told otherwise; the others are not.
    bool isOutputConnected(std::size_t port) const override {
        return port < mConnected.size() ? mConnected[port] : false;
    }
    void setOutputConnected(std::size_t port, bool connected) {
        if (mConnected.size() <= port) mConnected.resize(port + 1, false);
        mConnected[port] = connected;
    }

    /// Hold buffers made from now on keep only the serialized bytes of what is pushed, as the
    /// engine's do once they spill, and decode on pop(); so a payload outlives push() only if its
    /// caller keeps it. Call once per kind held; every payload pushed must be of a kind given
    /// (a failed REQUIRE otherwise).
    void spillHeldPayloads(ChunkKind kind, PayloadDecoder decode);

    /// Counts over every hold buffer this context made (they stay valid after it is gone).
    const HoldCounts& holdCounts() const { return *mCounts; }

    /// Keeps the finisher (the first under each key) until endRun().
    void atRunEnd(const std::string& key, std::function<void()> finish) override {
        mFinishers.try_emplace(key, std::move(finish));
    }
    /// What the engine does when a run ends: the finishers, in key order, once.
    void endRun() {
        auto finishers = std::move(mFinishers);
        mFinishers.clear();
        for (auto& [key, finish] : finishers) finish();
    }
    /// The same for a run whose graph has a node of `spec`'s op: its atEveryRunEnd too, keyed as
    /// the engine keys it, with this context's work directory.
    void endRun(const OperatorSpec& spec) {
        if (spec.atEveryRunEnd)
            atRunEnd(std::string(spec.op) + ": every run",
                     [finish = spec.atEveryRunEnd, work = mWorkDir] { finish(work); });
        endRun();
    }

private:
    HoldBuffers mHolds = HoldBuffers::InMemory;
    std::string mNodeId = "node";
    int mTileRows = 3;
    std::size_t mTileBytesTarget = 4096;
    std::filesystem::path mWorkDir = "/nonexistent";
    std::uint64_t mBudgetBytes = 1ull << 30;
    /// By kind; empty: hold buffers keep the payloads themselves.
    std::map<std::string, PayloadDecoder> mSpillDecoders;
    std::shared_ptr<HoldCounts> mCounts = std::make_shared<HoldCounts>();
    std::vector<bool> mConnected{true};
    std::map<std::string, std::function<void()>> mFinishers;
};

/// An Emitter that records what an operator sends: payloads in emission order and the sum of
/// every counter. Sub-streams keep Emitter's default (they throw), as for a Parallel operator.
class CollectingEmitter final : public Emitter {
public:
    void emit(PayloadPtr payload) override { emitted.push_back(std::move(payload)); }
    void count(std::string_view counter, std::uint64_t n) override {
        counters[std::string(counter)] += n;
    }
    void countMax(std::string_view counter, std::uint64_t n) override {
        std::uint64_t& value = counters[std::string(counter)];
        value = std::max(value, n);
    }

    std::vector<PayloadPtr> emitted;
    std::map<std::string, std::uint64_t> counters;
};

/// One sub-stream emission, as the operator made it.
struct SubstreamEmission {
    std::size_t port = 0;
    std::string name;
    PayloadPtr header;
    PayloadPtr payload;
};

/// An Emitter for operators that make sub-streams (serial ones): records every sub-stream
/// emission in order, besides what CollectingEmitter records.
class SubstreamCollectingEmitter final : public Emitter {
public:
    void emit(PayloadPtr payload) override { emitted.push_back(std::move(payload)); }
    void emitToSubstreamOn(std::size_t port, const std::string& name, PayloadPtr header,
                           PayloadPtr payload) override {
        substreams.push_back({port, name, std::move(header), std::move(payload)});
    }
    void count(std::string_view counter, std::uint64_t n) override {
        counters[std::string(counter)] += n;
    }
    void countMax(std::string_view counter, std::uint64_t n) override {
        std::uint64_t& value = counters[std::string(counter)];
        value = std::max(value, n);
    }

    std::vector<PayloadPtr> emitted;
    std::vector<SubstreamEmission> substreams;
    std::map<std::string, std::uint64_t> counters;
};

} // namespace rf::test
