/// @file
/// @brief RerunActivation on its own, on a fresh run (an empty journal): every scan is read and
/// reaches every node below its source, and a sub-stream made on a later port reaches that
/// port's consumers only.
#include "engine/graph.h"
#include "engine/node_runtime.h"
#include "engine/rerun_activation.h"
#include "engine/stream_lifecycle.h"
#include "tests/support/fake_source.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

using namespace rf;
using namespace rf::test;

namespace {

/// src (2 scans) -> route; `even` takes route's first port, `odd` its port 'odd'.
struct RouteGraph {
    static constexpr std::size_t kSource = 0, kRoute = 1, kEven = 2, kOdd = 3;
    TempDir dir{"rerun-activation"};
    GraphSpec graph;
    MemoryBudget budget{std::uint64_t{1} << 30, 4};
    std::vector<NodeRuntime> nodes;
    RunFailure failure;
    StreamLifecycle lifecycle{nodes, failure};
    std::unique_ptr<RerunPlan> plan;
    std::unique_ptr<RerunActivation> activation;

    RouteGraph() {
        graph.file = "test";
        graph.nodes = {testNode("src", "fake_source", {}, {{"streams", std::int64_t{2}}}),
                       testNode("route", "test_route", {"src"}),
                       testNode("even", "collect_sink", {"route"}),
                       testNode("odd", "collect_sink", {"route.odd"})};
        validateGraph(graph, testRegistry());
        nodes = makeNodeRuntimes(graph, testRegistry(), graph.topologicalOrder());
        for (auto& n : nodes) {
            n.streams = std::make_unique<StreamTable>(budget, n.index);
            n.spill = std::make_shared<SpillFile>(dir.path(), "node-" + n.spec->id);
        }
        for (std::uint32_t s = 0; s < 2; ++s) {
            nodes[kSource].discovered.push_back(s);
            nodes[kSource].streams->make(s).outInfo.name = "stream" + std::to_string(s);
        }
        lifecycle.addSourceStreams(2);
        plan = std::make_unique<RerunPlan>(graph, testRegistry(), "test", std::vector<std::string>{});
        activation = std::make_unique<RerunActivation>(nodes, lifecycle, *plan, testRegistry().codecs());
    }
    bool isActiveAt(std::size_t node, std::uint32_t stream) const {
        const StreamState* st = nodes[node].streams->find(stream);
        return st && st->isActive;
    }
};

} // namespace

TEST_CASE("rerun activation: on a fresh run every scan is read, and its stream is active with a "
          "queue at every node below, on every port",
          "[engine][activation]") {
    RouteGraph g;
    g.activation->planScans(g.graph.topologicalOrder());
    const NodeRuntime& source = g.nodes[RouteGraph::kSource];
    CHECK(source.openStreams == std::vector<std::uint32_t>{0, 1});
    CHECK(source.ready == std::set<std::uint32_t>{0, 1});
    for (std::size_t node : {RouteGraph::kRoute, RouteGraph::kEven, RouteGraph::kOdd})
        for (std::uint32_t s : {0u, 1u}) {
            INFO("node " << node << ", stream " << s);
            CHECK(g.isActiveAt(node, s));
            CHECK(g.nodes[node].streams->at(s).queue != nullptr);
            CHECK(g.lifecycle.roleOf(node, s) == UnitRole::Run);
        }
    CHECK(g.activation->reusedStreams() == 0);
    CHECK(g.activation->replayedUnits() == 0);
    CHECK_FALSE(g.lifecycle.isFinished());
}

TEST_CASE("rerun activation: a sub-stream made on a later port is active at that port's consumers "
          "only",
          "[engine][activation]") {
    RouteGraph g;
    g.activation->planScans(g.graph.topologicalOrder());
    const auto odd = g.lifecycle.openSubstream(RouteGraph::kRoute, 0, 1, "odd", nullptr);
    REQUIRE(odd.isNew);
    g.activation->activateBelow(RouteGraph::kRoute, odd.id);
    CHECK(g.isActiveAt(RouteGraph::kOdd, odd.id));
    CHECK_FALSE(g.isActiveAt(RouteGraph::kEven, odd.id));
    CHECK(g.nodes[RouteGraph::kOdd].ready.count(odd.id) == 1);
}
