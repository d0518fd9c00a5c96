/// @file
/// @brief Parts of a split run: the --part syntax, slices that cover every unit once, phases
/// found from a graph's structure alone, and the journal's segments.
#include "engine/errors.h"
#include "engine/journal.h"
#include "engine/journal_segments.h"
#include "engine/run_part.h"
#include "engine/shard_bucket.h"
#include "tests/support/fake_source.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <algorithm>

using namespace rf;
using namespace rf::test;

TEST_CASE("parts: --part takes scans:K/N, voxels:K/N and final, and names its segment after it",
          "[engine][parts]") {
    const RunPart scans = parseRunPart("scans:2/3");
    CHECK(scans.phase == PartPhase::Inputs);
    CHECK(scans.index == 2);
    CHECK(scans.count == 3);
    CHECK(scans.label() == "scans-2-of-3");
    CHECK(scans.flag() == "scans:2/3");
    const RunPart voxels = parseRunPart("voxels:4/4");
    CHECK(voxels.phase == PartPhase::Groups);
    CHECK(voxels.label() == "voxels-4-of-4");
    const RunPart final = parseRunPart("final");
    CHECK(final.phase == PartPhase::Final);
    CHECK(final.label() == "final");
    CHECK(RunPart{}.isWhole());
    for (const std::string bad : {"", "scans", "scans:", "scans:1", "scans:0/3", "scans:4/3",
                                  "scans:1/0", "scans:1/x", "scans:-1/3", "scans:1/3 ", "merge:1/2",
                                  "final:1/1", "voxels:1/100001", "scans/1:3"}) {
        INFO(bad);
        CHECK_THROWS_WITH(parseRunPart(bad), Catch::Contains("--part takes scans:K/N, voxels:K/N"));
    }
    // Voxels are dealt in 4096 buckets: a 4097th part would hold none.
    CHECK(parseRunPart("voxels:4096/4096").count == 4096);
    CHECK(parseRunPart("scans:1/5000").count == 5000);
    CHECK_THROWS_WITH(parseRunPart("voxels:1/4097"),
                      Catch::Contains("the voxels phase splits into at most 4096 parts") &&
                          Catch::Contains("take N <= 4096"));
}

TEST_CASE("parts: sorted-name ranges give every input to exactly one of N slices, in sizes that "
          "differ by one at most",
          "[engine][parts]") {
    for (std::size_t total = 0; total <= 25; ++total)
        for (int count = 1; count <= 7; ++count) {
            INFO(total << " inputs in " << count << " slices");
            std::vector<std::size_t> sizes(static_cast<std::size_t>(count), 0);
            for (std::size_t rank = 0; rank < total; ++rank) {
                int holders = 0;
                for (int k = 1; k <= count; ++k)
                    if (rangeSliceHolds(rank, total, k, count)) {
                        ++holders;
                        ++sizes[static_cast<std::size_t>(k - 1)];
                    }
                CHECK(holders == 1);
            }
            const auto [least, most] = std::minmax_element(sizes.begin(), sizes.end());
            CHECK(*most - *least <= 1);
        }
}

TEST_CASE("parts: a group's slice is a fixed hash of its name, the same in every build",
          "[engine][parts]") {
    // Parts on different hosts must agree: these values are FNV-1a of the name mod 4096 (its
    // bucket), mod N, plus 1.
    CHECK(shardBucketOf("voxel_1_2_3") == 370);
    CHECK(shardBucketOf("voxel_0_0_0") == 2278);
    CHECK(hashSliceOf("voxel_1_2_3", 4) == 3);
    CHECK(hashSliceOf("voxel_1_2_3", 7) == 7);
    CHECK(hashSliceOf("voxel_0_0_0", 7) == 4);
    CHECK(hashSliceOf("all", 7) == 1);
    CHECK(bucketSliceOf(370, 7) == 7);
    for (int count = 1; count <= 9; ++count)
        for (int i = 0; i < 50; ++i) {
            const int slice = hashSliceOf("voxel_" + std::to_string(i), count);
            CHECK(slice >= 1);
            CHECK(slice <= count);
        }
}

namespace {

GraphSpec graphOf(std::vector<NodeSpec> nodes) {
    GraphSpec graph;
    graph.file = "parts.yaml";
    graph.nodes = std::move(nodes);
    return graph;
}

} // namespace

