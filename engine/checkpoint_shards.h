/// @file
/// @brief The shards that wait for a gathering node, left where the checkpointing node above it
/// wrote them: in that node's unit checkpoints (one file per scan, with an index record; see
/// stream_checkpoint.h). The gathering node keeps only where each shard is, and reads a group's
/// shards back one chunk at a time when the group runs: so the (scan, voxel) shards of a 120-scan
/// job cost a few dozen bytes each while they wait, not a live stream with its queue, and their
/// data is written once (the checkpoint) instead of twice (the checkpoint and a spill).
///
/// The same layout serves separate processes sharing a work directory: a per-voxel job finds its
/// shards from the journal's records of the per-scan units (their checkpoint paths) and the
/// checkpoints' index records, without the process that wrote them.
#pragma once

#include "engine/held_bytes.h"
#include "engine/memory_budget.h"
#include "engine/stream_checkpoint.h"

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace rf {

/// One unit's checkpoint, as its shards refer to it.
struct ShardSegment {
    std::filesystem::path path;
    std::string unitName;  ///< the scan: members are named "<unitName>/<relativeName>"
    std::string unitKey;   ///< the unit's journal key ("" = not journaled), for group keys
    std::uint64_t maxChunkBytes = 0;  ///< the largest payload in it, for read reservations
};

/// The index entries of the checkpoint at `path` whose groups are in the buckets `wants` takes
/// (shard_bucket.h; every entry when it is empty): a per-group part reads its buckets' only.
/// @param bytesRead set to the bytes read from the file.
/// @throw SpillCorruption, having deleted the checkpoint (so running again recomputes what it
/// held), if it cannot be read.
CheckpointIndex readShardIndex(const std::filesystem::path& path, const PayloadCodecs& codecs,
                               const WantsBucket& wants, std::uint64_t& bytesRead);

/// One (unit, sub-stream): where its records are.
struct StoredShard {
    std::uint32_t segment = 0;  ///< index into CheckpointShards::segment()
    std::uint32_t stream = 0;   ///< its stream index in that checkpoint
    std::string relativeName;
    std::uint64_t streamRecord = 0;
    std::vector<std::uint64_t> chunkRecords;
};

/// A group's members, sorted by member name (never by arrival: that depends on timing).
using StoredGroup = std::vector<StoredShard>;

/// Not thread-safe (the scheduler's lock guards it).
class CheckpointShards {
public:
    /// What one waiting shard is accounted at, beyond 8 bytes per chunk: the entry, its name
    /// and the map node around it.
    static constexpr std::uint64_t kShardBytes = sizeof(StoredShard) + 64;

    /// @param budget where the shards' bookkeeping is reserved (as an overdraft: the engine
    /// cannot refuse it), under `tag` (the gathering node), until this object goes (the run's
    /// end: a group holds its members' entries until it closes); @param port the upstream
    /// output port the node takes.
    CheckpointShards(MemoryBudget& budget, std::size_t tag, std::size_t port)
        : mBudget(&budget), mTag(tag), mPort(port) {}

    /// Adds the sub-streams of `index` that leave on the node's port (the unit's own stream,
    /// which only fed sub-streams, is not a member). @param groupOf member name → group name.
    template <typename GroupOf>
    void add(ShardSegment segment, const CheckpointIndex& index, GroupOf&& groupOf) {
        const auto id = static_cast<std::uint32_t>(mSegments.size());
        std::uint64_t bytes = sizeof(ShardSegment) + segment.path.native().size() +
                              segment.unitName.size() + segment.unitKey.size();
        for (const CheckpointStreamIndex& stream : index) {
            if (stream.port != mPort || stream.relativeName.empty()) continue;
            std::string group = groupOf(segment.unitName + "/" + stream.relativeName);
            mGroups[std::move(group)].push_back({id, stream.streamIndex, stream.relativeName,
                                                 stream.streamRecord, stream.chunkRecords});
            bytes += kShardBytes + 8 * stream.chunkRecords.size();
        }
        mSegments.push_back(std::move(segment));
        mBookkeeping.push_back(Reservation::overdraft(*mBudget, bytes, mTag));
    }

    /// Every group, by name, its members sorted by member name; leaves none behind.
    std::map<std::string, StoredGroup> takeGroups();

    const ShardSegment& segment(std::uint32_t id) const { return mSegments.at(id); }
    std::string memberName(const StoredShard& shard) const {
        return mSegments.at(shard.segment).unitName + "/" + shard.relativeName;
    }
    std::size_t segmentCount() const { return mSegments.size(); }

    /// The headers of a stored group's members, in order, each read from its checkpoint (a
    /// group's are read when it opens: not kept while it waits).
    /// @throw SpillCorruption, having deleted the checkpoint (so running again recomputes what it
    /// held), if one cannot be read.
    std::vector<PayloadPtr> readHeaders(const StoredGroup& members,
                                        const PayloadCodecs& codecs) const;
    /// Chunk `chunk` of `shard`, read through `reader`: kept open from one chunk of a member to
    /// the next, opened again when `readerSegment` (the segment it reads) is another; what its
    /// buffers hold is accounted in `readerHeld` (made with it), which `room` (reserved for
    /// CheckpointReader::readScratchBytes() before the job ran) covers first, lent and given back.
    /// @throw SpillCorruption as readHeaders(); `reader` is closed then.
    PayloadPtr readChunk(const StoredShard& shard, std::size_t chunk,
                         std::unique_ptr<CheckpointReader>& reader,
                         std::shared_ptr<HeldBytes>& readerHeld, std::uint32_t& readerSegment,
                         const PayloadCodecs& codecs, Reservation& room) const;

private:
    MemoryBudget* mBudget;
    std::size_t mTag;
    std::size_t mPort;
    std::vector<ShardSegment> mSegments;
    std::map<std::string, StoredGroup> mGroups;
    std::vector<Reservation> mBookkeeping;
};

} // namespace rf
