/// @file
/// @brief CheckpointWriter (buffered records through an AtomicFile) and CheckpointReader
/// (record-by-record reads, every length checked against the file before it is trusted).
#include "engine/stream_checkpoint.h"

#include "engine/atomic_file.h"
#include "engine/errors.h"
#include "engine/params.h"
#include "engine/shard_bucket.h"
#include "engine/spill.h"

// For the context size estimates (exported by Debian's libzstd 1.5).
#define ZSTD_STATIC_LINKING_ONLY
#include <zstd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <new>
#include <set>
#include <stdexcept>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace rf {

namespace {

constexpr std::uint32_t kMagic = 0x4B434652; // the bytes "RFCK" read as a little-endian u32
// 2: stream records carry their output port. 3: an index record before the end record, whose
// body gives its offset, so that one stream's chunks can be read without reading the others.
// 4: the index filed in buckets by group, so that a part that runs some groups reads their
// entries alone.
constexpr std::uint32_t kFormatVersion = 4;
constexpr std::uint32_t kOldestReadableVersion = 2;
constexpr std::size_t kFileHeaderBytes = 8;
constexpr std::size_t kRecordPrefixBytes = 5; // type, body length
constexpr std::size_t kCrcBytes = 4;
constexpr std::size_t kEndBodyBytesV2 = 16;
constexpr std::size_t kEndBodyBytes = 24;
constexpr unsigned char kStreamRecord = 'S';
constexpr unsigned char kChunkRecord = 'C';
constexpr unsigned char kIndexRecord = 'X';
constexpr unsigned char kBucketRecord = 'K';
constexpr unsigned char kEndRecord = 'E';
// Small records collect up to this much before one write; a big chunk record is written as soon
// as it is complete, so the buffer never holds more than one compressed payload beyond this. Small,
// because a run keeps one writer per open unit, and what it holds is accounted.
constexpr std::size_t kFlushBytes = 16u << 10;
// Scratch buffers a chunk grew are given back after use, so that an idle writer or reader holds
// little between chunks: a run may hold a writer per open unit, and one reader per gathering
// group in progress.
constexpr std::size_t kKeepCapacityBytes = 32u << 10;
// Wanted bucket records less than this apart are read in one pread: the few records between
// cost less to copy than another system call, and more would read most of the index again when
// the part count is small.
constexpr std::uint64_t kCoalesceGapBytes = 256;
// The smallest 'K' entry (stream index, port, name length, record offset, chunk count) and
// directory entry (bucket, offset): no count a corrupted file gives can allocate more than its
// body.
constexpr std::uint64_t kBucketEntryBytes = 28;
constexpr std::uint64_t kDirectoryEntryBytes = 12;
// The most one coalesced read of bucket records takes into memory at once.
constexpr std::uint64_t kWindowBytes = 1u << 20;
// What a stream or chunk record holds besides a payload's bytes (names, kinds, counts), at most.
constexpr std::uint64_t kRecordNamesBytes = 64u << 10;

std::uint32_t load32(const unsigned char* p) {
    return std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 |
           std::uint32_t{p[3]} << 24;
}

std::uint64_t load64(const unsigned char* p) {
    return std::uint64_t{load32(p)} | std::uint64_t{load32(p + 4)} << 32;
}

void put32(std::vector<unsigned char>& out, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) out.push_back(static_cast<unsigned char>(v >> (8 * i)));
}

void put64(std::vector<unsigned char>& out, std::uint64_t v) {
    for (int i = 0; i < 8; ++i) out.push_back(static_cast<unsigned char>(v >> (8 * i)));
}

void putStr(std::vector<unsigned char>& out, const std::string& s) {
    put32(out, static_cast<std::uint32_t>(s.size()));
    out.insert(out.end(), s.begin(), s.end());
}

void store32(unsigned char* p, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) p[i] = static_cast<unsigned char>(v >> (8 * i));
}

std::string hex32(std::uint32_t v) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "0x%08X", v);
    return buf;
}

template <class T>
void releaseIfLarge(std::vector<T>& buffer) {
    if (buffer.capacity() > kKeepCapacityBytes) std::vector<T>().swap(buffer);
}

/// Room reserved for a payload's serialization before it is made: Payload::bytes() counts the
/// data, the serialization adds headers and lengths; reserving enough at once keeps a growing
/// vector from holding its old and its new storage together.
std::uint64_t serializationBound(std::uint64_t payloadBytes) {
    return payloadBytes + payloadBytes / 16 + 4096;
}

/// A scratch buffer may keep kKeepCapacityBytes, and growing it holds that beside the new storage.
constexpr std::uint64_t kRegrowBytes = 2 * kKeepCapacityBytes;

RuntimeError badRecord(const std::filesystem::path& path, std::uint64_t offset,
                       const std::string& what) {
    return RuntimeError(path.string() + ": offset " + std::to_string(offset) + ": " + what);
}

/// Reads the fields of one record body whose CRC has passed; a field that runs past the body
/// still means a malformed file (a writer bug or a crafted file), never a crash.
class BodyReader {
public:
    BodyReader(const std::vector<unsigned char>& body, const std::filesystem::path& path,
               std::uint64_t recordOffset, const char* recordName)
        : mBody(body), mPath(path), mRecordOffset(recordOffset), mRecordName(recordName) {}

    std::uint32_t u32(const char* field) { return load32(take(4, field)); }
    std::uint64_t u64(const char* field) { return load64(take(8, field)); }
    std::string str(const char* field) {
        const std::uint32_t size = u32(field);
        const unsigned char* p = take(size, field);
        return std::string(reinterpret_cast<const char*>(p), size);
    }
    const unsigned char* take(std::uint64_t size, const char* field) {
        if (size > remaining())
            throw fail(std::string(field) + " needs " + std::to_string(size) +
                       " bytes but only " + std::to_string(remaining()) + " remain in the body");
        const unsigned char* p = mBody.data() + mPos;
        mPos += static_cast<std::size_t>(size);
        return p;
    }
    std::size_t remaining() const { return mBody.size() - mPos; }
    void expectEnd() {
        if (remaining() != 0)
            throw fail(std::to_string(remaining()) + " unexpected bytes after the last field");
    }
    RuntimeError fail(const std::string& what) const {
        return badRecord(mPath, mRecordOffset, std::string(mRecordName) + " record: " + what);
    }

private:
    const std::vector<unsigned char>& mBody;
    const std::filesystem::path& mPath;
    std::uint64_t mRecordOffset;
    const char* mRecordName;
    std::size_t mPos = 0;
};

} // namespace

