/// @file
/// @brief HeldBytes: an overdraft that follows what buffers hold, and a checkpoint writer and
/// reader accounted through it in a real budget.
#include "engine/held_bytes.h"

#include "engine/edge_buffer.h"
#include "engine/spill.h"
#include "engine/stream_checkpoint.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <random>
#include <vector>

namespace {

using rf::HeldBytes;
using rf::MemoryBudget;
using rf::ReservePriority;

constexpr rf::ChunkKind kBlobKind = "held_bytes_test_blob";

struct Blob final : rf::Payload {
    explicit Blob(std::vector<std::byte> blobData) : data(std::move(blobData)) {}
    rf::ChunkKind kind() const override { return kBlobKind; }
    std::size_t bytes() const override { return data.size(); }
    std::uint64_t points() const override { return 0; }
    void serialize(std::vector<std::byte>& out) const override {
        out.insert(out.end(), data.begin(), data.end());
    }
    std::vector<std::byte> data;
};

} // namespace

TEST_CASE("held bytes: grows past the limit as an overdraft, which holds other reservations back "
          "until it shrinks",
          "[engine][memory]") {
    MemoryBudget budget(1000, 2);
    {
        HeldBytes held(budget, 1);
        held.set(400);
        CHECK(budget.used() == 400);
        CHECK(budget.usedBy(1) == 400);
        held.set(1500);
        CHECK(budget.used() == 1500);
        CHECK_FALSE(budget.tryReserve(1, ReservePriority::Work, 0));
        held.set(100);
        CHECK(budget.used() == 100);
        CHECK(budget.tryReserve(800, ReservePriority::Work, 0));
        budget.release(800, 0, rf::MemoryClass::Work);
        CHECK(budget.peak() == 1500);
    }
    CHECK(budget.used() == 0);
}

TEST_CASE("held bytes: takes room from the budget before it overdraws, and gives the overdraft "
          "back first",
          "[engine][memory]") {
    MemoryBudget budget(1000, 2);
    REQUIRE(budget.tryReserve(700, ReservePriority::Work, 0));
    HeldBytes held(budget, 1);
    held.set(200);
    CHECK(held.overdraftBytes() == 0);
    CHECK(budget.usedAs(rf::MemoryClass::Work) == 900);
    held.set(500);  // 100 more fit, 200 do not: all 300 go over (one reservation per growth)
    CHECK(held.overdraftBytes() == 300);
    CHECK(budget.used() == 1200);
    held.set(250);
    CHECK(held.overdraftBytes() == 50);
    held.set(200);
    CHECK(held.overdraftBytes() == 0);
    CHECK(budget.used() == 900);
    budget.release(700, 0, rf::MemoryClass::Work);
}

TEST_CASE("held bytes: a loan covers what is held first, what is still held when it ends is "
          "kept from it, or, ending with the figure released, the whole loan comes back",
          "[engine][memory]") {
    MemoryBudget budget(1000, 2);
    HeldBytes held(budget, 1);
    rf::Reservation room = rf::Reservation::tryMake(budget, 600, ReservePriority::Work, 0);
    REQUIRE(room.isValid());
    // The rest of the jobs' room is taken: whatever the loan does not cover would go over it.
    REQUIRE(budget.tryReserve(369, ReservePriority::Work, 0));
    REQUIRE_FALSE(budget.tryReserve(1, ReservePriority::Work, 0));
    SECTION("the figure kept") {
        {
            const rf::HeldBytesLoan loan(held, room);
            CHECK_FALSE(room.isValid());
            held.set(550);
            CHECK(budget.used() == 969);
            CHECK(held.overdraftBytes() == 0);
            held.set(40);  // what the buffers keep between uses
        }
        CHECK(room.bytes() == 560);
        CHECK(held.overdraftBytes() == 0);
        CHECK(budget.used() == 969);
        CHECK(budget.peak() == 969);
        room.reset();
        CHECK(budget.used() == 409);
        held.set(0);
    }
    SECTION("the figure released (a spill read-back's block and serialization)") {
        {
            const rf::HeldBytesLoan loan(held, room, rf::LoanEnd::ReleaseFigure);
            held.set(550);
            CHECK(budget.used() == 969);
        }
        CHECK(held.bytes() == 0);
        CHECK(room.bytes() == 600);
        CHECK(budget.used() == 969);
        CHECK(budget.peak() == 969);
        room.reset();
    }
    CHECK(budget.used() == 369);
    budget.release(369, 0, rf::MemoryClass::Work);
}

