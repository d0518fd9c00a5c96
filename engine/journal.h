/// @file
/// @brief The run's journal: an append-only, checksummed log of completed units of work in the
/// work directory, so a rerun can skip what an interrupted run finished.
///
/// File format: records one after another, each `"RFJ1"`, u32 payload length, u32 CRC-32C of the
/// payload (little-endian), then the payload (JSON text). append() writes a record and
/// fdatasyncs it before returning, so a unit is journaled only after its outputs are durable
/// (they were written through AtomicFile, which fsyncs). A torn last record (a crash mid-append)
/// or any corrupt byte is found on open: that record and everything after it are ignored and
/// cut off the file, and discardedBytes() says how many bytes went. Thread-safe.
#pragma once

#include <cstdint>
#include <filesystem>
#include <mutex>
#include <string>
#include <vector>

namespace rf {

/// The valid records of the journal at `path`, without creating, cutting or locking anything
/// (for `rangeflow status`); none when it does not exist.
/// @throw RuntimeError naming the path on an I/O error.
std::vector<std::string> readJournalRecords(const std::filesystem::path& path);

class Journal {
public:
    /// Opens (creating if missing) and reads `path`.
    /// @throw RuntimeError naming the path on an I/O error.
    explicit Journal(std::filesystem::path path);
    ~Journal();
    Journal(const Journal&) = delete;
    Journal& operator=(const Journal&) = delete;

    /// The valid records found on open, in order (not those appended since).
    const std::vector<std::string>& records() const { return mRecords; }
    /// Bytes cut off the end on open because they were not a valid record.
    std::uint64_t discardedBytes() const { return mDiscarded; }
    const std::filesystem::path& path() const { return mPath; }

    /// Appends one record durably. @throw RuntimeError naming the path on an I/O error (for
    /// example a full disk: the partial record is then cut off again, so the file stays valid).
    void append(const std::string& payload);

private:
    std::filesystem::path mPath;
    int mFd = -1;
    std::uint64_t mEnd = 0;  ///< bytes of valid records
    std::vector<std::string> mRecords;
    std::uint64_t mDiscarded = 0;
    std::mutex mMutex;
};

} // namespace rf
