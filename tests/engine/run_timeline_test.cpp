/// @file
/// @brief RunTimeline's bounds (samples decimated, spans merged keeping their busy seconds, units
/// capped and accounted against the budget), and the files a run leaves at a clean stop.
#include "engine/errors.h"
#include "engine/graph.h"
#include "engine/memory_budget.h"
#include "engine/run_timeline.h"
#include "engine/scheduler.h"
#include "tests/support/collect_sink.h"
#include "tests/support/fake_source.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <csignal>
#include <fstream>
#include <set>
#include <thread>

using namespace rf;
using namespace rf::test;

namespace {

struct OneNode {
    MemoryBudget budget{1ull << 30, 1};
    NodeMetrics metrics;
    OneNode() {
        metrics.id = "n";
        metrics.op = "op";
    }
};

} // namespace

TEST_CASE("timeline: ten thousand jobs on one lane keep at most kMaxSpans spans and every busy "
          "second",
          "[engine][timeline]") {
    OneNode one;
    RunTimeline timeline(one.budget, {&one.metrics}, 2, std::chrono::steady_clock::now());
    for (int i = 0; i < 10000; ++i) {
        const int lane = timeline.takeLane();
        REQUIRE(lane == 0);  // one job at a time takes the first lane
        timeline.noteJob(0, lane, i * 0.01, i * 0.01 + 0.005);
    }
    const auto j = nlohmann::json::parse(timeline.json());
    const auto& lanes = j["busy_spans"][0]["lanes"];
    REQUIRE(lanes.size() == 2);
    CHECK(lanes[0].size() <= RunTimeline::kMaxSpans);
    CHECK(lanes[0].size() > 10);
    CHECK(lanes[1].empty());
    double busy = 0, last = -1;
    for (const auto& s : lanes[0]) {
        busy += s[2].get<double>();
        CHECK(s[0].get<double>() >= last);  // in order, not overlapping
        last = s[1].get<double>();
    }
    CHECK(busy == Approx(10000 * 0.005).epsilon(0.01));
    CHECK(last == Approx(9999 * 0.01 + 0.005));
}

TEST_CASE("timeline: sampling faster than kMaxSamples fit decimates, keeps the phases and "
          "doubles the interval",
          "[engine][timeline]") {
    OneNode one;
    RunTimeline timeline(one.budget, {&one.metrics}, 1, std::chrono::steady_clock::now(), 0.0001);
    timeline.start();
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    timeline.notePhase("n started");
    std::this_thread::sleep_for(std::chrono::milliseconds(2700));
    timeline.stop();
    CHECK(timeline.sampleCount() <= RunTimeline::kMaxSamples);
    CHECK(timeline.interval() > 0.0001);
    const auto j = nlohmann::json::parse(timeline.json());
    std::vector<std::string> phases;
    for (const auto& p : j["samples"]["phases"]) phases.push_back(p["phase"]);
    CHECK(std::find(phases.begin(), phases.end(), "start") != phases.end());
    CHECK(std::find(phases.begin(), phases.end(), "n started") != phases.end());
    CHECK(phases.back() == "end");
    const auto& t = j["samples"]["t"];
    for (std::size_t i = 1; i < t.size(); ++i) CHECK(t[i].get<double>() >= t[i - 1].get<double>());
    CHECK(j["samples"]["rss_bytes"][0].get<std::uint64_t>() > 0);
}

TEST_CASE("timeline: units beyond the cap are summed into one entry, and what units take is "
          "accounted against the budget until the timeline goes",
          "[engine][timeline]") {
    OneNode one;
    {
        RunTimeline timeline(one.budget, {&one.metrics}, 1, std::chrono::steady_clock::now());
        const std::map<std::string, std::uint64_t> counted{{"faces", 3}};
        const std::size_t units = RunTimeline::kMaxUnitsPerNode + 10;
        for (std::size_t i = 0; i < units; ++i) {
            UnitJob job;
            job.start = double(i);
            job.end = double(i) + 0.5;
            job.pointsIn = 2;
            job.counted = &counted;
            timeline.noteUnit(0, "voxel_" + std::to_string(i) + "_0_0", job);
        }
        CHECK(one.budget.usedBy(0) > RunTimeline::kMaxUnitsPerNode * 100);
        const auto j = nlohmann::json::parse(timeline.json());
        const auto& list = j["units"][0]["units"];
        REQUIRE(list.size() == RunTimeline::kMaxUnitsPerNode + 1);
        const auto& other = list.back();
        CHECK(other["name"] == "(other units)");
        CHECK(other["jobs"] == 10);
        CHECK(other["points_in"] == 20);
        CHECK(other["counters"]["faces"] == 30);
        CHECK(list[0]["counters"]["faces"] == 3);
    }
    CHECK(one.budget.usedBy(0) == 0);
}