struct CheckpointWriter::Impl {
    Impl(const std::filesystem::path& finalPath, int zstdLevel, BufferBytesSink heldBytes)
        : file(finalPath), level(zstdLevel), held(std::move(heldBytes)) {}
    Impl(const Impl&) = delete;
    Impl& operator=(const Impl&) = delete;

    /// The file offset the next record starts at.
    std::uint64_t nextOffset() const { return written + pending.size(); }

    /// Tells the sink what the buffers hold now (capacities: what the allocator gave).
    void noteHeld() {
        if (!held) return;
        const std::uint64_t bytes =
            pending.capacity() + raw.capacity() * sizeof(std::byte) + compressorBytes;
        if (bytes != heldReported) held(bytes);
        heldReported = bytes;
    }
    /// Grows `pending` to `size`, accounted before the bytes are touched.
    void growPending(std::size_t size) {
        if (size > pending.capacity()) {
            if (held) held(heldReported + (size - pending.capacity()));
            pending.reserve(size);
        }
        pending.resize(size);
        noteHeld();
    }

    /// Starts a record in `pending`; @return where it starts.
    std::size_t beginRecord(unsigned char type) {
        const std::size_t start = pending.size();
        pending.push_back(type);
        put32(pending, 0);
        return start;
    }

    /// Fills in the length and appends the CRC of the record that began at `start`.
    void endRecord(std::size_t start) {
        const std::size_t bodyBytes = pending.size() - start - kRecordPrefixBytes;
        if (bodyBytes > UINT32_MAX) {
            pending.resize(start);
            throw RuntimeError(file.finalPath().string() + ": a record of " +
                               formatBytes(bodyBytes) +
                               " exceeds the checkpoint format's 4 GiB record limit");
        }
        store32(pending.data() + start + 1, static_cast<std::uint32_t>(bodyBytes));
        put32(pending, crc32c(pending.data() + start, pending.size() - start));
    }

    void flush() {
        if (pending.empty()) return;
        try {
            file.write(pending.data(), pending.size());
        } catch (...) {
            hasFailed = true;
            throw;
        }
        written += pending.size();
        pending.clear();
        releaseIfLarge(pending);
        noteHeld();
    }

    void flushIfFull() {
        if (pending.size() >= kFlushBytes) flush();
    }

    /// Compresses `raw` into `out` (of `room` bytes) with a context made for this chunk only: an
    /// open writer per unit keeps none between chunks. @return ZSTD_compress2's result.
    std::size_t compressRaw(unsigned char* out, std::size_t room) {
        const ZSTD_compressionParameters params = ZSTD_getCParams(level, raw.size(), 0);
        compressorBytes = ZSTD_estimateCCtxSize_usingCParams(params);
        noteHeld();
        const std::unique_ptr<ZSTD_CCtx, std::size_t (*)(ZSTD_CCtx*)> context(ZSTD_createCCtx(),
                                                                             ZSTD_freeCCtx);
        if (!context) throw std::bad_alloc();
        ZSTD_CCtx_setParameter(context.get(), ZSTD_c_compressionLevel, level);
        ZSTD_CCtx_setParameter(context.get(), ZSTD_c_contentSizeFlag, 1);
        const std::size_t result =
            ZSTD_compress2(context.get(), out, room, raw.data(), raw.size());
        compressorBytes = 0;
        return result;
    }

    AtomicFile file;
    int level;
    std::uint64_t compressorBytes = 0;  ///< while compressRaw() runs
    std::vector<unsigned char> pending; ///< records not yet written
    std::vector<std::byte> raw;         ///< one payload's serialization
    BufferBytesSink held;
    std::uint64_t heldReported = 0;
    /// (port, name) declared so far; their count is the next index.
    std::set<std::pair<std::uint32_t, std::string>> names;
    CheckpointIndex index;  ///< by stream index: where its records went
    std::uint64_t written = 0;
    bool hasFailed = false;
    bool isCommitted = false;
};

CheckpointWriter::CheckpointWriter(std::filesystem::path finalPath, int zstdLevel,
                                   BufferBytesSink heldBytes)
    : mFinalPath(std::move(finalPath)) {
    if (zstdLevel < ZSTD_minCLevel() || zstdLevel > ZSTD_maxCLevel())
        throw std::invalid_argument("checkpoint " + mFinalPath.string() + ": zstd level " +
                                    std::to_string(zstdLevel) + " must be " +
                                    std::to_string(ZSTD_minCLevel()) + ".." +
                                    std::to_string(ZSTD_maxCLevel()));
    mImpl = std::make_unique<Impl>(mFinalPath, zstdLevel, std::move(heldBytes));
    put32(mImpl->pending, kMagic);
    put32(mImpl->pending, kFormatVersion);
    mImpl->noteHeld();
}

CheckpointWriter::~CheckpointWriter() = default;

std::uint64_t CheckpointWriter::appendScratchBytes(std::uint64_t payloadBytes, int zstdLevel) {
    const std::uint64_t raw = serializationBound(payloadBytes);
    const ZSTD_compressionParameters params =
        ZSTD_getCParams(zstdLevel, static_cast<unsigned long long>(raw), 0);
    // The record's fields before its frame: type, length, stream, raw size and the kind's name.
    constexpr std::uint64_t kRecordFieldsBytes = 256;
    return raw + ZSTD_compressBound(static_cast<std::size_t>(raw)) + kRecordFieldsBytes +
           ZSTD_estimateCCtxSize_usingCParams(params) + kFlushBytes + kRegrowBytes;
}

