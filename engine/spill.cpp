/// @file
/// @brief SpillFile (segment files of zstd blocks with CRC-32C), and CRC-32C: tables, SSE 4.2 where
/// the CPU has it, and combining the CRCs of two parts.
///
/// Fault injection for tests: with the environment variable RANGEFLOW_FAULT_CORRUPT_SPILL=N (N a
/// positive integer), the Nth block the process appends (1-based, counted over all its
/// SpillFiles) gets one byte of its body flipped on disk right after it is written, once per
/// process, so a test can make a real run meet a corrupt block. Unset, empty or not a positive
/// integer: no fault. The variable is read once, at the first append.
#include "engine/spill.h"

#include "engine/errors.h"
#include "engine/params.h"

#include <zstd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <stdexcept>
#include <system_error>

#include <fcntl.h>
#include <unistd.h>

namespace rf {

namespace {

constexpr std::uint32_t kMagic = 0x42534652; // the bytes "RFSB" read as a little-endian u32
constexpr std::uint32_t kFormatVersion = 1;
constexpr std::size_t kPrefixBytes = 12; // magic, version, kind length
constexpr std::size_t kFieldsBytes = 28; // stream, seq, raw size, compressed size
constexpr std::size_t kCrcBytes = 4;
constexpr std::size_t kFixedBytes = kPrefixBytes + kFieldsBytes + kCrcBytes;

using Crc32cTables = std::array<std::array<std::uint32_t, 256>, 8>;

constexpr Crc32cTables makeCrc32cTables() {
    constexpr std::uint32_t kReflectedPolynomial = 0x82F63B78;
    Crc32cTables t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
        std::uint32_t c = i;
        for (int bit = 0; bit < 8; ++bit) c = (c & 1) ? (c >> 1) ^ kReflectedPolynomial : c >> 1;
        t[0][i] = c;
    }
    for (std::size_t k = 1; k < 8; ++k)
        for (std::size_t i = 0; i < 256; ++i)
            t[k][i] = (t[k - 1][i] >> 8) ^ t[0][t[k - 1][i] & 0xFF];
    return t;
}

constexpr Crc32cTables kCrc32cTables = makeCrc32cTables();

std::uint32_t load32(const unsigned char* p) {
    return std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 |
           std::uint32_t{p[3]} << 24;
}

std::uint64_t load64(const unsigned char* p) {
    return std::uint64_t{load32(p)} | std::uint64_t{load32(p + 4)} << 32;
}

void store32(unsigned char* p, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) p[i] = static_cast<unsigned char>(v >> (8 * i));
}

void store64(unsigned char* p, std::uint64_t v) {
    for (int i = 0; i < 8; ++i) p[i] = static_cast<unsigned char>(v >> (8 * i));
}

std::string hex32(std::uint32_t v) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "0x%08X", v);
    return buf;
}

/// Closes on destruction; shared so that a read in flight keeps its descriptor open even if the
/// segment is deleted meanwhile, and a reused descriptor number can never be read by mistake.
class FileDescriptor {
public:
    explicit FileDescriptor(int fd) : mFd(fd) {}
    ~FileDescriptor() { ::close(mFd); }
    FileDescriptor(const FileDescriptor&) = delete;
    FileDescriptor& operator=(const FileDescriptor&) = delete;
    int get() const { return mFd; }

private:
    int mFd;
};

/// zstd contexts hold megabytes of workspace, so each thread keeps one pair for all spill files.
struct ZstdContexts {
    ZSTD_CCtx* compressor = ZSTD_createCCtx();
    ZSTD_DCtx* decompressor = ZSTD_createDCtx();
    ZstdContexts() {
        if (!compressor || !decompressor) {
            ZSTD_freeCCtx(compressor);
            ZSTD_freeDCtx(decompressor);
            throw std::bad_alloc();
        }
    }
    ~ZstdContexts() {
        ZSTD_freeCCtx(compressor);
        ZSTD_freeDCtx(decompressor);
    }
    ZstdContexts(const ZstdContexts&) = delete;
    ZstdContexts& operator=(const ZstdContexts&) = delete;
};

ZstdContexts& zstdContexts() {
    thread_local ZstdContexts contexts;
    return contexts;
}

