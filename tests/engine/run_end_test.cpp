/// @file
/// @brief OperatorSpec::atEveryRunEnd: once per run that has a node of the op, with the work
/// directory, also when that node opens no stream (a resumed run whose units were all journaled
/// must still finish what the killed run left).
#include "engine/graph.h"
#include "engine/registry.h"
#include "engine/scheduler.h"
#include "tests/support/collect_sink.h"
#include "tests/support/fake_source.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <filesystem>
#include <vector>

using namespace rf;
using namespace rf::test;

namespace {

std::vector<std::filesystem::path>& finishedIn() {
    static std::vector<std::filesystem::path> dirs;
    return dirs;
}

/// The test operators, and collect_sink again as "test_run_end_sink" with an every-run finisher.
const Registry& runEndRegistry() {
    static const Registry registry = [] {
        Registry r;
        registerTestOperators(r);
        OperatorEntry sink = *r.find("collect_sink");
        sink.spec.op = "test_run_end_sink";
        sink.spec.atEveryRunEnd = [](const std::filesystem::path& work) {
            finishedIn().push_back(work);
        };
        r.addEntry(std::move(sink));
        return r;
    }();
    return registry;
}

} // namespace

TEST_CASE("an op's every-run finisher runs once per run with the work directory, also in a "
          "rerun where its node opens no stream",
          "[engine][run_end]") {
    GraphSpec graph;
    graph.file = "test";
    NodeSpec sink = testNode("sink", "collect_sink", {"src"}, {{"key", "run-end"}});
    sink.op = "test_run_end_sink";
    NodeSpec otherSink = sink;
    otherSink.id = "sink2";
    otherSink.params.set("key", std::string("run-end-2"));
    graph.nodes = {testNode("src", "fake_source", {},
                            {{"streams", std::int64_t{3}}, {"chunks", std::int64_t{4}},
                             {"identity", std::string("same input")}}),
                   sink, otherSink};
    validateGraph(graph, runEndRegistry());
    TempDir work("rfrunend");
    RunOptions options;
    options.threads = 2;
    options.workDir = work.path();
    finishedIn().clear();

    const RunReport first = Scheduler(graph, runEndRegistry(), options).run();
    (void)takeCollected("run-end");
    (void)takeCollected("run-end-2");
    REQUIRE(first.find("sink")->chunksIn == 12);
    // Two nodes of the op: one finisher.
    CHECK(finishedIn() == std::vector<std::filesystem::path>{work.path()});

    const RunReport rerun = Scheduler(graph, runEndRegistry(), options).run();
    (void)takeCollected("run-end");
    (void)takeCollected("run-end-2");
    CHECK(rerun.summary.reusedStreams == 3);
    CHECK(rerun.find("sink")->chunksIn == 0);
    CHECK(finishedIn() == std::vector<std::filesystem::path>{work.path(), work.path()});
}