std::uint32_t CheckpointWriter::declareStream(const std::string& relativeName,
                                              const StreamInfo& info, std::uint32_t port) {
    Impl& impl = *mImpl;
    if (impl.isCommitted)
        throw std::logic_error(mFinalPath.string() + ": stream '" + relativeName +
                               "' declared after commit");
    if (impl.names.count({port, relativeName}) != 0)
        throw std::logic_error(mFinalPath.string() + ": stream '" + relativeName +
                               "' declared twice");
    const auto index = static_cast<std::uint32_t>(impl.names.size());

    std::vector<std::byte> header;
    if (info.header) info.header->serialize(header);
    const std::uint64_t offset = impl.nextOffset();
    const std::size_t start = impl.beginRecord(kStreamRecord);
    put32(impl.pending, index);
    putStr(impl.pending, relativeName);
    put32(impl.pending, port);
    put64(impl.pending, info.expectedChunks);
    put64(impl.pending, info.expectedPoints);
    putStr(impl.pending, info.header ? std::string(info.header->kind()) : std::string());
    put64(impl.pending, header.size());
    const auto* headerBytes = reinterpret_cast<const unsigned char*>(header.data());
    impl.pending.insert(impl.pending.end(), headerBytes, headerBytes + header.size());
    impl.endRecord(start);
    impl.names.insert({port, relativeName});
    impl.index.push_back({index, port, relativeName, offset, {}});
    impl.noteHeld();
    impl.flushIfFull();
    return index;
}

void CheckpointWriter::append(std::uint32_t streamIndex, const Payload& payload) {
    Impl& impl = *mImpl;
    if (impl.isCommitted) throw std::logic_error(mFinalPath.string() + ": append after commit");
    if (streamIndex >= impl.names.size())
        throw std::logic_error(mFinalPath.string() + ": append to stream index " +
                               std::to_string(streamIndex) + ", but only " +
                               std::to_string(impl.names.size()) + " streams are declared");

    impl.raw.clear();
    // The serialization's size is only known once it is made: about what the payload holds.
    const std::uint64_t wanted = serializationBound(payload.bytes());
    if (wanted > impl.raw.capacity()) {
        if (impl.held) impl.held(impl.heldReported + wanted);
        std::vector<std::byte>().swap(impl.raw);
        impl.raw.reserve(static_cast<std::size_t>(wanted));
    }
    payload.serialize(impl.raw);
    impl.noteHeld();
    if (impl.raw.size() > kMaxStoredChunkBytes) {
        const std::uint64_t rawBytes = impl.raw.size();
        std::vector<std::byte>().swap(impl.raw);
        impl.noteHeld();
        throw RuntimeError(mFinalPath.string() + ": a chunk of '" + std::string(payload.kind()) +
                           "' serializes to " + formatBytes(rawBytes) +
                           ", more than the largest chunk a checkpoint holds (" +
                           formatBytes(kMaxStoredChunkBytes) + "): the operator must emit it in "
                           "smaller chunks");
    }
    const std::uint64_t offset = impl.nextOffset();
    const std::size_t start = impl.beginRecord(kChunkRecord);
    try {
        put32(impl.pending, streamIndex);
        putStr(impl.pending, std::string(payload.kind()));
        put64(impl.pending, impl.raw.size());
        const std::size_t sizeAt = impl.pending.size();
        put64(impl.pending, 0);
        // Compressing straight into the record buffer keeps a single compressed copy.
        const std::size_t frameAt = impl.pending.size();
        impl.growPending(frameAt + ZSTD_compressBound(impl.raw.size()));
        const std::size_t frameBytes =
            impl.compressRaw(impl.pending.data() + frameAt, impl.pending.size() - frameAt);
        if (ZSTD_isError(frameBytes))
            throw RuntimeError(mFinalPath.string() + ": zstd cannot compress " +
                               formatBytes(impl.raw.size()) + " of '" +
                               std::string(payload.kind()) + "': " +
                               ZSTD_getErrorName(frameBytes));
        impl.pending.resize(frameAt + frameBytes);
        for (int i = 0; i < 8; ++i)
            impl.pending[sizeAt + static_cast<std::size_t>(i)] =
                static_cast<unsigned char>(std::uint64_t{frameBytes} >> (8 * i));
        impl.endRecord(start);
    } catch (...) {
        // Nothing of a record that could not be built may reach the file.
        impl.pending.resize(start);
        impl.raw.clear();
        releaseIfLarge(impl.raw);
        impl.noteHeld();
        throw;
    }
    impl.raw.clear();
    releaseIfLarge(impl.raw);
    impl.noteHeld();
    ++mChunks;
    impl.index[streamIndex].chunkRecords.push_back(offset);
    impl.flushIfFull();
}

const CheckpointIndex& CheckpointWriter::index() const { return mImpl->index; }

std::uint64_t CheckpointWriter::commit() {
    Impl& impl = *mImpl;
    if (impl.isCommitted) throw std::logic_error(mFinalPath.string() + ": committed twice");
    if (impl.hasFailed)
        throw std::logic_error(mFinalPath.string() +
                               ": commit after a failed write; the checkpoint is incomplete and "
                               "is not published");
    std::map<std::uint32_t, std::vector<const CheckpointStreamIndex*>> byBucket;
    for (const CheckpointStreamIndex& stream : impl.index)
        byBucket[shardBucketOf(groupNameOf(stream.relativeName))].push_back(&stream);
    std::vector<std::pair<std::uint32_t, std::uint64_t>> directory;
    for (const auto& [bucket, streams] : byBucket) {
        directory.emplace_back(bucket, impl.nextOffset());
        const std::size_t start = impl.beginRecord(kBucketRecord);
        put32(impl.pending, bucket);
        put64(impl.pending, streams.size());
        for (const CheckpointStreamIndex* stream : streams) {
            put32(impl.pending, stream->streamIndex);
            put32(impl.pending, stream->port);
            putStr(impl.pending, stream->relativeName);
            put64(impl.pending, stream->streamRecord);
            put64(impl.pending, stream->chunkRecords.size());
            for (std::uint64_t at : stream->chunkRecords) put64(impl.pending, at);
        }
        impl.endRecord(start);
        impl.flushIfFull();
    }
    const std::uint64_t indexOffset = impl.nextOffset();
    const std::size_t indexStart = impl.beginRecord(kIndexRecord);
    put64(impl.pending, impl.index.size());
    put32(impl.pending, kShardBuckets);
    put64(impl.pending, directory.size());
    for (const auto& [bucket, at] : directory) {
        put32(impl.pending, bucket);
        put64(impl.pending, at);
    }
    impl.endRecord(indexStart);
    const std::size_t start = impl.beginRecord(kEndRecord);
    put64(impl.pending, impl.names.size());
    put64(impl.pending, mChunks);
    put64(impl.pending, indexOffset);
    impl.endRecord(start);
    impl.flush();
    impl.file.commit();
    impl.isCommitted = true;
    return impl.written;
}