/// @return 0 or the errno of the failure; `written` says how far it got.
int pwriteAll(int fd, const unsigned char* data, std::size_t size, std::uint64_t offset,
              std::size_t& written) {
    written = 0;
    while (written < size) {
        const ssize_t n =
            ::pwrite(fd, data + written, size - written, static_cast<off_t>(offset + written));
        if (n < 0) {
            if (errno == EINTR) continue;
            return errno;
        }
        // A write that makes no progress on a regular file means the device is full.
        if (n == 0) return ENOSPC;
        written += static_cast<std::size_t>(n);
    }
    return 0;
}

/// @return bytes read, fewer than `size` only at end of file.
std::size_t preadAll(int fd, unsigned char* data, std::size_t size, std::uint64_t offset,
                     const std::filesystem::path& path) {
    std::size_t done = 0;
    while (done < size) {
        const ssize_t n = ::pread(fd, data + done, size - done, static_cast<off_t>(offset + done));
        if (n < 0) {
            if (errno == EINTR) continue;
            throw RuntimeError("spill file " + path.string() + ": cannot read " +
                               formatBytes(size) + " at offset " + std::to_string(offset) + ": " +
                               std::strerror(errno));
        }
        if (n == 0) break;
        done += static_cast<std::size_t>(n);
    }
    return done;
}

SpillCorruption corrupted(const std::filesystem::path& path, std::uint64_t offset,
                          const std::string& what) {
    return SpillCorruption(path.string() + ": offset " + std::to_string(offset) + ": " + what +
                           " (spill block corrupted; the run cannot trust it)");
}

/// 0 = no fault injected (see the file comment).
std::uint64_t faultBlockNumber() {
    static const std::uint64_t number = [] {
        const char* text = std::getenv("RANGEFLOW_FAULT_CORRUPT_SPILL");
        if (!text || !*text) return std::uint64_t{0};
        char* end = nullptr;
        const unsigned long long n = std::strtoull(text, &end, 10);
        return *end == '\0' && text[0] != '-' ? std::uint64_t{n} : std::uint64_t{0};
    }();
    return number;
}

std::atomic<std::uint64_t> gBlocksAppended{0};

/// Flips the middle byte of the block just written, on disk only (the caller's copy stays good), so
/// nothing but the read-back checks can notice it.
void injectFaultIfDue(int fd, const std::filesystem::path& path, std::uint64_t offset,
                      const std::vector<unsigned char>& block) {
    const std::uint64_t due = faultBlockNumber();
    if (due == 0 || gBlocksAppended.fetch_add(1) + 1 != due) return;
    const std::size_t at = block.size() / 2;
    const unsigned char flipped = static_cast<unsigned char>(block[at] ^ 0xFF);
    std::size_t written = 0;
    if (const int err = pwriteAll(fd, &flipped, 1, offset + at, written))
        throw RuntimeError("spill file " + path.string() + ": RANGEFLOW_FAULT_CORRUPT_SPILL: " +
                           "cannot write offset " + std::to_string(offset + at) + ": " +
                           std::strerror(err));
}

} // namespace

std::uint32_t crc32cPortable(const void* data, std::size_t size, std::uint32_t crc) {
    const auto& t = kCrc32cTables;
    const auto* p = static_cast<const unsigned char*>(data);
    crc = ~crc;
    for (; size >= 8; p += 8, size -= 8) {
        const std::uint32_t lo = load32(p) ^ crc;
        const std::uint32_t hi = load32(p + 4);
        crc = t[7][lo & 0xFF] ^ t[6][(lo >> 8) & 0xFF] ^ t[5][(lo >> 16) & 0xFF] ^ t[4][lo >> 24] ^
              t[3][hi & 0xFF] ^ t[2][(hi >> 8) & 0xFF] ^ t[1][(hi >> 16) & 0xFF] ^ t[0][hi >> 24];
    }
    for (; size > 0; ++p, --size) crc = (crc >> 8) ^ t[0][(crc ^ *p) & 0xFF];
    return ~crc;
}

