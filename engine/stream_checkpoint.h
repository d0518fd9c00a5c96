/// @file
/// @brief Checkpoints: what one node sent for one unit of work (a scan and every sub-stream it
/// made there, or one gathered stream), persisted in the work directory so that a rerun replays it
/// to the nodes below instead of recomputing everything above.
///
/// File layout (all integers little-endian), a sequence of records:
///   file header   "RFCK" u32 format version (4; versions 2, without an index, and 3, with one
///                 index record of every stream, are read)
///   each record   u8 type, u32 body length L, L bytes body, u32 CRC-32C of type+length+body
///     type 'S' (a stream)  u32 stream index (0, 1, 2... in order of first appearance), str name
///                          (relative: "" = the unit's own stream, else the sub-stream's name),
///                          u32 output port (0 for the own stream), u64 expectedChunks, u64 expectedPoints, str header kind ("" = none),
///                          u64 header size H, H bytes header serialization
///     type 'C' (a chunk)   u32 stream index (declared by an earlier 'S'), str payload kind,
///                          u64 raw size, u64 compressed size Z, Z bytes zstd frame
///     type 'K' (an index bucket) u32 bucket, u64 stream count, then per stream of that bucket in
///                          index order: u32 stream index, u32 port, str name, u64 offset of its
///                          'S' record, u64 chunk count C, C × u64 offsets of its 'C' records in
///                          order. One per non-empty bucket, in bucket order, after the last 'C'.
///     type 'X' (the index) u64 stream count, u32 bucket count B, u64 count M of 'K' records, then
///                          M × (u32 bucket, u64 offset of its 'K' record), in bucket order. Right
///                          before 'E'. (Version 3: u64 stream count, then per stream in index
///                          order its entry as in 'K' without the stream index; no 'K' records.)
///     type 'E' (the end)   u64 stream count, u64 chunk count, u64 offset of the 'X' record: the
///                          file is complete
///   (str = u32 length + bytes.) Nothing may follow the 'E' record, which has a fixed size, so
///   the index is found from the file's end.
///
/// The index makes a checkpoint a shard store: a gathering node below reads one sub-stream (one
/// (scan, voxel) shard) with a few preads, without reading the scan's other shards, and a later
/// process that shares the work directory can do the same from the journal's record alone. A
/// stream's bucket is that of the group it joins when gathered by name (shard_bucket.h), so a
/// part that runs some of the groups reads the index entries of its buckets only.
/// The writer writes to a temporary name beside the final one, fsyncs, renames and fsyncs the
/// directory (engine/atomic_file.h), so a checkpoint under its final name is always complete.
#pragma once