struct CheckpointReader::Impl {
    Impl(const std::filesystem::path& filePath, const PayloadCodecs& payloadCodecs,
         std::uint64_t maxChunk, BufferBytesSink heldBytes)
        : path(filePath), codecs(payloadCodecs), maxChunkBytes(maxChunk),
          held(std::move(heldBytes)) {
        noteHeld();
    }
    ~Impl() {
        if (fd >= 0) ::close(fd);
    }
    Impl(const Impl&) = delete;
    Impl& operator=(const Impl&) = delete;

    /// @return bytes read, fewer than `size` only at the end of the file.
    std::size_t readAt(std::uint64_t offset, unsigned char* data, std::size_t size) {
        if (!window.empty() && offset >= windowAt && offset - windowAt <= window.size() &&
            size <= window.size() - (offset - windowAt)) {
            std::memcpy(data, window.data() + (offset - windowAt), size);
            return size;
        }
        const std::size_t done = preadAt(offset, data, size);
        fetched += done;
        return done;
    }

    /// Tells the sink what the buffers hold now (capacities: what the allocator gave).
    void noteHeld() {
        if (!held) return;
        const std::uint64_t bytes = body.capacity() + window.capacity() +
                                    raw.capacity() * sizeof(std::byte) + decompressorBytes;
        if (bytes != heldReported) held(bytes);
        heldReported = bytes;
    }
    /// Resizes `buffer` to `size`, accounted before the bytes are touched.
    template <class T>
    void grow(std::vector<T>& buffer, std::size_t size) {
        if (size > buffer.capacity()) {
            if (held) held(heldReported + (size - buffer.capacity()) * sizeof(T));
            std::vector<T>().swap(buffer);  // no second copy while growing
            buffer.reserve(size);
        }
        buffer.resize(size);
        noteHeld();
    }
    /// After a call: what one record grew goes back (kKeepCapacityBytes).
    void releaseScratch() {
        releaseIfLarge(body);
        releaseIfLarge(raw);
        noteHeld();
    }
    /// Calls releaseScratch() when a public call ends, also by an exception.
    struct ReleaseOnExit {
        Impl& impl;
        ~ReleaseOnExit() { impl.releaseScratch(); }
    };

    /// Reads [from, to) at once, for the loadRecord() calls that follow (clearWindow() ends it).
    void fillWindow(std::uint64_t from, std::uint64_t to) {
        grow(window, static_cast<std::size_t>(to - from));
        window.resize(readAt(from, window.data(), window.size()));
        windowAt = from;
    }
    void clearWindow() {
        window.clear();
        releaseIfLarge(window);
        noteHeld();
    }

    std::size_t preadAt(std::uint64_t offset, unsigned char* data, std::size_t size) const {
        std::size_t done = 0;
        while (done < size) {
            const ssize_t n =
                ::pread(fd, data + done, size - done, static_cast<off_t>(offset + done));
            if (n < 0) {
                if (errno == EINTR) continue;
                throw badRecord(path, offset + done,
                                "cannot read " + formatBytes(size - done) + ": " +
                                    std::strerror(errno));
            }
            if (n == 0) break;
            done += static_cast<std::size_t>(n);
        }
        return done;
    }

    /// @param expected the stream index the record must have; none: the next in sequence.
    StreamInfo readStream(std::uint64_t at, CheckpointItem& item,
                          std::optional<std::uint32_t> expected = std::nullopt) const {
        BodyReader in(body, path, at, "stream");
        item.streamIndex = in.u32("stream index");
        const std::uint32_t wanted = expected ? *expected : static_cast<std::uint32_t>(names.size());
        if (item.streamIndex != wanted)
            throw in.fail("stream index " + std::to_string(item.streamIndex) + ", expected " +
                          std::to_string(wanted) +
                          (expected ? " (the index record points here)"
                                    : " (indices count up from 0)"));
        item.relativeName = in.str("name");
        item.port = in.u32("port");
        if (!expected && names.count({item.port, item.relativeName}) != 0)
            throw in.fail("stream '" + item.relativeName + "' is declared twice");
        StreamInfo info;
        info.name = item.relativeName;
        info.expectedChunks = in.u64("expected chunks");
        info.expectedPoints = in.u64("expected points");
        const std::string headerKind = in.str("header kind");
        const std::uint64_t headerBytes = in.u64("header size");
        const unsigned char* header = in.take(headerBytes, "header");
        in.expectEnd();
        if (headerKind.empty() && headerBytes != 0)
            throw in.fail("a header of " + std::to_string(headerBytes) + " bytes but no kind");
        if (!headerKind.empty())
            info.header = decode(in, headerKind, header, static_cast<std::size_t>(headerBytes),
                                 "header");
        return info;
    }

    /// @param expected the stream index the record must have; none: any declared so far.
    PayloadPtr readChunk(std::uint64_t at, std::uint32_t& streamIndex,
                         std::optional<std::uint32_t> expected = std::nullopt) {
        BodyReader in(body, path, at, "chunk");
        streamIndex = in.u32("stream index");
        if (expected && streamIndex != *expected)
            throw in.fail("stream index " + std::to_string(streamIndex) + ", but the index record "
                          "lists this chunk under stream " + std::to_string(*expected));
        if (!expected && streamIndex >= names.size())
            throw in.fail("stream index " + std::to_string(streamIndex) + " was not declared (" +
                          std::to_string(names.size()) + " streams so far)");
        const std::string kind = in.str("payload kind");
        const std::uint64_t rawBytes = in.u64("raw size");
        const std::uint64_t frameBytes = in.u64("compressed size");
        if (frameBytes != in.remaining())
            throw in.fail("compressed size " + std::to_string(frameBytes) + ", but " +
                          std::to_string(in.remaining()) + " bytes remain in the body");
        const unsigned char* frame = in.take(frameBytes, "zstd frame");
        const auto frameSize = static_cast<std::size_t>(frameBytes);
        if (rawBytes > frameBytes * kZstdMaxExpansion + kZstdBlockBytes)
            throw in.fail("raw size " + std::to_string(rawBytes) +
                          " cannot come from a zstd frame of " + std::to_string(frameBytes) +
                          " bytes");
        if (rawBytes > maxChunkBytes)
            throw in.fail("raw size " + std::to_string(rawBytes) + " is more than " +
                          (maxChunkBytes == kMaxStoredChunkBytes
                               ? "the largest chunk the engine writes (" +
                                     formatBytes(kMaxStoredChunkBytes) + ")"
                               : "the memory budget can hold (" + formatBytes(maxChunkBytes) +
                                     "): written by a run with more --memory, or corrupt") +
                          "; nothing was allocated for it");
        const unsigned long long contentBytes = ZSTD_getFrameContentSize(frame, frameSize);
        if (contentBytes != rawBytes)
            throw in.fail("zstd frame declares " +
                          (contentBytes == ZSTD_CONTENTSIZE_ERROR
                               ? std::string("no valid content size")
                               : contentBytes == ZSTD_CONTENTSIZE_UNKNOWN
                                     ? std::string("an unknown content size")
                                     : std::to_string(contentBytes) + " bytes") +
                          ", expected the raw size " + std::to_string(rawBytes));
        decompressorBytes = ZSTD_estimateDCtxSize();
        grow(raw, static_cast<std::size_t>(rawBytes));
        const std::size_t decoded = ZSTD_decompress(raw.data(), raw.size(), frame, frameSize);
        decompressorBytes = 0;
        if (ZSTD_isError(decoded))
            throw in.fail(std::string("zstd: ") + ZSTD_getErrorName(decoded));
        if (decoded != rawBytes)
            throw in.fail("zstd frame holds " + std::to_string(decoded) + " bytes, expected " +
                          std::to_string(rawBytes));
        PayloadPtr payload = decode(in, kind, raw.data(), raw.size(), "payload");
        releaseScratch();
        return payload;
    }