namespace {

#if defined(__x86_64__)
/// SSE 4.2's crc32 instruction computes this very CRC (Castagnoli, reflected) 8 bytes a step:
/// about 5x the tables' speed, which matters once every output byte is summed as it is written.
__attribute__((target("sse4.2"))) std::uint32_t crc32cSse42(const void* data, std::size_t size,
                                                            std::uint32_t crc) {
    const auto* p = static_cast<const unsigned char*>(data);
    std::uint64_t c = ~crc;
    for (; size >= 8; p += 8, size -= 8) {
        std::uint64_t word = 0;
        std::memcpy(&word, p, sizeof word);
        c = __builtin_ia32_crc32di(c, word);
    }
    auto c32 = static_cast<std::uint32_t>(c);
    for (; size > 0; ++p, --size) c32 = __builtin_ia32_crc32qi(c32, *p);
    return ~c32;
}
#endif

using Crc32cFunction = std::uint32_t (*)(const void*, std::size_t, std::uint32_t);

Crc32cFunction fastestCrc32c() {
#if defined(__x86_64__)
    if (__builtin_cpu_supports("sse4.2")) return crc32cSse42;
#endif
    return crc32cPortable;
}

/// The operator that appends 2^k zero bytes to a CRC register, for k = 0..63, as 32 x 32 GF(2)
/// matrices (column i = the image of bit i): zlib's crc32_combine method, tabulated once.
using Gf2Matrix = std::array<std::uint32_t, 32>;

std::uint32_t times(const Gf2Matrix& m, std::uint32_t v) {
    std::uint32_t sum = 0;
    for (std::size_t i = 0; v != 0; ++i, v >>= 1)
        if (v & 1) sum ^= m[i];
    return sum;
}

Gf2Matrix squared(const Gf2Matrix& m) {
    Gf2Matrix out{};
    for (std::size_t i = 0; i < 32; ++i) out[i] = times(m, m[i]);
    return out;
}

const std::array<Gf2Matrix, 64>& zeroBytesOperators() {
    static const std::array<Gf2Matrix, 64> table = [] {
        constexpr std::uint32_t kReflectedPolynomial = 0x82F63B78;
        Gf2Matrix oneBit{};  // one zero bit: shift right, folding the polynomial in for bit 0
        oneBit[0] = kReflectedPolynomial;
        for (std::size_t i = 1; i < 32; ++i) oneBit[i] = std::uint32_t{1} << (i - 1);
        Gf2Matrix op = squared(squared(squared(oneBit)));  // 8 bits = one byte
        std::array<Gf2Matrix, 64> t{};
        for (auto& entry : t) {
            entry = op;
            op = squared(op);
        }
        return t;
    }();
    return table;
}

} // namespace

std::uint32_t crc32c(const void* data, std::size_t size, std::uint32_t crc) {
    static const Crc32cFunction fastest = fastestCrc32c();
    return fastest(data, size, crc);
}

std::uint32_t crc32cCombine(std::uint32_t crcA, std::uint32_t crcB, std::uint64_t sizeB) {
    // crc(A B) = crc(A) shifted through |B| zero bytes, xor crc(B): the pre- and post-inversions
    // cancel (both are all ones).
    const auto& ops = zeroBytesOperators();
    for (std::size_t k = 0; sizeB != 0; ++k, sizeB >>= 1)
        if (sizeB & 1) crcA = times(ops[k], crcA);
    return crcA ^ crcB;
}

struct SpillFile::Segment {
    std::filesystem::path path;
    std::shared_ptr<const FileDescriptor> file; // null once the segment is deleted
    std::uint64_t endBytes = 0;
    std::uint64_t liveBlocks = 0;
};

SpillFile::SpillFile(std::filesystem::path dir, std::string stem, std::uint64_t segmentBytes,
                     int zstdLevel)
    : mDir(std::move(dir)), mStem(std::move(stem)), mSegmentBytes(segmentBytes),
      mZstdLevel(zstdLevel) {
    if (zstdLevel < ZSTD_minCLevel() || zstdLevel > ZSTD_maxCLevel())
        throw std::invalid_argument("spill: zstd level " + std::to_string(zstdLevel) + " must be " +
                                    std::to_string(ZSTD_minCLevel()) + ".." +
                                    std::to_string(ZSTD_maxCLevel()));
}

SpillFile::~SpillFile() {
    for (auto& segment : mSegments)
        if (segment->file) deleteSegment(*segment);
}

