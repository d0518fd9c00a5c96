/// @file
/// @brief AtomicFile: temporary + fsync + rename + directory fsync, and the CRC of what was written.
#include "engine/atomic_file.h"

#include "engine/errors.h"
#include "engine/params.h"
#include "engine/spill.h"

#include <algorithm>
#include <signal.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <iterator>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string_view>
#include <system_error>

#include <fcntl.h>
#include <unistd.h>

#include <vector>

namespace rf {

namespace {

std::filesystem::path directoryOf(const std::filesystem::path& path) {
    return path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
}

} // namespace

void removeDeadTemporaries(const std::filesystem::path& dir) noexcept {
    constexpr std::string_view marker = ".rf-tmp.";
    std::error_code ec;
    for (std::filesystem::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        const std::size_t at = name.rfind(marker);
        if (name.empty() || name[0] != '.' || at == std::string::npos) continue;
        const std::string pidText = name.substr(at + marker.size());
        if (pidText.empty() || pidText.size() > 9 ||
            pidText.find_first_not_of("0123456789") != std::string::npos)
            continue;
        const long pid = std::strtol(pidText.c_str(), nullptr, 10);
        if (pid <= 0 || (::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH)) {
            std::error_code ignored;
            std::filesystem::remove(it->path(), ignored);
        }
    }
}

void removeDeadTemporariesOnce(const std::filesystem::path& dir) noexcept {
    static std::mutex mutex;
    static std::set<std::filesystem::path> swept;
    try {
        std::error_code ec;
        std::filesystem::path key = std::filesystem::absolute(dir, ec).lexically_normal();
        if (ec) key = dir;
        {
            const std::lock_guard lock(mutex);
            if (!swept.insert(std::move(key)).second) return;
        }
        removeDeadTemporaries(dir);
    } catch (...) {  // allocation failure: a missed sweep only leaves a dead temporary behind
    }
}

AtomicFile::AtomicFile(std::filesystem::path finalPath) : mFinal(std::move(finalPath)) {
    if (!mFinal.has_filename())
        throw RuntimeError(mFinal.string() + ": cannot write a file here: the path names no file");
    removeDeadTemporariesOnce(directoryOf(mFinal));
    // Same directory as the final file, so the rename never crosses file systems.
    mTemp = mFinal.parent_path() /
            ("." + mFinal.filename().string() + ".rf-tmp." + std::to_string(::getpid()));
    const std::filesystem::path dir = directoryOf(mFinal);
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec)
        throw RuntimeError(mFinal.string() + ": cannot create its directory " + dir.string() +
                           ": " + ec.message());
    mFd = ::open(mTemp.c_str(), O_CREAT | O_TRUNC | O_WRONLY | O_CLOEXEC, 0644);
    if (mFd < 0)
        throw RuntimeError(mFinal.string() + ": cannot create the temporary file " +
                           mTemp.string() + ": " + std::strerror(errno));
}

AtomicFile::~AtomicFile() {
    if (mFd >= 0) ::close(mFd);
    if (!mCommitted) ::unlink(mTemp.c_str());
}

void AtomicFile::fail(const std::string& what, int err, std::size_t missingBytes) {
    // A temporary that missed a write must never be published, whatever the caller does next.
    mFailed = true;
    std::string message = mFinal.string() + ": " + what + ": " + std::strerror(err);
    if (err == ENOSPC || err == EDQUOT) {
        if (missingBytes > 0)
            message += ": needed " + std::to_string(missingBytes) + " more bytes (" +
                       formatBytes(missingBytes) + ")";
        message += " (free disk space or write the output to a larger disk)";
    }
    throw RuntimeError(message);
}

void AtomicFile::write(const void* data, std::size_t size) { writeAt(mEnd, data, size); }

void AtomicFile::writeAt(std::uint64_t offset, const void* data, std::size_t size) {
    if (mFd < 0) throw std::logic_error(mFinal.string() + ": write after commit");
    const auto* bytes = static_cast<const unsigned char*>(data);
    std::size_t done = 0;
    while (done < size) {
        const ssize_t n =
            ::pwrite(mFd, bytes + done, size - done, static_cast<off_t>(offset + done));
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0)
            fail("cannot write " + formatBytes(size) + " at offset " + std::to_string(offset),
                 n < 0 ? errno : ENOSPC, size - done);
        done += static_cast<std::size_t>(n);
    }
    if (mIsContentKnown) noteRegion(offset, size, crc32c(data, size));
    mEnd = std::max(mEnd, offset + size);
    noteWritten(size);
}

