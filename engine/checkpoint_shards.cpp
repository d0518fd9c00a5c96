/// @file
/// @brief CheckpointShards: groups sorted by member name when they are taken; members read back
/// from their checkpoints, which are deleted when they cannot be.
#include "engine/checkpoint_shards.h"

#include "engine/errors.h"
#include "engine/held_bytes.h"

#include <algorithm>
#include <system_error>

namespace rf {

namespace {

/// Never trusted again: without the file the rerun recomputes the unit.
[[noreturn]] void dropCorrupt(const std::filesystem::path& path, const RuntimeError& e) {
    std::error_code ec;
    std::filesystem::remove(path, ec);
    throw SpillCorruption(std::string(e.what()) + " (the checkpoint was deleted, so running "
                          "again recomputes what it held)");
}

} // namespace

CheckpointIndex readShardIndex(const std::filesystem::path& path, const PayloadCodecs& codecs,
                               const WantsBucket& wants, std::uint64_t& bytesRead) {
    try {
        CheckpointReader reader(path, codecs);
        CheckpointIndex index = wants ? reader.readIndex(wants) : reader.readIndex();
        bytesRead = reader.bytesFetched();
        return index;
    } catch (const RuntimeError& e) {
        dropCorrupt(path, e);
    }
}

std::map<std::string, StoredGroup> CheckpointShards::takeGroups() {
    std::map<std::string, StoredGroup> groups;
    groups.swap(mGroups);
    for (auto& [name, members] : groups)
        std::sort(members.begin(), members.end(), [&](const StoredShard& a, const StoredShard& b) {
            return memberName(a) < memberName(b);
        });
    return groups;
}

std::vector<PayloadPtr> CheckpointShards::readHeaders(const StoredGroup& members,
                                                      const PayloadCodecs& codecs) const {
    std::vector<PayloadPtr> headers;
    headers.reserve(members.size());
    for (const StoredShard& shard : members) {
        const ShardSegment& seg = segment(shard.segment);
        try {
            CheckpointReader reader(seg.path, codecs, kMaxStoredChunkBytes,
                                    HeldBytes::sinkIn(*mBudget, mTag));
            headers.push_back(reader.readStreamAt(shard.streamRecord, shard.stream).info.header);
        } catch (const RuntimeError& e) {
            dropCorrupt(seg.path, e);
        }
    }
    return headers;
}

PayloadPtr CheckpointShards::readChunk(const StoredShard& shard, std::size_t chunk,
                                       std::unique_ptr<CheckpointReader>& reader,
                                       std::shared_ptr<HeldBytes>& readerHeld,
                                       std::uint32_t& readerSegment, const PayloadCodecs& codecs,
                                       Reservation& room) const {
    const ShardSegment& seg = segment(shard.segment);
    try {
        if (!reader || readerSegment != shard.segment) {
            reader.reset();
            readerHeld = std::make_shared<HeldBytes>(*mBudget, mTag);
            reader = std::make_unique<CheckpointReader>(seg.path, codecs, mBudget->limit(),
                                                        HeldBytes::sinkOf(readerHeld));
            readerSegment = shard.segment;
        }
        const HeldBytesLoan loan(*readerHeld, room);
        return reader->readChunkAt(shard.chunkRecords[chunk], shard.stream);
    } catch (const RuntimeError& e) {
        reader.reset();
        readerHeld.reset();
        dropCorrupt(seg.path, e);
    }
}

} // namespace rf