    /// Reads the record at `at` into `body` (without its CRC), checking its type, its length
    /// against the file and its CRC. @return its type.
    unsigned char loadRecord(std::uint64_t at) {
        if (at > fileBytes) throw badRecord(path, at, "offset past the end of the file");
        const std::uint64_t left = fileBytes - at;
        if (left == 0)
            throw badRecord(path, at, "file ends without the end record (checkpoint incomplete)");
        if (left < kRecordPrefixBytes + kCrcBytes)
            throw badRecord(path, at,
                            "file ends " + std::to_string(left) +
                                " bytes into a record (a record takes at least " +
                                std::to_string(kRecordPrefixBytes + kCrcBytes) + ")");
        unsigned char prefix[kRecordPrefixBytes];
        if (readAt(at, prefix, sizeof prefix) < sizeof prefix)
            throw badRecord(path, at, "file shrank while it was read");
        const unsigned char type = prefix[0];
        const std::uint32_t bodyBytes = load32(prefix + 1);
        const bool isKnown = type == kStreamRecord || type == kChunkRecord || type == kEndRecord ||
                             (type == kIndexRecord && version >= 3) ||
                             (type == kBucketRecord && version >= 4);
        if (!isKnown)
            throw badRecord(path, at,
                            "unknown record type " + std::to_string(type) +
                                (version >= 4   ? " (expected 'S' stream, 'C' chunk, 'K' index "
                                                  "bucket, 'X' index or 'E' end)"
                                 : version >= 3 ? " (expected 'S' stream, 'C' chunk, 'X' index or "
                                                  "'E' end)"
                                                : " (expected 'S' stream, 'C' chunk or 'E' end)"));
        const std::size_t endBytes = version >= 3 ? kEndBodyBytes : kEndBodyBytesV2;
        if (type == kEndRecord && bodyBytes != endBytes)
            throw badRecord(path, at,
                            "end record body of " + std::to_string(bodyBytes) +
                                " bytes, expected " + std::to_string(endBytes));
        // Checked before allocating: a flipped length byte must not make us allocate gigabytes.
        const std::uint64_t room = left - kRecordPrefixBytes - kCrcBytes;
        if (bodyBytes > room)
            throw badRecord(path, at,
                            "record body of " + std::to_string(bodyBytes) +
                                " bytes runs past the end of the file (" + std::to_string(room) +
                                " bytes remain for it; truncated or corrupted)");
        // A stream or chunk record the writer made from a chunk within the reader's room is
        // never longer than that chunk's compressed bound plus its names and counts: a longer
        // one would be read whole before its raw size is refused.
        if ((type == kStreamRecord || type == kChunkRecord) && bodyBytes > maxRecordBodyBytes())
            throw badRecord(path, at,
                            "record body of " + std::to_string(bodyBytes) + " bytes is more than "
                            "a chunk of at most " + formatBytes(maxChunkBytes) + " (" +
                            (maxChunkBytes == kMaxStoredChunkBytes
                                 ? std::string("the largest chunk the engine writes")
                                 : std::string("what the memory budget can hold")) +
                            ") can take; nothing was allocated for it");
        grow(body, bodyBytes + kCrcBytes);
        if (readAt(at + kRecordPrefixBytes, body.data(), body.size()) < body.size())
            throw badRecord(path, at, "file shrank while it was read");
        const std::uint32_t storedCrc = load32(body.data() + bodyBytes);
        const std::uint32_t crc = crc32c(body.data(), bodyBytes, crc32c(prefix, sizeof prefix));
        if (crc != storedCrc)
            throw badRecord(path, at,
                            "record CRC-32C " + hex32(crc) + " does not match the stored " +
                                hex32(storedCrc) + " (checkpoint corrupted)");
        body.resize(bodyBytes);
        return type;
    }

    static void parseEntry(BodyReader& in, CheckpointStreamIndex& stream) {
        stream.port = in.u32("port");
        stream.relativeName = in.str("name");
        stream.streamRecord = in.u64("stream record offset");
        const std::uint64_t chunkCount = in.u64("chunk count");
        if (chunkCount > in.remaining() / 8)
            throw in.fail(std::to_string(chunkCount) + " chunk offsets cannot fit in the " +
                          std::to_string(in.remaining()) + " bytes left");
        stream.chunkRecords.resize(static_cast<std::size_t>(chunkCount));
        for (std::uint64_t& offset : stream.chunkRecords) offset = in.u64("chunk offset");
    }

    std::uint64_t maxRecordBodyBytes() const {
        return ZSTD_COMPRESSBOUND(maxChunkBytes) + kRecordNamesBytes;
    }

    /// A version-3 index record: every stream's entry.
    CheckpointIndex parseIndex(std::uint64_t at) const {
        BodyReader in(body, path, at, "index");
        const std::uint64_t count = in.u64("stream count");
        // Each entry takes at least 24 bytes: no count a corrupted file gives can allocate more
        // than the body.
        if (count > in.remaining() / 24)
            throw in.fail(std::to_string(count) + " streams cannot fit in the " +
                          std::to_string(in.remaining()) + " bytes left");
        CheckpointIndex index(static_cast<std::size_t>(count));
        for (std::size_t i = 0; i < index.size(); ++i) {
            index[i].streamIndex = static_cast<std::uint32_t>(i);
            parseEntry(in, index[i]);
        }
        in.expectEnd();
        return index;
    }

