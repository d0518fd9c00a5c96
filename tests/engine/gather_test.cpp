/// @file
/// @brief Gathered streams: every stream's sub-stream of one name reaches a gathering operator as
/// one stream, member after member in name order, whatever the threads, the budget and the
/// order in which upstream finished.
#include "engine/errors.h"
#include "engine/graph.h"
#include "engine/scheduler.h"
#include "tests/support/collect_sink.h"
#include "tests/support/fake_source.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <atomic>
#include <string>

using namespace rf;
using namespace rf::test;

namespace {

/// Shorter to read in graphs below.
NodeSpec node(const std::string& id, const std::string& op, std::vector<std::string> inputs,
              std::map<std::string, ParamValue> given = {}) {
    return testNode(id, op, std::move(inputs), std::move(given));
}

std::string uniqueKey() {
    static std::atomic<int> counter{0};
    return "gather" + std::to_string(counter++);
}

struct Seen {
    /// Per output stream name: (source stream, block index) of each pass-through block, then the
    /// summary's member names and count.
    std::map<std::string, std::vector<std::pair<std::uint32_t, std::uint64_t>>> blocks;
    std::map<std::string, std::string> members;
    std::map<std::string, std::uint64_t> counted;
    RunReport report;
    std::uint64_t spilledBytes = 0;
};

Seen run(std::vector<NodeSpec> nodes, const std::string& key, int threads, std::uint64_t memory) {
    GraphSpec graph;
    graph.file = "test";
    graph.nodes = std::move(nodes);
    validateGraph(graph, testRegistry());
    TempDir work("rfgather");
    RunOptions options;
    options.threads = threads;
    options.memoryBytes = memoryWithBookkeeping(memory);
    options.workDir = work.path();
    Scheduler scheduler(graph, testRegistry(), options);
    Seen seen;
    seen.report = scheduler.run();
    Collected collected = takeCollected(key);
    for (const auto& [id, chunks] : collected.byStream) {
        const std::string& name = collected.streamNames[id];
        CHECK(collected.closes[id] == 1);
        for (const auto& bytes : chunks) {
            auto payload = TestBlock::decode(bytes);
            const auto& block = static_cast<const TestBlock&>(*payload);
            if (block.stream == 999999) {
                seen.members[name] = std::string(block.data.begin(), block.data.end());
                seen.counted[name] = block.index;
            } else {
                seen.blocks[name].emplace_back(block.stream, block.index);
            }
        }
    }
    for (const auto* n : seen.report.view()) seen.spilledBytes += n->spill.spilledBytes;
    return seen;
}

} // namespace

TEST_CASE("sub-streams of one name from every stream reach a gathering node as one stream, "
          "members in name order, across threads {1,2} x budget {48KiB,1GiB}",
          "[engine][gather]") {
    const int threads = GENERATE(1, 2);
    const std::uint64_t memory = GENERATE(std::uint64_t{48} << 10, std::uint64_t{1} << 30);
    const std::string key = uniqueKey();
    Seen seen = run({node("src", "fake_source", {},
                          {{"streams", std::int64_t{3}}, {"chunks", std::int64_t{40}},
                           {"chunk_bytes", std::int64_t{1500}}}),
                     node("split", "test_split", {"src"}, {{"parts", std::int64_t{4}}}),
                     node("add", "test_add", {"split"}, {{"amount", std::int64_t{1}}}),
                     node("gather", "test_gather", {"add"}),
                     node("sink", "collect_sink", {"gather"}, {{"key", key}})},
                    key, threads, memory);
    REQUIRE(seen.blocks.size() == 4);
    for (int part = 0; part < 4; ++part) {
        const std::string name = "part" + std::to_string(part);
        INFO(name);
        std::vector<std::pair<std::uint32_t, std::uint64_t>> expected;
        std::string members;
        for (std::uint32_t s = 0; s < 3; ++s) {
            for (std::uint64_t i = static_cast<std::uint64_t>(part); i < 40; i += 4)
                expected.emplace_back(s, i);
            members += "stream" + std::to_string(s) + "/" + name + "\n";
        }
        CHECK(seen.blocks[name] == expected);
        CHECK(seen.members[name] == members);
        CHECK(seen.counted[name] == expected.size());
    }
    CHECK(seen.report.summary.peakAccountedBytes <= seen.report.summary.budgetBytes);
    if (memory < (1u << 20)) CHECK(seen.spilledBytes > 0);  // 180 KB waited for the groups
}

TEST_CASE("Gather::All makes one stream 'all' of every input stream, in name order",
          "[engine][gather]") {
    const int threads = GENERATE(1, 2);
    const std::string key = uniqueKey();
    Seen seen = run({node("src", "fake_source", {},
                          {{"streams", std::int64_t{3}}, {"chunks", std::int64_t{5}},
                           {"chunk_bytes", std::int64_t{100}}}),
                     node("split", "test_split", {"src"}, {{"parts", std::int64_t{2}}}),
                     node("gather", "test_gather_all", {"split"}),
                     node("sink", "collect_sink", {"gather"}, {{"key", key}})},
                    key, threads, std::uint64_t{1} << 30);
    REQUIRE(seen.blocks.size() == 1);
    std::vector<std::pair<std::uint32_t, std::uint64_t>> expected;
    std::string members;
    for (std::uint32_t s = 0; s < 3; ++s)
        for (int part = 0; part < 2; ++part) {
            for (std::uint64_t i = static_cast<std::uint64_t>(part); i < 5; i += 2)
                expected.emplace_back(s, i);
            members += "stream" + std::to_string(s) + "/part" + std::to_string(part) + "\n";
        }
    CHECK(seen.blocks["all"] == expected);
    CHECK(seen.members["all"] == members);
}

TEST_CASE("a gathering node fed by plain streams groups them by their whole name",
          "[engine][gather]") {
    const std::string key = uniqueKey();
    Seen seen = run({node("src", "fake_source", {},
                          {{"streams", std::int64_t{2}}, {"chunks", std::int64_t{3}},
                           {"chunk_bytes", std::int64_t{10}}}),
                     node("gather", "test_gather", {"src"}),
                     node("sink", "collect_sink", {"gather"}, {{"key", key}})},
                    key, 2, std::uint64_t{1} << 30);
    REQUIRE(seen.blocks.size() == 2);
    CHECK(seen.members["stream0"] == "stream0\n");
    CHECK(seen.blocks["stream1"] ==
          std::vector<std::pair<std::uint32_t, std::uint64_t>>{{1, 0}, {1, 1}, {1, 2}});
}
