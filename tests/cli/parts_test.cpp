/// @file
/// @brief A graph run as parts (`run --part`, README "Running as parts") by a plain shell loop:
/// the bytes of a local run; a lost part rerun alone; a part killed mid-run going on from its
/// journaled voxels; parts that may not start yet, or split differently from their phase's
/// other parts, refused with what is missing.
#include "tests/cli/cli_kit.h"

#include "engine/journal.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <signal.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

using namespace rf::test;
namespace fs = std::filesystem;

namespace {

/// Six scans around the temple, small enough for a test, large enough that voxels keep faces.
struct SixScans {
    TempDir dir{"rfparts"};
    std::string glob;
    SixScans() {
        const std::vector<std::string> scanners = {"-20,-12,1.7", "20,12,1.7",  "0,-15,1.7",
                                                   "-10,14,1.7",  "15,-14,1.7", "22,0,1.7"};
        for (std::size_t k = 0; k < scanners.size(); ++k)
            REQUIRE(runRangeflow({"synth", "--width", "2400", "--height", "426", "--scanner",
                                  scanners[k], "--seed", std::to_string(k + 1), "--threads", "2",
                                  "--out", (dir / ("s" + std::to_string(k) + ".pfm")).string()}) == 0);
        glob = (dir / "s*.pfm").string();
    }
};

const SixScans& sixScans() {
    static const SixScans made;
    return made;
}

/// `--var` flags beyond the scans and out (e.g. a finer voxel grid).
using MoreVars = std::vector<std::string>;

/// `run GRAPH` flags for the six scans into `out`, work directory `work`.
std::string graphFlags(const fs::path& out, const fs::path& work, const MoreVars& vars = {}) {
    std::string flags = graphPath("parthenon.yaml") + " --var 'scans=" + sixScans().glob +
                        "' --var min_triangles=0 --var out=" + out.string() + " --work " +
                        work.string() + " --threads 1 -q";
    for (const auto& v : vars) flags += " --var " + v;
    return flags;
}

/// Runs `parts` (e.g. "scans:1/3 scans:2/3") one after another with /bin/sh, as a user's
/// script or a scheduler's tasks would. @return the loop's exit status.
int runPartsInShell(const fs::path& out, const fs::path& work, const std::string& parts,
                    const fs::path& log, const MoreVars& vars = {}) {
    const std::string script = "for part in " + parts + "; do \"" + std::string(RANGEFLOW_BINARY) +
                               "\" run " + graphFlags(out, work, vars) +
                               " --part $part || exit $?; done >" + log.string() + " 2>&1";
    const int status = std::system(script.c_str());
    if (status != 0) FAIL_CHECK(readFileBytes(log));
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
}

std::vector<nlohmann::json> segmentRecords(const fs::path& work, const std::string& label) {
    std::vector<nlohmann::json> records;
    for (const auto& text : rf::readJournalRecords(work / "journal.d" / label))
        records.push_back(nlohmann::json::parse(text));
    return records;
}

std::set<std::string> nodesOf(const std::vector<nlohmann::json>& records) {
    std::set<std::string> nodes;
    for (const auto& r : records) nodes.insert(r["node"].get<std::string>());
    return nodes;
}

std::uint64_t partChunksIn(const fs::path& work, const std::string& label, const std::string& node) {
    return nodeMetrics(work / "parts" / label, node)["chunks_in"].get<std::uint64_t>();
}

/// The units of `records` (journal records) of node `node`, in journal order.
std::vector<std::string> unitsOf(const std::vector<nlohmann::json>& records, const std::string& node) {
    std::vector<std::string> units;
    for (const auto& r : records)
        if (r["node"] == node) units.push_back(r["unit"].get<std::string>());
    return units;
}

/// The units node `node` took input for in the last run of `runDir` (its timeline.json).
std::set<std::string> unitsRunIn(const fs::path& runDir, const std::string& node) {
    std::set<std::string> names;
    const auto timeline = nlohmann::json::parse(readFileBytes(runDir / "timeline.json"));
    for (const auto& n : timeline["units"])
        if (n["node"] == node)
            for (const auto& u : n["units"])
                if (u["chunks_in"].get<std::uint64_t>() > 0) names.insert(u["name"].get<std::string>());
    return names;
}

const std::string kAllParts =
    "scans:1/3 scans:2/3 scans:3/3 voxels:1/4 voxels:2/4 voxels:3/4 voxels:4/4 final";

} // namespace