    struct Directory {
        std::uint64_t streams = 0;
        std::uint32_t buckets = 0;
        std::vector<std::pair<std::uint32_t, std::uint64_t>> records;  ///< (bucket, offset)
    };

    /// A version-4 index record: where each bucket's record is.
    Directory parseDirectory(std::uint64_t at) const {
        BodyReader in(body, path, at, "index");
        Directory d;
        d.streams = in.u64("stream count");
        d.buckets = in.u32("bucket count");
        const std::uint64_t count = in.u64("bucket record count");
        if (count > in.remaining() / kDirectoryEntryBytes)
            throw in.fail(std::to_string(count) + " bucket records cannot fit in the " +
                          std::to_string(in.remaining()) + " bytes left");
        d.records.resize(static_cast<std::size_t>(count));
        for (auto& [bucket, offset] : d.records) {
            bucket = in.u32("bucket");
            offset = in.u64("bucket record offset");
        }
        in.expectEnd();
        for (std::size_t i = 0; i < d.records.size(); ++i) {
            const auto& [bucket, offset] = d.records[i];
            if (bucket >= d.buckets)
                throw in.fail("bucket " + std::to_string(bucket) + " of " +
                              std::to_string(d.buckets));
            if (i > 0 && (bucket <= d.records[i - 1].first || offset <= d.records[i - 1].second))
                throw in.fail("bucket records out of order at bucket " + std::to_string(bucket));
        }
        return d;
    }

    /// A 'K' record: (bucket, its streams' entries).
    std::pair<std::uint32_t, CheckpointIndex> parseBucket(std::uint64_t at) const {
        BodyReader in(body, path, at, "index bucket");
        const std::uint32_t bucket = in.u32("bucket");
        const std::uint64_t count = in.u64("stream count");
        if (count > in.remaining() / kBucketEntryBytes)
            throw in.fail(std::to_string(count) + " streams cannot fit in the " +
                          std::to_string(in.remaining()) + " bytes left");
        CheckpointIndex streams(static_cast<std::size_t>(count));
        for (CheckpointStreamIndex& stream : streams) {
            stream.streamIndex = in.u32("stream index");
            parseEntry(in, stream);
        }
        in.expectEnd();
        return {bucket, std::move(streams)};
    }

    PayloadPtr decode(const BodyReader& in, const std::string& kind, const void* data,
                      std::size_t size, const char* what) const {
        PayloadPtr payload;
        try {
            payload = codecs.decode(kind, {static_cast<const std::byte*>(data), size});
        } catch (const std::exception& e) {
            // Decoders report only what is wrong; the file and record are ours to name.
            throw in.fail(std::string(what) + " '" + kind + "': " + e.what());
        }
        if (!payload || payload->kind() != kind)
            throw in.fail(std::string(what) + " '" + kind + "' decoded to " +
                          (payload ? "'" + std::string(payload->kind()) + "'" : "nothing"));
        return payload;
    }

    const std::filesystem::path path;
    const PayloadCodecs& codecs;
    const std::uint64_t maxChunkBytes;  ///< the largest raw size a chunk record may declare
    int fd = -1;
    std::uint64_t fileBytes = 0;
    std::uint64_t pos = 0;
    std::vector<unsigned char> body; ///< the current record's body and CRC
    std::vector<unsigned char> window;  ///< fillWindow(): bytes read ahead, from windowAt
    std::uint64_t windowAt = 0;
    std::uint64_t fetched = 0;          ///< bytes read from the file
    std::vector<std::byte> raw;      ///< the current chunk's decompressed serialization
    BufferBytesSink held;
    std::uint64_t heldReported = 0;
    std::uint64_t decompressorBytes = 0;  ///< while a chunk is decompressed
    /// (port, name) declared so far; their count is the next index.
    std::set<std::pair<std::uint32_t, std::string>> names;
    std::uint64_t chunks = 0;
    std::uint32_t version = 0;
    std::uint64_t indexOffset = 0;  ///< sequential reads: where the index record was, 0 = none yet
    /// Sequential reads of version 4: the bucket records so far (bucket, offset), and the
    /// streams and chunks they list.
    std::vector<std::pair<std::uint32_t, std::uint64_t>> bucketsSeen;
    std::uint64_t bucketStreams = 0, bucketChunks = 0;
    bool isAtEnd = false;
};

CheckpointReader::CheckpointReader(std::filesystem::path path, const PayloadCodecs& codecs,
                                   std::uint64_t maxChunkBytes, BufferBytesSink heldBytes)
    : mPath(std::move(path)) {
    mImpl = std::make_unique<Impl>(mPath, codecs, std::min(maxChunkBytes, kMaxStoredChunkBytes),
                                   std::move(heldBytes));
    Impl& impl = *mImpl;
    impl.fd = ::open(mPath.c_str(), O_RDONLY | O_CLOEXEC);
    if (impl.fd < 0)
        throw badRecord(mPath, 0, std::string("cannot open the checkpoint: ") +
                                      std::strerror(errno));
    struct stat st {};
    if (::fstat(impl.fd, &st) != 0)
        throw badRecord(mPath, 0, std::string("cannot stat the checkpoint: ") +
                                      std::strerror(errno));
    impl.fileBytes = static_cast<std::uint64_t>(st.st_size);

    unsigned char header[kFileHeaderBytes];
    const std::size_t got = impl.readAt(0, header, sizeof header);
    if (got < sizeof header)
        throw badRecord(mPath, got,
                        "file of " + std::to_string(got) +
                            " bytes ends inside the 8-byte checkpoint header (not a checkpoint)");
    if (const std::uint32_t magic = load32(header); magic != kMagic)
        throw badRecord(mPath, 0,
                        "not a checkpoint: starts with " + hex32(magic) + ", expected \"RFCK\"");
    impl.version = load32(header + 4);
    if (impl.version < kOldestReadableVersion || impl.version > kFormatVersion)
        throw badRecord(mPath, 4,
                        "checkpoint format version " + std::to_string(impl.version) +
                            ", this build reads versions " +
                            std::to_string(kOldestReadableVersion) + " to " +
                            std::to_string(kFormatVersion));
    impl.pos = kFileHeaderBytes;
}

