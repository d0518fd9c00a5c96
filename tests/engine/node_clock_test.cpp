/// @file
/// @brief Where each node's wall-clock time goes: NodeClock on given instants, then real runs of
/// graphs whose nodes sleep for known times, where busy + waiting for a thread + short of memory +
/// blocked + starved must add up to the node's active span and each figure must be where the sleeps put it. The
/// timing tolerances are those of a loaded 2-core machine (25 % or 0.2 s), never tighter.
#include "engine/graph.h"
#include "engine/memory_budget.h"
#include "engine/node_clock.h"
#include "engine/scheduler.h"
#include "tests/support/collect_sink.h"
#include "tests/support/fake_source.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <thread>

using namespace rf;
using namespace rf::test;

namespace {

/// `test_sleep` (Serial): sleeps `ms` per chunk, then passes it on; each job asks the budget for
/// `working_bytes`, so two such jobs can be made not to fit at once.
class TestSleep final : public Operator {
public:
    static OperatorSpec spec() {
        return {"test_sleep",
                "sleeps per chunk",
                {{"in", kTestBlockKind}},
                {{"out", kTestBlockKind}},
                {{"ms", ParamType::Int, ParamValue{std::int64_t{10}}, "ms", "sleep per chunk", 0, 10000, {}},
                 {"working_bytes", ParamType::Int, ParamValue{std::int64_t{0}}, "bytes",
                  "working memory per job", 0, std::int64_t{1} << 40, {}}},
                Concurrency::Serial};
    }
    explicit TestSleep(const Params& params)
        : mMs(params.getInt("ms")),
          mWorkingBytes(static_cast<std::size_t>(params.getInt("working_bytes"))) {}
    std::size_t workingBytes(const Chunk& in) const override {
        return std::max(mWorkingBytes, in.bytes());
    }
    void process(const Chunk& in, Emitter& out) override {
        std::this_thread::sleep_for(std::chrono::milliseconds(mMs));
        out.emit(in.payload);
    }

private:
    std::int64_t mMs;
    std::size_t mWorkingBytes;
};

/// `test_sleep_split` (Serial): sleeps `ms` per chunk and sends block i to sub-stream
/// part<i % 2>, declaring sub-streams as bin_to_voxel does: checkpointed, it feeds a gathering
/// node through shards in its checkpoints, never through queues.
class TestSleepSplit final : public Operator {
public:
    static OperatorSpec spec() {
        OperatorSpec spec{"test_sleep_split",
                          "sleeps per chunk, block i to sub-stream part<i % 2>",
                          {{"in", kTestBlockKind}},
                          {{"out", kTestBlockKind}},
                          {{"ms", ParamType::Int, ParamValue{std::int64_t{10}}, "ms", "sleep per chunk", 0, 10000, {}}},
                          Concurrency::Serial};
        spec.makesSubstreams = true;
        return spec;
    }
    explicit TestSleepSplit(const Params& params) : mMs(params.getInt("ms")) {}
    void process(const Chunk& in, Emitter& out) override {
        std::this_thread::sleep_for(std::chrono::milliseconds(mMs));
        out.emitToSubstream("part" + std::to_string(in.as<TestBlock>().index % 2), nullptr,
                            in.payload);
    }

private:
    std::int64_t mMs;
};

const Registry& sleepRegistry() {
    static const Registry registry = [] {
        Registry r;
        registerTestOperators(r);
        r.add<TestSleep>();
        r.add<TestSleepSplit>();
        return r;
    }();
    return registry;
}

/// testNode() fills defaults from the shared test registry, which has no test_sleep.
NodeSpec sleepNode(const std::string& id, const std::string& input, std::int64_t ms,
                   std::int64_t workingBytes = 0, const std::string& op = "test_sleep") {
    NodeSpec n;
    n.id = id;
    n.op = op;
    n.inputs = {input};
    n.inputPorts = {""};
    n.params.set("ms", ParamValue{ms});
    if (op == "test_sleep") n.params.set("working_bytes", ParamValue{workingBytes});
    return n;
}

struct Timed {
    RunReport report;
    nlohmann::json metrics;
    const NodeMetrics& at(std::string_view id) const { return *report.find(id); }
};

Timed runTimed(std::vector<NodeSpec> nodes, int threads, std::uint64_t memoryBytes) {
    GraphSpec graph;
    graph.file = "test";
    graph.nodes = std::move(nodes);
    validateGraph(graph, sleepRegistry());
    TempDir work("rfclock");
    RunOptions options;
    options.threads = threads;
    options.memoryBytes = memoryWithBookkeeping(memoryBytes);
    options.workDir = work.path();
    Scheduler scheduler(graph, sleepRegistry(), options);
    Timed out{scheduler.run(), {}};
    std::ifstream in(work.path() / "metrics.json");
    out.metrics = nlohmann::json::parse(in);
    return out;
}

/// Within 25 % or 0.2 s of `expected`, whichever is wider: what a loaded 2-core machine allows.
bool near(double got, double expected) {
    return std::abs(got - expected) <= std::max(0.25 * expected, 0.2);
}

void checkAddsUp(const NodeMetrics& m, double wall) {
    INFO("node " << m.id << ": busy " << m.busySeconds << ", waiting " << m.waitingForThreadSeconds
                 << ", short of memory " << m.shortOfMemorySeconds << ", blocked "
                 << m.blockedSeconds << ", starved " << m.starvedSeconds << ", active "
                 << m.activeSeconds << " from " << m.firstActiveSeconds << ", wall " << wall);
    const double sum = m.busySeconds + m.waitingForThreadSeconds + m.shortOfMemorySeconds +
                       m.blockedSeconds + m.starvedSeconds;
    CHECK(std::abs(sum - m.activeSeconds) <= 1e-6 * std::max(1.0, m.activeSeconds));
    CHECK(m.activeSeconds <= wall + 1e-6);
    CHECK(m.firstActiveSeconds + m.activeSeconds <= wall + 1e-6);
    // Busy on the wall clock never exceeds the thread-seconds of its jobs.
    CHECK(m.busySeconds <= m.busyThreadSeconds + 1e-6);
}

} // namespace