TEST_CASE("held bytes: a checkpoint written and read back through a budget holds a chunk's "
          "scratch while it works on it, and nothing once closed",
          "[engine][memory][checkpoint]") {
    rf::test::TempDir dir("held-bytes");
    const auto path = dir / "unit.rfck";
    constexpr std::size_t kChunk = 4u << 20;
    std::vector<std::byte> data(kChunk);
    std::mt19937_64 rng(11);
    for (std::byte& b : data) b = static_cast<std::byte>(rng() & 0xFF);  // incompressible
    MemoryBudget budget(1ull << 30, 1);
    {
        rf::CheckpointWriter writer(path, 1, HeldBytes::sinkIn(budget, 0));
        CHECK(budget.used() > 0);
        const std::uint32_t own = writer.declareStream("", rf::StreamInfo{});
        writer.append(own, Blob(data));
        writer.commit();
        CHECK(budget.used() < (2u << 20));
    }
    CHECK(budget.used() == 0);
    CHECK(budget.peak() >= 2 * kChunk);

    rf::PayloadCodecs codecs;
    codecs.add(kBlobKind, [](std::span<const std::byte> bytes) -> rf::PayloadPtr {
        return std::make_shared<Blob>(std::vector<std::byte>(bytes.begin(), bytes.end()));
    });
    MemoryBudget readBudget(1ull << 30, 1);
    {
        rf::CheckpointReader reader(path, codecs, rf::kMaxStoredChunkBytes,
                                    HeldBytes::sinkIn(readBudget, 0));
        bool sawChunk = false;
        while (std::optional<rf::CheckpointItem> item = reader.next()) {
            if (item->type != rf::CheckpointItem::Type::Chunk) continue;
            sawChunk = true;
            CHECK(static_cast<const Blob&>(*item->payload).data == data);
            CHECK(readBudget.used() < (512u << 10));
        }
        CHECK(sawChunk);
    }
    CHECK(readBudget.used() == 0);
    // The compressed body (this data barely compresses) and the serialization at once.
    CHECK(readBudget.peak() >= 2 * kChunk);
}

TEST_CASE("held bytes: spilling a chunk and reading it back accounts its serialization and its "
          "block while they exist",
          "[engine][memory][spill]") {
    rf::test::TempDir dir("held-spill");
    constexpr std::size_t kChunk = 3u << 20;
    std::vector<std::byte> data(kChunk);
    std::mt19937_64 rng(5);
    for (std::byte& b : data) b = static_cast<std::byte>(rng() & 0xFF);
    rf::PayloadCodecs codecs;
    codecs.add(kBlobKind, [](std::span<const std::byte> bytes) -> rf::PayloadPtr {
        return std::make_shared<Blob>(std::vector<std::byte>(bytes.begin(), bytes.end()));
    });
    rf::SpillCounters counters;
    auto spill = std::make_shared<rf::SpillFile>(dir.path(), "q");
    MemoryBudget writeBudget(1ull << 30, 1);
    rf::EdgeBuffer writer(spill, counters, &writeBudget, 0);
    const rf::SpillBlockRef ref = writer.writeBlock(Blob(data), 0, 0);
    CHECK(writeBudget.used() == 0);
    CHECK(writeBudget.peak() >= 2 * kChunk);

    MemoryBudget readBudget(1ull << 30, 1);
    rf::EdgeBuffer reader(spill, counters, &readBudget, 0);
    const rf::PayloadPtr back = reader.readBlock(ref, codecs);
    CHECK(static_cast<const Blob&>(*back).data == data);
    CHECK(readBudget.used() == 0);
    CHECK(readBudget.peak() >= 2 * kChunk);
}