std::filesystem::path SpillFile::segmentPath(std::uint32_t segment) const {
    char number[16];
    std::snprintf(number, sizeof number, "%06u", static_cast<unsigned>(segment));
    return mDir / (mStem + "." + number + ".spill");
}

SpillFile::Segment& SpillFile::appendSegment() {
    if (!mSegments.empty() && mSegments.back()->endBytes < mSegmentBytes) return *mSegments.back();

    std::error_code ec;
    std::filesystem::create_directories(mDir, ec);
    if (ec)
        throw RuntimeError("spill directory " + mDir.string() + ": cannot create: " + ec.message() +
                           " (point --work at a writable directory)");
    auto segment = std::make_unique<Segment>();
    segment->path = segmentPath(static_cast<std::uint32_t>(mSegments.size()));
    const int fd = ::open(segment->path.c_str(), O_CREAT | O_TRUNC | O_RDWR | O_CLOEXEC, 0600);
    if (fd < 0)
        throw RuntimeError("spill file " + segment->path.string() + ": cannot create: " +
                           std::strerror(errno) + " (point --work at a writable directory)");
    segment->file = std::make_shared<const FileDescriptor>(fd);

    // The segment we leave may already be fully released; only now is it no longer the append
    // segment, so only now can it go.
    if (!mSegments.empty() && mSegments.back()->file && mSegments.back()->liveBlocks == 0)
        deleteSegment(*mSegments.back());
    mSegments.push_back(std::move(segment));
    return *mSegments.back();
}

void SpillFile::deleteSegment(Segment& segment) {
    segment.file.reset();
    segment.endBytes = 0;
    std::error_code ec;
    std::filesystem::remove(segment.path, ec);
}

std::uint64_t SpillFile::blockBound(std::string_view kind, std::uint64_t rawBytes) {
    return kPrefixBytes + kind.size() + kFieldsBytes +
           ZSTD_compressBound(static_cast<std::size_t>(rawBytes)) + kCrcBytes;
}

SpillBlockRef SpillFile::append(std::string_view kind, std::uint32_t stream, std::uint64_t seq,
                                const std::vector<std::byte>& raw) {
    if (kind.size() > kSpillMaxKindBytes)
        throw std::invalid_argument("spill: kind '" + std::string(kind) + "' is " +
                                    std::to_string(kind.size()) + " bytes, at most " +
                                    std::to_string(kSpillMaxKindBytes) + " allowed");
    if (raw.size() > kMaxStoredChunkBytes)
        throw RuntimeError("spill: a chunk of '" + std::string(kind) + "' serializes to " +
                           formatBytes(raw.size()) + ", more than the largest chunk the engine "
                           "stores (" + formatBytes(kMaxStoredChunkBytes) + ")");

    const std::size_t headerBytes = kPrefixBytes + kind.size() + kFieldsBytes;
    std::vector<unsigned char> block(headerBytes + ZSTD_compressBound(raw.size()) + kCrcBytes);
    ZSTD_CCtx* cctx = zstdContexts().compressor;
    ZSTD_CCtx_setParameter(cctx, ZSTD_c_compressionLevel, mZstdLevel);
    ZSTD_CCtx_setParameter(cctx, ZSTD_c_checksumFlag, 1);
    const std::size_t frameBytes =
        ZSTD_compress2(cctx, block.data() + headerBytes, block.size() - headerBytes - kCrcBytes,
                       raw.data(), raw.size());
    if (ZSTD_isError(frameBytes))
        throw RuntimeError("spill: zstd cannot compress " + formatBytes(raw.size()) + ": " +
                           ZSTD_getErrorName(frameBytes));

    unsigned char* p = block.data();
    store32(p, kMagic);
    store32(p + 4, kFormatVersion);
    store32(p + 8, static_cast<std::uint32_t>(kind.size()));
    std::memcpy(p + kPrefixBytes, kind.data(), kind.size());
    p += kPrefixBytes + kind.size();
    store32(p, stream);
    store64(p + 4, seq);
    store64(p + 12, raw.size());
    store64(p + 20, frameBytes);
    block.resize(headerBytes + frameBytes + kCrcBytes);
    store32(block.data() + headerBytes + frameBytes,
            crc32c(block.data(), headerBytes + frameBytes));

    // The write stays under the lock: a failed write is truncated back to where it started,
    // which is only safe while no later block can have been placed behind it.
    std::lock_guard lock(mMutex);
    Segment& segment = appendSegment();
    const std::uint64_t offset = segment.endBytes;
    std::size_t written = 0;
    if (const int err =
            pwriteAll(segment.file->get(), block.data(), block.size(), offset, written)) {
        std::string message = "spill file " + segment.path.string() + ": cannot write " +
                              formatBytes(block.size()) + " at offset " + std::to_string(offset) +
                              ": " + std::strerror(err);
        if (err == ENOSPC || err == EDQUOT)
            message += " (free disk space or point --work at a larger disk)";
        if (::ftruncate(segment.file->get(), static_cast<off_t>(offset)) != 0)
            message += "; truncating back to offset " + std::to_string(offset) +
                       " also failed: " + std::strerror(errno);
        throw RuntimeError(message);
    }
    injectFaultIfDue(segment.file->get(), segment.path, offset, block);
    segment.endBytes += block.size();
    ++segment.liveBlocks;
    mBytesWritten += block.size();
    mRawBytesWritten += raw.size();
    return SpillBlockRef{static_cast<std::uint32_t>(mSegments.size() - 1), offset, block.size(),
                         raw.size()};
}

