/// @file
/// @brief Spillable FIFOs: EdgeBuffer, the queue of chunks waiting for one (node, stream); and
/// SpillingHoldBuffer, the engine's HoldBuffer for operator state. Both keep each entry either in
/// memory (with its reservation) or on disk (a spill block), and hand entries out in order.
#pragma once

#include "engine/chunk.h"
#include "engine/memory_budget.h"
#include "engine/operator.h"
#include "engine/spill.h"

#include <atomic>
#include <deque>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

namespace rf {

/// Counters a buffer adds its spill traffic to (owned by the node's metrics).
struct SpillCounters {
    std::atomic<std::uint64_t> spilledBytes{0};     ///< on-disk bytes written
    std::atomic<std::uint64_t> spilledRawBytes{0};  ///< serialized bytes written
    std::atomic<std::uint64_t> spilledChunks{0};
    std::atomic<std::uint64_t> readBackBytes{0};    ///< on-disk bytes read back
};

/// One queued chunk. Exactly one of: in memory (payload set, memory valid), spilled (block set),
/// or being spilled (neither yet: a writer outside the scheduler lock will complete it).
struct QueuedChunk {
    std::uint32_t stream = 0;
    std::uint64_t seq = 0;
    std::uint64_t bytes = 0;   ///< payload bytes (known even while on disk)
    std::uint64_t points = 0;
    double enqueuedAt = 0;     ///< seconds on the run clock, for wait-time metrics
    /// Row-band geometry (RowBand payloads only; rows == 0 otherwise), known even on disk.
    std::int64_t firstRow = 0, gridRows = 0;
    int rows = 0;
    int pins = 0;              ///< running jobs that read this entry as halo context
    PayloadPtr payload;
    Reservation memory;
    std::optional<SpillBlockRef> block;

    bool isInMemory() const { return payload != nullptr; }
    bool isSpilled() const { return block.has_value(); }
    bool isReady() const { return isInMemory() || isSpilled(); }
};

/// The FIFO itself. Not thread-safe: the scheduler guards it with its lock. Its blocks go to a
/// spill file that many buffers may share (the engine gives every node one, so open descriptors
/// and segment files follow the bytes spilled, not the number of queues); a SpillFile writes
/// nothing until its first block, so queues that never spill never touch the disk.
class EdgeBuffer {
public:
    /// @param scratchBudget where writing or reading a block accounts its serialization and its
    /// compressed block while they exist, under `tag` (HeldBytes: the payload itself is the
    /// caller's); none: unaccounted.
    EdgeBuffer(std::shared_ptr<SpillFile> spill, SpillCounters& counters,
               MemoryBudget* scratchBudget = nullptr, std::size_t tag = 0);
    /// With a spill file of its own, `spillDir/stem.NNNNNN.spill`.
    EdgeBuffer(std::filesystem::path spillDir, std::string stem, SpillCounters& counters,
               MemoryBudget* scratchBudget = nullptr, std::size_t tag = 0);
    /// Gives back the blocks of entries still on disk, so a shared file can drop their segments.
    ~EdgeBuffer();
    EdgeBuffer(const EdgeBuffer&) = delete;
    EdgeBuffer& operator=(const EdgeBuffer&) = delete;

    void push(QueuedChunk entry) { mEntries.push_back(std::move(entry)); }
    bool isEmpty() const { return mEntries.empty(); }
    std::size_t size() const { return mEntries.size(); }
    QueuedChunk& front() { return mEntries.front(); }
    QueuedChunk& at(std::size_t i) { return mEntries[i]; }
    QueuedChunk popFront();

    /// The entry with this seq (for completing a spill that was written outside the lock).
    QueuedChunk* find(std::uint64_t seq);

    /// Spills the newest in-memory, unpinned entry right away (relief when memory is short),
    /// never one of the first `keepFront` entries (those the consumer needs next: spilling them
    /// would only make it read them back).
    /// @return bytes released, 0 if nothing could be spilled.
    std::uint64_t spillNewest(std::size_t keepFront = 0);
    /// Bytes of in-memory entries after the first `keepFront`.
    std::uint64_t spillableBytes(std::size_t keepFront) const;

    /// Writes a payload as a spill block of this buffer (thread-safe; call outside the lock).
    SpillBlockRef writeBlock(const Payload& payload, std::uint32_t stream, std::uint64_t seq);
    /// Whether a block read back is then given back to the spill file (the entry leaves the
    /// queue), or stays the entry's to be read again.
    enum class AfterRead { Release, Keep };
    /// Reads an entry's block back (thread-safe). Its scratch (readScratchBytes()) is covered by
    /// `room` first when given (lent, and given back). @throw SpillCorruption on a bad block.
    PayloadPtr readBlock(const SpillBlockRef& ref, const PayloadCodecs& codecs,
                         Reservation* room = nullptr, AfterRead after = AfterRead::Release);
    /// What reading `ref` back holds at once besides the payload: the block and its
    /// serialization.
    static std::uint64_t readScratchBytes(const SpillBlockRef& ref) {
        return ref.blockBytes + ref.rawBytes;
    }

private:
    SpillCounters& mCounters;
    std::shared_ptr<SpillFile> mSpill;
    MemoryBudget* mScratchBudget;
    std::size_t mScratchTag;
    std::deque<QueuedChunk> mEntries;
};

/// The HoldBuffer operators get from Context::makeHoldBuffer(). A push keeps the payload in
/// memory when the budget's buffer share allows and writes it to disk otherwise, so holding more
/// than the budget works (slowly) instead of failing. The engine may also spill held payloads
/// while the operator works (relief), so every method takes the buffer's own lock.
class SpillingHoldBuffer final : public HoldBuffer {
public:
    /// `onDestroy` runs first thing in the destructor (the engine forgets the buffer there).
    SpillingHoldBuffer(MemoryBudget& budget, std::size_t tag, const PayloadCodecs& codecs,
                       std::shared_ptr<SpillFile> spill, SpillCounters& counters,
                       std::function<void(SpillingHoldBuffer*)> onDestroy = {});
    /// With a spill file of its own, `spillDir/stem.NNNNNN.spill`.
    SpillingHoldBuffer(MemoryBudget& budget, std::size_t tag, const PayloadCodecs& codecs,
                       std::filesystem::path spillDir, std::string stem, SpillCounters& counters);
    ~SpillingHoldBuffer() override;

    void push(PayloadPtr payload) override;
    PayloadPtr pop() override;
    PayloadPtr read(std::size_t index) override;
    std::size_t size() const override;

    std::uint64_t inMemoryBytes() const;
    /// Relief: spills the newest held payload that is in memory. @return bytes released.
    std::uint64_t spillNewest();

private:
    MemoryBudget& mBudget;
    std::size_t mTag;
    const PayloadCodecs& mCodecs;
    mutable std::mutex mMutex;
    EdgeBuffer mBuffer;
    std::uint64_t mNextSeq = 0;
    std::function<void(SpillingHoldBuffer*)> mOnDestroy;
};

} // namespace rf
