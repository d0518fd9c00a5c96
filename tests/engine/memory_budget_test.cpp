/// @file
/// @brief MemoryBudget and Reservation: limits per priority, RAII release, per-tag peaks.
#include "engine/memory_budget.h"

#include <catch2/catch.hpp>

#include <string>
#include <thread>
#include <vector>

using namespace rf;

TEST_CASE("reservations beyond a priority's share are refused and reserve nothing", "[engine][budget]") {
    MemoryBudget budget(1000, 2);
    CHECK(budget.ceiling(ReservePriority::Source) == 500);
    CHECK(budget.ceiling(ReservePriority::Buffer) == 800);
    CHECK(budget.ceiling(ReservePriority::Work) == 969);  // the bookkeeping room is left
    CHECK(budget.tryReserve(500, ReservePriority::Source, 0));
    CHECK_FALSE(budget.tryReserve(1, ReservePriority::Source, 0));
    CHECK(budget.tryReserve(300, ReservePriority::Buffer, 1));
    CHECK_FALSE(budget.tryReserve(1, ReservePriority::Buffer, 1));
    CHECK(budget.tryReserve(169, ReservePriority::Work, 1));
    CHECK_FALSE(budget.tryReserve(1, ReservePriority::Work, 1));
    budget.reserveOverdraft(31, 1);
    CHECK(budget.used() == 1000);
    budget.release(500, 0, MemoryClass::Source);
    budget.release(300, 1, MemoryClass::Buffer);
    budget.release(169, 1, MemoryClass::Work);
    budget.release(31, 1, MemoryClass::Bookkeeping);
}

TEST_CASE("a reservation gives its bytes back when it goes out of scope, split or shrunk", "[engine][budget]") {
    MemoryBudget budget(100, 1);
    {
        Reservation r = Reservation::tryMake(budget, 60, ReservePriority::Work, 0);
        REQUIRE(r.isValid());
        Reservation part = r.split(20);
        CHECK(r.bytes() == 40);
        CHECK(part.bytes() == 20);
        CHECK(budget.used() == 60);
        r.shrinkTo(10);
        CHECK(budget.used() == 30);
        Reservation moved = std::move(part);
        CHECK(budget.used() == 30);
    }
    CHECK(budget.used() == 0);
    CHECK(budget.peak() == 60);
    CHECK_FALSE(Reservation::tryMake(budget, 101, ReservePriority::Work, 0).isValid());
    CHECK(budget.used() == 0);
}

TEST_CASE("per-tag use and peaks follow retagging", "[engine][budget]") {
    MemoryBudget budget(100, 3);
    Reservation r = Reservation::tryMake(budget, 30, ReservePriority::Work, 0);
    r.retag(2);
    CHECK(budget.usedBy(0) == 0);
    CHECK(budget.usedBy(2) == 30);
    CHECK(budget.peakOf(0) == 30);
    CHECK(budget.peakOf(2) == 30);
    r.reset();
    CHECK(budget.usedBy(2) == 0);
}

TEST_CASE("concurrent reservations never push the total over the limit", "[engine][budget]") {
    MemoryBudget budget(10'000, 2);
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t)
        threads.emplace_back([&budget, t] {
            for (int i = 0; i < 20'000; ++i) {
                std::uint64_t bytes = static_cast<std::uint64_t>(1 + (i * 7 + t) % 900);
                if (budget.tryReserve(bytes, ReservePriority::Work, static_cast<std::size_t>(t % 2)))
                    budget.release(bytes, static_cast<std::size_t>(t % 2), MemoryClass::Work);
            }
        });
    for (auto& t : threads) t.join();
    CHECK(budget.used() == 0);
    CHECK(budget.peak() <= 10'000);
}

TEST_CASE("a process's memory: 7/8 accounted for data, sources pausing at half of that, buffers "
          "spilling above 80 %, and the rest kept for the process",
          "[engine][budget]") {
    const std::uint64_t memory = (std::uint64_t{1} << 30) + 5;  // not a multiple of 8
    const ProcessMemory shares = MemoryBudget::forProcess(memory);
    CHECK(shares.accountedBytes == MemoryBudget::accountedFor(memory));
    CHECK(shares.accountedBytes + shares.keptBytes == memory);
    CHECK(shares.keptBytes == memory / 8);
    MemoryBudget budget(shares.accountedBytes, 1);
    CHECK(shares.sourcePauseBytes == budget.ceiling(ReservePriority::Source));
    CHECK(shares.bufferSpillBytes == budget.ceiling(ReservePriority::Buffer));
    CHECK(shares.sourcePauseBytes == shares.accountedBytes / 2);
}

TEST_CASE("bytes are counted by the class they were reserved as, through splits, shrinks, "
          "moves and retags, and the classes add up to the total",
          "[engine][budget]") {
    MemoryBudget budget(1000, 2);
    auto sumOfClasses = [&] {
        std::uint64_t sum = 0;
        for (std::size_t c = 0; c < kMemoryClasses; ++c) sum += budget.usedAs(MemoryClass(c));
        return sum;
    };
    Reservation source = Reservation::tryMake(budget, 100, ReservePriority::Source, 0);
    Reservation buffer = Reservation::tryMake(budget, 200, ReservePriority::Buffer, 1);
    Reservation work = Reservation::tryMake(budget, 300, ReservePriority::Work, 0);
    Reservation kept = Reservation::overdraft(budget, 900, 1);  // past the limit
    CHECK(budget.usedAs(MemoryClass::Source) == 100);
    CHECK(budget.usedAs(MemoryClass::Buffer) == 200);
    CHECK(budget.usedAs(MemoryClass::Work) == 300);
    CHECK(budget.usedAs(MemoryClass::Bookkeeping) == 900);
    CHECK(sumOfClasses() == budget.used());

    Reservation part = work.split(120);  // a job's output handed on stays Work
    part.retag(1);
    CHECK(part.reservedAs() == MemoryClass::Work);
    source.shrinkTo(40);
    Reservation moved = std::move(buffer);
    CHECK(budget.usedAs(MemoryClass::Source) == 40);
    CHECK(budget.usedAs(MemoryClass::Buffer) == 200);
    CHECK(budget.usedAs(MemoryClass::Work) == 300);
    CHECK(sumOfClasses() == budget.used());

    work.reset();
    kept.shrinkTo(100);
    CHECK(budget.usedAs(MemoryClass::Work) == 120);
    CHECK(budget.usedAs(MemoryClass::Bookkeeping) == 100);
    CHECK(sumOfClasses() == budget.used());
    part.reset();
    source.reset();
    moved.reset();
    kept.reset();
    CHECK(sumOfClasses() == 0);
    CHECK(budget.used() == 0);
    CHECK(std::string(memoryClassName(MemoryClass::Bookkeeping)) == "bookkeeping");
}
