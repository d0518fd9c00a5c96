/// @file
/// @brief Scheduler behaviour with the engine test kit: order, determinism across threads and
/// budgets, spilling, accounting, failures.
#include "engine/errors.h"
#include "engine/graph.h"
#include "engine/journal.h"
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
    return "k" + std::to_string(counter++);
}

struct Outcome {
    Collected collected;
    RunReport report;
};

Outcome runGraph(std::vector<NodeSpec> nodes, const std::string& key, int threads,
                 std::uint64_t memoryBytes) {
    GraphSpec graph;
    graph.file = "test";
    graph.nodes = std::move(nodes);
    validateGraph(graph, testRegistry());
    TempDir work("rfsched");
    RunOptions options;
    options.threads = threads;
    options.memoryBytes = memoryWithBookkeeping(memoryBytes);
    options.workDir = work.path();
    Scheduler scheduler(graph, testRegistry(), options);
    Outcome out{{}, scheduler.run()};
    out.collected = takeCollected(key);
    CHECK(std::filesystem::exists(work.path() / "metrics.json"));
    CHECK_FALSE(std::filesystem::exists(work.path() / "spill"));
    return out;
}

/// The in-core reference of source → add(amount) → expand: what each stream must receive.
std::vector<std::vector<std::byte>> referenceStream(std::uint32_t stream, int chunks, int chunkBytes,
                                                    int amount) {
    std::vector<std::vector<std::byte>> out;
    for (int i = 0; i < chunks; ++i)
        for (int copy = 0; copy < i % 3; ++copy) {
            TestBlock b;
            b.stream = stream;
            b.index = static_cast<std::uint64_t>(i);
            b.data.resize(static_cast<std::size_t>(chunkBytes - i % 3));
            for (std::size_t k = 0; k < b.data.size(); ++k)
                b.data[k] = static_cast<std::uint8_t>(
                    patternByte(stream, b.index, k) + amount + copy + 1);
            std::vector<std::byte> bytes;
            b.serialize(bytes);
            out.push_back(std::move(bytes));
        }
    return out;
}

} // namespace

TEST_CASE("chunks reach the sink in sequence order and equal the in-core reference, across "
          "threads {1,2} x budget {tiny,1GiB}",
          "[engine][scheduler]") {
    const int threads = GENERATE(1, 2);
    const std::uint64_t memory = GENERATE(std::uint64_t{64} << 10, std::uint64_t{1} << 30);
    const std::string key = uniqueKey();
    auto out = runGraph({node("src", "fake_source", {},
                              {{"streams", std::int64_t{3}}, {"chunks", std::int64_t{40}},
                               {"chunk_bytes", std::int64_t{2000}}}),
                         node("add", "test_add", {"src"}, {{"amount", std::int64_t{5}}}),
                         node("expand", "test_expand", {"add"}),
                         node("sink", "collect_sink", {"expand"}, {{"key", key}})},
                        key, threads, memory);
    REQUIRE(out.collected.byStream.size() == 3);
    for (std::uint32_t s = 0; s < 3; ++s) {
        CHECK(out.collected.byStream[s] == referenceStream(s, 40, 2000, 5));
        CHECK(out.collected.closes[s] == 1);
        CHECK(out.collected.streamNames[s] == "stream" + std::to_string(s));
    }
    CHECK(out.report.summary.peakAccountedBytes <= out.report.summary.budgetBytes);
}

TEST_CASE("a hold buffer larger than the budget spills and gives identical output", "[engine][spill]") {
    auto runWith = [](std::uint64_t memory, int threads) {
        const std::string key = uniqueKey();
        return runGraph({node("src", "fake_source", {},
                              {{"streams", std::int64_t{2}}, {"chunks", std::int64_t{60}},
                               {"chunk_bytes", std::int64_t{4000}}}),
                         node("hold", "test_hold", {"src"}),
                         node("sink", "collect_sink", {"hold"}, {{"key", key}})},
                        key, threads, memory);
    };
    auto roomy = runWith(std::uint64_t{1} << 30, 2);
    auto tight = runWith(std::uint64_t{48} << 10, GENERATE(1, 2));
    CHECK(roomy.collected.byStream == tight.collected.byStream);
    CHECK(roomy.report.find("hold")->spill.spilledBytes == 0);
    CHECK(tight.report.find("hold")->spill.spilledBytes > 0);
    CHECK(tight.report.find("hold")->spill.readBackBytes ==
          tight.report.find("hold")->spill.spilledBytes);
    CHECK(tight.report.summary.peakAccountedBytes <= tight.report.summary.budgetBytes);
    REQUIRE(tight.collected.byStream[0].size() == 60);
}

