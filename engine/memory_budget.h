/// @file
/// @brief The memory budget: every byte that grows with the data is reserved here first, so the
/// accounted total can never exceed the limit. Reservations are tagged with the node that holds
/// them, for per-node peaks in the metrics, and counted by the class they were reserved as, for
/// the timeline.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace rf {

/// How far a reservation may fill the budget. Buffered data (queues, held state) stops at a
/// fraction so that a job's working memory always finds room, and sources stop earlier still, so
/// the graph drains instead of filling up: that is the backpressure.
enum class ReservePriority {
    Source,  ///< new data entering the graph: up to kSourceFraction of the limit
    Buffer,  ///< data waiting in a queue or held by an operator: up to kBufferFraction
    Work,    ///< a job's input and output while it runs: up to the limit less the bookkeeping room
};

/// What accounted bytes were reserved as: a priority's share (ReservePriority, same order), or
/// the engine's bookkeeping, reserved past the limit (MemoryBudget::reserveOverdraft). A
/// reservation keeps its class for its life, even when its bytes change hands (a job's output
/// queued at its consumer stays Work), so the classes say what the budget let in, by which rule.
enum class MemoryClass : std::uint8_t { Source, Buffer, Work, Bookkeeping };
inline constexpr std::size_t kMemoryClasses = 4;
/// "source", "buffer", "work", "bookkeeping": the keys of timeline.json's class_bytes.
const char* memoryClassName(MemoryClass c);
inline constexpr MemoryClass classOf(ReservePriority priority) {
    return static_cast<MemoryClass>(priority);
}

/// What a process given --memory M works within, as `plan` and `run` tell the user: every figure
/// from MemoryBudget's rules, so nothing outside it computes a share.
struct ProcessMemory {
    std::uint64_t accountedBytes = 0;  ///< the budget for data (MemoryBudget::accountedFor)
    std::uint64_t sourcePauseBytes = 0;  ///< sources pause while more than this is accounted
    std::uint64_t bufferSpillBytes = 0;  ///< queued and held data beyond this goes to disk
    std::uint64_t keptBytes = 0;  ///< kept for the process itself: --memory minus accountedBytes
};

class MemoryBudget {
public:
    static constexpr double kSourceFraction = 0.5;
    static constexpr double kBufferFraction = 0.8;
    /// Input that waits for a gathering node (which starts only once everything above it has
    /// finished) stays in memory up to this share of the limit per node, and goes to disk beyond
    /// it, so that waiting data does not stall the sources.
    static constexpr double kGatherWaitFraction = 0.25;
    /// Jobs stop short of the limit by this share of it, which is left for what the engine
    /// cannot refuse once it is needed (MemoryBudget::reserveOverdraft: stream states, a
    /// writer's buffers a job had no room reserved for), so that those fit under the limit
    /// instead of going past it.
    static constexpr std::uint64_t bookkeepingRoom(std::uint64_t limitBytes) {
        return limitBytes / 32;
    }

    /// Bytes of --memory the engine accounts for data: 7/8 of it. The rest covers what is not
    /// data (code, thread stacks, compression contexts, allocator slack), so that a process
    /// given --memory M stays under a hard cap of M.
    static constexpr std::uint64_t accountedFor(std::uint64_t memoryBytes) {
        return memoryBytes - memoryBytes / 8;
    }
    /// What the process takes besides the accounted data, measured: peak RSS of an unchanged
    /// rerun, which holds no data, is 36 MiB (code, libraries, thread stacks, allocator). Below
    /// kSmallestHonestMemory the 1/8 reserve is smaller than that, so a process given --memory M
    /// may exceed M (at --memory 64MiB a small merge peaked at 90 MiB); the CLI warns.
    static constexpr std::uint64_t kProcessFootprintBytes = 40ull << 20;
    static constexpr std::uint64_t kSmallestHonestMemory = 8 * kProcessFootprintBytes;
    /// Bytes a priority may fill up to in a budget of `limitBytes`.
    static std::uint64_t shareOf(std::uint64_t limitBytes, ReservePriority priority);
    /// The budget and its shares for a process given `memoryBytes` (--memory).
    static ProcessMemory forProcess(std::uint64_t memoryBytes);

    /// @param limitBytes accounted bytes allowed; @param tags number of per-node tags.
    MemoryBudget(std::uint64_t limitBytes, std::size_t tags);