TEST_CASE("NodeClock integrates the states between the instants it is told, and drops a "
          "trailing starved stretch",
          "[engine][node_clock]") {
    NodeClock clock;
    clock.enter(NodeState::Idle, 0.5);  // before the node was first active: not counted
    clock.enter(NodeState::Starved, 1.0);
    clock.enter(NodeState::Busy, 2.0);
    clock.enter(NodeState::WaitingForThread, 4.0);
    clock.enter(NodeState::Blocked, 4.5);
    clock.enter(NodeState::ShortOfMemory, 5.5);
    clock.enter(NodeState::Busy, 6.0);
    clock.enter(NodeState::Busy, 6.5);  // no change
    clock.enter(NodeState::Starved, 7.0);
    clock.finish(20.0);
    CHECK(clock.secondsIn(NodeState::Busy) == Approx(3.0));
    CHECK(clock.secondsIn(NodeState::WaitingForThread) == Approx(0.5));
    CHECK(clock.secondsIn(NodeState::Blocked) == Approx(1.0));
    CHECK(clock.secondsIn(NodeState::ShortOfMemory) == Approx(0.5));
    CHECK(clock.secondsIn(NodeState::Starved) == Approx(1.0));
    CHECK(clock.firstActive() == Approx(1.0));
    CHECK(clock.activeSeconds() == Approx(6.0));

    NodeClock never;
    never.enter(NodeState::Idle, 1.0);
    never.finish(3.0);
    CHECK_FALSE(never.hasStarted());
    CHECK(never.activeSeconds() == 0.0);

    NodeClock busyToTheEnd;
    busyToTheEnd.enter(NodeState::Busy, 1.0);
    busyToTheEnd.finish(2.5);
    CHECK(busyToTheEnd.secondsIn(NodeState::Busy) == Approx(1.5));
    CHECK(busyToTheEnd.activeSeconds() == Approx(1.5));
}