CheckpointReader::~CheckpointReader() = default;

std::uint64_t CheckpointReader::readScratchBytes(std::uint64_t chunkBytes) {
    const std::uint64_t raw = serializationBound(chunkBytes);
    constexpr std::uint64_t kRecordFieldsBytes = 256;
    return raw + ZSTD_compressBound(static_cast<std::size_t>(raw)) + kRecordFieldsBytes +
           ZSTD_estimateDCtxSize() + kRegrowBytes;
}

std::uint64_t CheckpointReader::bytesRead() const { return mImpl->pos; }

std::uint64_t CheckpointReader::bytesFetched() const { return mImpl->fetched; }

std::optional<CheckpointItem> CheckpointReader::next() {
    Impl& impl = *mImpl;
    const Impl::ReleaseOnExit release{impl};
    while (!impl.isAtEnd) {
        const std::uint64_t at = impl.pos;
        const unsigned char type = impl.loadRecord(at);
        const std::uint64_t recordEnd = at + kRecordPrefixBytes + impl.body.size() + kCrcBytes;
        if (type == kEndRecord) {
            const std::uint64_t streams = load64(impl.body.data());
            const std::uint64_t chunks = load64(impl.body.data() + 8);
            if (streams != impl.names.size() || chunks != impl.chunks)
                throw badRecord(mPath, at,
                                "end record counts " + std::to_string(streams) + " streams and " +
                                    std::to_string(chunks) + " chunks, but the file holds " +
                                    std::to_string(impl.names.size()) + " and " +
                                    std::to_string(impl.chunks));
            if (impl.version >= 3) {
                const std::uint64_t indexAt = load64(impl.body.data() + 16);
                if (impl.indexOffset == 0 || indexAt != impl.indexOffset)
                    throw badRecord(mPath, at,
                                    "end record places the index record at offset " +
                                        std::to_string(indexAt) + ", but " +
                                        (impl.indexOffset == 0
                                             ? std::string("the file has none")
                                             : "it is at " + std::to_string(impl.indexOffset)));
            }
            if (recordEnd != impl.fileBytes)
                throw badRecord(mPath, recordEnd,
                                std::to_string(impl.fileBytes - recordEnd) +
                                    " bytes after the end record (nothing may follow it)");
            impl.pos = recordEnd;
            impl.isAtEnd = true;
            releaseIfLarge(impl.body);
            return std::nullopt;
        }
        if (impl.indexOffset != 0)
            throw badRecord(mPath, at, "a record after the index record (only the end record may "
                                       "follow it)");
        if (type == kBucketRecord) {
            const auto [bucket, streams] = impl.parseBucket(at);
            if (!impl.bucketsSeen.empty() && bucket <= impl.bucketsSeen.back().first)
                throw badRecord(mPath, at, "index bucket record: bucket " + std::to_string(bucket) +
                                               " after bucket " +
                                               std::to_string(impl.bucketsSeen.back().first));
            impl.bucketsSeen.emplace_back(bucket, at);
            impl.bucketStreams += streams.size();
            for (const auto& stream : streams) impl.bucketChunks += stream.chunkRecords.size();
            impl.pos = recordEnd;
            releaseIfLarge(impl.body);
            continue;
        }
        if (type == kIndexRecord) {
            std::uint64_t streams = 0, chunks = 0;
            if (impl.version >= 4) {
                const Impl::Directory directory = impl.parseDirectory(at);
                if (directory.records != impl.bucketsSeen || directory.streams != impl.bucketStreams)
                    throw badRecord(mPath, at,
                                    "index record lists " +
                                        std::to_string(directory.records.size()) +
                                        " bucket records and " +
                                        std::to_string(directory.streams) +
                                        " streams, but the file holds " +
                                        std::to_string(impl.bucketsSeen.size()) + " listing " +
                                        std::to_string(impl.bucketStreams));
                streams = impl.bucketStreams;
                chunks = impl.bucketChunks;
            } else {
                const CheckpointIndex index = impl.parseIndex(at);
                streams = index.size();
                for (const auto& stream : index) chunks += stream.chunkRecords.size();
            }
            if (streams != impl.names.size() || chunks != impl.chunks)
                throw badRecord(mPath, at,
                                "index record lists " + std::to_string(streams) + " streams and " +
                                    std::to_string(chunks) + " chunks, but the file holds " +
                                    std::to_string(impl.names.size()) + " and " +
                                    std::to_string(impl.chunks));
            impl.indexOffset = at;
            impl.pos = recordEnd;
            releaseIfLarge(impl.body);
            continue;
        }
        if (!impl.bucketsSeen.empty())
            throw badRecord(mPath, at, "a stream or chunk record after the index's bucket records");
        CheckpointItem item;
        if (type == kStreamRecord) {
            item.type = CheckpointItem::Type::Stream;
            item.info = impl.readStream(at, item);
            impl.names.insert({item.port, item.relativeName});
        } else {
            item.type = CheckpointItem::Type::Chunk;
            item.payload = impl.readChunk(at, item.streamIndex);
            ++impl.chunks;
        }
        releaseIfLarge(impl.body);
        impl.pos = recordEnd;
        return item;
    }
    return std::nullopt;
}

CheckpointIndex CheckpointReader::readIndex() { return readIndex(WantsBucket()); }