    /// Reserves `bytes` for `tag` if the total stays within the priority's share.
    /// @return false (and reserves nothing) otherwise. Thread-safe, lock-free.
    bool tryReserve(std::uint64_t bytes, ReservePriority priority, std::size_t tag);
    /// Gives back bytes reserved under `tag` as `reservedAs` (classOf(priority), or Bookkeeping
    /// for an overdraft).
    void release(std::uint64_t bytes, std::size_t tag, MemoryClass reservedAs);
    /// Reserves `bytes` for `tag` even past the limit: for the engine's own bookkeeping (stream
    /// states), which it cannot refuse. Going over stops every other reservation until enough is
    /// released or spilled, so data makes room for bookkeeping instead of the process growing
    /// unseen. Thread-safe, lock-free.
    void reserveOverdraft(std::uint64_t bytes, std::size_t tag);
    /// Moves bytes already reserved from one tag to another (the total does not change).
    void retag(std::uint64_t bytes, std::size_t from, std::size_t to);

    std::uint64_t limit() const { return mLimit; }
    std::uint64_t used() const { return mUsed.load(std::memory_order_relaxed); }
    std::uint64_t peak() const { return mPeak.load(std::memory_order_relaxed); }
    std::uint64_t peakOf(std::size_t tag) const;
    std::uint64_t usedBy(std::size_t tag) const;
    /// Bytes held now that were reserved as `c`. Each class is read on its own: while others
    /// reserve and release, the classes read one after the other may differ from used() by what
    /// moved in between; at rest they add up to it exactly.
    std::uint64_t usedAs(MemoryClass c) const {
        return mClasses[static_cast<std::size_t>(c)].load(std::memory_order_relaxed);
    }
    /// Bytes a priority may fill up to.
    std::uint64_t ceiling(ReservePriority priority) const { return shareOf(mLimit, priority); }
    /// Bytes of gathering input one node may keep in memory (kGatherWaitFraction).
    std::uint64_t gatherWaitCeiling() const {
        return static_cast<std::uint64_t>(double(mLimit) * kGatherWaitFraction);
    }

private:
    struct TagCounters {
        std::atomic<std::uint64_t> used{0}, peak{0};
    };
    std::uint64_t mLimit;
    std::atomic<std::uint64_t> mUsed{0}, mPeak{0};
    std::array<std::atomic<std::uint64_t>, kMemoryClasses> mClasses{};
    std::unique_ptr<TagCounters[]> mTags;
    std::size_t mTagCount;
};

/// RAII ownership of reserved bytes. Move-only; releases on destruction.
class Reservation {
public:
    Reservation() = default;
    /// Adopts bytes already reserved in `budget` under `tag` as `reservedAs`.
    Reservation(MemoryBudget& budget, std::uint64_t bytes, std::size_t tag, MemoryClass reservedAs)
        : mBudget(&budget), mBytes(bytes), mTag(tag), mClass(reservedAs) {}
    /// Tries to reserve; an empty (invalid) reservation when it does not fit.
    static Reservation tryMake(MemoryBudget& budget, std::uint64_t bytes, ReservePriority priority,
                               std::size_t tag);
    /// Always reserves (MemoryBudget::reserveOverdraft): engine bookkeeping only.
    static Reservation overdraft(MemoryBudget& budget, std::uint64_t bytes, std::size_t tag);
    ~Reservation() { reset(); }
    Reservation(Reservation&& other) noexcept { *this = std::move(other); }
    Reservation& operator=(Reservation&& other) noexcept;
    Reservation(const Reservation&) = delete;
    Reservation& operator=(const Reservation&) = delete;

    bool isValid() const { return mBudget != nullptr; }
    std::uint64_t bytes() const { return mBytes; }
    MemoryClass reservedAs() const { return mClass; }
    /// Gives back all but `keep` bytes (keep <= bytes()).
    void shrinkTo(std::uint64_t keep);
    /// Splits off `bytes` (<= bytes()) into a new reservation with the same tag.
    Reservation split(std::uint64_t bytes);
    /// Takes over `other`'s bytes, which must be of the same budget, tag and class.
    /// @throw std::logic_error otherwise.
    void absorb(Reservation&& other);
    void reset();
    /// Attributes these bytes to another tag from now on (e.g. a chunk handed to its consumer).
    void retag(std::size_t tag);

private:
    MemoryBudget* mBudget = nullptr;
    std::uint64_t mBytes = 0;
    std::size_t mTag = 0;
    MemoryClass mClass = MemoryClass::Work;
};

} // namespace rf
