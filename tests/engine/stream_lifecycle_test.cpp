/// @file
/// @brief StreamLifecycle on its own: sub-streams made once per name, a stream that only fed
/// sub-streams ending below its node, consumers told their input is complete, pairs and units
/// counted, finished units queued for the journal unless the run is aborting.
#include "engine/graph.h"
#include "engine/node_runtime.h"
#include "engine/stream_lifecycle.h"
#include "tests/support/fake_source.h"

#include <catch2/catch.hpp>

using namespace rf;
using namespace rf::test;

namespace {

/// src -> split (sub-streams part0, part1, ...) -> sink, as the scheduler links them.
struct SplitGraph {
    GraphSpec graph;
    MemoryBudget budget{std::uint64_t{1} << 30, 3};
    std::vector<NodeRuntime> nodes;
    RunFailure failure;
    StreamLifecycle lifecycle{nodes, failure};
    static constexpr std::size_t kSplit = 1, kSink = 2;

    SplitGraph() {
        graph.file = "test";
        graph.nodes = {testNode("src", "fake_source", {}), testNode("split", "test_split", {"src"}),
                       testNode("sink", "collect_sink", {"split"})};
        validateGraph(graph, testRegistry());
        nodes = makeNodeRuntimes(graph, testRegistry(), graph.topologicalOrder());
        for (auto& n : nodes) n.streams = std::make_unique<StreamTable>(budget, n.index);
        lifecycle.addSourceStreams(1);
    }
    /// `stream` is live at `node`, as activation leaves it.
    StreamState& activate(std::size_t node, std::uint32_t stream) {
        StreamState& st = nodes[node].streams->make(stream);
        st.isActive = true;
        nodes[node].openStreams.push_back(stream);
        lifecycle.pairOpened(node, stream);
        return st;
    }
};

} // namespace

TEST_CASE("stream lifecycle: a sub-stream is made once per port and name, in its parent's family",
          "[engine][lifecycle]") {
    SplitGraph g;
    g.activate(SplitGraph::kSplit, 0).outInfo.name = "scan";
    const auto first = g.lifecycle.openSubstream(SplitGraph::kSplit, 0, 0, "part0", nullptr);
    const auto again = g.lifecycle.openSubstream(SplitGraph::kSplit, 0, 0, "part0", nullptr);
    const auto other = g.lifecycle.openSubstream(SplitGraph::kSplit, 0, 0, "part1", nullptr);
    CHECK(first.isNew);
    CHECK_FALSE(again.isNew);
    CHECK(again.id == first.id);
    CHECK(other.isNew);
    CHECK(other.id == first.id + 1);
    CHECK(g.lifecycle.familyOf(first.id) == 0);
    CHECK(g.lifecycle.familyOf(other.id) == 0);
    CHECK(g.lifecycle.streamCount() == 3);
    CHECK(g.nodes[SplitGraph::kSplit].streams->at(first.id).outInfo.name == "scan/part0");
}

TEST_CASE("stream lifecycle: a stream that only fed sub-streams ends below its node, and its "
          "sub-streams' consumers learn that their input is complete",
          "[engine][lifecycle]") {
    SplitGraph g;
    g.activate(SplitGraph::kSplit, 0).outInfo.name = "scan";
    g.activate(SplitGraph::kSink, 0);
    const std::uint32_t part = g.lifecycle.openSubstream(SplitGraph::kSplit, 0, 0, "part0", nullptr).id;
    g.activate(SplitGraph::kSink, part);
    g.nodes[SplitGraph::kSink].ready.clear();

    g.lifecycle.close(SplitGraph::kSplit, 0);

    const NodeRuntime& sink = g.nodes[SplitGraph::kSink];
    CHECK(sink.streams->find(0) == nullptr);  // ended there: its state is gone
    const StreamState* fed = sink.streams->find(part);
    REQUIRE(fed != nullptr);
    CHECK(fed->isUpstreamClosed);
    CHECK(fed->inInfo.name == "scan/part0");
    CHECK(sink.ready.count(part) == 1);
    CHECK(sink.openStreams == std::vector<std::uint32_t>{part});
    CHECK(g.nodes[SplitGraph::kSplit].metrics->streamsDone == 2);
    CHECK_FALSE(g.lifecycle.isFinished());  // the sink has still to close its sub-stream
    g.lifecycle.close(SplitGraph::kSink, part);
    CHECK(g.lifecycle.isFinished());
}

TEST_CASE("stream lifecycle: a hold keeps the run open while no pair is", "[engine][lifecycle]") {
    SplitGraph g;
    CHECK(g.lifecycle.isFinished());
    g.lifecycle.holdOpen();
    CHECK_FALSE(g.lifecycle.isFinished());
    g.lifecycle.releaseHold();
    CHECK(g.lifecycle.isFinished());
}

TEST_CASE("stream lifecycle: a journaled unit is queued once, when its last pair closes, and not "
          "once the run is aborting",
          "[engine][lifecycle]") {
    const bool isAborting = GENERATE(false, true);
    SplitGraph g;
    g.activate(SplitGraph::kSplit, 0).outInfo.name = "scan";
    Unit& unit = g.lifecycle.units()[{SplitGraph::kSink, 0}];
    unit.name = "scan";
    unit.key = "k";
    unit.role = UnitRole::Run;
    g.activate(SplitGraph::kSink, 0);
    const std::uint32_t part = g.lifecycle.openSubstream(SplitGraph::kSplit, 0, 0, "part0", nullptr).id;
    g.activate(SplitGraph::kSink, part);
    CHECK(unit.openPairs == 2);
    if (isAborting) g.failure.fail("node 'x' (y): broken");

    g.lifecycle.close(SplitGraph::kSplit, 0);  // ends stream 0 at the sink: one pair left
    CHECK(g.lifecycle.takeFinishedUnits().empty());
    g.lifecycle.close(SplitGraph::kSink, part);

    const std::vector<UnitAt> finished = g.lifecycle.takeFinishedUnits();
    if (isAborting) {
        CHECK(finished.empty());
    } else {
        CHECK(finished == std::vector<UnitAt>{{SplitGraph::kSink, 0}});
    }
    CHECK(g.lifecycle.takeFinishedUnits().empty());
}

TEST_CASE("stream lifecycle: a retired member closes at its node and leaves no state",
          "[engine][lifecycle]") {
    SplitGraph g;
    g.activate(SplitGraph::kSink, 0);
    g.lifecycle.retireMember(SplitGraph::kSink, 0);
    CHECK(g.nodes[SplitGraph::kSink].streams->find(0) == nullptr);
    CHECK(g.lifecycle.isFinished());
}
