/// @file
/// @brief Faults under the real binary: a corrupt spill block costs one retry and never a wrong
/// byte; a journal damaged at random is cut back and the work redone to the same bytes; a
/// checkpoint forged to declare more than the budget is refused before it is allocated.
#include "engine/journal.h"
#include "tests/support/forged_checkpoint.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <map>
#include <random>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using rf::test::readFileBytes;
using rf::test::TempDir;
using rf::test::writeFileBytes;

struct Exit {
    int code = -1;
    std::string out, err;
};

/// Runs the rangeflow binary to completion; `faultBlock` > 0 sets RANGEFLOW_FAULT_CORRUPT_SPILL
/// for it alone.
Exit runBinary(const std::vector<std::string>& args, const fs::path& scratch, int faultBlock = 0) {
    const fs::path outFile = scratch / "stdout.txt", errFile = scratch / "stderr.txt";
    const pid_t pid = ::fork();
    if (pid == 0) {
        if (!std::freopen(outFile.c_str(), "w", stdout) ||
            !std::freopen(errFile.c_str(), "w", stderr))
            std::_Exit(126);
        const std::string fault = std::to_string(faultBlock);
        if (faultBlock > 0) ::setenv("RANGEFLOW_FAULT_CORRUPT_SPILL", fault.c_str(), 1);
        else ::unsetenv("RANGEFLOW_FAULT_CORRUPT_SPILL");
        std::string binary = RANGEFLOW_BINARY;
        std::vector<std::string> copy = args;
        std::vector<char*> argv{binary.data()};
        for (auto& a : copy) argv.push_back(a.data());
        argv.push_back(nullptr);
        ::execv(binary.c_str(), argv.data());
        std::_Exit(127);
    }
    REQUIRE(pid > 0);
    int status = 0;
    REQUIRE(::waitpid(pid, &status, 0) == pid);
    Exit e;
    e.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    e.out = readFileBytes(outFile);
    e.err = readFileBytes(errFile);
    return e;
}

std::map<std::string, std::string> outputFiles(const fs::path& dir) {
    std::map<std::string, std::string> files;
    if (!fs::exists(dir)) return files;
    for (const auto& e : fs::directory_iterator(dir))
        files[e.path().filename().string()] = readFileBytes(e.path());
    return files;
}

std::string graphPath(const std::string& name) {
    return std::string(RANGEFLOW_SOURCE_DIR) + "/graphs/" + name;
}

nlohmann::json nodeMetrics(const fs::path& work, const std::string& id) {
    const auto metrics = nlohmann::json::parse(readFileBytes(work / "metrics.json"));
    for (const auto& n : metrics["nodes"])
        if (n["id"] == id) return n;
    return {};
}

} // namespace

TEST_CASE("a spill block corrupted on disk during a run is detected, the run is retried once from "
          "the journal, and the output is byte-identical to a clean run's",
          "[cli][fault][spill]") {
    TempDir dir("rffaultspill");
    const std::string scan = (dir / "scan.pfm").string();
    REQUIRE(runBinary({"synth", "--width", "400", "--height", "300", "--out", scan}, dir.path())
                .code == 0);
    // The barrier holds the whole 1.4 MiB scan: with 1 MiB and 4-row tiles, most of it is spilled
    // and read back, so the corrupted block is one the run needs.
    const auto args = [&](const std::string& out, const fs::path& work) {
        return std::vector<std::string>{"run", graphPath("barrier.yaml"), "--var", "in=" + scan,
                                        "--var", "out=" + out, "--work", work.string(),
                                        "--memory", "1MiB", "--tile-rows", "4", "--threads", "2",
                                        "-q"};
    };
    const std::string clean = (dir / "clean.pfm").string();
    const Exit reference = runBinary(args(clean, dir / "w0"), dir.path());
    REQUIRE(reference.code == 0);
    CHECK_THAT(reference.out, !Catch::Contains("retry"));
    // Every N below must name a block that exists.
    REQUIRE(nodeMetrics(dir / "w0", "hold")["spilled_chunks"].get<std::uint64_t>() >= 30);

    for (const int block : {1, 7, 30}) {
        INFO("RANGEFLOW_FAULT_CORRUPT_SPILL=" << block);
        const std::string out =
            (dir / ("faulted_" + std::to_string(block) + ".pfm")).string();
        const fs::path work = dir / ("w" + std::to_string(block));
        const Exit faulted = runBinary(args(out, work), dir.path(), block);
        INFO(faulted.err);
        CHECK(faulted.code == 0);
        CHECK_THAT(faulted.out,
                   Catch::Contains((work / "spill").string()) &&
                       Catch::Contains(".spill: offset ") &&
                       Catch::Contains("nothing made from that spill block was used") &&
                       Catch::Contains("(retry 1 of 1)"));
        CHECK(readFileBytes(out) == readFileBytes(clean));
        CHECK((!fs::exists(work / "spill") || fs::is_empty(work / "spill")));
    }
}

