/// @file
/// @brief CommitQueue: files published by its thread, actions only after the files queued before
/// them, one directory fsync per group, a full queue makes the submitter wait, the first failure
/// drops what follows and is thrown, bookkeeping accounted while it waits.
#include "engine/commit_queue.h"

#include "engine/errors.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <atomic>
#include <chrono>
#include <future>
#include <thread>

namespace {

using rf::AtomicFile;
using rf::CommitQueue;
namespace fs = std::filesystem;

std::unique_ptr<AtomicFile> writtenFile(const fs::path& path, const std::string& text) {
    auto file = std::make_unique<AtomicFile>(path);
    file->write(text.data(), text.size());
    return file;
}

/// An action that holds the queue's thread until release(), so that what is queued meanwhile
/// forms the next group. submitTo() returns once the thread runs it (its own group).
class Gate {
public:
    void submitTo(CommitQueue& queue) {
        queue.submitAfterDurable(
            [this] {
                mStarted.set_value();
                mOpen.get_future().wait();
            },
            0, 0);
        mStarted.get_future().wait();
    }
    void release() { mOpen.set_value(); }

private:
    std::promise<void> mStarted, mOpen;
};

} // namespace

TEST_CASE("commit queue publishes the files handed to it, and runs an action only once every "
          "file queued before it is under its final name",
          "[engine][commit_queue]") {
    rf::test::TempDir dir("commits");
    rf::MemoryBudget budget(1 << 20, 1);
    CommitQueue queue(budget);
    queue.submit(writtenFile(dir / "a.ply", "aaa"), 0);
    queue.submit(writtenFile(dir / "sub" / "b.ply", "bbbb"), 0);
    std::string seen;
    queue.submitAfterDurable(
        [&] { seen = rf::test::readFileBytes(dir / "a.ply") + rf::test::readFileBytes(dir / "sub" / "b.ply"); },
        0, 0);
    queue.drain();
    CHECK(seen == "aaabbbb");
    CHECK(queue.filesCommitted() == 2);
    CHECK(budget.used() == 0);
    // No temporary is left beside the files.
    CHECK(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()) == 2);
}

TEST_CASE("commit queue: the files queued while its thread is busy form one group with one "
          "directory fsync, and their bookkeeping is accounted until done",
          "[engine][commit_queue]") {
    rf::test::TempDir dir("commits");
    rf::MemoryBudget budget(1 << 20, 1);
    CommitQueue queue(budget);
    Gate gate;
    gate.submitTo(queue);
    for (int i = 0; i < 10; ++i)
        queue.submit(writtenFile(dir / ("f" + std::to_string(i) + ".ply"), "x"), 0);
    CHECK(budget.used() > 10 * 2 * (dir / "f0.ply").native().size());
    CHECK_FALSE(fs::exists(dir / "f0.ply"));
    gate.release();
    queue.drain();
    for (int i = 0; i < 10; ++i) CHECK(fs::exists(dir / ("f" + std::to_string(i) + ".ply")));
    CHECK(queue.filesCommitted() == 10);
    CHECK(queue.directorySyncs() == 1);
    CHECK(budget.used() == 0);
}

TEST_CASE("commit queue: a worker that finds it full waits until an entry is done",
          "[engine][commit_queue]") {
    rf::test::TempDir dir("commits");
    rf::MemoryBudget budget(1 << 20, 1);
    CommitQueue queue(budget, 2);
    Gate gate;
    gate.submitTo(queue);
    queue.submit(writtenFile(dir / "one.ply", "1"), 0);
    std::atomic<bool> isSubmitted{false};
    std::thread worker([&] {
        queue.submit(writtenFile(dir / "two.ply", "2"), 0);
        isSubmitted = true;
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    CHECK_FALSE(isSubmitted.load());
    gate.release();
    worker.join();
    CHECK(isSubmitted.load());
    queue.drain();
    CHECK(rf::test::readFileBytes(dir / "two.ply") == "2");
}

TEST_CASE("commit queue: a file that cannot be published fails with its name, what was queued "
          "after it is dropped (no action runs, no file or temporary is left) and later submits "
          "throw",
          "[engine][commit_queue]") {
    rf::test::TempDir dir("commits");
    rf::MemoryBudget budget(1 << 20, 1);
    CommitQueue queue(budget);
    Gate gate;
    gate.submitTo(queue);
    // A non-empty folder stands where the file goes: the rename fails (EISDIR / ENOTEMPTY).
    const fs::path blocked = dir / "blocked.ply";
    fs::create_directories(blocked / "inside");
    queue.submit(writtenFile(blocked, "never"), 0);
    queue.submit(writtenFile(dir / "after.ply", "dropped"), 0);
    bool isRun = false;
    queue.submitAfterDurable([&] { isRun = true; }, 0, 0);
    gate.release();
    try {
        queue.drain();
        FAIL("the failed commit was not reported");
    } catch (const rf::RuntimeError& e) {
        CHECK_THAT(e.what(), Catch::Contains(blocked.string()) && Catch::Contains("rename"));
    }
    CHECK_FALSE(isRun);
    CHECK_FALSE(fs::exists(dir / "after.ply"));
    for (const auto& entry : fs::directory_iterator(dir.path()))
        CHECK(entry.path().filename() == "blocked.ply");
    const fs::path late = dir / "late.ply";
    CHECK_THROWS_AS(queue.submit(writtenFile(late, "late"), 0), rf::RuntimeError);
    CHECK_FALSE(fs::exists(late));
    CHECK(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()) == 1);
    CHECK(budget.used() == 0);
}

TEST_CASE("commit queue destroyed without drain drops what is queued and leaves no temporary",
          "[engine][commit_queue]") {
    rf::test::TempDir dir("commits");
    rf::MemoryBudget budget(1 << 20, 1);
    Gate gate;
    bool isRun = false;
    {
        CommitQueue queue(budget);
        gate.submitTo(queue);
        queue.submit(writtenFile(dir / "pending.ply", "p"), 0);
        queue.submitAfterDurable([&] { isRun = true; }, 0, 0);
        gate.release();
        // The gate's group may or may not have taken the rest with it: either way, once the
        // queue is gone no temporary is left, and a file is published only with its action run.
    }
    CHECK(fs::exists(dir / "pending.ply") == isRun);
    CHECK(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()) ==
          (isRun ? 1 : 0));
    CHECK(budget.used() == 0);
}
