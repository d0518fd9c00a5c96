/// @file
/// @brief Lock-free accounting: a CAS loop on the total keeps it under the limit under contention.
#include "engine/memory_budget.h"

#include <algorithm>
#include <cassert>
#include <stdexcept>

namespace rf {

MemoryBudget::MemoryBudget(std::uint64_t limitBytes, std::size_t tags)
    : mLimit(limitBytes), mTags(new TagCounters[std::max<std::size_t>(tags, 1)]),
      mTagCount(std::max<std::size_t>(tags, 1)) {}

const char* memoryClassName(MemoryClass c) {
    switch (c) {
    case MemoryClass::Source: return "source";
    case MemoryClass::Buffer: return "buffer";
    case MemoryClass::Work: return "work";
    case MemoryClass::Bookkeeping: return "bookkeeping";
    }
    return "work";
}

std::uint64_t MemoryBudget::shareOf(std::uint64_t limitBytes, ReservePriority priority) {
    switch (priority) {
    case ReservePriority::Source: return static_cast<std::uint64_t>(double(limitBytes) * kSourceFraction);
    case ReservePriority::Buffer: return static_cast<std::uint64_t>(double(limitBytes) * kBufferFraction);
    case ReservePriority::Work: return limitBytes - bookkeepingRoom(limitBytes);
    }
    return limitBytes;
}

ProcessMemory MemoryBudget::forProcess(std::uint64_t memoryBytes) {
    ProcessMemory memory;
    memory.accountedBytes = accountedFor(memoryBytes);
    memory.sourcePauseBytes = shareOf(memory.accountedBytes, ReservePriority::Source);
    memory.bufferSpillBytes = shareOf(memory.accountedBytes, ReservePriority::Buffer);
    memory.keptBytes = memoryBytes - memory.accountedBytes;
    return memory;
}

static void raisePeak(std::atomic<std::uint64_t>& peak, std::uint64_t value) {
    std::uint64_t old = peak.load(std::memory_order_relaxed);
    while (value > old && !peak.compare_exchange_weak(old, value, std::memory_order_relaxed)) {
    }
}

bool MemoryBudget::tryReserve(std::uint64_t bytes, ReservePriority priority, std::size_t tag) {
    const std::uint64_t cap = ceiling(priority);
    std::uint64_t old = mUsed.load(std::memory_order_relaxed);
    do {
        if (old + bytes > cap) return false;
    } while (!mUsed.compare_exchange_weak(old, old + bytes, std::memory_order_relaxed));
    raisePeak(mPeak, old + bytes);
    mClasses[static_cast<std::size_t>(classOf(priority))].fetch_add(bytes, std::memory_order_relaxed);
    auto& t = mTags[tag % mTagCount];
    raisePeak(t.peak, t.used.fetch_add(bytes, std::memory_order_relaxed) + bytes);
    return true;
}

void MemoryBudget::reserveOverdraft(std::uint64_t bytes, std::size_t tag) {
    raisePeak(mPeak, mUsed.fetch_add(bytes, std::memory_order_relaxed) + bytes);
    mClasses[static_cast<std::size_t>(MemoryClass::Bookkeeping)].fetch_add(
        bytes, std::memory_order_relaxed);
    auto& t = mTags[tag % mTagCount];
    raisePeak(t.peak, t.used.fetch_add(bytes, std::memory_order_relaxed) + bytes);
}

void MemoryBudget::release(std::uint64_t bytes, std::size_t tag, MemoryClass reservedAs) {
    assert(mUsed.load() >= bytes);
    mUsed.fetch_sub(bytes, std::memory_order_relaxed);
    mClasses[static_cast<std::size_t>(reservedAs)].fetch_sub(bytes, std::memory_order_relaxed);
    mTags[tag % mTagCount].used.fetch_sub(bytes, std::memory_order_relaxed);
}

void MemoryBudget::retag(std::uint64_t bytes, std::size_t from, std::size_t to) {
    if (from % mTagCount == to % mTagCount) return;
    mTags[from % mTagCount].used.fetch_sub(bytes, std::memory_order_relaxed);
    auto& t = mTags[to % mTagCount];
    raisePeak(t.peak, t.used.fetch_add(bytes, std::memory_order_relaxed) + bytes);
}

std::uint64_t MemoryBudget::peakOf(std::size_t tag) const {
    return mTags[tag % mTagCount].peak.load(std::memory_order_relaxed);
}
std::uint64_t MemoryBudget::usedBy(std::size_t tag) const {
    return mTags[tag % mTagCount].used.load(std::memory_order_relaxed);
}

Reservation Reservation::tryMake(MemoryBudget& budget, std::uint64_t bytes,
                                 ReservePriority priority, std::size_t tag) {
    if (!budget.tryReserve(bytes, priority, tag)) return {};
    return Reservation(budget, bytes, tag, classOf(priority));
}

Reservation Reservation::overdraft(MemoryBudget& budget, std::uint64_t bytes, std::size_t tag) {
    budget.reserveOverdraft(bytes, tag);
    return Reservation(budget, bytes, tag, MemoryClass::Bookkeeping);
}

Reservation& Reservation::operator=(Reservation&& other) noexcept {
    if (this != &other) {
        reset();
        mBudget = other.mBudget;
        mBytes = other.mBytes;
        mTag = other.mTag;
        mClass = other.mClass;
        other.mBudget = nullptr;
        other.mBytes = 0;
    }
    return *this;
}

void Reservation::shrinkTo(std::uint64_t keep) {
    if (!mBudget || keep >= mBytes) return;
    mBudget->release(mBytes - keep, mTag, mClass);
    mBytes = keep;
}

Reservation Reservation::split(std::uint64_t bytes) {
    if (!mBudget) return {};
    bytes = std::min(bytes, mBytes);
    mBytes -= bytes;
    return Reservation(*mBudget, bytes, mTag, mClass);
}

void Reservation::absorb(Reservation&& other) {
    if (!other.mBudget) return;
    if (other.mBudget != mBudget || other.mTag != mTag || other.mClass != mClass)
        throw std::logic_error("Reservation::absorb: another budget, tag or class");
    mBytes += other.mBytes;
    other.mBudget = nullptr;
    other.mBytes = 0;
}

void Reservation::retag(std::size_t tag) {
    if (mBudget && mBytes) mBudget->retag(mBytes, mTag, tag);
    mTag = tag;
}

void Reservation::reset() {
    if (mBudget && mBytes) mBudget->release(mBytes, mTag, mClass);
    mBudget = nullptr;
    mBytes = 0;
}

} // namespace rf