#include "engine/chunk.h"
#include "engine/operator.h"
#include "engine/spill.h"

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace rf {

/// Where one stream's records are in a checkpoint.
struct CheckpointStreamIndex {
    std::uint32_t streamIndex = 0;            ///< the order it was declared in
    std::uint32_t port = 0;
    std::string relativeName;                 ///< "" = the unit's own stream
    std::uint64_t streamRecord = 0;           ///< offset of its 'S' record
    std::vector<std::uint64_t> chunkRecords;  ///< offsets of its 'C' records, in order
};
/// A checkpoint's streams (all of them, or those of some buckets) in stream index order.
using CheckpointIndex = std::vector<CheckpointStreamIndex>;
/// Which index buckets (shard_bucket.h) a reader wants.
using WantsBucket = std::function<bool(std::uint32_t bucket)>;
/// Told the bytes a reader's or writer's own buffers hold (a record's body, its compressed and
/// serialized forms, the read window, the zstd context) each time that total changes, and before
/// the bytes are used, so that a caller can account them (engine/held_bytes.h). Whatever is held
/// is given back when the reader or writer is destroyed, which destroys the sink.
using BufferBytesSink = std::function<void(std::uint64_t bytes)>;

/// Writes one checkpoint. Not thread-safe: one writer per unit, used by one job at a time.
class CheckpointWriter {
public:
    /// Creates the temporary file beside `finalPath` (its directory is created if missing).
    /// @param zstdLevel ZSTD_minCLevel()..ZSTD_maxCLevel() (1 = fast).
    /// @throw RuntimeError naming the path on an I/O error. @throw std::invalid_argument if
    /// zstdLevel is out of range. @param heldBytes told what the writer's buffers hold: up to
    /// 48 KiB of records not yet written between chunks, and while a chunk is appended also its
    /// serialization, its compressed bound and a zstd context (appendScratchBytes()).
    explicit CheckpointWriter(std::filesystem::path finalPath, int zstdLevel = 1,
                              BufferBytesSink heldBytes = {});
    /// Removes the temporary file unless commit() succeeded.
    ~CheckpointWriter();
    CheckpointWriter(const CheckpointWriter&) = delete;
    CheckpointWriter& operator=(const CheckpointWriter&) = delete;

    /// Declares a stream: `relativeName` "" for the unit's own stream, else the sub-stream's
    /// name, sent on output `port`; those and the header, expectedChunks and expectedPoints of
    /// `info` are kept (info.name, id and the rest are not: the reader gives name = relativeName).
    /// @return its index for append(). @throw std::logic_error if (port, name) was declared
    /// already or after commit(). @throw RuntimeError as append() when a buffered write fails.
    std::uint32_t declareStream(const std::string& relativeName, const StreamInfo& info,
                                std::uint32_t port = 0);
    /// Appends one chunk of a declared stream. @throw RuntimeError naming the path, the offset
    /// and the bytes wanted on a write error (e.g. disk full); also for a payload whose
    /// compressed record would exceed the format's u32 record length. @throw std::logic_error for
    /// an undeclared index, a null payload or a call after commit(). Writes are buffered (16 KiB,
    /// and a chunk's record), so an error may surface on a later call or in commit().
    void append(std::uint32_t streamIndex, const Payload& payload);
    /// The most append() holds at once for a payload of `payloadBytes` (Payload::bytes()) besides
    /// the payload: its serialization, its compressed bound, a zstd context and the records not
    /// yet written. What a caller reserves before appending, so that nothing is taken while it
    /// runs.
    static std::uint64_t appendScratchBytes(std::uint64_t payloadBytes, int zstdLevel = 1);
    /// Writes the end record, fsyncs, renames to the final path and fsyncs the directory.
    /// @return the final file's size. @throw RuntimeError on an I/O error (nothing is then left
    /// under the final name). @throw std::logic_error if called twice or after a failed write.
    std::uint64_t commit();

    const std::filesystem::path& finalPath() const { return mFinalPath; }
    std::uint64_t chunkCount() const { return mChunks; }
    /// Where each stream's records are (what the index record holds): 8 bytes per chunk and a
    /// name per stream, kept by the writer for as long as it lives.
    const CheckpointIndex& index() const;

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
    std::filesystem::path mFinalPath;
    std::uint64_t mChunks = 0;
};

/// One record read back.
struct CheckpointItem {
    enum class Type { Stream, Chunk };
    Type type = Type::Stream;
    std::uint32_t streamIndex = 0;
    /// Stream records: the relative name and the StreamInfo (name = the relative name, header
    /// decoded, expected counts; id 0, no source identity).
    std::string relativeName;
    std::uint32_t port = 0;  ///< stream records: the output port it is sent on
    StreamInfo info;
    /// Chunk records: the payload, decoded.
    PayloadPtr payload;
};

/// Reads a checkpoint front to back, verifying every record. Not thread-safe.
class CheckpointReader {
public:
    /// Opens the file and checks its header. @param maxChunkBytes the largest raw size a chunk
    /// record may declare, at most kMaxStoredChunkBytes (spill.h): the room the caller's memory
    /// budget has for it. A record declaring more is refused before anything is allocated.
    /// @throw RuntimeError "PATH: offset N: ..." when it is missing, not a checkpoint or of
    /// another format version. @param heldBytes told what the reader's buffers hold: while a chunk
    /// is read its record body and its serialization (the decoded payload is the caller's), and
    /// a few KiB between records.
    CheckpointReader(std::filesystem::path path, const PayloadCodecs& codecs,
                     std::uint64_t maxChunkBytes = kMaxStoredChunkBytes,
                     BufferBytesSink heldBytes = {});
    ~CheckpointReader();
    CheckpointReader(const CheckpointReader&) = delete;
    /// The most reading one chunk of `chunkBytes` (its raw size, at most) holds at once besides
    /// the decoded payload: the record body, the serialization and a zstd context.
    static std::uint64_t readScratchBytes(std::uint64_t chunkBytes);
    CheckpointReader& operator=(const CheckpointReader&) = delete;

    /// The next stream or chunk record; nullopt after the end record (having checked its counts
    /// and that nothing follows it).
    /// @throw RuntimeError "PATH: offset N: ..." (N = the offset of the bad record) on a CRC
    /// mismatch, a truncated file, an unknown record type, a chunk of an undeclared stream, a
    /// chunk whose raw size is above maxChunkBytes or above what its frame can hold, a stream or
    /// chunk record longer than a chunk of maxChunkBytes can be written as (checked before its
    /// body is read), a
    /// zstd or payload decoding error, counts that disagree with the end record, or bytes after it.
    std::optional<CheckpointItem> next();

    /// Random access (version 3 and later), independent of next(): every stream's index entry
    /// (entry i is stream i), found from the end record, with every offset checked to lie within
    /// the file's records.
    /// @throw RuntimeError "PATH: offset N: ..." for a version-2 file (no index), a missing or
    /// corrupted end, index or bucket record, or streams the buckets miss or list twice.
    CheckpointIndex readIndex();
    /// The index entries of the streams whose group (groupNameOf their name) is in a bucket that
    /// `wants` takes, in stream index order. From a version-4 file only those buckets' records
    /// are read (those less than 256 bytes apart in one read); from a version-3 file all of it.
    /// @throw RuntimeError as readIndex(), also for an entry filed under another bucket.
    CheckpointIndex readIndex(const WantsBucket& wants);
    /// The stream record at `offset`, which must declare stream `streamIndex`.
    /// @throw RuntimeError "PATH: offset N: ..." if it is not such a record, or as next().
    CheckpointItem readStreamAt(std::uint64_t offset, std::uint32_t streamIndex);
    /// The chunk record at `offset`, which must belong to stream `streamIndex`, decoded.
    /// @throw RuntimeError "PATH: offset N: ..." if it is not such a record, or as next().
    PayloadPtr readChunkAt(std::uint64_t offset, std::uint32_t streamIndex);

    const std::filesystem::path& path() const { return mPath; }
    /// Bytes of the file consumed so far by next() (for metrics).
    std::uint64_t bytesRead() const;
    /// Bytes read from the file so far by every call (the index's share, for metrics).
    std::uint64_t bytesFetched() const;

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
    std::filesystem::path mPath;
};

} // namespace rf
