/// @file
/// @brief Spill files: zstd-compressed, checksummed blocks of serialized payloads, appended to
/// segment files in a directory and read back by reference. A block that fails its checksum is
/// reported (as SpillCorruption), never trusted.
///
/// Test hook: RANGEFLOW_FAULT_CORRUPT_SPILL=N flips one byte of the Nth block the process appends
/// (1-based, over all SpillFiles, once per process) right after writing it, so tests can corrupt
/// a spill block of a real run.
///
/// Block layout (all integers little-endian):
///   offset 0   u32 magic "RFSB"      offset 4   u32 format version (1)
///   offset 8   u32 kind length K     offset 12  K bytes kind name (K <= 64)
///   then       u32 stream, u64 seq, u64 raw size, u64 compressed size C
///   then       C bytes zstd frame (with zstd's own content checksum)
///   then       u32 CRC-32C of every preceding byte of the block
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

namespace rf {

/// Longest kind name a block can carry, in bytes.
inline constexpr std::size_t kSpillMaxKindBytes = 64;

/// The largest serialized chunk the engine stores, in a spill block or a checkpoint's chunk
/// record: 1 GiB, far above any chunk an operator emits (tiles and shards of a few MiB, a
/// voxel's mesh of tens). Writers refuse a larger chunk with an error naming it; readers refuse
/// a record that declares more before they allocate anything, so a corrupt or crafted file
/// cannot make the engine ask for more than this, nor more than the room its caller names (the
/// memory budget): zstd's own bound would let a 16 KiB frame ask for 512 MiB.
inline constexpr std::uint64_t kMaxStoredChunkBytes = 1ull << 30;
/// A zstd block holds at most 128 KiB and takes at least 4 bytes (3-byte header + 1 RLE byte),
/// so a frame of Z bytes never decodes to more than Z × this + kZstdBlockBytes.
inline constexpr std::uint64_t kZstdMaxExpansion = (128u << 10) / 4;
inline constexpr std::uint64_t kZstdBlockBytes = 128u << 10;

/// Where a block lives. Small and copyable; valid while its SpillFile lives and until released.
struct SpillBlockRef {
    std::uint32_t segment = 0;
    std::uint64_t offset = 0;     ///< of the block's first byte in its segment file
    std::uint64_t blockBytes = 0; ///< whole block on disk
    std::uint64_t rawBytes = 0;   ///< the payload's serialized size
};

/// A block read back: what was appended.
struct SpillBlock {
    std::string kind;
    std::uint32_t stream = 0;
    std::uint64_t seq = 0;
    std::vector<std::byte> raw;
};

/// Checks and decompresses one block's bytes, as SpillFile::read() does after reading them:
/// `expectedRawBytes` is what its ref says, `path` and `offset` where the block lies (for
/// messages). Memory: the block plus expectedRawBytes (a block's own size fields are checked
/// against it and against blockBytes before anything is allocated).
/// @throw SpillCorruption as SpillFile::read().
SpillBlock decodeSpillBlock(const unsigned char* block, std::size_t blockBytes,
                            std::uint64_t expectedRawBytes, const std::filesystem::path& path,
                            std::uint64_t offset);

/// One spill area (e.g. one edge's queue). Thread-safe: append, read and release may be called
/// from several threads at once (compression and decompression run outside the lock; writes are
/// serialized). A ref must not be read or released after it has been released.
class SpillFile {
public:
    /// Segment files are `dir/stem.NNNNNN.spill`; a new segment starts once the current one holds
    /// `segmentBytes` (so a segment exceeds it by at most one block). `dir` is created if missing
    /// when the first segment is. Nothing is written until the first append.
    /// @param zstdLevel ZSTD_minCLevel()..ZSTD_maxCLevel() (1 = fast).
    /// @throw std::invalid_argument if zstdLevel is out of range.
    SpillFile(std::filesystem::path dir, std::string stem,
              std::uint64_t segmentBytes = 256ull << 20, int zstdLevel = 1);
    /// Deletes every segment file it created that still exists.
    ~SpillFile();
    SpillFile(const SpillFile&) = delete;
    SpillFile& operator=(const SpillFile&) = delete;

    /// Compresses and writes one block at the end of the current segment. @throw RuntimeError
    /// naming the file, the bytes and the offset when the write fails (e.g. disk full); the segment
    /// is truncated back, so nothing partial is left on disk or referenced.
    /// @throw std::invalid_argument if `kind` is longer than kSpillMaxKindBytes.
    SpillBlockRef append(std::string_view kind, std::uint32_t stream, std::uint64_t seq,
                         const std::vector<std::byte>& raw);
    /// The most memory append() takes for its block (header, zstd bound, CRC) besides `raw`.
    static std::uint64_t blockBound(std::string_view kind, std::uint64_t rawBytes);

    /// Reads and verifies one block. @throw SpillCorruption "FILE: offset N: ..." on a checksum
    /// mismatch, a bad header, a short read or a zstd error (FILE is the segment path, N the
    /// absolute offset of the bad field). @throw std::logic_error for a ref this file never made
    /// or one already released.
    SpillBlock read(const SpillBlockRef& ref) const;

    /// The block will not be read again; a segment whose blocks are all released (and that is not
    /// being appended to) is deleted, and the append segment is emptied, so disk use follows what
    /// is still queued. @throw std::logic_error if the ref was already released.
    void release(const SpillBlockRef& ref);

    std::uint64_t bytesWritten() const;    ///< on-disk bytes appended so far (cumulative)
    std::uint64_t rawBytesWritten() const; ///< serialized bytes appended so far (cumulative)
    std::uint64_t bytesRead() const;       ///< on-disk bytes read back so far (cumulative)
    std::uint64_t bytesOnDisk() const;     ///< current size of live segments
    std::filesystem::path segmentPath(std::uint32_t segment) const;

private:
    struct Segment;
    Segment& appendSegment(); ///< the segment to append to, started if needed (mMutex held)
    void deleteSegment(Segment& segment); ///< (mMutex held)

    std::filesystem::path mDir;
    std::string mStem;
    std::uint64_t mSegmentBytes;
    int mZstdLevel;
    mutable std::mutex mMutex;
    std::vector<std::unique_ptr<Segment>> mSegments; ///< index = segment number
    std::uint64_t mBytesWritten = 0, mRawBytesWritten = 0;
    mutable std::uint64_t mBytesRead = 0;
};

/// CRC-32C (Castagnoli) of a byte range, continuing from `crc` (0 to start), so
/// crc32c(b, nb, crc32c(a, na)) is the CRC of a followed by b.
/// Uses the CPU's crc32 instruction where there is one (SSE 4.2), else crc32cPortable.
std::uint32_t crc32c(const void* data, std::size_t size, std::uint32_t crc = 0);
/// The same CRC from tables, on any CPU (what crc32c falls back to; tests compare the two).
std::uint32_t crc32cPortable(const void* data, std::size_t size, std::uint32_t crc = 0);
/// The CRC-32C of A followed by B, from crc32c(A), crc32c(B) and B's size alone (zlib's
/// crc32_combine for the Castagnoli polynomial; O(log sizeB), no byte read): so a file's CRC is
/// known from the CRCs of parts written apart, e.g. bytes copied in from another file.
std::uint32_t crc32cCombine(std::uint32_t crcA, std::uint32_t crcB, std::uint64_t sizeB);

} // namespace rf
