/// @file
/// @brief FakeContext's hold buffers.
#include "tests/support/operator_kit.h"

#include <catch2/catch.hpp>

#include <deque>
#include <map>
#include <stdexcept>
#include <utility>

namespace rf::test {

Params paramsWithDefaults(const OperatorSpec& spec, const std::map<std::string, ParamValue>& given) {
    Params params;
    for (const ParamSpec& p : spec.params)
        if (p.defaultValue) params.set(std::string(p.name), *p.defaultValue);
    for (const auto& [name, value] : given) params.set(name, value);
    return params;
}

namespace {

/// Keeps the pointers it is given.
class InMemoryHoldBuffer final : public HoldBuffer {
public:
    explicit InMemoryHoldBuffer(std::shared_ptr<HoldCounts> counts) : mCounts(std::move(counts)) {}
    void push(PayloadPtr payload) override {
        ++mCounts->pushes;
        mHeld.push_back(std::move(payload));
    }
    PayloadPtr pop() override {
        ++mCounts->pops;
        if (mHeld.empty()) return nullptr;
        PayloadPtr front = std::move(mHeld.front());
        mHeld.pop_front();
        return front;
    }
    PayloadPtr read(std::size_t index) override {
        ++mCounts->reads;
        return index < mHeld.size() ? mHeld[index] : nullptr;
    }
    std::size_t size() const override { return mHeld.size(); }

private:
    std::shared_ptr<HoldCounts> mCounts;
    std::deque<PayloadPtr> mHeld;
};

/// Keeps only serialized bytes, as the engine's buffer does under memory pressure.
class SpillingHoldBuffer final : public HoldBuffer {
public:
    SpillingHoldBuffer(std::shared_ptr<HoldCounts> counts,
                       std::map<std::string, PayloadDecoder> decoders)
        : mCounts(std::move(counts)), mDecoders(std::move(decoders)) {}
    void push(PayloadPtr payload) override {
        ++mCounts->pushes;
        const std::string kind(payload->kind());
        REQUIRE(mDecoders.count(kind) == 1);
        mHeld.push_back({kind, {}});
        payload->serialize(mHeld.back().second);
    }
    PayloadPtr pop() override {
        ++mCounts->pops;
        if (mHeld.empty()) return nullptr;
        PayloadPtr front = mDecoders.at(mHeld.front().first)(mHeld.front().second);
        mHeld.pop_front();
        return front;
    }
    PayloadPtr read(std::size_t index) override {
        ++mCounts->reads;
        if (index >= mHeld.size()) return nullptr;
        return mDecoders.at(mHeld[index].first)(mHeld[index].second);
    }
    std::size_t size() const override { return mHeld.size(); }

private:
    std::shared_ptr<HoldCounts> mCounts;
    std::map<std::string, PayloadDecoder> mDecoders;
    std::deque<std::pair<std::string, std::vector<std::byte>>> mHeld;
};

} // namespace

FakeContext::FakeContext(int tileRows, std::size_t tileBytesTarget, HoldBuffers holds)
    : mHolds(holds), mTileRows(tileRows), mTileBytesTarget(tileBytesTarget) {}

std::unique_ptr<HoldBuffer> FakeContext::makeHoldBuffer() {
    if (mHolds == HoldBuffers::Forbidden)
        throw std::logic_error("node '" + mNodeId + "' must not ask for a hold buffer");
    ++mCounts->buffers;
    if (!mSpillDecoders.empty())
        return std::make_unique<SpillingHoldBuffer>(mCounts, mSpillDecoders);
    return std::make_unique<InMemoryHoldBuffer>(mCounts);
}

void FakeContext::spillHeldPayloads(ChunkKind kind, PayloadDecoder decode) {
    mSpillDecoders[std::string(kind)] = std::move(decode);
}

} // namespace rf::test