TEST_CASE("accounted memory never exceeds the budget, whatever the budget", "[engine][budget]") {
    const std::uint64_t memory = GENERATE(std::uint64_t{24} << 10, std::uint64_t{100} << 10,
                                          std::uint64_t{1} << 20);
    const std::string key = uniqueKey();
    auto out = runGraph({node("src", "fake_source", {},
                              {{"streams", std::int64_t{4}}, {"chunks", std::int64_t{30}},
                               {"chunk_bytes", std::int64_t{3000}}}),
                         node("hold", "test_hold", {"src"}), node("add", "test_add", {"hold"}),
                         node("sink", "collect_sink", {"add"}, {{"key", key}})},
                        key, 2, memory);
    CHECK(out.report.summary.peakAccountedBytes <= out.report.summary.budgetBytes);
    CHECK(out.report.summary.peakAccountedBytes > 0);
    for (const auto* n : out.report.view()) CHECK(n->peakAccountedBytes <= out.report.summary.budgetBytes);
    CHECK(out.collected.byStream.size() == 4);
}

TEST_CASE("an operator failure stops the run and names the node", "[engine][scheduler]") {
    GraphSpec graph;
    graph.file = "test";
    graph.nodes = {node("src", "fake_source", {}, {{"chunks", std::int64_t{50}}}),
                   node("bad", "test_fail", {"src"}, {{"at", std::int64_t{7}}}),
                   node("sink", "collect_sink", {"bad"}, {{"key", uniqueKey()}})};
    TempDir work("rfsched");
    RunOptions options;
    options.threads = 2;
    options.workDir = work.path();
    Scheduler scheduler(graph, testRegistry(), options);
    REQUIRE_THROWS_WITH(scheduler.run(),
                        Catch::StartsWith("node 'bad' (test_fail): boom at block 7"));
}

TEST_CASE("a budget that cannot hold one chunk fails with what it needed", "[engine][budget]") {
    GraphSpec graph;
    graph.file = "test";
    graph.nodes = {node("src", "fake_source", {}, {{"chunk_bytes", std::int64_t{100000}}}),
                   node("sink", "collect_sink", {"src"}, {{"key", uniqueKey()}})};
    TempDir work("rfsched");
    RunOptions options;
    options.memoryBytes = 64 << 10;
    options.workDir = work.path();
    Scheduler scheduler(graph, testRegistry(), options);
    REQUIRE_THROWS_WITH(scheduler.run(), Catch::Contains("memory budget too small") &&
                                             Catch::Contains("node 'src' (fake_source)") &&
                                             Catch::Contains("raise --memory"));
}

TEST_CASE("a stream with no chunks is still opened and closed once", "[engine][scheduler]") {
    const std::string key = uniqueKey();
    auto out = runGraph({node("src", "fake_source", {},
                              {{"streams", std::int64_t{2}}, {"chunks", std::int64_t{0}}}),
                         node("hold", "test_hold", {"src"}),
                         node("sink", "collect_sink", {"hold"}, {{"key", key}})},
                        key, 2, 1 << 20);
    CHECK(out.collected.closes[0] == 1);
    CHECK(out.collected.closes[1] == 1);
    CHECK(out.collected.byStream.empty());
}

TEST_CASE("metrics count chunks, points and bytes per node", "[engine][metrics]") {
    const std::string key = uniqueKey();
    auto out = runGraph({node("src", "fake_source", {},
                              {{"chunks", std::int64_t{9}}, {"chunk_bytes", std::int64_t{100}}}),
                         node("expand", "test_expand", {"src"}),
                         node("sink", "collect_sink", {"expand"}, {{"key", key}})},
                        key, 2, 1 << 20);
    const auto* src = out.report.find("src");
    const auto* expand = out.report.find("expand");
    CHECK(src->chunksOut == 9);
    CHECK(src->counters().at("blocks_made") == 9);
    CHECK(expand->chunksIn == 9);
    CHECK(expand->chunksOut == 9);  // 0+1+2 per three blocks
    CHECK(expand->pointsIn == 100 * 9 - 9);  // sizes 100, 99, 98 repeating
    CHECK(out.report.find("sink")->chunksIn == 9);
}

TEST_CASE("halo rows come from the neighbouring bands: streaming equals the in-core window sum "
          "for band rows {1,3,7} x halo {1,2,5} x threads {1,2}",
          "[engine][halo]") {
    const int bandRows = GENERATE(1, 3, 7);
    const int halo = GENERATE(1, 2, 5);
    const int threads = GENERATE(1, 2);
    const std::uint64_t memory = GENERATE(std::uint64_t{1} << 30, std::uint64_t{8} << 10);
    const std::string key = uniqueKey();
    auto out = runGraph({node("src", "fake_bands", {},
                              {{"streams", std::int64_t{2}}, {"rows", std::int64_t{23}},
                               {"width", std::int64_t{5}}, {"band_rows", std::int64_t{bandRows}}}),
                         node("sum", "test_window_sum", {"src"}, {{"halo", std::int64_t{halo}}}),
                         node("sink", "collect_bands", {"sum"}, {{"key", key}})},
                        key, threads, memory);
    for (std::uint32_t s = 0; s < 2; ++s) {
        std::vector<std::uint8_t> streamed;
        for (const auto& bytes : out.collected.byStream[s]) {
            auto band = TestBand::decode(bytes);
            const auto& b = static_cast<const TestBand&>(*band);
            streamed.insert(streamed.end(), b.data.begin(), b.data.end());
        }
        CHECK(streamed == windowSumReference(s, 23, 5, halo));
    }
    CHECK(out.report.summary.peakAccountedBytes <= out.report.summary.budgetBytes);
}

