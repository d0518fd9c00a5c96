/// @file
/// @brief RunServices on its own: what a node's Context tells an operator (the run budget's
/// accounted bytes, the ports taken), its hold buffers listed for relief, and the run-end
/// finishers run once in key order.
#include "engine/graph.h"
#include "engine/memory_budget.h"
#include "engine/node_runtime.h"
#include "engine/run_services.h"
#include "tests/support/fake_source.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <oneapi/tbb/task_arena.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>
#include <vector>

using namespace rf;
using namespace rf::test;

namespace {

/// src -> route; only route's first port is taken.
struct ServedGraph {
    TempDir dir{"run-services"};
    GraphSpec graph;
    RunOptions options;
    std::unique_ptr<MemoryBudget> budget;
    std::vector<NodeRuntime> nodes;
    std::mutex lock;
    std::unique_ptr<RunServices> services;

    ServedGraph() {
        graph.file = "test";
        graph.nodes = {testNode("src", "fake_source", {}), testNode("route", "test_route", {"src"}),
                       testNode("even", "collect_sink", {"route"})};
        validateGraph(graph, testRegistry());
        nodes = makeNodeRuntimes(graph, testRegistry(), graph.topologicalOrder());
        options.memoryBytes = std::uint64_t{512} << 20;
        options.workDir = dir.path();
        budget = std::make_unique<MemoryBudget>(MemoryBudget::accountedFor(options.memoryBytes),
                                                nodes.size());
        for (auto& n : nodes) n.spill = std::make_shared<SpillFile>(dir.path(), "node-" + n.spec->id);
        services = std::make_unique<RunServices>(nodes, options, *budget, testRegistry().codecs(), lock);
        services->attachContexts();
    }
};

} // namespace

TEST_CASE("run services: a node's context gives the run budget's accounted bytes and says which of "
          "its ports are taken",
          "[engine][services]") {
    ServedGraph g;
    Context& route = *g.nodes[1].context;
    CHECK(route.nodeId() == "route");
    CHECK(route.budgetBytes() == g.budget->limit());
    CHECK(route.budgetBytes() == (std::uint64_t{512} << 20) / 8 * 7);
    CHECK(route.workDir() == g.dir.path());
    CHECK(route.isOutputConnected(0));
    CHECK_FALSE(route.isOutputConnected(1));
    CHECK_FALSE(route.isOutputConnected(2));
}

TEST_CASE("run services: forEachIndex runs every body once, on up to the run's threads at once, "
          "and rethrows a body's exception",
          "[engine][services]") {
    ServedGraph g;
    g.options.threads = 2;
    Context& route = *g.nodes[1].context;
    CHECK(route.workers() == 2);
    // Inside an arena of two threads, as a job runs: two bodies that wait for each other can
    // only finish when they run at once.
    tbb::task_arena arena(2);
    std::vector<int> ran(40, 0);
    std::atomic<int> running{0}, mostAtOnce{0};
    arena.execute([&] {
        route.forEachIndex(ran.size(), [&](std::size_t k) {
            const int now = ++running;
            int most = mostAtOnce.load();
            while (now > most && !mostAtOnce.compare_exchange_weak(most, now)) {}
            const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(5);
            while (std::chrono::steady_clock::now() < until) {}
            ran[k] += 1;
            --running;
        });
    });
    CHECK(ran == std::vector<int>(40, 1));
    CHECK(mostAtOnce.load() == 2);

    std::atomic<int> bodies{0};
    CHECK_THROWS_WITH(arena.execute([&] {
                          route.forEachIndex(10, [&](std::size_t k) {
                              ++bodies;
                              if (k == 3) throw std::runtime_error("body 3 failed");
                          });
                      }),
                      "body 3 failed");
    CHECK(bodies.load() >= 1);
    g.options.threads = 0;
    CHECK(route.workers() >= 1);
}

TEST_CASE("run services: hold buffers are listed for relief while they live", "[engine][services]") {
    ServedGraph g;
    std::unique_ptr<HoldBuffer> hold = g.nodes[1].context->makeHoldBuffer();
    CHECK(g.services->holds().size() == 1);
    hold.reset();
    CHECK(g.services->holds().empty());
}

TEST_CASE("run services: run-end finishers run once, in key order, the first of a key kept, and one "
          "that throws is the run's error, named by its node, and the others still run",
          "[engine][services]") {
    ServedGraph g;
    std::vector<std::string> ran;
    g.nodes[2].context->atRunEnd("b", [&] { ran.push_back("b"); });
    g.nodes[2].context->atRunEnd("b", [&] { ran.push_back("b again"); });
    g.nodes[1].context->atRunEnd("a", [&] {
        ran.push_back("a");
        throw std::runtime_error("index not written");
    });
    RunFailure failure;
    g.services->runFinishers(failure);
    g.services->runFinishers(failure);
    CHECK(ran == std::vector<std::string>{"a", "b"});
    CHECK(failure.error() == "node 'route' (test_route): index not written");
    CHECK_FALSE(failure.isAborting());
}
