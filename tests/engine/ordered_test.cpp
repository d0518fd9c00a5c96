/// @file
/// @brief Ordered operators (Concurrency::ParallelOrdered): process() runs on every core, and
/// release() sees its outputs one at a time in input order, so running ranks and the sub-streams
/// it creates are what a serial operator would make, whatever the threads or the budget.
#include "engine/errors.h"
#include "engine/graph.h"
#include "engine/scheduler.h"
#include "tests/support/collect_sink.h"
#include "tests/support/fake_source.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <atomic>
#include <map>
#include <string>

using namespace rf;
using namespace rf::test;

namespace {

std::string uniqueKey() {
    static std::atomic<int> counter{0};
    return "ordered-" + std::to_string(counter++);
}

/// Stream `stream` of fake_source (chunks × chunkBytes) through test_ordered_split: what each
/// sub-stream part<p> must receive, in order.
std::map<std::string, std::vector<std::vector<std::byte>>> reference(std::uint32_t stream,
                                                                     int chunks, int chunkBytes,
                                                                     int parts) {
    std::map<std::string, std::vector<std::vector<std::byte>>> out;
    std::uint64_t rank = 0;
    for (int i = 0; i < chunks; ++i)
        for (int copy = 0; copy < i % 3; ++copy) {
            TestBlock b;
            b.stream = stream;
            b.index = rank;
            b.data.resize(static_cast<std::size_t>(chunkBytes - i % 3));
            for (std::size_t k = 0; k < b.data.size(); ++k)
                b.data[k] = static_cast<std::uint8_t>(
                    patternByte(stream, static_cast<std::uint64_t>(i), k) + 1 + copy);
            std::vector<std::byte> bytes;
            b.serialize(bytes);
            out["stream" + std::to_string(stream) + "/part" +
                std::to_string(rank % static_cast<std::uint64_t>(parts))]
                .push_back(std::move(bytes));
            ++rank;
        }
    return out;
}

} // namespace

TEST_CASE("an ordered operator's release() numbers its outputs and makes its sub-streams as a "
          "serial operator would, across threads {1,2} x budget {tiny,1GiB}",
          "[engine][ordered]") {
    const int threads = GENERATE(1, 2);
    const std::uint64_t memory = GENERATE(std::uint64_t{48} << 10, std::uint64_t{1} << 30);
    const std::string key = uniqueKey();
    GraphSpec graph;
    graph.file = "test";
    graph.nodes = {testNode("src", "fake_source", {},
                            {{"streams", std::int64_t{2}}, {"chunks", std::int64_t{60}},
                             {"chunk_bytes", std::int64_t{1200}}}),
                   testNode("split", "test_ordered_split", {"src"}, {{"parts", std::int64_t{4}}}),
                   testNode("sink", "collect_sink", {"split"}, {{"key", key}})};
    validateGraph(graph, testRegistry());
    TempDir work("rfordered");
    RunOptions options;
    options.threads = threads;
    options.memoryBytes = memoryWithBookkeeping(memory);
    options.workDir = work.path();
    Scheduler scheduler(graph, testRegistry(), options);
    const RunReport report = scheduler.run();
    const Collected collected = takeCollected(key);

    std::map<std::string, std::vector<std::vector<std::byte>>> byName;
    for (const auto& [id, chunks] : collected.byStream) {
        byName[collected.streamNames.at(id)] = chunks;
        CHECK(collected.closes.at(id) == 1);
    }
    auto expected = reference(0, 60, 1200, 4);
    expected.merge(reference(1, 60, 1200, 4));
    CHECK(byName == expected);
    const NodeMetrics* split = report.find("split");
    REQUIRE(split != nullptr);
    CHECK(split->chunksIn == 120);
}

TEST_CASE("a checkpoint may sit on an ordered operator, but not on a parallel one",
          "[engine][ordered][checkpoint]") {
    auto graphWith = [](const std::string& op) {
        GraphSpec graph;
        graph.file = "test";
        graph.nodes = {testNode("src", "fake_source", {}),
                       testNode("mid", op, {"src"}),
                       testNode("sink", "collect_sink", {"mid"}, {{"key", std::string("unused")}})};
        graph.nodes[1].checkpoint = true;
        return graph;
    };
    auto ordered = graphWith("test_ordered_split");
    CHECK_NOTHROW(validateGraph(ordered, testRegistry()));
    auto parallel = graphWith("test_add");
    CHECK_THROWS_AS(validateGraph(parallel, testRegistry()), GraphError);
}
