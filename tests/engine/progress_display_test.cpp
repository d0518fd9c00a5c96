/// @file
/// @brief The progress text: the fraction read and ETA from the sources, a line per node, lines
/// that erase what an earlier, longer redraw left.
#include "engine/memory_budget.h"
#include "engine/metrics.h"
#include "engine/progress_display.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <sstream>

TEST_CASE("progress text says how much the sources have read, the ETA and a line per node",
          "[engine][progress]") {
    rf::MemoryBudget budget(1u << 20, 2);
    REQUIRE(budget.tryReserve(1u << 19, rf::ReservePriority::Work, 0));
    rf::NodeMetrics read, bin;
    read.id = "read";
    read.op = "read_pfm";
    read.expectedChunks = 8;
    read.chunksOut = 2;
    bin.id = "bin";
    bin.op = "bin_to_voxel";
    bin.chunksIn = 2;
    bin.pointsIn = 3'000'000;
    const std::string text =
        rf::progressText(10.0, budget, {{&read, true}, {&bin, false}});
    INFO(text);
    CHECK(std::count(text.begin(), text.end(), '\n') == 3);
    CHECK_THAT(text, Catch::StartsWith("rangeflow: 10.0 s  memory 512 KiB / 1.00 MiB  read 25%  "
                                       "ETA 30 s\x1b[K\n"));
    CHECK_THAT(text, Catch::Contains("  bin            bin_to_voxel       2 in       0 out"
                                     "       3.0 Mpts     0.3 Mpt/s spilled 0 B\x1b[K\n"));
    budget.release(1u << 19, 0, rf::MemoryClass::Work);

    // Nothing known about the sources: no fraction, no ETA.
    read.expectedChunks = 0;
    CHECK_THAT(rf::progressText(1.0, budget, {{&read, true}}),
               Catch::Contains("read ?  ETA ?"));
}

TEST_CASE("the progress display draws once more when stopped, and stops at once",
          "[engine][progress]") {
    rf::MemoryBudget budget(1u << 20, 1);
    rf::NodeMetrics read;
    read.id = "read";
    read.op = "read_pfm";
    std::ostringstream out;
    rf::ProgressDisplay display;
    display.start(out, budget, {{&read, true}}, std::chrono::steady_clock::now());
    display.stop();
    display.stop();  // idempotent
    const std::string text = out.str();
    CHECK_THAT(text, Catch::StartsWith("rangeflow: "));
    CHECK_THAT(text, Catch::Contains("  read           read_pfm"));
}

TEST_CASE("progress lines show the steps a long job reports, beside its node", "[engine][progress]") {
    rf::MemoryBudget budget(1u << 20, 1);
    rf::NodeMetrics samples, reg;
    samples.id = "samples";
    samples.op = "sample_points";
    reg.id = "register";
    reg.op = "register";
    reg.stepsName = "pairs";
    reg.stepsPlanned = 480;
    reg.stepsDone = 12;
    const std::string redraw = rf::progressText(5.0, budget, {{&samples, false}, {&reg, false}});
    INFO(redraw);
    CHECK_THAT(redraw, Catch::Contains("spilled 0 B  pairs 12/480\x1b[K\n"));
    const std::string samplesLine = redraw.substr(redraw.find("  samples"));
    CHECK_THAT(samplesLine.substr(0, samplesLine.find('\n')), Catch::EndsWith("spilled 0 B\x1b[K"));
    const std::string lines = rf::progressLines(5.0, budget, {{&samples, false}, {&reg, false}});
    INFO(lines);
    CHECK_THAT(lines, Catch::Contains("register (register): 0 in, 0 out, 0.0 Mpts, 0.0 Mpt/s, "
                                      "0 running, 0 queued, spilled 0 B, pairs 12/480\n"));
    CHECK_THAT(lines, Catch::Contains("samples (sample_points): 0 in, 0 out, 0.0 Mpts, 0.0 Mpt/s, "
                                      "0 running, 0 queued, spilled 0 B\n"));
}