TEST_CASE("one thread, two sleeping stages: each is busy for its sleeps and starved while the "
          "other runs, the source waits for the thread, and every node's figures add up",
          "[engine][node_clock]") {
    const int chunks = 20;
    const double sleep = 0.03;
    const Timed t = runTimed(
        {testNode("src", "fake_source", {},
                  {{"streams", std::int64_t{1}}, {"chunks", std::int64_t{chunks}},
                   {"chunk_bytes", std::int64_t{64}}}),
         sleepNode("a", "src", 30), sleepNode("b", "a", 30),
         testNode("sink", "collect_sink", {"b"}, {{"key", std::string("clock-chain")}})},
        1, std::uint64_t{1} << 30);
    takeCollected("clock-chain");
    const double wall = t.report.summary.wallSeconds;
    for (const auto& m : t.report.nodes) checkAddsUp(*m, wall);
    const NodeMetrics &src = t.at("src"), &a = t.at("a"), &b = t.at("b");
    const double sleeps = chunks * sleep;
    CHECK(near(a.busySeconds, sleeps));
    CHECK(near(b.busySeconds, sleeps));
    // One thread: while b sleeps, a has nothing (the source waits for the thread) or waits too.
    CHECK(near(a.starvedSeconds + a.waitingForThreadSeconds, sleeps));
    CHECK(near(b.starvedSeconds + b.waitingForThreadSeconds, sleeps));
    CHECK(near(src.waitingForThreadSeconds, 2 * sleeps));
    CHECK(src.busySeconds < 0.2);
    CHECK(near(b.activeSeconds, 2 * sleeps));
    CHECK(a.blockedSeconds < 0.05);
    // metrics.json carries the same figures.
    const auto& nodes = t.metrics["nodes"];
    const auto jb = std::find_if(nodes.begin(), nodes.end(), [](const auto& n) { return n["id"] == "b"; });
    REQUIRE(jb != nodes.end());
    CHECK((*jb)["busy_seconds"].get<double>() == Approx(b.busySeconds));
    CHECK((*jb)["starved_seconds"].get<double>() == Approx(b.starvedSeconds));
    CHECK((*jb)["active_seconds"].get<double>() == Approx(b.activeSeconds));
    CHECK_FALSE((*jb).contains("wait_seconds"));
}

TEST_CASE("a source whose chunks do not fit under the budget's backpressure threshold is "
          "blocked while a slow stage drains them, and its figures add up",
          "[engine][node_clock]") {
    const int chunks = 20;
    const Timed t = runTimed(
        {testNode("src", "fake_source", {},
                  {{"streams", std::int64_t{1}}, {"chunks", std::int64_t{chunks}},
                   {"chunk_bytes", std::int64_t{16000}}}),
         sleepNode("slow", "src", 50),
         testNode("sink", "collect_sink", {"slow"}, {{"key", std::string("clock-blocked")}})},
        2, std::uint64_t{48} << 10);
    takeCollected("clock-blocked");
    const double wall = t.report.summary.wallSeconds;
    for (const auto& m : t.report.nodes) checkAddsUp(*m, wall);
    const NodeMetrics &src = t.at("src"), &slow = t.at("slow");
    CHECK(near(slow.busySeconds, chunks * 0.05));
    // Two threads, one of them free: the source is held back by memory, not by threads.
    CHECK(src.blockedSeconds > 0.5 * chunks * 0.05);
    CHECK(src.waitingForThreadSeconds < 0.2);
    CHECK(src.shortOfMemorySeconds < 0.2);
    CHECK(src.busySeconds < 0.3);
}

