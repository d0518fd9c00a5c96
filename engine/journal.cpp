/// @file
/// @brief Journal: read valid records, cut the rest, append with fdatasync.
#include "engine/journal.h"

#include "engine/errors.h"
#include "engine/params.h"
#include "engine/spill.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace rf {

namespace {

constexpr char kMagic[4] = {'R', 'F', 'J', '1'};
constexpr std::size_t kHeaderBytes = 12;
// A record longer than this is taken as corruption of its length field.
constexpr std::uint32_t kMaxRecordBytes = 64u << 20;

std::uint32_t readU32(const unsigned char* p) {
    return std::uint32_t(p[0]) | std::uint32_t(p[1]) << 8 | std::uint32_t(p[2]) << 16 |
           std::uint32_t(p[3]) << 24;
}

void writeU32(unsigned char* p, std::uint32_t v) {
    for (int k = 0; k < 4; ++k) p[k] = static_cast<unsigned char>(v >> (8 * k));
}

std::vector<unsigned char> readAll(int fd, const std::filesystem::path& path) {
    std::vector<unsigned char> bytes;
    unsigned char buffer[1 << 16];
    while (true) {
        const ssize_t n = ::read(fd, buffer, sizeof buffer);
        if (n < 0) {
            if (errno == EINTR) continue;
            throw RuntimeError(path.string() + ": cannot read the journal: " + std::strerror(errno));
        }
        if (n == 0) break;
        bytes.insert(bytes.end(), buffer, buffer + n);
    }
    return bytes;
}

/// The records of `bytes` up to the first one that is not valid. @return the valid bytes.
std::size_t parseRecords(const std::vector<unsigned char>& bytes, std::vector<std::string>& records) {
    std::size_t at = 0;
    while (bytes.size() - at >= kHeaderBytes) {
        const unsigned char* h = bytes.data() + at;
        if (std::memcmp(h, kMagic, 4) != 0) break;
        const std::uint32_t length = readU32(h + 4);
        if (length > kMaxRecordBytes || bytes.size() - at - kHeaderBytes < length) break;
        const unsigned char* payload = h + kHeaderBytes;
        if (crc32c(payload, length) != readU32(h + 8)) break;
        records.emplace_back(reinterpret_cast<const char*>(payload), length);
        at += kHeaderBytes + length;
    }
    return at;
}

} // namespace

std::vector<std::string> readJournalRecords(const std::filesystem::path& path) {
    std::vector<std::string> records;
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        if (errno == ENOENT) return records;
        throw RuntimeError(path.string() + ": cannot open the journal: " + std::strerror(errno));
    }
    try {
        parseRecords(readAll(fd, path), records);
    } catch (...) {
        ::close(fd);
        throw;
    }
    ::close(fd);
    return records;
}

Journal::Journal(std::filesystem::path path) : mPath(std::move(path)) {
    mFd = ::open(mPath.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (mFd < 0)
        throw RuntimeError(mPath.string() + ": cannot open the journal: " + std::strerror(errno));
    const std::vector<unsigned char> bytes = readAll(mFd, mPath);
    const std::size_t at = parseRecords(bytes, mRecords);
    mEnd = at;
    mDiscarded = bytes.size() - at;
    if (mDiscarded > 0 && (::ftruncate(mFd, static_cast<off_t>(mEnd)) != 0 || ::fsync(mFd) != 0))
        throw RuntimeError(mPath.string() + ": cannot cut off its invalid last " +
                           formatBytes(mDiscarded) + ": " + std::strerror(errno));
}

Journal::~Journal() {
    if (mFd < 0) return;
    if (mIsDirty) (void)::fdatasync(mFd);  // best effort: a destructor cannot report
    ::close(mFd);
}

void Journal::sync() {
    const std::lock_guard lock(mMutex);
    syncLocked();
}

void Journal::syncLocked() {
    if (!mIsDirty) return;
    if (::fdatasync(mFd) != 0)
        throw RuntimeError(mPath.string() + ": cannot flush the journal to disk: " +
                           std::strerror(errno));
    mIsDirty = false;
    mLastSync = std::chrono::steady_clock::now();
}

void Journal::append(const std::string& payload) {
    if (payload.size() > kMaxRecordBytes)
        throw RuntimeError(mPath.string() + ": journal record of " + formatBytes(payload.size()) +
                           " is larger than the " + formatBytes(kMaxRecordBytes) + " allowed");
    std::vector<unsigned char> record(kHeaderBytes + payload.size());
    std::memcpy(record.data(), kMagic, 4);
    writeU32(record.data() + 4, static_cast<std::uint32_t>(payload.size()));
    writeU32(record.data() + 8, crc32c(payload.data(), payload.size()));
    std::memcpy(record.data() + kHeaderBytes, payload.data(), payload.size());
    const std::lock_guard lock(mMutex);
    std::size_t done = 0;
    while (done < record.size()) {
        const ssize_t n = ::pwrite(mFd, record.data() + done, record.size() - done,
                                   static_cast<off_t>(mEnd + done));
        if (n < 0) {
            const int error = errno;
            if (::ftruncate(mFd, static_cast<off_t>(mEnd)) != 0) {
                // The next open cuts the partial record off anyway.
            }
            throw RuntimeError(mPath.string() + ": cannot append " + formatBytes(record.size()) +
                               " to the journal: " + std::strerror(error));
        }
        done += static_cast<std::size_t>(n);
    }
    mEnd += record.size();
    mIsDirty = true;
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - mLastSync).count() >=
        kSyncInterval)
        syncLocked();
}

} // namespace rf
