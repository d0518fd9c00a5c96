/// @file
/// @brief Spillable FIFOs: order is kept whether entries stay in memory or go to disk.
#include "engine/edge_buffer.h"
#include "engine/errors.h"
#include "tests/support/fake_source.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

using namespace rf;
using namespace rf::test;

namespace {
PayloadCodecs testCodecs() {
    PayloadCodecs c;
    c.add(kTestBlockKind, [](auto bytes) { return TestBlock::decode(bytes); });
    return c;
}
PayloadPtr block(std::uint64_t index, std::size_t size) {
    auto b = std::make_shared<TestBlock>();
    b->index = index;
    b->data.resize(size);
    for (std::size_t k = 0; k < size; ++k) b->data[k] = patternByte(0, index, k);
    return b;
}
// Block i of a hold buffer's test sequence: 1000 + i bytes.
PayloadPtr heldBlock(std::uint64_t index) { return block(index, 1000 + index); }
// Whether `p` is heldBlock(index), bytes included.
bool isHeldBlock(const PayloadPtr& p, std::uint64_t index) {
    if (!p) return false;
    const auto& b = static_cast<const TestBlock&>(*p);
    return b.index == index && b.data == static_cast<const TestBlock&>(*heldBlock(index)).data;
}
// A hold buffer's surroundings: its spill directory, codecs, budget and counters.
struct HoldSetup {
    TempDir dir{"rfedge"};
    PayloadCodecs codecs = testCodecs();
    MemoryBudget budget;
    SpillCounters counters;
    explicit HoldSetup(std::uint64_t limit) : budget(limit, 1) {}
};
} // namespace

TEST_CASE("a hold buffer returns payloads in push order, spilling what the budget cannot hold",
          "[engine][spill]") {
    const std::uint64_t limit = GENERATE(std::uint64_t{1} << 30, std::uint64_t{5000});
    HoldSetup setup(limit);
    {
        SpillingHoldBuffer hold(setup.budget, 0, setup.codecs, setup.dir.path(), "hold",
                                setup.counters);
        for (std::uint64_t i = 0; i < 50; ++i) hold.push(heldBlock(i));
        CHECK(hold.size() == 50);
        CHECK(setup.budget.used() <= setup.budget.ceiling(ReservePriority::Buffer));
        for (std::uint64_t i = 0; i < 50; ++i) CHECK(isHeldBlock(hold.pop(), i));
        CHECK(hold.pop() == nullptr);
        CHECK(setup.budget.used() == 0);
    }
    if (limit < 10000) {
        CHECK(setup.counters.spilledChunks > 0);
        CHECK(setup.counters.readBackBytes == setup.counters.spilledBytes);
    } else {
        CHECK(setup.counters.spilledChunks == 0);
    }
    CHECK(std::filesystem::is_empty(setup.dir.path()));
}

TEST_CASE("relief spilling takes the newest in-memory entry and frees its reservation",
          "[engine][spill]") {
    TempDir dir("rfedge");
    const PayloadCodecs codecs = testCodecs();
    MemoryBudget budget(1 << 20, 1);
    SpillCounters counters;
    EdgeBuffer queue(dir.path(), "q", counters);
    for (std::uint64_t i = 0; i < 3; ++i) {
        QueuedChunk e;
        e.seq = i;
        e.payload = block(i, 500);
        e.bytes = e.payload->bytes();
        e.memory = Reservation::tryMake(budget, e.bytes, ReservePriority::Buffer, 0);
        queue.push(std::move(e));
    }
    const std::uint64_t before = budget.used();
    CHECK(queue.spillNewest() == block(2, 500)->bytes());
    CHECK(budget.used() < before);
    CHECK(queue.find(2)->isSpilled());
    CHECK(queue.find(1)->isInMemory());
    QueuedChunk last = std::move(*queue.find(2));
    PayloadPtr back = queue.readBlock(*last.block, codecs);
    CHECK(static_cast<const TestBlock&>(*back).index == 2);
}

TEST_CASE("a hold buffer reads any held payload again without writing it twice",
          "[engine][spill]") {
    const std::uint64_t limit = GENERATE(std::uint64_t{1} << 30, std::uint64_t{5000});
    HoldSetup setup(limit);
    {
        SpillingHoldBuffer hold(setup.budget, 0, setup.codecs, setup.dir.path(), "hold",
                                setup.counters);
        for (std::uint64_t i = 0; i < 20; ++i) hold.push(heldBlock(i));
        const std::uint64_t written = setup.counters.spilledBytes;
        const std::uint64_t used = setup.budget.used();
        // Two passes, the second from the start again, as a job that needs its state twice.
        for (int pass = 0; pass < 2; ++pass)
            for (std::uint64_t i = 0; i < 20; ++i) CHECK(isHeldBlock(hold.read(i), i));
        CHECK(hold.read(20) == nullptr);
        CHECK(hold.size() == 20);
        CHECK(setup.counters.spilledBytes == written);
        CHECK(setup.budget.used() == used);
        // Relief while it is read: a payload spilled after a read is read back from disk.
        if (limit > 10000) {
            CHECK(hold.spillNewest() > 0);
            CHECK(isHeldBlock(hold.read(19), 19));
            CHECK(setup.counters.readBackBytes == setup.counters.spilledBytes);
        } else {
            CHECK(setup.counters.spilledChunks > 0);
            CHECK(setup.counters.readBackBytes == 2 * setup.counters.spilledBytes);
        }
        for (std::uint64_t i = 0; i < 20; ++i) CHECK(isHeldBlock(hold.pop(), i));
        CHECK(hold.read(0) == nullptr);
        CHECK(setup.budget.used() == 0);
    }
    CHECK(std::filesystem::is_empty(setup.dir.path()));
}