TEST_CASE("timeline: a run stopped by a signal still leaves metrics.json, timeline.json and "
          "report.html",
          "[engine][timeline]") {
    GraphSpec graph;
    graph.file = "test";
    graph.nodes = {testNode("src", "fake_source", {},
                            {{"streams", std::int64_t{2}}, {"chunks", std::int64_t{5}},
                             {"chunk_bytes", std::int64_t{100}}}),
                   testNode("add", "test_add", {"src"}),
                   testNode("sink", "collect_sink", {"add"}, {{"key", std::string("timeline-stop")}})};
    validateGraph(graph, testRegistry());
    TempDir work("rftimelinestop");
    const std::atomic<int> stop{SIGINT};
    RunOptions options;
    options.threads = 2;
    options.workDir = work.path();
    options.stopSignal = &stop;
    Scheduler scheduler(graph, testRegistry(), options);
    CHECK_THROWS_AS(scheduler.run(), Interrupted);
    takeCollected("timeline-stop");
    CHECK(std::filesystem::exists(work.path() / "metrics.json"));
    CHECK(std::filesystem::exists(work.path() / "timeline.json"));
    CHECK(std::filesystem::exists(work.path() / "report.html"));
    std::ifstream in(work.path() / "metrics.json");
    CHECK(nlohmann::json::parse(in)["run"]["interrupted"] == true);
}

TEST_CASE("timeline: a unit name that is not UTF-8 (a file name) is written with the byte "
          "replaced, not fatal",
          "[engine][timeline]") {
    OneNode one;
    RunTimeline timeline(one.budget, {&one.metrics}, 1, std::chrono::steady_clock::now());
    UnitJob job;
    job.end = 1;
    timeline.noteUnit(0, std::string("scan\xff") + "_1_2_3", job);
    const auto j = nlohmann::json::parse(timeline.json());
    CHECK(j["units"][0]["units"][0]["name"] == "scan\xEF\xBF\xBD_1_2_3");
}

TEST_CASE("timeline: each sample holds accounted memory per class, and the classes add up to "
          "the total",
          "[engine][timeline]") {
    OneNode one;
    RunTimeline timeline(one.budget, {&one.metrics}, 1, std::chrono::steady_clock::now(), 0.01);
    Reservation source = Reservation::tryMake(one.budget, 1000, ReservePriority::Source, 0);
    Reservation buffer = Reservation::tryMake(one.budget, 20000, ReservePriority::Buffer, 0);
    Reservation work = Reservation::tryMake(one.budget, 300000, ReservePriority::Work, 0);
    Reservation kept = Reservation::overdraft(one.budget, 4000000, 0);
    timeline.start();
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    timeline.notePhase("half released");
    work.reset();
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    timeline.stop();
    const auto j = nlohmann::json::parse(timeline.json());
    const auto& samples = j["samples"];
    const auto& byClass = samples["class_bytes"];
    REQUIRE(byClass.size() == kMemoryClasses);
    const std::size_t count = samples["t"].size();
    REQUIRE(count >= 3);
    for (const char* name : {"source", "buffer", "work", "bookkeeping"}) {
        INFO(name);
        REQUIRE(byClass.contains(name));
        REQUIRE(byClass[name].size() == count);
    }
    std::set<std::uint64_t> workSeen;
    for (std::size_t i = 0; i < count; ++i) {
        INFO("sample " << i);
        std::uint64_t sum = 0;
        for (const auto& [name, column] : byClass.items()) sum += column[i].get<std::uint64_t>();
        CHECK(sum == samples["accounted_bytes"][i].get<std::uint64_t>());
        CHECK(byClass["source"][i] == 1000);
        CHECK(byClass["buffer"][i] == 20000);
        CHECK(byClass["bookkeeping"][i] == 4000000);
        workSeen.insert(byClass["work"][i].get<std::uint64_t>());
    }
    CHECK(workSeen == std::set<std::uint64_t>{0, 300000});
    CHECK(byClass["work"][0] == 300000);
    CHECK(byClass["work"][count - 1] == 0);
}