SpillBlock decodeSpillBlock(const unsigned char* block, std::size_t blockBytes,
                            std::uint64_t expectedRawBytes, const std::filesystem::path& path,
                            std::uint64_t offset) {
    if (blockBytes < kFixedBytes)
        throw corrupted(path, offset,
                        "block of " + std::to_string(blockBytes) +
                            " bytes is shorter than the smallest block (" +
                            std::to_string(kFixedBytes) + " bytes)");
    const unsigned char* p = block;
    if (const std::uint32_t magic = load32(p); magic != kMagic)
        throw corrupted(path, offset, "bad magic " + hex32(magic) + " (expected \"RFSB\")");
    if (const std::uint32_t version = load32(p + 4); version != kFormatVersion)
        throw corrupted(path, offset + 4,
                        "format version " + std::to_string(version) + ", expected " +
                            std::to_string(kFormatVersion));
    const std::uint32_t kindBytes = load32(p + 8);
    if (kindBytes > kSpillMaxKindBytes || kFixedBytes + kindBytes > blockBytes)
        throw corrupted(path, offset + 8,
                        "kind length " + std::to_string(kindBytes) + " must be 0.." +
                            std::to_string(std::min(kSpillMaxKindBytes, blockBytes - kFixedBytes)));

    const std::size_t fieldsAt = kPrefixBytes + kindBytes;
    const std::size_t frameAt = fieldsAt + kFieldsBytes;
    const std::uint64_t rawBytes = load64(p + fieldsAt + 12);
    if (rawBytes != expectedRawBytes)
        throw corrupted(path, offset + fieldsAt + 12,
                        "raw size " + std::to_string(rawBytes) + ", expected " +
                            std::to_string(expectedRawBytes));
    const std::uint64_t frameBytes = load64(p + fieldsAt + 20);
    if (frameBytes != blockBytes - frameAt - kCrcBytes)
        throw corrupted(path, offset + fieldsAt + 20,
                        "compressed size " + std::to_string(frameBytes) + ", expected " +
                            std::to_string(blockBytes - frameAt - kCrcBytes) + " for a block of " +
                            std::to_string(blockBytes) + " bytes");
    const std::size_t crcAt = blockBytes - kCrcBytes;
    const std::uint32_t storedCrc = load32(p + crcAt);
    if (const std::uint32_t crc = crc32c(p, crcAt); crc != storedCrc)
        throw corrupted(path, offset + crcAt,
                        "CRC-32C " + hex32(crc) + " does not match the stored " + hex32(storedCrc));

    // The caller's expected size comes from the ref the writer made; these bounds hold for any
    // caller, before a byte is allocated (kMaxStoredChunkBytes).
    if (rawBytes > kMaxStoredChunkBytes || rawBytes > frameBytes * kZstdMaxExpansion + kZstdBlockBytes)
        throw corrupted(path, offset + fieldsAt + 12,
                        "raw size " + std::to_string(rawBytes) + " is more than " +
                            (rawBytes > kMaxStoredChunkBytes
                                 ? "the largest chunk the engine writes (" +
                                       formatBytes(kMaxStoredChunkBytes) + ")"
                                 : "a zstd frame of " + std::to_string(frameBytes) +
                                       " bytes can hold"));
    SpillBlock out;
    out.kind.assign(reinterpret_cast<const char*>(p + kPrefixBytes), kindBytes);
    out.stream = load32(p + fieldsAt);
    out.seq = load64(p + fieldsAt + 4);
    out.raw.resize(static_cast<std::size_t>(rawBytes));
    const std::size_t decoded =
        ZSTD_decompressDCtx(zstdContexts().decompressor, out.raw.data(), out.raw.size(),
                            p + frameAt, static_cast<std::size_t>(frameBytes));
    if (ZSTD_isError(decoded))
        throw corrupted(path, offset + frameAt,
                        std::string("zstd: ") + ZSTD_getErrorName(decoded));
    if (decoded != rawBytes)
        throw corrupted(path, offset + frameAt,
                        "zstd frame holds " + std::to_string(decoded) + " bytes, expected " +
                            std::to_string(rawBytes));
    return out;
}