CheckpointIndex CheckpointReader::readIndex(const WantsBucket& wants) {
    Impl& impl = *mImpl;
    const Impl::ReleaseOnExit release{impl};
    if (impl.version < 3)
        throw badRecord(mPath, 4,
                        "checkpoint format version " + std::to_string(impl.version) +
                            " has no index record (this build writes version " +
                            std::to_string(kFormatVersion) + "); recompute the unit");
    constexpr std::uint64_t endRecordBytes = kRecordPrefixBytes + kEndBodyBytes + kCrcBytes;
    if (impl.fileBytes < kFileHeaderBytes + endRecordBytes)
        throw badRecord(mPath, impl.fileBytes, "file too short for an end record (checkpoint "
                                               "incomplete)");
    const std::uint64_t endAt = impl.fileBytes - endRecordBytes;
    if (impl.loadRecord(endAt) != kEndRecord)
        throw badRecord(mPath, endAt, "the file does not end with the end record (checkpoint "
                                      "incomplete or corrupted)");
    const std::uint64_t indexAt = load64(impl.body.data() + 16);
    const auto noIndex = [&](const std::string& why) {
        return badRecord(mPath, endAt,
                         "end record places the index record at offset " +
                             std::to_string(indexAt) + ", where there is none" + why);
    };
    if (indexAt < kFileHeaderBytes || indexAt >= endAt) throw noIndex("");
    unsigned char type = 0;
    try {
        type = impl.loadRecord(indexAt);
    } catch (const RuntimeError& e) {
        throw noIndex(std::string(" (") + e.what() + ")");
    }
    if (type != kIndexRecord) throw noIndex("");
    const auto isWanted = [&](const CheckpointStreamIndex& stream) {
        return !wants || wants(shardBucketOf(groupNameOf(stream.relativeName)));
    };
    CheckpointIndex index;
    std::uint64_t recordsEnd = indexAt;  ///< where streams' and chunks' records end
    if (impl.version == 3) {
        index = impl.parseIndex(indexAt);
        std::erase_if(index, [&](const CheckpointStreamIndex& s) { return !isWanted(s); });
    } else {
        const Impl::Directory directory = impl.parseDirectory(indexAt);
        const auto& records = directory.records;
        if (!records.empty() &&
            (records.front().second < kFileHeaderBytes || records.back().second >= indexAt))
            throw badRecord(mPath, indexAt, "index record: a bucket record outside the records");
        if (!records.empty()) recordsEnd = records.front().second;
        // Filed by other buckets than this build's: every record is read, each entry judged.
        const bool isFiledAlike = directory.buckets == kShardBuckets;
        std::vector<std::size_t> picked;
        for (std::size_t i = 0; i < records.size(); ++i)
            if (!wants || !isFiledAlike || wants(records[i].first)) picked.push_back(i);
        const auto endOf = [&](std::size_t i) {
            return i + 1 < records.size() ? records[i + 1].second : indexAt;
        };
        for (std::size_t run = 0; run < picked.size();) {
            std::size_t last = run;
            const std::uint64_t from = records[picked[run]].second;
            while (last + 1 < picked.size() &&
                   records[picked[last + 1]].second - endOf(picked[last]) < kCoalesceGapBytes &&
                   endOf(picked[last + 1]) - from <= kWindowBytes)
                ++last;
            if (endOf(picked[last]) - from <= kWindowBytes) impl.fillWindow(from, endOf(picked[last]));
            for (std::size_t k = run; k <= last; ++k) {
                const auto [bucket, at] = records[picked[k]];
                if (impl.loadRecord(at) != kBucketRecord)
                    throw badRecord(mPath, at, "no index bucket record here, but the index record "
                                               "points here for bucket " +
                                                   std::to_string(bucket));
                auto [filed, streams] = impl.parseBucket(at);
                if (filed != bucket)
                    throw badRecord(mPath, at, "index bucket record of bucket " +
                                                   std::to_string(filed) + ", but the index "
                                                   "record points here for bucket " +
                                                   std::to_string(bucket));
                for (CheckpointStreamIndex& stream : streams) {
                    if (stream.streamIndex >= directory.streams)
                        throw badRecord(mPath, at, "index bucket record: stream index " +
                                                       std::to_string(stream.streamIndex) +
                                                       " of " + std::to_string(directory.streams));
                    const std::uint32_t own = shardBucketOf(groupNameOf(stream.relativeName));
                    if (isFiledAlike && own != bucket)
                        throw badRecord(mPath, at, "index bucket record: stream '" +
                                                       stream.relativeName + "' of bucket " +
                                                       std::to_string(own) + " filed under " +
                                                       std::to_string(bucket));
                    if (isFiledAlike || isWanted(stream)) index.push_back(std::move(stream));
                }
            }
            impl.clearWindow();
            run = last + 1;
        }
        std::sort(index.begin(), index.end(), [](const auto& a, const auto& b) {
            return a.streamIndex < b.streamIndex;
        });
        for (std::size_t i = 1; i < index.size(); ++i)
            if (index[i].streamIndex == index[i - 1].streamIndex)
                throw badRecord(mPath, indexAt, "index: stream index " +
                                                    std::to_string(index[i].streamIndex) +
                                                    " is listed twice");
        // Then, without duplicates and each below the count, entry i is stream i.
        if (!wants && index.size() != directory.streams)
            throw badRecord(mPath, indexAt, "index record counts " +
                                                std::to_string(directory.streams) +
                                                " streams, but its bucket records list " +
                                                std::to_string(index.size()));
    }
    releaseIfLarge(impl.body);
    for (const auto& stream : index) {
        if (stream.streamRecord < kFileHeaderBytes || stream.streamRecord >= recordsEnd)
            throw badRecord(mPath, indexAt, "index record: stream '" + stream.relativeName +
                                                "' at offset " +
                                                std::to_string(stream.streamRecord) +
                                                ", outside the records");
        for (std::uint64_t at : stream.chunkRecords)
            if (at <= stream.streamRecord || at >= recordsEnd)
                throw badRecord(mPath, indexAt, "index record: a chunk of stream '" +
                                                    stream.relativeName + "' at offset " +
                                                    std::to_string(at) + ", outside its records");
    }
    return index;
}

CheckpointItem CheckpointReader::readStreamAt(std::uint64_t offset, std::uint32_t streamIndex) {
    Impl& impl = *mImpl;
    const Impl::ReleaseOnExit release{impl};
    if (impl.loadRecord(offset) != kStreamRecord)
        throw badRecord(mPath, offset, "no stream record here, but the index record points here "
                                       "for stream " + std::to_string(streamIndex));
    CheckpointItem item;
    item.type = CheckpointItem::Type::Stream;
    item.info = impl.readStream(offset, item, streamIndex);
    releaseIfLarge(impl.body);
    return item;
}

PayloadPtr CheckpointReader::readChunkAt(std::uint64_t offset, std::uint32_t streamIndex) {
    Impl& impl = *mImpl;
    const Impl::ReleaseOnExit release{impl};
    if (impl.loadRecord(offset) != kChunkRecord)
        throw badRecord(mPath, offset, "no chunk record here, but the index record points here "
                                       "for stream " + std::to_string(streamIndex));
    std::uint32_t found = 0;
    PayloadPtr payload = impl.readChunk(offset, found, streamIndex);
    releaseIfLarge(impl.body);
    return payload;
}

} // namespace rf