void AtomicFile::noteRegion(std::uint64_t offset, std::uint64_t size, std::uint32_t crc) {
    if (size == 0) return;
    const std::uint64_t end = offset + size;
    // The common case: appending after the last region.
    if (!mRegions.empty()) {
        auto last = std::prev(mRegions.end());
        if (last->second.end == offset) {
            last->second.crc32c = crc32cCombine(last->second.crc32c, crc, size);
            last->second.end = end;
            return;
        }
    }
    auto next = mRegions.lower_bound(offset);
    if (next != mRegions.end() && next->first < end) {
        mIsContentKnown = false;  // overwrites bytes written before: their CRC is lost
        mRegions.clear();
        return;
    }
    if (next != mRegions.begin()) {
        auto before = std::prev(next);
        if (before->second.end > offset) {
            mIsContentKnown = false;
            mRegions.clear();
            return;
        }
        if (before->second.end == offset) {
            before->second.crc32c = crc32cCombine(before->second.crc32c, crc, size);
            before->second.end = end;
            if (next != mRegions.end() && next->first == end) {
                before->second.crc32c = crc32cCombine(before->second.crc32c, next->second.crc32c,
                                                      next->second.end - next->first);
                before->second.end = next->second.end;
                mRegions.erase(next);
            }
            return;
        }
    }
    Region region{end, crc};
    if (next != mRegions.end() && next->first == end) {
        region.crc32c = crc32cCombine(crc, next->second.crc32c, next->second.end - next->first);
        region.end = next->second.end;
        mRegions.erase(next);
    }
    mRegions.emplace(offset, region);
}

std::optional<FileContent> AtomicFile::content() const {
    if (!mIsContentKnown) return std::nullopt;
    if (mRegions.empty()) {
        if (mEnd != 0) return std::nullopt;  // resized, never written: a hole
        return FileContent{.exists = true, .size = 0, .crc32c = 0};
    }
    const auto& [offset, region] = *mRegions.begin();
    if (mRegions.size() != 1 || offset != 0 || region.end != mEnd) return std::nullopt;
    return FileContent{.exists = true, .size = mEnd, .crc32c = region.crc32c};
}

void AtomicFile::noteWritten(std::uint64_t bytes) noexcept {
    mWrittenSinceWriteback += bytes;
    if (mWrittenSinceWriteback < kWritebackStepBytes) return;
    mWrittenSinceWriteback = 0;
    // Only a hint (the whole file, as writes may land anywhere): a failure shows again, and is
    // reported, at commit()'s fsync.
    (void)::sync_file_range(mFd, 0, 0, SYNC_FILE_RANGE_WRITE);
}