TEST_CASE("parts: parthenon.yaml as 3 scans parts, 4 voxels parts and final, run by a shell "
          "loop, writes the bytes of a local run, and a lost voxels part reruns alone",
          "[cli][parts]") {
    TempDir dir("rfpartsbytes");
    const fs::path local = dir / "local", split = dir / "split", work = dir / "work";
    REQUIRE(runRangeflow({"run", graphPath("parthenon.yaml"), "--var", "scans=" + sixScans().glob,
                          "--var", "min_triangles=0", "--var", "out=" + local.string(), "--work",
                          (dir / "local_work").string(), "--threads", "2", "-q"}) == 0);
    const auto expected = outputFiles(local);
    REQUIRE(expected.count("merged.ply") == 1);
    REQUIRE(expected.count("voxels/manifest.json") == 1);
    REQUIRE(expected.size() > 8);

    REQUIRE(runPartsInShell(split, work, kAllParts, dir / "loop.log") == 0);
    CHECK(outputFiles(split) == expected);

    // Each part journaled its own phase's units in its own segment, and nothing else.
    const std::set<std::string> scanNodes{"read", "smooth", "half", "register", "frame", "bin"};
    std::size_t binUnits = 0, mergeUnits = 0;
    for (int k = 1; k <= 3; ++k) {
        const auto records = segmentRecords(work, "scans-" + std::to_string(k) + "-of-3");
        for (const auto& node : nodesOf(records)) CHECK(scanNodes.count(node) == 1);
        for (const auto& r : records) binUnits += r["node"] == "bin";
    }
    CHECK(binUnits == 6);
    std::map<int, std::string> voxelSegments;
    for (int k = 1; k <= 4; ++k) {
        const std::string label = "voxels-" + std::to_string(k) + "-of-4";
        const auto records = segmentRecords(work, label);
        CHECK(nodesOf(records) == std::set<std::string>{"merge"});
        mergeUnits += records.size();
        voxelSegments[k] = readFileBytes(work / "journal.d" / label);
    }
    CHECK(mergeUnits >= 8);
    CHECK(nodesOf(segmentRecords(work, "final")).count("merge") == 0);
    CHECK(!fs::exists(work / "journal"));

    // rangeflow status: per part, the units a later phase reads.
    const auto status = [&] {
        std::ostringstream out, err;
        REQUIRE(rf::cli::runCli({"status", graphPath("parthenon.yaml"), "--var",
                                 "scans=" + sixScans().glob, "--var", "min_triangles=0", "--var",
                                 "out=" + split.string(), "--work", work.string()},
                                out, err) == 0);
        return out.str();
    };
    const std::string done = status();
    CHECK_THAT(done, Catch::Contains("parts (journal.d):\n  scans:1/3  2/2 scans done (bin)\n"
                                     "  scans:2/3  2/2 scans done (bin)\n"
                                     "  scans:3/3  2/2 scans done (bin)\n") &&
                         Catch::Contains("  final  done\n"));
    const std::string part2 = std::to_string(segmentRecords(work, "voxels-2-of-4").size());
    CHECK_THAT(done, Catch::Contains("  voxels:2/4  " + part2 + "/" + part2 + " voxels done (merge)\n"));

    // Voxels part 2 died before it journaled anything, so final never ran either: its segment,
    // its checkpoints and the outputs are gone.
    const auto lost = segmentRecords(work, "voxels-2-of-4");
    REQUIRE(!lost.empty());
    for (const auto& r : lost) fs::remove(r["checkpoint"]["path"].get<std::string>());
    fs::remove(work / "journal.d" / "voxels-2-of-4");
    fs::remove(work / "journal.d" / "final");
    fs::remove_all(split);
    const std::string lostStatus = status();
    CHECK_THAT(lostStatus,
               Catch::Contains("  voxels:2/4  0/" + std::to_string(lost.size()) +
                               " voxels done (merge)  pending\n") &&
                   Catch::Contains("  final  pending\n"));
    REQUIRE(runPartsInShell(split, work, "voxels:2/4 final", dir / "rerun.log") == 0);
    CHECK(outputFiles(split) == expected);
    CHECK(segmentRecords(work, "voxels-2-of-4").size() == lost.size());
    for (int k : {1, 3, 4})
        CHECK(readFileBytes(work / "journal.d" / ("voxels-" + std::to_string(k) + "-of-4")) ==
              voxelSegments[k]);
    CHECK(partChunksIn(work, "voxels-2-of-4", "merge") > 0);
    CHECK(partChunksIn(work, "final", "clean") > 0);

    // Every part again: each finds its units done and reads nothing.
    REQUIRE(runPartsInShell(split, work, kAllParts, dir / "again.log") == 0);
    for (const std::string label : {"scans-1-of-3", "scans-2-of-3", "scans-3-of-3"})
        CHECK(partChunksIn(work, label, "smooth") == 0);
    for (int k = 1; k <= 4; ++k)
        CHECK(partChunksIn(work, "voxels-" + std::to_string(k) + "-of-4", "merge") == 0);
    CHECK(partChunksIn(work, "final", "clean") == 0);
    CHECK(outputFiles(split) == expected);

    // A plain run on the parts' work directory reuses all of it.
    REQUIRE(runRangeflow({"run", graphPath("parthenon.yaml"), "--var", "scans=" + sixScans().glob,
                          "--var", "min_triangles=0", "--var", "out=" + split.string(), "--work",
                          work.string(), "--threads", "2", "-q"}) == 0);
    CHECK(nodeMetrics(work, "smooth")["chunks_in"] == 0);
    CHECK(nodeMetrics(work, "merge")["chunks_in"] == 0);
    CHECK(outputFiles(split) == expected);

    // --fresh discards the parts' segments with the checkpoints they name, and redoes it all.
    REQUIRE(runRangeflow({"run", graphPath("parthenon.yaml"), "--var", "scans=" + sixScans().glob,
                          "--var", "min_triangles=0", "--var", "out=" + split.string(), "--work",
                          work.string(), "--threads", "2", "-q", "--fresh"}) == 0);
    CHECK(!fs::exists(work / "journal.d"));
    CHECK(nodeMetrics(work, "smooth")["chunks_in"] > 0);
    CHECK(nodeMetrics(work, "clean")["chunks_in"] > 0);
    CHECK(outputFiles(split) == expected);
}

