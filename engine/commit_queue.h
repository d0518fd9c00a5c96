/// @file
/// @brief Output files made durable off the worker threads. A worker hands over a file it has
/// written completely (an AtomicFile not yet committed) and goes on computing; one engine-owned
/// I/O thread fsyncs it, renames it over its final name and fsyncs the directory. The files
/// waiting together form a group: each is fsync'd (after all were asked to start writeback) and
/// renamed, then each of their directories is fsync'd once for the whole group, where a commit
/// of its own would fsync it per file. Work that may happen only once those files are durable —
/// the journal record of the unit that wrote them — is queued behind them
/// (submitAfterDurable()) and runs in order on the same thread, after the group it was queued
/// in, so a power cut never leaves a journaled unit whose file is missing or partial, and never
/// a partial file under a final name (AtomicFile's temporaries).
///
/// Bounded: at most `capacity` entries wait or are being done (each holds the file's open
/// descriptor and a few hundred bytes, reserved in the memory budget as engine bookkeeping
/// while it waits); a worker that finds the queue full waits. The first failure (ENOSPC or EIO
/// at an fsync, a failed rename, an action that throws) is kept: everything queued after it is
/// dropped — temporaries removed, actions not run, so no unit whose file failed is journaled —
/// and the next submit() or drain() throws it, which fails the run with the file named.
#pragma once

#include "engine/atomic_file.h"
#include "engine/memory_budget.h"

#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

namespace rf {

class CommitQueue {
public:
    /// Enough for a directory's group to share its fsync among many files, few enough that the
    /// descriptors it holds stay far below the run's limit (tests run under ulimit -n 256).
    static constexpr std::size_t kCapacity = 16;

    /// Starts the I/O thread. `budget` outlives the queue.
    explicit CommitQueue(MemoryBudget& budget, std::size_t capacity = kCapacity);
    /// Drops what is still queued (temporaries removed, actions not run) and joins the thread:
    /// call drain() first to have it done.
    ~CommitQueue();
    CommitQueue(const CommitQueue&) = delete;
    CommitQueue& operator=(const CommitQueue&) = delete;

    /// Queues `file` to be fsync'd, renamed over its final path and its directory fsync'd;
    /// waits while the queue is full. `tag` is the node its bookkeeping is accounted to.
    /// @throw RuntimeError the first failure so far (`file` is dropped, its temporary removed).
    void submit(std::unique_ptr<AtomicFile> file, std::size_t tag);
    /// Queues `action` to run on the I/O thread once every file submitted before it is durable
    /// under its final name. `bytes` is what the action holds, accounted while it waits.
    /// @throw RuntimeError the first failure so far (`action` is dropped).
    void submitAfterDurable(std::function<void()> action, std::uint64_t bytes, std::size_t tag);
    /// Waits until everything submitted so far is done.
    /// @throw RuntimeError the first failure (of a commit or an action), if any.
    void drain();

    /// Directory fsyncs done, and those the files' own commits would have done: what grouping
    /// saved. Read after drain().
    std::uint64_t directorySyncs() const;
    std::uint64_t filesCommitted() const;

private:
    struct Entry {
        std::unique_ptr<AtomicFile> file;  ///< a file to commit, or null for an action
        std::function<void()> action;
        Reservation memory;
    };

    void serve();
    /// Does one group, without the lock. @return the first failure's message, "" if none.
    std::string commitGroup(std::deque<Entry>& group);
    void waitForRoom(std::unique_lock<std::mutex>& lock);
    void throwIfFailed() const;

    MemoryBudget& mBudget;
    const std::size_t mCapacity;
    mutable std::mutex mMutex;
    std::condition_variable mWake;     ///< entries queued, or stopping
    std::condition_variable mChanged;  ///< room freed, or the queue went idle
    std::deque<Entry> mQueue;
    std::size_t mInProgress = 0;  ///< entries the I/O thread took and has not finished
    std::string mFailure;         ///< the first failure; "" = none
    bool mIsGroupRunning = false;  ///< until its directories are fsync'd and its actions ran
    bool mIsStopping = false;
    std::uint64_t mDirectorySyncs = 0, mFilesCommitted = 0;
    std::thread mThread;  ///< last: starts once everything above is constructed
};

} // namespace rf
