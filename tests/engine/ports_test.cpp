/// @file
/// @brief Nodes with several output ports: each port's sub-streams reach that port's consumers
/// only, an operator learns which ports are taken, and checkpoints replay every port faithfully.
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

NodeSpec node(const std::string& id, const std::string& op, std::vector<std::string> inputs,
              std::map<std::string, ParamValue> given = {}) {
    return testNode(id, op, std::move(inputs), std::move(given));
}

std::string uniqueKey(const char* what) {
    static std::atomic<int> counter{0};
    return std::string("ports-") + what + std::to_string(counter++);
}

/// Per stream name: (source stream, block index) of every block, in arrival order.
using Blocks = std::map<std::string, std::vector<std::pair<std::uint32_t, std::uint64_t>>>;

Blocks blocksOf(const std::string& key) {
    Collected collected = takeCollected(key);
    Blocks out;
    for (const auto& [id, chunks] : collected.byStream) {
        CHECK(collected.closes[id] == 1);
        auto& list = out[collected.streamNames[id]];
        for (const auto& bytes : chunks) {
            auto payload = TestBlock::decode(bytes);
            const auto& block = static_cast<const TestBlock&>(*payload);
            list.emplace_back(block.stream, block.index);
        }
    }
    return out;
}

/// Per stream name: the chunks' bytes, in arrival order.
std::map<std::string, std::vector<std::vector<std::byte>>> bytesOf(const std::string& key) {
    Collected collected = takeCollected(key);
    std::map<std::string, std::vector<std::vector<std::byte>>> out;
    for (auto& [id, chunks] : collected.byStream) out[collected.streamNames[id]] = chunks;
    return out;
}

RunReport runIn(const std::filesystem::path& work, std::vector<NodeSpec> nodes, int threads = 2,
                std::uint64_t memory = std::uint64_t{1} << 30) {
    GraphSpec graph;
    graph.file = "test";
    graph.nodes = std::move(nodes);
    validateGraph(graph, testRegistry());
    RunOptions options;
    options.threads = threads;
    options.memoryBytes = memoryWithBookkeeping(memory);
    options.workDir = work;
    Scheduler scheduler(graph, testRegistry(), options);
    return scheduler.run();
}

NodeSpec source(std::int64_t streams = 2, std::int64_t chunks = 10) {
    return node("src", "fake_source", {},
                {{"streams", streams}, {"chunks", chunks}, {"chunk_bytes", std::int64_t{1500}},
                 {"identity", std::string("v1")}});
}

std::vector<std::pair<std::uint32_t, std::uint64_t>> expected(std::uint32_t stream, int parity,
                                                              int chunks = 10) {
    std::vector<std::pair<std::uint32_t, std::uint64_t>> out;
    for (int i = parity; i < chunks; i += 2) out.emplace_back(stream, static_cast<std::uint64_t>(i));
    return out;
}

std::uint64_t counterOf(const RunReport& report, const std::string& node, const std::string& name) {
    const auto counters = report.find(node)->counters();
    const auto it = counters.find(name);
    return it == counters.end() ? 0 : it->second;
}

} // namespace

TEST_CASE("each output port's streams reach only the nodes that take that port, across threads "
          "{1,2} x budget {48KiB,1GiB}",
          "[engine][ports]") {
    const int threads = GENERATE(1, 2);
    const std::uint64_t memory = GENERATE(std::uint64_t{48} << 10, std::uint64_t{1} << 30);
    const std::string evens = uniqueKey("evens"), odds = uniqueKey("odds");
    TempDir work("rfports");
    const RunReport report =
        runIn(work.path(),
              {source(), node("route", "test_route", {"src"}),
               node("keep", "collect_sink", {"route"}, {{"key", evens}}),
               node("plus", "test_add", {"route.odd"}, {{"amount", std::int64_t{0}}}),
               node("taken", "collect_sink", {"plus"}, {{"key", odds}})},
              threads, memory);
    CHECK(blocksOf(evens) == Blocks{{"stream0", expected(0, 0)}, {"stream1", expected(1, 0)}});
    CHECK(blocksOf(odds) ==
          Blocks{{"stream0/odd", expected(0, 1)}, {"stream1/odd", expected(1, 1)}});
    CHECK(counterOf(report, "route", "dropped") == 0);
    CHECK(report.find("plus")->chunksIn == 10);
    CHECK(report.summary.peakAccountedBytes <= report.summary.budgetBytes);
}

TEST_CASE("an operator is told which ports are taken: a port nobody takes is not computed",
          "[engine][ports]") {
    const std::string evens = uniqueKey("evens");
    TempDir work("rfports");
    const RunReport report = runIn(work.path(), {source(), node("route", "test_route", {"src"}),
                                                 node("keep", "collect_sink", {"route"},
                                                      {{"key", evens}})});
    CHECK(blocksOf(evens) == Blocks{{"stream0", expected(0, 0)}, {"stream1", expected(1, 0)}});
    CHECK(counterOf(report, "route", "dropped") == 10);
}

TEST_CASE("a node may take only a later port: the first port's streams then reach nobody",
          "[engine][ports]") {
    const std::string odds = uniqueKey("odds");
    TempDir work("rfports");
    const RunReport report =
        runIn(work.path(), {source(), node("route", "test_route", {"src"}),
                            node("taken", "collect_sink", {"route.odd"}, {{"key", odds}})});
    CHECK(blocksOf(odds) ==
          Blocks{{"stream0/odd", expected(0, 1)}, {"stream1/odd", expected(1, 1)}});
    CHECK(report.find("route")->chunksOut == 20);  // 10 sent on "out" to no one, 10 on "odd"
    CHECK(report.find("taken")->chunksIn == 10);
}