TEST_CASE("a budget too small for a node's next job fails naming a node, instead of spilling and "
          "reading back the same chunks for ever",
          "[cli][fault][spill][budget]") {
    // At 2 MiB and 4-row tiles the filter's next job never fits: relief spilled one queued chunk,
    // the read-back of another took its room, and so on (244,879 spills in 30 s before the bound).
    TempDir dir("rffaultchurn");
    const std::string scan = (dir / "scan.pfm").string();
    REQUIRE(runBinary({"synth", "--width", "1800", "--height", "320", "--out", scan}, dir.path())
                .code == 0);
    const Exit run = runBinary({"run", graphPath("parthenon.yaml"), "--var", "scans=" + scan,
                                "--var", "out=" + (dir / "out").string(), "--var", "voxel_size=0.25",
                                "--var", "nx=152", "--var", "ny=84", "--var", "nz=52",
                                "--var", "min_triangles=0", "--threads", "1", "--memory", "2MiB",
                                "--tile-rows", "4", "--work", (dir / "w").string(),
                                "--progress", "never", "-q"},
                               dir.path());
    INFO(run.err);
    CHECK(run.code == 1);
    CHECK_THAT(run.err, Catch::Contains("memory budget too small") &&
                            Catch::Contains("raise --memory") &&
                            Catch::Contains("were spilled to make room and read back"));
}

TEST_CASE("a checkpoint forged to declare a 900 MiB chunk is refused under --memory 256MiB naming "
          "the file and offset, deleted, and the retry recomputes the bytes of a fresh run",
          "[cli][fault][checkpoint]") {
    TempDir dir("rffaultckpt");
    const std::string scan = (dir / "scan.pfm").string();
    REQUIRE(runBinary({"synth", "--width", "600", "--height", "300", "--out", scan}, dir.path())
                .code == 0);
    // A parameter below bin changed: bin's unit is replayed from its checkpoint.
    const fs::path edited = dir / "front_edited.yaml";
    {
        std::string graph = readFileBytes(graphPath("front.yaml"));
        const auto at = graph.find("max_edge: 0.06");
        REQUIRE(at != std::string::npos);
        graph.replace(at, 14, "max_edge: 0.05");
        writeFileBytes(edited, graph);
    }
    const auto args = [&](const fs::path& graph, const fs::path& out, const fs::path& work) {
        return std::vector<std::string>{"run", graph.string(), "--var", "scans=" + scan, "--var",
                                        "out=" + out.string(), "--work", work.string(),
                                        "--memory", "256MiB", "--threads", "2", "-q"};
    };
    const fs::path work = dir / "w";
    REQUIRE(runBinary(args(graphPath("front.yaml"), dir / "out", work), dir.path()).code == 0);
    std::vector<fs::path> checkpoints;
    for (const auto& e : fs::directory_iterator(work / "checkpoints" / "bin"))
        checkpoints.push_back(e.path());
    REQUIRE(checkpoints.size() == 1);
    const std::uint64_t at = rf::test::declareHugeChunk(checkpoints.front(), 900);

    const Exit forged = runBinary(args(edited, dir / "out", work), dir.path());
    INFO(forged.out << forged.err);
    CHECK(forged.code == 0);
    CHECK_THAT(forged.out,
               Catch::Contains(checkpoints.front().string() + ": offset " + std::to_string(at) +
                               ": chunk record: raw size 943718400 is more than the memory "
                               "budget can hold (224 MiB)") &&
                   Catch::Contains("nothing was allocated for it") &&
                   Catch::Contains("the checkpoint was deleted") &&
                   Catch::Contains("(retry 1 of 1)"));
    CHECK(nodeMetrics(work, "bin")["chunks_in"].get<std::uint64_t>() > 0);  // recomputed

    REQUIRE(runBinary(args(edited, dir / "fresh", dir / "wf"), dir.path()).code == 0);
    const auto outputs = outputFiles(dir / "out");
    CHECK(outputs.size() > 1);
    CHECK(outputs == outputFiles(dir / "fresh"));
    for (const auto& [name, bytes] : outputs) CHECK_THAT(name, !Catch::Contains(".rf-tmp"));
}

