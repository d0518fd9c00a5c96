/// @file
/// @brief Fuzz target: a checkpoint file through CheckpointReader, front to back (next(), as a
/// replay reads it), by its index (readIndex(), readStreamAt(), readChunkAt(), as merge reads
/// a voxel's shards) and by some of its index's buckets (readIndex(wants), as a voxels part
/// reads its own; which buckets, from the input's size), with the payload codecs of the range-image and voxel kinds. Mutated bytes
/// seldom keep a record's CRC, so each input is read twice: as given, and with every record's
/// CRC recomputed, which lets the fuzzer reach the record bodies and the payload decoders.
#include "engine/errors.h"
#include "engine/spill.h"
#include "engine/stream_checkpoint.h"
#include "operators/formats/ply_format.h"
#include "operators/range_image/range_image.h"
#include "operators/voxels/voxel_shard.h"
#include "tests/fuzz/memory_file.h"

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <vector>

namespace {

const rf::PayloadCodecs& codecs() {
    static const rf::PayloadCodecs all = [] {
        using Bytes = std::span<const std::byte>;
        rf::PayloadCodecs c;
        c.add(rf::kScanInfoKind, [](Bytes b) { return rf::ScanInfo::decode(b); });
        c.add(rf::kImageTileKind, [](Bytes b) { return rf::ImageTile::decode(b); });
        c.add(rf::kVoxelInfoKind, [](Bytes b) { return rf::VoxelInfo::decode(b); });
        c.add(rf::kVoxelShardKind, [](Bytes b) { return rf::VoxelShard::decode(b); });
        c.add(rf::kPlyFaceRecordsKind, [](Bytes b) { return rf::PlyFaceRecords::decode(b); });
        return c;
    }();
    return all;
}

/// The input with each record's CRC made right, walking stream_checkpoint.h's layout: an
/// 8-byte file header, then records of u8 type, u32 length L, L bytes, u32 CRC-32C.
std::vector<std::uint8_t> withRecordCrcs(const std::uint8_t* data, std::size_t size) {
    std::vector<std::uint8_t> bytes(data, data + size);
    std::size_t at = 8;
    while (at + 5 <= bytes.size()) {
        std::uint32_t length = 0;
        for (int i = 0; i < 4; ++i) length |= std::uint32_t{bytes[at + 1 + std::size_t(i)]} << (8 * i);
        const std::size_t crcAt = at + 5 + length;
        if (crcAt + 4 > bytes.size()) break;
        const std::uint32_t crc = rf::crc32c(bytes.data() + at, 5 + length);
        for (int i = 0; i < 4; ++i) bytes[crcAt + std::size_t(i)] = std::uint8_t(crc >> (8 * i));
        at = crcAt + 4;
    }
    return bytes;
}

/// The room the harness gives a chunk, as the engine's budget would (CheckpointShards passes
/// its limit): under bench/fuzz.sh's -malloc_limit_mb=64, so a record that asks for more than
/// the reader allows is a finding, not a limit hit.
constexpr std::uint64_t kChunkRoomBytes = 16ull << 20;

void readCheckpoint(const std::uint8_t* data, std::size_t size) {
    const rf::fuzz::MemoryFile file(data, size);
    try {
        rf::CheckpointReader reader(file.path(), codecs(), kChunkRoomBytes);
        while (reader.next()) {
        }
    } catch (const rf::RuntimeError&) {
    }
    try {
        rf::CheckpointReader reader(file.path(), codecs(), kChunkRoomBytes);
        const rf::CheckpointIndex index = reader.readIndex();
        for (std::size_t s = 0; s < index.size(); ++s) {
            const auto stream = static_cast<std::uint32_t>(s);
            reader.readStreamAt(index[s].streamRecord, stream);
            for (const std::uint64_t chunk : index[s].chunkRecords) reader.readChunkAt(chunk, stream);
        }
    } catch (const rf::RuntimeError&) {
    }
    try {
        rf::CheckpointReader reader(file.path(), codecs(), kChunkRoomBytes);
        const std::uint32_t parts = 1 + static_cast<std::uint32_t>(size % 7);
        const std::uint32_t part = static_cast<std::uint32_t>(size / 7 % parts);
        const rf::CheckpointIndex some =
            reader.readIndex([&](std::uint32_t bucket) { return bucket % parts == part; });
        for (const rf::CheckpointStreamIndex& stream : some)
            reader.readStreamAt(stream.streamRecord, stream.streamIndex);
    } catch (const rf::RuntimeError&) {
    }
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    readCheckpoint(data, size);
    const std::vector<std::uint8_t> fixed = withRecordCrcs(data, size);
    readCheckpoint(fixed.data(), fixed.size());
    return 0;
}
