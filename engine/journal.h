/// @file
/// @brief The run's journal: an append-only, checksummed log of completed units of work in the
/// work directory, so a rerun can skip what an interrupted run finished.
///
/// File format: records one after another, each `"RFJ1"`, u32 payload length, u32 CRC-32C of the
/// payload (little-endian), then the payload (JSON text). append() writes a record at once (a
/// killed process loses nothing appended); it is made durable by the first append at least
/// kSyncInterval after the last fdatasync, by sync() (the engine calls it when a run ends) or by
/// the destructor. A unit's
/// outputs are durable before its record is written (AtomicFile fsyncs them), so a power cut
/// can only lose the last records, whose units then run again; one fdatasync per unit cost a
/// merge of 10,000 voxels tens of seconds. A torn last record (a crash mid-append)
/// or any corrupt byte is found on open: that record and everything after it are ignored and
/// cut off the file, and discardedBytes() says how many bytes went. Thread-safe.
#pragma once

#include <chrono>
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
    /// Makes every record appended so far durable. @throw RuntimeError naming the path.
    void sync();

    /// Least time between two fdatasyncs while records are appended.
    static constexpr double kSyncInterval = 0.25;

private:
    void syncLocked();

    std::filesystem::path mPath;
    int mFd = -1;
    std::uint64_t mEnd = 0;  ///< bytes of valid records
    std::vector<std::string> mRecords;
    std::uint64_t mDiscarded = 0;
    std::mutex mMutex;
    bool mIsDirty = false;  ///< records appended since the last fdatasync
    std::chrono::steady_clock::time_point mLastSync = std::chrono::steady_clock::now();
};

} // namespace rf
