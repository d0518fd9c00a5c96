/// @file
/// @brief CommitQueue: the I/O thread, its groups, and the first failure.
#include "engine/commit_queue.h"

#include "engine/errors.h"

#include <algorithm>
#include <exception>
#include <utility>
#include <vector>

namespace rf {

namespace {

std::filesystem::path directoryOf(const std::filesystem::path& file) {
    return file.has_parent_path() ? file.parent_path() : std::filesystem::path(".");
}

} // namespace

CommitQueue::CommitQueue(MemoryBudget& budget, std::size_t capacity)
    : mBudget(budget), mCapacity(std::max<std::size_t>(capacity, 1)) {
    mThread = std::thread([this] { serve(); });
}

CommitQueue::~CommitQueue() {
    {
        std::lock_guard lock(mMutex);
        mIsStopping = true;
    }
    mWake.notify_all();
    mThread.join();
}

void CommitQueue::throwIfFailed() const {
    if (!mFailure.empty()) throw RuntimeError(mFailure);
}

void CommitQueue::waitForRoom(std::unique_lock<std::mutex>& lock) {
    mChanged.wait(lock, [&] {
        return !mFailure.empty() || mQueue.size() + mInProgress < mCapacity;
    });
    throwIfFailed();
}

void CommitQueue::submit(std::unique_ptr<AtomicFile> file, std::size_t tag) {
    const std::uint64_t bytes = sizeof(Entry) + sizeof(AtomicFile) +
                                file->finalPath().native().size() +
                                file->tempPath().native().size();
    Reservation memory = Reservation::overdraft(mBudget, bytes, tag);
    {
        std::unique_lock lock(mMutex);
        waitForRoom(lock);
        mQueue.push_back(Entry{std::move(file), {}, std::move(memory)});
    }
    mWake.notify_one();
}

void CommitQueue::submitAfterDurable(std::function<void()> action, std::uint64_t bytes,
                                     std::size_t tag) {
    Reservation memory = Reservation::overdraft(mBudget, sizeof(Entry) + bytes, tag);
    {
        std::unique_lock lock(mMutex);
        waitForRoom(lock);
        mQueue.push_back(Entry{nullptr, std::move(action), std::move(memory)});
    }
    mWake.notify_one();
}

void CommitQueue::drain() {
    std::unique_lock lock(mMutex);
    mChanged.wait(lock, [&] { return mQueue.empty() && !mIsGroupRunning; });
    throwIfFailed();
}

std::uint64_t CommitQueue::directorySyncs() const {
    std::lock_guard lock(mMutex);
    return mDirectorySyncs;
}

std::uint64_t CommitQueue::filesCommitted() const {
    std::lock_guard lock(mMutex);
    return mFilesCommitted;
}

void CommitQueue::serve() {
    std::unique_lock lock(mMutex);
    while (true) {
        mWake.wait(lock, [&] { return !mQueue.empty() || mIsStopping; });
        if (mIsStopping) return;
        std::deque<Entry> group;
        group.swap(mQueue);
        mInProgress = group.size();
        mIsGroupRunning = true;
        const bool isDropped = !mFailure.empty();
        lock.unlock();
        std::string failure = isDropped ? std::string() : commitGroup(group);
        // Dropped entries go here: their temporaries are removed, their actions never run.
        group.clear();
        lock.lock();
        if (mFailure.empty()) mFailure = std::move(failure);
        mInProgress = 0;
        mIsGroupRunning = false;
        mChanged.notify_all();
    }
}

std::string CommitQueue::commitGroup(std::deque<Entry>& group) {
    // One slot is freed as each entry is done, so workers refill the queue while the group runs.
    const auto done = [&] {
        std::lock_guard lock(mMutex);
        --mInProgress;
        mChanged.notify_all();
    };
    try {
        // Every file's writeback under way before the first fsync waits for its own.
        for (auto& entry : group)
            if (entry.file) entry.file->startWriteback();
        std::vector<std::pair<std::filesystem::path, std::filesystem::path>> directories;
        std::uint64_t files = 0;
        for (auto& entry : group) {
            if (!entry.file) continue;
            entry.file->commitExceptDirectory();
            ++files;
            const std::filesystem::path dir = directoryOf(entry.file->finalPath());
            if (std::none_of(directories.begin(), directories.end(),
                             [&](const auto& d) { return d.first == dir; }))
                directories.emplace_back(dir, entry.file->finalPath());
            entry.file.reset();
            done();
        }
        for (const auto& [dir, file] : directories) syncDirectory(dir, file);
        {
            std::lock_guard lock(mMutex);
            mFilesCommitted += files;
            mDirectorySyncs += directories.size();
        }
        for (auto& entry : group) {
            if (!entry.action) continue;
            entry.action();
            entry.action = nullptr;
            done();
        }
    } catch (const std::exception& e) {
        return e.what();
    }
    return {};
}

} // namespace rf