TEST_CASE("parts: phases come from the graph's structure: per input down to the first gather, "
          "per group below a gather by name, final below a gather of all, and cuts need checkpoints",
          "[engine][parts]") {
    GraphSpec graph = graphOf({testNode("src", "fake_source", {}),
                               testNode("split", "test_split", {"src"}),
                               testNode("by_name", "test_gather", {"split"}),
                               testNode("add", "test_add", {"by_name"}),
                               testNode("everything", "test_gather_all", {"add"}),
                               testNode("sink", "collect_sink", {"everything"})});
    const PartPhases phases(graph, testRegistry());
    const std::vector<PartPhase> expected{PartPhase::Inputs, PartPhase::Inputs, PartPhase::Groups,
                                          PartPhase::Groups, PartPhase::Final,  PartPhase::Final};
    for (std::size_t i = 0; i < expected.size(); ++i) {
        INFO(graph.nodes[i].id);
        CHECK(phases.phaseOf(i) == expected[i]);
    }
    CHECK(phases.cutNodes(PartPhase::Inputs) == std::vector<std::size_t>{1});
    CHECK(phases.cutNodes(PartPhase::Groups) == std::vector<std::size_t>{3});
    CHECK(phases.cutNodes(PartPhase::Final).empty());
    CHECK_THROWS_WITH(phases.requireSplittable(parseRunPart("voxels:1/2")),
                      Catch::Contains("node 'split' (test_split): a later part reads what it sends") &&
                          Catch::Contains("add `checkpoint: true`"));
    CHECK_NOTHROW(phases.requireSplittable(RunPart{}));

    graph.nodes[1].checkpoint = true;
    graph.nodes[3].checkpoint = true;
    const PartPhases checkpointed(graph, testRegistry());
    CHECK_NOTHROW(checkpointed.requireSplittable(parseRunPart("scans:1/2")));
    CHECK_NOTHROW(checkpointed.requireSplittable(parseRunPart("final")));

    // No gather by name: scans and final only.
    GraphSpec flat = graphOf({testNode("src", "fake_source", {}),
                              testNode("everything", "test_gather_all", {"src"}),
                              testNode("sink", "collect_sink", {"everything"})});
    flat.nodes[0].checkpoint = true;
    const PartPhases twoPhases(flat, testRegistry());
    CHECK(!twoPhases.has(PartPhase::Groups));
    CHECK(twoPhases.phaseOf(1) == PartPhase::Final);
    CHECK_THROWS_WITH(twoPhases.requireSplittable(parseRunPart("voxels:1/2")),
                      Catch::Contains("--part voxels:1/2: the graph has no voxels phase"));
}

TEST_CASE("parts: the whole journal is the journal then every segment by name, other files in "
          "journal.d are not read, and a phase keeps one split",
          "[engine][parts]") {
    TempDir work("rfsegments");
    const auto segment = [&](const std::string& label, const std::string& record) {
        std::filesystem::create_directories(work / "journal.d");
        Journal journal(work / "journal.d" / label);
        journal.append(record);
    };
    {
        Journal main(work / "journal");
        main.append("main");
    }
    segment("voxels-1-of-2", "v1");
    segment("scans-2-of-3", "s2");
    segment("scans-1-of-3", "s1");
    segment("final", "f");
    writeFileBytes(work / "journal.d" / "notes.txt", "not a segment");
    writeFileBytes(work / "journal.d" / "scans-01-of-3", "not a segment either");

    std::vector<std::string> labels;
    for (const RunPart& p : journalSegments(work.path())) labels.push_back(p.label());
    CHECK(labels == std::vector<std::string>{"final", "scans-1-of-3", "scans-2-of-3", "voxels-1-of-2"});
    CHECK(readWholeJournal(work.path()) == std::vector<std::string>{"main", "f", "s1", "s2", "v1"});
    CHECK(readWholeJournal(work.path(), work / "journal.d" / "scans-1-of-3") ==
          std::vector<std::string>{"main", "f", "s2", "v1"});
    CHECK(partCountsOf(journalSegments(work.path()), PartPhase::Inputs) == std::set<int>{3});

    CHECK_NOTHROW(requireSameSplit(work.path(), parseRunPart("scans:3/3")));
    CHECK_NOTHROW(requireSameSplit(work.path(), parseRunPart("final")));
    CHECK_THROWS_WITH(requireSameSplit(work.path(), parseRunPart("voxels:1/3")),
                      Catch::Contains("--part voxels:1/3: the voxels phase of " + work.path().string() +
                                      " is already split into 2 parts") &&
                          Catch::Contains("voxels-1-of-2") && Catch::Contains("run it as voxels:K/2"));
    CHECK(journalPathOf(work.path(), RunPart{}) == work / "journal");
    CHECK(journalPathOf(work.path(), parseRunPart("final")) == work / "journal.d" / "final");
    CHECK(partRunDir(work.path(), parseRunPart("scans:1/3")) == work / "parts" / "scans-1-of-3");
}

TEST_CASE("parts: a voxels part holds exactly the groups of the hash buckets whose shard index "
          "entries it reads, one part each, and parts of other phases read every bucket",
          "[engine][parts]") {
    GraphSpec graph = graphOf({testNode("src", "fake_source", {}),
                               testNode("split", "test_split", {"src"}),
                               testNode("by_name", "test_gather", {"split"}),
                               testNode("sink", "collect_sink", {"by_name"})});
    graph.nodes[1].checkpoint = true;
    const std::size_t gather = 2;
    for (int count : {1, 3, 4, 7}) {
        std::vector<int> holders(kShardBuckets, 0);
        for (int k = 1; k <= count; ++k) {
            const PartScope scope(
                parseRunPart("voxels:" + std::to_string(k) + "/" + std::to_string(count)),
                PartPhases(graph, testRegistry()));
            for (int i = 0; i < 300; ++i) {
                const std::string name = "voxel_" + std::to_string(i % 17) + "_" +
                                         std::to_string(i / 17) + "_0";
                INFO(name << " in part " << k << " of " << count);
                CHECK(scope.holds(gather, name) == scope.holdsBucket(gather, shardBucketOf(name)));
            }
            for (std::uint32_t b = 0; b < kShardBuckets; ++b)
                holders[b] += scope.holdsBucket(gather, b) ? 1 : 0;
        }
        CHECK(std::all_of(holders.begin(), holders.end(), [](int n) { return n == 1; }));
    }
    for (const std::string other : {"scans:1/2", "final"}) {
        const PartScope scope(parseRunPart(other), PartPhases(graph, testRegistry()));
        CHECK(scope.holdsBucket(gather, 0));
        CHECK(scope.holdsBucket(gather, kShardBuckets - 1));
    }
    const PartScope whole(RunPart{}, PartPhases(graph, testRegistry()));
    CHECK(whole.holdsBucket(gather, 7));
}