TEST_CASE("a checkpointed node with two ports replays both, and taking a port it did not send "
          "before recomputes it instead of replaying a checkpoint without that port",
          "[engine][ports][resume]") {
    TempDir work("rfports");
    const std::string evens = uniqueKey("evens"), odds = uniqueKey("odds");
    auto route = [] {
        NodeSpec n = node("route", "test_route", {"src"});
        n.checkpoint = true;
        return n;
    };
    auto both = [&](std::int64_t amount) {
        return std::vector<NodeSpec>{
            source(), route(), node("keep", "collect_sink", {"route"}, {{"key", evens}}),
            node("plus", "test_add", {"route.odd"}, {{"amount", amount}}),
            node("taken", "collect_sink", {"plus"}, {{"key", odds}})};
    };

    // Only the first port is taken: the checkpoint holds the even blocks alone.
    const RunReport evensOnly = runIn(work.path(), {source(), route(),
                                                    node("keep", "collect_sink", {"route"},
                                                         {{"key", evens}})});
    CHECK(counterOf(evensOnly, "route", "dropped") == 10);
    CHECK(blocksOf(evens).size() == 2);

    // Taking "odd" changes route's key: it runs again (reading the scans), not replaying.
    const RunReport first = runIn(work.path(), both(1));
    CHECK(first.find("src")->chunksOut == 20);
    CHECK(first.summary.replayedUnits == 0);
    CHECK(blocksOf(odds).size() == 2);
    CHECK(blocksOf(evens).size() == 2);  // keep's key is route's, which changed

    // A parameter below the second port: route replays both ports, only "plus" and "taken" run.
    const RunReport replayed = runIn(work.path(), both(2));
    CHECK(replayed.find("src")->chunksOut == 0);
    CHECK(replayed.summary.replayedUnits == 2);
    CHECK(replayed.find("plus")->chunksIn == 10);
    CHECK(replayed.find("keep")->chunksIn == 0);
    const auto replayedOdds = bytesOf(odds);
    CHECK(replayedOdds.size() == 2);
    blocksOf(evens);

    TempDir fresh("rfports");
    runIn(fresh.path(), both(2));
    CHECK(bytesOf(odds) == replayedOdds);
    blocksOf(evens);
}

TEST_CASE("a node on a port that got no sub-stream from a scan still finishes that scan's unit, so "
          "an unchanged rerun reads nothing",
          "[engine][ports][resume]") {
    TempDir work("rfports");
    const std::string evens = uniqueKey("evens"), odds = uniqueKey("odds");
    // One chunk per stream: block 0 only, so nothing is ever sent on "odd".
    auto graph = [&] {
        return std::vector<NodeSpec>{source(2, 1), node("route", "test_route", {"src"}),
                                     node("keep", "collect_sink", {"route"}, {{"key", evens}}),
                                     node("taken", "collect_sink", {"route.odd"}, {{"key", odds}})};
    };
    const RunReport first = runIn(work.path(), graph());
    CHECK(first.find("src")->chunksOut == 2);
    CHECK(blocksOf(odds).empty());
    CHECK(blocksOf(evens).size() == 2);
    const RunReport again = runIn(work.path(), graph());
    CHECK(again.summary.reusedStreams == 2);
    CHECK(again.find("src")->chunksOut == 0);
    blocksOf(evens);
    blocksOf(odds);
}

TEST_CASE("a checkpoint below a later port, or below a node that splits scans into sub-streams, "
          "is refused when the graph loads",
          "[engine][ports][resume]") {
    NodeSpec again = node("again", "test_route", {"route.odd"});
    again.checkpoint = true;
    GraphSpec graph;
    graph.file = "test";
    graph.nodes = {source(), node("route", "test_route", {"src"}), again};
    CHECK_THROWS_WITH(validateGraph(graph, testRegistry()),
                      Catch::Contains("node 'again': checkpoint: true keeps what a node sends for "
                                      "a whole scan, but node 'route' (test_route) above it sends "
                                      "sub-streams on port 'odd'"));
    graph.nodes[2] = node("again", "test_route", {"route"});
    graph.nodes[2].checkpoint = true;
    CHECK_NOTHROW(validateGraph(graph, testRegistry()));
}

TEST_CASE("a gathering node on a later port groups that port's sub-streams only",
          "[engine][ports][gather]") {
    const int threads = GENERATE(1, 2);
    const std::string key = uniqueKey("gathered");
    TempDir work("rfports");
    runIn(work.path(),
          {source(3, 6), node("route", "test_route", {"src"}),
           node("gather", "test_gather", {"route.odd"}),
           node("sink", "collect_sink", {"gather"}, {{"key", key}})},
          threads);
    const auto seen = bytesOf(key);
    REQUIRE(seen.size() == 1);
    REQUIRE(seen.count("odd") == 1);
    const auto& chunks = seen.at("odd");
    // 3 blocks per stream (1, 3, 5), member after member, then test_gather's summary.
    REQUIRE(chunks.size() == 10);
    std::vector<std::pair<std::uint32_t, std::uint64_t>> order;
    for (std::size_t k = 0; k + 1 < chunks.size(); ++k) {
        const auto payload = TestBlock::decode(chunks[k]);
        const auto& block = static_cast<const TestBlock&>(*payload);
        order.emplace_back(block.stream, block.index);
    }
    CHECK(order == std::vector<std::pair<std::uint32_t, std::uint64_t>>{
                       {0, 1}, {0, 3}, {0, 5}, {1, 1}, {1, 3}, {1, 5}, {2, 1}, {2, 3}, {2, 5}});
    const auto summary = TestBlock::decode(chunks.back());
    const auto& names = static_cast<const TestBlock&>(*summary).data;
    CHECK(std::string(names.begin(), names.end()) == "stream0/odd\nstream1/odd\nstream2/odd\n");
}