TEST_CASE("sub-streams made by a serial operator each get their chunks in order and close once, "
          "across threads {1,2} x budget {tiny,1GiB}",
          "[engine][substream]") {
    const int threads = GENERATE(1, 2);
    const std::uint64_t memory = GENERATE(std::uint64_t{48} << 10, std::uint64_t{1} << 30);
    const std::string key = uniqueKey();
    auto out = runGraph({node("src", "fake_source", {},
                              {{"streams", std::int64_t{2}}, {"chunks", std::int64_t{30}},
                               {"chunk_bytes", std::int64_t{1500}}}),
                         node("split", "test_split", {"src"}, {{"parts", std::int64_t{4}}}),
                         node("hold", "test_hold", {"split"}),
                         node("sink", "collect_sink", {"hold"}, {{"key", key}})},
                        key, threads, memory);
    // Stream ids of sub-streams depend on timing; names do not.
    std::map<std::string, std::vector<std::uint64_t>> indicesByName;
    for (const auto& [id, chunks] : out.collected.byStream)
        for (const auto& bytes : chunks) {
            auto block = TestBlock::decode(bytes);
            indicesByName[out.collected.streamNames[id]].push_back(
                static_cast<const TestBlock&>(*block).index);
        }
    REQUIRE(indicesByName.size() == 8);
    for (int s = 0; s < 2; ++s)
        for (int part = 0; part < 4; ++part) {
            const std::string name = "stream" + std::to_string(s) + "/part" + std::to_string(part);
            INFO(name);
            std::vector<std::uint64_t> expected;
            for (std::uint64_t i = static_cast<std::uint64_t>(part); i < 30; i += 4) expected.push_back(i);
            CHECK(indicesByName[name] == expected);
        }
    for (const auto& [id, closes] : out.collected.closes) CHECK(closes == 1);
    CHECK(out.collected.closes.size() == 8);  // the parents fed only sub-streams: they end at split
    CHECK(out.report.summary.peakAccountedBytes <= out.report.summary.budgetBytes);
}

TEST_CASE("an input whose identity changed while it was read fails the run, names the stream "
          "and both identities, and journals nothing made from it",
          "[engine][scheduler][resume]") {
    GraphSpec graph;
    graph.file = "test";
    const std::string key = uniqueKey();
    graph.nodes = {node("src", "fake_source", {},
                        {{"streams", std::int64_t{2}}, {"chunks", std::int64_t{3}},
                         {"identity", std::string("file v1")},
                         {"identity_later", std::string("file v2")}}),
                   node("sink", "collect_sink", {"src"}, {{"key", key}})};
    validateGraph(graph, testRegistry());
    TempDir work("rfchanged");
    RunOptions options;
    options.workDir = work.path();
    Scheduler scheduler(graph, testRegistry(), options);
    try {
        scheduler.run();
        FAIL("the run succeeded");
    } catch (const RuntimeError& e) {
        const std::string message = e.what();
        CHECK_THAT(message, Catch::Contains("node 'src'") &&
                                Catch::Contains("changed while it was read") &&
                                Catch::Contains("was: file v1; now: file v2"));
    }
    takeCollected(key);
    const Journal journal(work.path() / "journal");
    CHECK(journal.records().empty());
}

TEST_CASE("a rerun with the same identities skips every unit, a changed parameter below reruns "
          "only that node, a changed identity reruns the stream",
          "[engine][scheduler][resume]") {
    TempDir work("rfrerun");
    const std::string key = uniqueKey();
    auto runWith = [&](int amount, const std::string& identity) {
        GraphSpec graph;
        graph.file = "test";
        graph.nodes = {node("src", "fake_source", {},
                            {{"streams", std::int64_t{2}}, {"chunks", std::int64_t{4}},
                             {"identity", identity}}),
                       node("add", "test_add", {"src"}, {{"amount", std::int64_t{amount}}}),
                       node("sink", "collect_sink", {"add"}, {{"key", key}})};
        validateGraph(graph, testRegistry());
        RunOptions options;
        options.workDir = work.path();
        Scheduler scheduler(graph, testRegistry(), options);
        RunReport report = scheduler.run();
        takeCollected(key);
        return report;
    };
    CHECK(runWith(1, "v1").find("sink")->chunksIn == 8);
    const RunReport same = runWith(1, "v1");
    CHECK(same.summary.reusedStreams == 2);
    CHECK(same.summary.skippedUnits == 6);
    CHECK(same.find("src")->chunksOut == 0);
    // No checkpoint in this graph: a changed parameter redoes the whole path above the sink.
    const RunReport changed = runWith(2, "v1");
    CHECK(changed.find("add")->chunksIn == 8);
    CHECK(runWith(2, "v1").find("add")->chunksIn == 0);
    CHECK(runWith(2, "v2").find("src")->chunksOut == 8);
}