TEST_CASE("a stage whose job does not fit beside the next stage's is short of memory while "
          "that one runs, with a thread free, and its figures add up",
          "[engine][node_clock]") {
    const int chunks = 12;
    const double sleep = 0.04;
    // a's jobs ask 45 % of the budget, b's 60 %: never both at once. The source fills a's queue
    // below the backpressure threshold while a runs; each time b takes a's output, a has input
    // and a free thread but no room until b ends.
    const std::uint64_t memory = std::uint64_t{1} << 20;
    const double budget = double(MemoryBudget::accountedFor(memoryWithBookkeeping(memory)));
    const Timed t = runTimed(
        {testNode("src", "fake_source", {},
                  {{"streams", std::int64_t{1}}, {"chunks", std::int64_t{chunks}},
                   {"chunk_bytes", std::int64_t{64}}}),
         sleepNode("a", "src", 40, static_cast<std::int64_t>(0.45 * budget)),
         sleepNode("b", "a", 40, static_cast<std::int64_t>(0.6 * budget)),
         testNode("sink", "collect_sink", {"b"}, {{"key", std::string("clock-no-room")}})},
        2, memory);
    takeCollected("clock-no-room");
    const double wall = t.report.summary.wallSeconds;
    for (const auto& m : t.report.nodes) checkAddsUp(*m, wall);
    const NodeMetrics &a = t.at("a"), &b = t.at("b");
    const double sleeps = chunks * sleep;
    CHECK(near(a.busySeconds, sleeps));
    CHECK(near(b.busySeconds, sleeps));
    // The stages never overlap, so the run takes both stages' sleeps one after the other.
    CHECK(wall > 1.8 * sleeps);
    // a waits for b's room through most of b's sleeps (all but the last); never for a thread,
    // and a memory wait is not backpressure.
    CHECK(a.shortOfMemorySeconds > 0.5 * sleeps);
    CHECK(a.waitingForThreadSeconds < 0.2);
    CHECK(a.blockedSeconds == 0.0);
    // b is starved while a runs: its input comes from a alone.
    CHECK(b.starvedSeconds > 0.5 * sleeps);
    const auto& nodes = t.metrics["nodes"];
    const auto ja = std::find_if(nodes.begin(), nodes.end(), [](const auto& n) { return n["id"] == "a"; });
    REQUIRE(ja != nodes.end());
    CHECK((*ja)["short_of_memory_seconds"].get<double>() == Approx(a.shortOfMemorySeconds));
}

TEST_CASE("a gathering node fed by shards in its upstream's checkpoints is starved from its "
          "first shard until its groups form, and its figures add up",
          "[engine][node_clock]") {
    // One thread: the source starts one stream at a time, so the three scans' units end about
    // 0.3, 0.6 and 0.9 s in, each adding its shards; the groups form after the last.
    const int chunks = 10;
    const double unit = chunks * 0.03;
    NodeSpec split = sleepNode("split", "src", 30, 0, "test_sleep_split");
    split.checkpoint = true;
    const Timed t = runTimed(
        {testNode("src", "fake_source", {},
                  {{"streams", std::int64_t{3}}, {"chunks", std::int64_t{chunks}},
                   {"chunk_bytes", std::int64_t{64}}}),
         split, testNode("gather", "test_gather", {"split"}),
         testNode("sink", "collect_sink", {"gather"}, {{"key", std::string("clock-gather")}})},
        1, std::uint64_t{1} << 30);
    const Collected collected = takeCollected("clock-gather");
    REQUIRE(collected.byStream.size() == 2);  // part0, part1
    const double wall = t.report.summary.wallSeconds;
    for (const auto& m : t.report.nodes) checkAddsUp(*m, wall);
    const NodeMetrics &up = t.at("split"), &gather = t.at("gather");
    CHECK(near(up.busySeconds, 3 * unit));
    // Active from the first scan's shards on, not only once the groups have formed.
    CHECK(near(gather.firstActiveSeconds, unit));
    CHECK(near(gather.starvedSeconds, 2 * unit));
    CHECK(gather.activeSeconds >= gather.starvedSeconds);
}
