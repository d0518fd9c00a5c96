/// @file
/// @brief A checkpoint replayed into a run is read within the run's memory budget: a record that
/// declares a chunk larger than the budget's limit is refused, naming the file and the record's
/// offset, before anything is allocated for it; the checkpoint is deleted and the unit recomputed.
#include "engine/errors.h"
#include "engine/graph.h"
#include "engine/memory_budget.h"
#include "engine/params.h"
#include "engine/scheduler.h"
#include "tests/support/collect_sink.h"
#include "tests/support/fake_source.h"
#include "tests/support/forged_checkpoint.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

using namespace rf;
using namespace rf::test;
namespace fs = std::filesystem;

namespace {

constexpr std::uint64_t kMiB = 1ull << 20;

std::string uniqueKey() {
    static std::atomic<int> counter{0};
    return "replay-room-" + std::to_string(counter++);
}

/// src → kept (checkpointed) → plus → sink: changing `plus` replays kept's checkpoint.
RunReport runIn(const fs::path& work, std::int64_t amount, std::uint64_t memoryBytes,
                const std::string& key) {
    GraphSpec graph;
    graph.file = "test";
    graph.nodes = {testNode("src", "fake_source", {},
                            {{"chunks", std::int64_t{1000}}, {"chunk_bytes", std::int64_t{64}},
                             {"identity", std::string("v1")}}),
                   testNode("kept", "test_hold", {"src"}), testNode("plus", "test_add", {"kept"},
                                                                   {{"amount", amount}}),
                   testNode("sink", "collect_sink", {"plus"}, {{"key", key}})};
    graph.nodes[1].checkpoint = true;
    validateGraph(graph, testRegistry());
    RunOptions options;
    options.threads = 2;
    options.memoryBytes = memoryBytes;
    options.workDir = work;
    Scheduler scheduler(graph, testRegistry(), options);
    return scheduler.run();
}

std::vector<std::vector<std::byte>> chunksOf(const std::string& key) {
    Collected collected = takeCollected(key);
    REQUIRE(collected.byStream.size() == 1);
    return collected.byStream.begin()->second;
}

/// Restarts the kernel's peak-RSS count (VmHWM) of this process, so a check after a step sees that
/// step's peak, whatever tests ran before it in the same process.
void resetPeakRss() {
    std::ofstream clear("/proc/self/clear_refs");
    clear << "5";
    clear.flush();
    REQUIRE(clear.good());
}

std::uint64_t peakRssBytes() {
    std::ifstream status("/proc/self/status");
    std::string line;
    while (std::getline(status, line))
        if (line.rfind("VmHWM:", 0) == 0) return std::stoull(line.substr(6)) * 1024;  // in kB
    FAIL("no VmHWM in /proc/self/status");
    return 0;
}

} // namespace

TEST_CASE("a replayed checkpoint whose chunk record declares more than the run's memory budget is "
          "refused naming the file and offset, before it is allocated, and the unit is recomputed",
          "[engine][checkpoint][resume]") {
    TempDir work("rfreplayroom");
    const std::string key = uniqueKey();
    runIn(work.path(), 1, 1024 * kMiB, key);
    chunksOf(key);

    std::vector<fs::path> checkpoints;
    for (const auto& e : fs::recursive_directory_iterator(work.path() / "checkpoints" / "kept"))
        if (e.path().extension() == ".rfck") checkpoints.push_back(e.path());
    REQUIRE(checkpoints.size() == 1);
    const fs::path checkpoint = checkpoints.front();
    // 900 MiB: under the engine's 1 GiB cap on a stored chunk, over a 256 MiB run's budget.
    const std::uint64_t at = declareHugeChunk(checkpoint, 900);

    const std::uint64_t memory = 256 * kMiB;
    const std::string expected =
        checkpoint.string() + ": offset " + std::to_string(at) + ": chunk record: raw size " +
        std::to_string(900 * kMiB) + " is more than the memory budget can hold (" +
        formatBytes(MemoryBudget::accountedFor(memory)) + "): written by a run with more "
        "--memory, or corrupt; nothing was allocated for it";
    resetPeakRss();
    try {
        runIn(work.path(), 2, memory, key);
        FAIL("the run replayed the forged checkpoint without an error");
    } catch (const SpillCorruption& e) {
        INFO(e.what());
        CHECK_THAT(e.what(), Catch::Contains("node 'kept' (test_hold): " + expected));
        CHECK_THAT(e.what(), Catch::Contains("the checkpoint was deleted"));
    }
    // A zero-filled 900 MiB buffer would have raised the peak RSS past this.
    CHECK(peakRssBytes() < 512 * kMiB);
    CHECK_FALSE(fs::exists(checkpoint));
    takeCollected(key);

    // Running again (what `rangeflow run` does once after such an error) recomputes the unit and
    // gives what a fresh run gives.
    const RunReport again = runIn(work.path(), 2, memory, key);
    CHECK(again.summary.replayedUnits == 0);
    CHECK(again.find("src")->chunksOut == 1000);
    const auto recomputed = chunksOf(key);
    TempDir fresh("rfreplayroom");
    runIn(fresh.path(), 2, memory, key);
    CHECK(chunksOf(key) == recomputed);
}
