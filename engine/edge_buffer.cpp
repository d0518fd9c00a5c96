/// @file
/// @brief Spillable FIFOs.
#include "engine/edge_buffer.h"

#include "engine/errors.h"
#include "engine/held_bytes.h"

#include <optional>

namespace rf {

EdgeBuffer::EdgeBuffer(std::shared_ptr<SpillFile> spill, SpillCounters& counters,
                       MemoryBudget* scratchBudget, std::size_t tag)
    : mCounters(counters), mSpill(std::move(spill)), mScratchBudget(scratchBudget),
      mScratchTag(tag) {}

EdgeBuffer::EdgeBuffer(std::filesystem::path spillDir, std::string stem, SpillCounters& counters,
                       MemoryBudget* scratchBudget, std::size_t tag)
    : EdgeBuffer(std::make_shared<SpillFile>(std::move(spillDir), std::move(stem)), counters,
                 scratchBudget, tag) {}

EdgeBuffer::~EdgeBuffer() {
    for (const QueuedChunk& entry : mEntries) {
        if (!entry.block) continue;
        try {
            mSpill->release(*entry.block);
        } catch (const std::exception&) {
            // Released already: nothing of it is left to give back.
        }
    }
}

QueuedChunk EdgeBuffer::popFront() {
    QueuedChunk entry = std::move(mEntries.front());
    mEntries.pop_front();
    return entry;
}

QueuedChunk* EdgeBuffer::find(std::uint64_t seq) {
    // Pending spills are near the back: they were just pushed.
    for (auto it = mEntries.rbegin(); it != mEntries.rend(); ++it)
        if (it->seq == seq) return &*it;
    return nullptr;
}

std::uint64_t EdgeBuffer::spillableBytes(std::size_t keepFront) const {
    std::uint64_t total = 0;
    for (std::size_t i = keepFront; i < mEntries.size(); ++i)
        if (mEntries[i].isInMemory() && mEntries[i].pins == 0) total += mEntries[i].bytes;
    return total;
}

std::uint64_t EdgeBuffer::spillNewest(std::size_t keepFront) {
    std::size_t index = mEntries.size();
    for (auto it = mEntries.rbegin(); it != mEntries.rend(); ++it) {
        --index;
        if (index < keepFront) break;
        if (!it->isInMemory() || it->pins > 0) continue;
        it->block = writeBlock(*it->payload, it->stream, it->seq);
        it->payload.reset();
        std::uint64_t freed = it->memory.bytes();
        it->memory.reset();
        return freed ? freed : 1;
    }
    return 0;
}

SpillBlockRef EdgeBuffer::writeBlock(const Payload& payload, std::uint32_t stream,
                                     std::uint64_t seq) {
    // The serialization and the compressed block exist at once, beside the payload.
    // Room for the serialization's own header beside the payload's bytes.
    const std::uint64_t rawBound = payload.bytes() + 256;
    std::optional<HeldBytes> scratch;
    if (mScratchBudget) {
        scratch.emplace(*mScratchBudget, mScratchTag);
        scratch->set(rawBound + SpillFile::blockBound(payload.kind(), rawBound));
    }
    std::vector<std::byte> raw;
    raw.reserve(rawBound);
    payload.serialize(raw);
    if (scratch) scratch->set(raw.capacity() + SpillFile::blockBound(payload.kind(), raw.size()));
    SpillBlockRef ref = mSpill->append(payload.kind(), stream, seq, raw);
    mCounters.spilledBytes += ref.blockBytes;
    mCounters.spilledRawBytes += ref.rawBytes;
    mCounters.spilledChunks += 1;
    return ref;
}

PayloadPtr EdgeBuffer::readBlock(const SpillBlockRef& ref, const PayloadCodecs& codecs,
                                 Reservation* room, AfterRead after) {
    // The block read and its serialization exist at once, until the payload is decoded.
    std::optional<HeldBytes> scratch;
    std::optional<HeldBytesLoan> loan;
    if (mScratchBudget) {
        scratch.emplace(*mScratchBudget, mScratchTag);
        // The block and its serialization are gone when this returns.
        if (room) loan.emplace(*scratch, *room, LoanEnd::ReleaseFigure);
        scratch->set(readScratchBytes(ref));
    }
    SpillBlock block = mSpill->read(ref);
    mCounters.readBackBytes += ref.blockBytes;
    if (after == AfterRead::Release) mSpill->release(ref);
    return codecs.decode(block.kind, block.raw);
}

SpillingHoldBuffer::SpillingHoldBuffer(MemoryBudget& budget, std::size_t tag,
                                       const PayloadCodecs& codecs, std::shared_ptr<SpillFile> spill,
                                       SpillCounters& counters,
                                       std::function<void(SpillingHoldBuffer*)> onDestroy)
    : mBudget(budget), mTag(tag), mCodecs(codecs), mBuffer(std::move(spill), counters, &budget, tag),
      mOnDestroy(std::move(onDestroy)) {}

SpillingHoldBuffer::SpillingHoldBuffer(MemoryBudget& budget, std::size_t tag,
                                       const PayloadCodecs& codecs, std::filesystem::path spillDir,
                                       std::string stem, SpillCounters& counters)
    : SpillingHoldBuffer(budget, tag, codecs,
                         std::make_shared<SpillFile>(std::move(spillDir), std::move(stem)),
                         counters) {}

SpillingHoldBuffer::~SpillingHoldBuffer() {
    if (mOnDestroy) mOnDestroy(this);
}

std::size_t SpillingHoldBuffer::size() const {
    std::lock_guard lock(mMutex);
    return mBuffer.size();
}

std::uint64_t SpillingHoldBuffer::inMemoryBytes() const {
    std::lock_guard lock(mMutex);
    return mBuffer.spillableBytes(0);
}

std::uint64_t SpillingHoldBuffer::spillNewest() {
    std::lock_guard lock(mMutex);
    return mBuffer.spillNewest();
}

void SpillingHoldBuffer::push(PayloadPtr payload) {
    std::lock_guard lock(mMutex);
    QueuedChunk entry;
    entry.seq = mNextSeq++;
    entry.bytes = payload->bytes();
    entry.memory = Reservation::tryMake(mBudget, entry.bytes, ReservePriority::Buffer, mTag);
    if (entry.memory.isValid()) {
        entry.payload = std::move(payload);
    } else {
        // Oldest entries are popped first, so the newest is the one to keep on disk.
        entry.block = mBuffer.writeBlock(*payload, 0, entry.seq);
    }
    mBuffer.push(std::move(entry));
}

PayloadPtr SpillingHoldBuffer::pop() {
    std::lock_guard lock(mMutex);
    if (mBuffer.isEmpty()) return nullptr;
    QueuedChunk entry = mBuffer.popFront();
    if (entry.isInMemory()) return std::move(entry.payload);
    return mBuffer.readBlock(*entry.block, mCodecs);
}

PayloadPtr SpillingHoldBuffer::read(std::size_t index) {
    std::unique_lock lock(mMutex);
    if (index >= mBuffer.size()) return nullptr;
    const QueuedChunk& entry = mBuffer.at(index);
    if (entry.isInMemory()) return entry.payload;
    if (!entry.isSpilled()) throw std::logic_error("hold buffer: an entry neither held nor spilled");
    // The block stays the entry's, and readBlock is thread-safe: the disk read need not hold
    // the lock (relief may spill other entries meanwhile). Only the owner pops, so the entry
    // and its block outlive the read.
    const SpillBlockRef block = *entry.block;
    lock.unlock();
    return mBuffer.readBlock(block, mCodecs, nullptr, EdgeBuffer::AfterRead::Keep);
}

} // namespace rf