TEST_CASE("parts: a voxels part killed after some of its voxels are journaled goes on from "
          "them when every part runs again: the others do nothing, it merges only the voxels it "
          "had not journaled, and the bytes are those of a local run",
          "[cli][parts][kill]") {
    TempDir dir("rfpartskill");
    const fs::path local = dir / "local", split = dir / "split", work = dir / "work";
    // Voxels of 2.1 m instead of 4.2 (18 x 10 x 6 of them): voxels:2/4 then merges 117, each
    // journaled once its checkpoint is durable, so a kill at its first record leaves most to do.
    const MoreVars grid{"voxel_size=2.1", "nx=18", "ny=10", "nz=6"};
    std::vector<std::string> localArgs{"run", graphPath("parthenon.yaml"), "--var",
                                       "scans=" + sixScans().glob, "--var", "min_triangles=0",
                                       "--var", "out=" + local.string(), "--work",
                                       (dir / "local_work").string(), "--threads", "2", "-q"};
    for (const auto& v : grid) localArgs.insert(localArgs.end(), {"--var", v});
    REQUIRE(runRangeflow(localArgs) == 0);
    const auto expected = outputFiles(local);
    REQUIRE(expected.count("merged.ply") == 1);

    REQUIRE(runPartsInShell(split, work, "scans:1/3 scans:2/3 scans:3/3 voxels:1/4 voxels:3/4 "
                            "voxels:4/4", dir / "first.log", grid) == 0);
    std::map<std::string, std::string> segments;
    for (const std::string label : {"scans-1-of-3", "scans-2-of-3", "scans-3-of-3",
                                    "voxels-1-of-4", "voxels-3-of-4", "voxels-4-of-4"})
        segments[label] = readFileBytes(work / "journal.d" / label);

    // voxels:2/4, killed (SIGKILL) as soon as its segment holds a voxel.
    const fs::path killed = work / "journal.d" / "voxels-2-of-4";
    std::vector<std::string> partArgs{"run", graphPath("parthenon.yaml"), "--var",
                                      "scans=" + sixScans().glob, "--var", "min_triangles=0",
                                      "--var", "out=" + split.string(), "--work", work.string(),
                                      "--threads", "1", "-q", "--part", "voxels:2/4"};
    for (const auto& v : grid) partArgs.insert(partArgs.end(), {"--var", v});
    const pid_t pid = spawnRangeflow(partArgs, dir / "killed.err");
    bool isRunning = true;
    while (isRunning && rf::readJournalRecords(killed).empty()) {
        int status = 0;
        isRunning = ::waitpid(pid, &status, WNOHANG) == 0;
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    REQUIRE(isRunning);
    ::kill(pid, SIGKILL);
    REQUIRE(waitExit(pid) == 128 + SIGKILL);
    const std::vector<std::string> before = unitsOf(segmentRecords(work, "voxels-2-of-4"), "merge");
    REQUIRE(!before.empty());
    CHECK(!fs::exists(split / "merged.ply"));

    // Every part again, as a loop that does not know which one failed.
    REQUIRE(runPartsInShell(split, work, kAllParts, dir / "again.log", grid) == 0);
    CHECK(outputFiles(split) == expected);
    for (const auto& [label, bytes] : segments) {
        INFO(label);
        CHECK(readFileBytes(work / "journal.d" / label) == bytes);
        // Each found its units done and took in nothing.
        CHECK(unitsRunIn(work / "parts" / label, label.rfind("scans", 0) == 0 ? "smooth" : "merge")
                  .empty());
    }
    const std::vector<std::string> after = unitsOf(segmentRecords(work, "voxels-2-of-4"), "merge");
    INFO(before.size() << " of the part's " << after.size() << " voxels journaled before the kill");
    // The kill landed mid-run: some voxels were left to do.
    REQUIRE(before.size() < after.size());
    // The journaled ones are kept as they were, each voxel is journaled once, and the second run
    // merged exactly the others.
    CHECK(std::vector<std::string>(after.begin(), after.begin() + static_cast<std::ptrdiff_t>(before.size())) ==
          before);
    const std::set<std::string> all(after.begin(), after.end());
    CHECK(all.size() == after.size());
    std::set<std::string> left = all;
    for (const auto& v : before) left.erase(v);
    CHECK(unitsRunIn(work / "parts" / "voxels-2-of-4", "merge") == left);
}

TEST_CASE("parts: a part whose earlier phase is incomplete fails naming the missing units and "
          "the parts that make them, and journals nothing",
          "[cli][parts]") {
    TempDir dir("rfpartsearly");
    const fs::path out = dir / "out", work = dir / "work";
    const auto part = [&](const std::string& which) {
        return runCliInProcess({"run", graphPath("parthenon.yaml"), "--var",
                                "scans=" + sixScans().glob, "--var", "out=" + out.string(),
                                "--work", work.string(), "--threads", "1", "-q", "--part", which});
    };
    const CliResult early = part("voxels:1/4");
    CHECK(early.code == 1);
    CHECK_THAT(early.err, Catch::Contains("--part voxels:1/4 cannot start: the scans phase is not "
                                          "complete") &&
                              Catch::Contains("node 'bin' has not finished 6 of 6 scans: s0, s1") &&
                              Catch::Contains("no scans part has journaled anything yet"));
    CHECK(!fs::exists(work / "journal.d"));

    REQUIRE(part("scans:2/3").code == 0);
    const CliResult partly = part("final");
    CHECK(partly.code == 1);
    // Sorted-name ranges: s0, s1 in part 1 and s4, s5 in part 3.
    CHECK_THAT(partly.err, Catch::Contains("node 'bin' has not finished 4 of 6 scans: s0 (part "
                                           "scans:1/3), s1 (part scans:1/3), s4 (part scans:3/3), "
                                           "s5 (part scans:3/3)") &&
                               Catch::Contains("segments found in journal.d: scans-2-of-3"));
    CHECK(!fs::exists(work / "journal.d" / "final"));
    CHECK(!fs::exists(out));
}

TEST_CASE("parts: a part split into another count than its phase's other parts is refused, and "
          "so are a bad --part, --part with --fresh, and a cut node without a checkpoint",
          "[cli][parts]") {
    TempDir dir("rfpartsmismatch");
    const fs::path out = dir / "out", work = dir / "work";
    const auto run = [&](const std::string& graph, std::vector<std::string> more) {
        std::vector<std::string> args{"run", graph, "--var", "scans=" + sixScans().glob, "--var",
                                      "out=" + out.string(), "--work", work.string(),
                                      "--threads", "1", "-q"};
        args.insert(args.end(), more.begin(), more.end());
        return runCliInProcess(args);
    };
    REQUIRE(run(graphPath("parthenon.yaml"), {"--part", "scans:1/3"}).code == 0);
    const CliResult mismatched = run(graphPath("parthenon.yaml"), {"--part", "scans:2/4"});
    CHECK(mismatched.code == 1);
    CHECK_THAT(mismatched.err,
               Catch::Contains("--part scans:2/4: the scans phase of " + work.string() +
                               " is already split into 3 parts") &&
                   Catch::Contains("run it as scans:K/3"));
    CHECK(!fs::exists(work / "journal.d" / "scans-2-of-4"));

    for (const std::string bad : {"scans:4/3", "voxels:0/2", "scans", "merge:1/2", "final:1/1"}) {
        INFO(bad);
        const CliResult r = run(graphPath("parthenon.yaml"), {"--part", bad});
        CHECK(r.code == 2);
        CHECK_THAT(r.err, Catch::Contains("--part takes scans:K/N, voxels:K/N"));
    }
    const CliResult fresh = run(graphPath("parthenon.yaml"), {"--part", "scans:1/3", "--fresh"});
    CHECK(fresh.code == 2);
    CHECK_THAT(fresh.err, Catch::Contains("--fresh discards every part's work"));

    std::string text = readFileBytes(graphPath("parthenon.yaml"));
    const std::string from = "inputs: [frame], checkpoint: true,";
    REQUIRE(text.find(from) != std::string::npos);
    text.replace(text.find(from), from.size(), "inputs: [frame],");
    const fs::path edited = dir / "no_checkpoint.yaml";
    writeFileBytes(edited, text);
    const CliResult uncut = run(edited.string(), {"--part", "scans:1/2"});
    CHECK(uncut.code == 2);
    CHECK_THAT(uncut.err, Catch::Contains("node 'bin' (bin_to_voxel): a later part reads what it "
                                          "sends") &&
                              Catch::Contains("add `checkpoint: true`"));
}