TEST_CASE("a journal with one random byte flipped or cut at a random offset is cut back to its "
          "valid records, and the rerun redoes the rest to the clean run's bytes, 20 seeded times",
          "[cli][fault][journal]") {
    TempDir dir("rffaultjournal");
    for (const std::string k : {"0", "1"})
        REQUIRE(runBinary({"synth", "--width", "500", "--height", "200", "--seed", k, "--name",
                           "scan" + k, "--out", (dir / ("s" + k + ".pfm")).string()},
                          dir.path())
                    .code == 0);
    const fs::path work = dir / "w", out = dir / "out";
    const std::vector<std::string> args{"run", graphPath("front.yaml"), "--var",
                                        "scans=" + (dir / "s*.pfm").string(), "--var",
                                        "out=" + out.string(), "--work", work.string(), "-q"};
    REQUIRE(runBinary(args, dir.path()).code == 0);
    const auto reference = outputFiles(out);
    REQUIRE(reference.size() > 10);
    const std::string journal = readFileBytes(work / "journal");
    REQUIRE(journal.size() > 16);
    const std::size_t records = rf::readJournalRecords(work / "journal").size();
    REQUIRE(records > 0);

    std::mt19937_64 rng(20261215);
    int redone = 0;
    for (int trial = 0; trial < 20; ++trial) {
        std::string damaged = journal;
        const auto at = std::uniform_int_distribution<std::size_t>(0, journal.size() - 1)(rng);
        if (trial % 2 == 0) {
            const auto mask = static_cast<char>(std::uniform_int_distribution<int>(1, 255)(rng));
            damaged[at] = static_cast<char>(damaged[at] ^ mask);
        } else {
            damaged.resize(at);
        }
        INFO("trial " << trial << (trial % 2 == 0 ? ": byte flipped at " : ": cut to ") << at);
        writeFileBytes(work / "journal", damaged);
        const Exit rerun = runBinary(args, dir.path());
        INFO(rerun.err);
        REQUIRE(rerun.code == 0);
        CHECK(outputFiles(out) == reference);
        const auto metrics = nlohmann::json::parse(readFileBytes(work / "metrics.json"));
        // 2 scans x 8 nodes: fewer skipped means some unit ran again.
        if (metrics["run"]["skipped_units"].get<int>() < 16) ++redone;
        // The rerun journals what it redid: the next trial starts from a whole journal again.
        // Counted in records, not bytes: a record holds its outputs' inode numbers, and a file
        // written again may get one with fewer digits (ext4 reuses freed inodes), so the same
        // journal can come back a few bytes shorter.
        CHECK(rf::readJournalRecords(work / "journal").size() >= records);
    }
    // Every flip and every cut falls inside some record, so every trial redid at least one unit.
    CHECK(redone == 20);
}