void AtomicFile::appendFrom(int fd, std::uint64_t size, const std::filesystem::path& source,
                            std::optional<std::uint32_t> sourceCrc32c) {
    if (mFd < 0) throw std::logic_error(mFinal.string() + ": write after commit");
    const std::uint64_t start = mEnd;
    // The buffered copy below goes through writeAt(), which would sum the bytes itself.
    const bool wasContentKnown = mIsContentKnown;
    mIsContentKnown = false;
    loff_t from = 0;
    loff_t to = static_cast<loff_t>(mEnd);
    bool isKernelCopy = true;
    while (static_cast<std::uint64_t>(from) < size) {
        const std::uint64_t left = size - static_cast<std::uint64_t>(from);
        ssize_t n = -1;
        if (isKernelCopy) {
            n = ::copy_file_range(fd, &from, mFd, &to, static_cast<std::size_t>(left), 0);
            if (n < 0 && (errno == EXDEV || errno == EINVAL || errno == ENOSYS ||
                          errno == EOPNOTSUPP)) {
                isKernelCopy = false;  // not between these files: copy through a buffer
                continue;
            }
            if (n < 0 && errno == EINTR) continue;
            if (n < 0 && errno != ENOSPC && errno != EDQUOT)
                throw RuntimeError(mFinal.string() + ": cannot copy " + formatBytes(left) +
                                   " from " + source.string() + ": " + std::strerror(errno));
            if (n < 0)
                fail("cannot write " + formatBytes(left) + " at offset " + std::to_string(to),
                     errno, static_cast<std::size_t>(left));
            noteWritten(static_cast<std::uint64_t>(n));
        } else {
            std::vector<char> buffer(static_cast<std::size_t>(std::min<std::uint64_t>(left, 1 << 20)));
            n = ::pread(fd, buffer.data(), buffer.size(), from);
            if (n < 0 && errno == EINTR) continue;
            if (n < 0)
                throw RuntimeError(mFinal.string() + ": cannot read " + source.string() + ": " +
                                   std::strerror(errno));
            if (n > 0) {
                writeAt(static_cast<std::uint64_t>(to), buffer.data(), static_cast<std::size_t>(n));
                from += n;
                to += n;
            }
        }
        if (n == 0)
            throw RuntimeError(mFinal.string() + ": " + source.string() + " ends after " +
                               std::to_string(from) + " of the " + std::to_string(size) +
                               " bytes to copy");
    }
    mEnd = std::max(mEnd, static_cast<std::uint64_t>(to));
    mIsContentKnown = wasContentKnown && sourceCrc32c.has_value();
    if (mIsContentKnown)
        noteRegion(start, size, *sourceCrc32c);
    else
        mRegions.clear();
}

void AtomicFile::resize(std::uint64_t size) {
    if (mFd < 0) throw std::logic_error(mFinal.string() + ": resize after commit");
    if (::ftruncate(mFd, static_cast<off_t>(size)) != 0)
        fail("cannot resize to " + std::to_string(size) + " bytes", errno,
             size > mEnd ? static_cast<std::size_t>(size - mEnd) : 0);
    if (!mRegions.empty() && std::prev(mRegions.end())->second.end > size) {
        mIsContentKnown = false;  // the cut region's CRC would have to be summed again
        mRegions.clear();
    }
    mEnd = size;
}

void syncDirectory(const std::filesystem::path& dir, const std::filesystem::path& forFile) {
    const int dirFd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dirFd < 0)
        throw RuntimeError(forFile.string() + ": renamed, but cannot open its directory " +
                           dir.string() + " to fsync it: " + std::strerror(errno));
    // EINVAL: the file system does not support fsync on directories, so there is nothing to do.
    const bool isSynced = ::fsync(dirFd) == 0 || errno == EINVAL;
    const int syncErr = errno;
    ::close(dirFd);
    if (!isSynced)
        throw RuntimeError(forFile.string() + ": renamed, but cannot fsync its directory " +
                           dir.string() + ": " + std::strerror(syncErr));
}

void AtomicFile::startWriteback() noexcept {
    if (mFd >= 0) (void)::sync_file_range(mFd, 0, 0, SYNC_FILE_RANGE_WRITE);
}

std::optional<FileContent> AtomicFile::commitExceptDirectory() {
    if (mCommitted) throw std::logic_error(mFinal.string() + ": committed twice");
    if (mFailed)
        throw std::logic_error(mFinal.string() + ": commit after a failed write; the temporary " +
                               mTemp.string() + " is incomplete and is not published");
    if (::fsync(mFd) != 0) fail("cannot flush " + formatBytes(mEnd) + " to disk (fsync)", errno, 0);
    const int fd = mFd;
    mFd = -1;
    if (::close(fd) != 0) fail("cannot close the temporary file " + mTemp.string(), errno, 0);
    if (::rename(mTemp.c_str(), mFinal.c_str()) != 0)
        fail("cannot rename the temporary file " + mTemp.string() + " over it", errno, 0);
    mCommitted = true;
    return content();
}

std::optional<FileContent> AtomicFile::commit() {
    std::optional<FileContent> published = commitExceptDirectory();
    // Without this the rename itself may not survive a crash.
    syncDirectory(directoryOf(mFinal), mFinal);
    return published;
}

void writeFileAtomically(const std::filesystem::path& path, const std::string& contents) {
    AtomicFile file(path);
    file.write(contents.data(), contents.size());
    file.commit();
}

} // namespace rf