SpillBlock SpillFile::read(const SpillBlockRef& ref) const {
    std::shared_ptr<const FileDescriptor> file;
    std::filesystem::path path;
    {
        std::lock_guard lock(mMutex);
        if (ref.segment >= mSegments.size() || !mSegments[ref.segment]->file ||
            mSegments[ref.segment]->liveBlocks == 0)
            throw std::logic_error("spill " + segmentPath(ref.segment).string() +
                                   ": read of a block at offset " + std::to_string(ref.offset) +
                                   " that was released or never appended");
        file = mSegments[ref.segment]->file;
        path = mSegments[ref.segment]->path;
    }

    if (ref.blockBytes < kFixedBytes)
        throw corrupted(path, ref.offset,
                        "block of " + std::to_string(ref.blockBytes) +
                            " bytes is shorter than the smallest block (" +
                            std::to_string(kFixedBytes) + " bytes)");
    const auto blockBytes = static_cast<std::size_t>(ref.blockBytes);
    std::vector<unsigned char> block(blockBytes);
    const std::size_t got = preadAll(file->get(), block.data(), blockBytes, ref.offset, path);
    {
        std::lock_guard lock(mMutex);
        mBytesRead += got;
    }
    if (got < blockBytes)
        throw corrupted(path, ref.offset + got,
                        "file ends " + std::to_string(got) + " bytes into a block of " +
                            std::to_string(blockBytes) + " bytes");

    return decodeSpillBlock(block.data(), blockBytes, ref.rawBytes, path, ref.offset);
}

void SpillFile::release(const SpillBlockRef& ref) {
    std::lock_guard lock(mMutex);
    if (ref.segment >= mSegments.size() || !mSegments[ref.segment]->file ||
        mSegments[ref.segment]->liveBlocks == 0)
        throw std::logic_error("spill " + segmentPath(ref.segment).string() +
                               ": release of a block at offset " + std::to_string(ref.offset) +
                               " that was released or never appended");
    Segment& segment = *mSegments[ref.segment];
    if (--segment.liveBlocks > 0) return;
    if (ref.segment + 1 == mSegments.size()) {
        // Emptying the drained append segment keeps disk use at what is queued even for a queue
        // that never fills a segment; if the truncate fails the space is merely kept longer.
        if (::ftruncate(segment.file->get(), 0) == 0) segment.endBytes = 0;
        return;
    }
    deleteSegment(segment);
}

std::uint64_t SpillFile::bytesWritten() const {
    std::lock_guard lock(mMutex);
    return mBytesWritten;
}

std::uint64_t SpillFile::rawBytesWritten() const {
    std::lock_guard lock(mMutex);
    return mRawBytesWritten;
}

std::uint64_t SpillFile::bytesRead() const {
    std::lock_guard lock(mMutex);
    return mBytesRead;
}

std::uint64_t SpillFile::bytesOnDisk() const {
    std::lock_guard lock(mMutex);
    std::uint64_t total = 0;
    for (const auto& segment : mSegments)
        if (segment->file) total += segment->endBytes;
    return total;
}

} // namespace rf
