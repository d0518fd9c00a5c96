/// @file
/// @brief The command line at the user's level: commands called in-process, exit codes and the
/// words a user reads.
#include "engine/cli/cli.h"
#include "engine/journal.h"
#include "tests/cli/cli_kit.h"
#include "operators/formats/ply_format.h"
#include "tests/support/temp_dir.h"
#include "tests/support/tmpfs_mount.h"

#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <csignal>
#include <map>
#include <random>
#include <cstdio>
#include <fstream>
#include <sstream>

using namespace rf;
using rf::test::TempDir;
using rf::test::outputFiles;
using rf::test::spawnRangeflow;
using rf::test::waitExit;

namespace {

struct Result {
    int code;
    std::string out, err;
};

Result runRangeflow(std::vector<std::string> args) {
    std::ostringstream out, err;
    int code = rf::cli::runCli(args, out, err);
    return {code, out.str(), err.str()};
}

std::string graphPath(const std::string& name) {
    return std::string(RANGEFLOW_SOURCE_DIR) + "/graphs/" + name;
}

} // namespace

TEST_CASE("every command has --help and it names the command", "[cli]") {
    for (std::string command : {"run", "validate", "plan", "ops", "synth"}) {
        INFO(command);
        Result r = runRangeflow({command, "--help"});
        CHECK(r.code == 0);
        CHECK_THAT(r.out, Catch::Contains("Usage: rangeflow " + command));
    }
    CHECK_THAT(runRangeflow({"--help"}).out, Catch::Contains("Commands:"));
}

TEST_CASE("bad usage exits 2 and says what is valid", "[cli]") {
    Result unknown = runRangeflow({"frobnicate"});
    CHECK(unknown.code == 2);
    CHECK_THAT(unknown.err, Catch::Contains("unknown command 'frobnicate'"));
    Result noGraph = runRangeflow({"run"});
    CHECK(noGraph.code == 2);
    CHECK_THAT(noGraph.err, Catch::Contains("needs a GRAPH"));
    Result badMemory = runRangeflow({"run", graphPath("resample.yaml"), "--memory", "lots"});
    CHECK(badMemory.code == 2);
    CHECK_THAT(badMemory.err, Catch::Contains("--memory must be a size"));
    Result badThreads = runRangeflow({"run", graphPath("resample.yaml"), "--threads", "0"});
    CHECK(badThreads.code == 2);
    CHECK_THAT(badThreads.err, Catch::Contains("--threads must be an integer"));
    Result badFlag = runRangeflow({"validate", graphPath("resample.yaml"), "--florb"});
    CHECK(badFlag.code == 2);
    CHECK_THAT(badFlag.err, Catch::Contains("unknown option '--florb'"));
}

TEST_CASE("a graph with an undefined variable is rejected with its line and column", "[cli]") {
    Result r = runRangeflow({"validate", graphPath("resample.yaml"), "--var", "in=x.pfm"});
    CHECK(r.code == 2);
    CHECK_THAT(r.err, Catch::Contains("resample.yaml:") && Catch::Contains("out"));
}

TEST_CASE("validate accepts the shipped graphs", "[cli]") {
    for (std::string g : {"resample.yaml", "barrier.yaml"}) {
        INFO(g);
        Result r = runRangeflow({"validate", graphPath(g), "--var", "in=a.pfm", "--var", "out=b.pfm"});
        CHECK(r.code == 0);
        CHECK_THAT(r.out, Catch::Contains("ok"));
    }
}

TEST_CASE("ops lists every operator with its parameters and defaults", "[cli]") {
    Result r = runRangeflow({"ops"});
    CHECK(r.code == 0);
    for (std::string op : {"read_pfm", "write_pfm", "subsample", "transform", "barrier"})
        CHECK_THAT(r.out, Catch::Contains(op + " — "));
    CHECK_THAT(r.out, Catch::Contains("step (integer) = 2"));
    Result one = runRangeflow({"ops", "subsample"});
    CHECK(one.code == 0);
    CHECK_THAT(one.out, Catch::StartsWith("subsample — "));
    CHECK(runRangeflow({"ops", "nope"}).code == 2);
}

TEST_CASE("a missing input file fails the run with exit 1 and names the file", "[cli]") {
    TempDir dir("rfcli");
    Result r = runRangeflow({"run", graphPath("resample.yaml"), "--var", "in=" + (dir / "absent.pfm").string(),
                    "--var", "out=" + (dir / "out.pfm").string(), "--work", (dir / "w").string()});
    CHECK(r.code != 0);
    CHECK_THAT(r.err, Catch::Contains("absent.pfm"));
    CHECK_FALSE(std::filesystem::exists(dir / "out.pfm"));
}

TEST_CASE("synth scans the ruined site with --site ruins and names a bad site or a scanner in "
          "its rubble",
          "[cli]") {
    TempDir dir("rfcli");
    const std::string temple = (dir / "temple.pfm").string(), ruins = (dir / "ruins.pfm").string();
    REQUIRE(runRangeflow({"synth", "--width", "360", "--height", "64", "--out", temple}).code == 0);
    REQUIRE(runRangeflow({"synth", "--site", "ruins", "--width", "360", "--height", "64", "--out",
                          ruins}).code == 0);
    CHECK(rf::test::readFileBytes(temple) != rf::test::readFileBytes(ruins));
    CHECK_THAT(runRangeflow({"synth", "--help"}).out, Catch::Contains("--site NAME"));
    Result bad = runRangeflow({"synth", "--site", "castle", "--out", (dir / "c.pfm").string()});
    CHECK(bad.code == 2);
    CHECK_THAT(bad.err, Catch::Contains("--site must be one of: temple, ruins, got 'castle'"));
    // (-28, 19) is inside the ruin's neighbouring building, and free space on the temple's site.
    const std::string inside = (dir / "inside.pfm").string();
    Result blocked = runRangeflow({"synth", "--site", "ruins", "--scanner", "-28,19,1.7", "--width",
                                   "36", "--height", "8", "--out", inside});
    CHECK(blocked.code == 2);
    CHECK_THAT(blocked.err, Catch::Contains("--scanner must be in free space") &&
                                Catch::Contains("of --site ruins") && Catch::Contains("-28,19,1.7"));
    CHECK_FALSE(std::filesystem::exists(inside));
    CHECK(runRangeflow({"synth", "--scanner", "-28,19,1.7", "--width", "36", "--height", "8",
                        "--out", inside}).code == 0);
}

TEST_CASE("synth, plan and run work end to end on a small scan", "[cli]") {
    TempDir dir("rfcli");
    const std::string scan = (dir / "scan.pfm").string();
    Result s = runRangeflow({"synth", "--width", "120", "--height", "40", "--out", scan});
    REQUIRE(s.code == 0);
    CHECK(std::filesystem::exists(scan + ".json"));
    Result p = runRangeflow({"plan", graphPath("barrier.yaml"), "--var", "in=" + scan, "--var",
                    "out=" + (dir / "copy.pfm").string()});
    CHECK(p.code == 0);
    CHECK_THAT(p.out, Catch::Contains("hold: barrier") && Catch::Contains("holds up to"));
    CHECK_FALSE(std::filesystem::exists(dir / "copy.pfm"));
    Result r = runRangeflow({"run", graphPath("barrier.yaml"), "--var", "in=" + scan, "--var",
                    "out=" + (dir / "copy.pfm").string(), "--work", (dir / "w").string()});
    CHECK(r.code == 0);
    CHECK_THAT(r.out, Catch::Contains("peak RSS"));
    CHECK(std::filesystem::exists(dir / "w" / "metrics.json"));
    CHECK(test::readFileBytes(dir / "copy.pfm") == test::readFileBytes(scan));
}

TEST_CASE("config/defaults.yaml says exactly what the built-in defaults are", "[cli]") {
    const RunSettings file =
        loadSettingsFile(std::string(RANGEFLOW_SOURCE_DIR) + "/config/defaults.yaml");
    const RunSettings builtIn = cli::builtInSettings();
    CHECK(file.memoryBytes == builtIn.memoryBytes);
    CHECK(file.threads == builtIn.threads);
    CHECK(file.workDir == builtIn.workDir);
    CHECK(file.tileRows == builtIn.tileRows);
    CHECK(file.tileBytes == builtIn.tileBytes);
}

TEST_CASE("settings resolve defaults < config file < graph < flags", "[cli]") {
    TempDir dir("rfcli");
    test::writeFileBytes(dir / "config.yaml", "memory: 300MiB\nthreads: 1\ntile_rows: 9\n");
    test::writeFileBytes(dir / "g.yaml",
                         "settings: { threads: 2, work: from-graph }\n"
                         "nodes:\n  - { id: read, op: read_pfm, params: { path: x.pfm } }\n");
    cli::GraphOptions options = cli::parseGraphOptions(
        {(dir / "g.yaml").string(), "--config", (dir / "config.yaml").string(), "--tile-rows", "5"},
        "run");
    GraphSpec graph = loadGraphFile(options.graphPath, options.vars, cli::registry());
    RunOptions run = cli::resolveRunOptions(options, graph);
    CHECK(run.memoryBytes == 300ull << 20);
    CHECK(run.threads == 2);
    CHECK(run.workDir == "from-graph");
    CHECK(run.tileRows == 5);
    CHECK(run.tileBytes == 4ull << 20);
}

TEST_CASE("the progress option draws a live display on stderr when always and nothing when never", "[cli]") {
    TempDir dir("rfcli");
    const std::string scan = (dir / "scan.pfm").string();
    REQUIRE(runRangeflow({"synth", "--width", "64", "--height", "16", "--out", scan}).code == 0);
    auto run = [&](const std::string& progress) {
        return runRangeflow({"run", graphPath("resample.yaml"), "--var", "in=" + scan, "--var",
                             "out=" + (dir / "half.pfm").string(), "--work", (dir / "w").string(),
                             "--progress", progress});
    };
    Result shown = run("always");
    CHECK(shown.code == 0);
    CHECK_THAT(shown.err, Catch::Contains("rangeflow:") && Catch::Contains("subsample"));
    Result quiet = run("never");
    CHECK(quiet.code == 0);
    CHECK(quiet.err.empty());
}

TEST_CASE("SIGINT or SIGTERM stops a run cleanly: status 128+signal, a message, nothing "
          "half-written",
          "[cli][signals]") {
    const int signal = GENERATE(SIGINT, SIGTERM);
    rf::test::TempDir dir("rfsignal");
    const auto scan = dir / "scan.pfm";
    std::ostringstream out, err;
    REQUIRE(rf::cli::runCli({"synth", "--width", "2000", "--height", "800", "--out", scan.string()},
                            out, err) == 0);
    const auto work = dir / "work";
    const auto outDir = dir / "out";
    const pid_t pid = spawnRangeflow({"run", std::string(RANGEFLOW_SOURCE_DIR) + "/graphs/front.yaml",
                                      "--var", "scans=" + scan.string(), "--var",
                                      "out=" + outDir.string(), "--work", work.string(), "-q"},
                                     dir / "stderr.txt");
    REQUIRE(pid > 0);
    // The lock file names the process once its handlers are in place.
    for (int i = 0; i < 2000; ++i) {
        std::ifstream lock(work / "lock");
        std::string text((std::istreambuf_iterator<char>(lock)), std::istreambuf_iterator<char>());
        if (text.find("pid " + std::to_string(pid)) != std::string::npos) break;
        ::usleep(1000);
    }
    ::kill(pid, signal);
    int status = 0;
    REQUIRE(::waitpid(pid, &status, 0) == pid);
    REQUIRE(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 128 + signal);
    const std::string message = rf::test::readFileBytes(dir / "stderr.txt");
    CHECK_THAT(message, Catch::Contains("interrupted by signal " + std::to_string(signal)));
    CHECK_THAT(message, Catch::Contains("nothing was published half-written"));
    if (std::filesystem::exists(outDir))
        for (const auto& e : std::filesystem::directory_iterator(outDir)) {
            INFO(e.path());
            CHECK(e.path().string().find("rf-tmp") == std::string::npos);
            if (e.path().extension() == ".ply") CHECK_NOTHROW(rf::readPly(e.path()));
        }
    CHECK_FALSE(std::filesystem::exists(work / "spill"));
}


TEST_CASE("a full disk while spilling or writing outputs is a clear error naming the path, and a "
          "rerun with space completes with the same bytes",
          "[cli][resume][diskfull]") {
    rf::test::TempDir dir("rfdiskfull");
    std::ostringstream out, err;
    const auto scan = dir / "scan.pfm";
    REQUIRE(rf::cli::runCli({"synth", "--width", "1500", "--height", "500", "--out", scan.string()},
                            out, err) == 0);
    const auto small = dir / "small";
    std::filesystem::create_directories(small);
    const std::string barrier = std::string(RANGEFLOW_SOURCE_DIR) + "/graphs/barrier.yaml";
    const std::string front = std::string(RANGEFLOW_SOURCE_DIR) + "/graphs/front.yaml";
    const auto run = [&](std::vector<std::string> args) {
        out.str("");
        err.str("");
        return rf::cli::runCli(args, out, err);
    };
    SECTION("spill") {
        {
            rf::test::TmpfsMount mount(small, "1m");
            if (!mount.isMounted()) {
                WARN("skipped: cannot mount a tmpfs (" << mount.error() << ")");
                return;
            }
            // The barrier holds the whole 8.6 MiB scan; with 6 MiB it must spill, into 1 MiB.
            CHECK(run({"run", barrier, "--var", "in=" + scan.string(), "--var",
                       "out=" + (dir / "copy.pfm").string(), "--work", (small / "w").string(),
                       "--memory", "6MiB", "--tile-rows", "8", "-q"}) == 1);
            CHECK_THAT(err.str(), Catch::Contains("spill file " + (small / "w").string()) &&
                                      Catch::Contains("No space left on device") &&
                                      Catch::Contains("point --work at a larger disk"));
            CHECK_FALSE(std::filesystem::exists(dir / "copy.pfm"));
        }
        CHECK(run({"run", barrier, "--var", "in=" + scan.string(), "--var",
                   "out=" + (dir / "copy.pfm").string(), "--work", (dir / "w").string(), "--memory",
                   "6MiB", "--tile-rows", "8", "-q"}) == 0);
        CHECK(rf::test::readFileBytes(dir / "copy.pfm") == rf::test::readFileBytes(scan));
    }
    SECTION("outputs") {
        REQUIRE(run({"run", front, "--var", "scans=" + scan.string(), "--var",
                     "out=" + (dir / "reference").string(), "--work", (dir / "w0").string(),
                     "-q"}) == 0);
        const auto reference = outputFiles(dir / "reference");
        {
            rf::test::TmpfsMount mount(small, "200k");
            if (!mount.isMounted()) {
                WARN("skipped: cannot mount a tmpfs (" << mount.error() << ")");
                return;
            }
            CHECK(run({"run", front, "--var", "scans=" + scan.string(), "--var",
                       "out=" + (small / "out").string(), "--work", (dir / "w1").string(), "-q"}) == 1);
            CHECK_THAT(err.str(), Catch::Contains("No space left on device") &&
                                      Catch::Contains((small / "out").string()));
            // Whatever made it to the small disk is complete; no temporaries are left.
            for (const auto& [name, bytes] : outputFiles(small / "out")) {
                INFO(name);
                CHECK(name.find("rf-tmp") == std::string::npos);
                if (name != "manifest.json") CHECK(reference.at(name) == bytes);
            }
            // Move what was written to the big disk, as a user would, and run again.
            std::filesystem::create_directories(dir / "out");
            for (const auto& e : std::filesystem::directory_iterator(small / "out"))
                std::filesystem::copy(e.path(), dir / "out" / e.path().filename());
        }
        CHECK(run({"run", front, "--var", "scans=" + scan.string(), "--var",
                   "out=" + (dir / "out").string(), "--work", (dir / "w1").string(), "-q"}) == 0);
        CHECK(outputFiles(dir / "out") == reference);
    }
}

TEST_CASE("an output that cannot be published fails the run naming it, its unit is not "
          "journaled, and a rerun once it can completes with the same bytes",
          "[cli][resume][commit]") {
    rf::test::TempDir dir("rfcommit");
    std::ostringstream out, err;
    const auto scan = dir / "scan.pfm";
    REQUIRE(rf::cli::runCli({"synth", "--width", "1500", "--height", "500", "--out", scan.string()},
                            out, err) == 0);
    const std::string front = std::string(RANGEFLOW_SOURCE_DIR) + "/graphs/front.yaml";
    const auto run = [&](const std::filesystem::path& outDir, const std::filesystem::path& work) {
        out.str("");
        err.str("");
        return rf::cli::runCli({"run", front, "--var", "scans=" + scan.string(), "--var",
                                "out=" + outDir.string(), "--work", work.string(), "-q"},
                               out, err);
    };
    REQUIRE(run(dir / "reference", dir / "w0") == 0);
    const auto reference = outputFiles(dir / "reference");
    REQUIRE(reference.size() > 2);
    // A non-empty folder where one PLY goes: its rename, on the engine's commit thread, fails.
    const std::string blocked = std::next(reference.begin())->first;
    REQUIRE(blocked.ends_with(".ply"));
    std::filesystem::create_directories(dir / "out" / blocked / "in_the_way");
    CHECK(run(dir / "out", dir / "w1") == 1);
    CHECK_THAT(err.str(), Catch::Contains((dir / "out" / blocked).string()) &&
                              Catch::Contains("rename"));
    // write_ply's unit (the scan's) is not journaled: its files are not all durable.
    for (const auto& record : rf::readJournalRecords(dir / "w1" / "journal"))
        CHECK(nlohmann::json::parse(record)["node"] != "ply");
    for (const auto& entry : std::filesystem::directory_iterator(dir / "out"))
        CHECK(entry.path().filename().string().find("rf-tmp") == std::string::npos);
    std::filesystem::remove_all(dir / "out" / blocked);
    CHECK(run(dir / "out", dir / "w1") == 0);
    CHECK(outputFiles(dir / "out") == reference);
}

TEST_CASE("status shows per scan what a rerun reuses, and a rerun does exactly that",
          "[cli][resume][status]") {
    rf::test::TempDir dir("rfstatus");
    std::ostringstream out, err;
    for (const std::string k : {"0", "1"})
        REQUIRE(rf::cli::runCli({"synth", "--width", "600", "--height", "200", "--seed", k,
                                 "--name", "scan" + k, "--out", (dir / ("s" + k + ".pfm")).string()},
                                out, err) == 0);
    const std::vector<std::string> graph = {
        std::string(RANGEFLOW_SOURCE_DIR) + "/graphs/front.yaml", "--var",
        "scans=" + (dir / "s*.pfm").string(), "--var", "out=" + (dir / "out").string(),
        "--work", (dir / "w").string()};
    const auto cli = [&](const std::string& command, std::vector<std::string> extra = {}) {
        std::vector<std::string> args{command};
        args.insert(args.end(), graph.begin(), graph.end());
        args.insert(args.end(), extra.begin(), extra.end());
        out.str("");
        err.str("");
        REQUIRE(rf::cli::runCli(args, out, err) == 0);
        return out.str() + err.str();
    };
    CHECK_THAT(cli("status"), Catch::Contains("ply/scan0  pending") &&
                                  Catch::Contains("ply (write_ply): 0 done, 0 stale, 2 pending") &&
                                  Catch::Contains("0 done (0 B of outputs and checkpoints), 0 "
                                                  "stale, 16 pending"));
    cli("run", {"-q"});
    CHECK_THAT(cli("status"), Catch::Contains("ply/scan0  done") &&
                                  Catch::Contains("ply (write_ply): 2 done (") &&
                                  Catch::Contains("16 done (") && Catch::Contains("0 stale, 0 pending"));
    CHECK_THAT(cli("run", {"-q"}), Catch::Contains("16 finished unit(s) skipped, 0 replayed from "
                                                   "checkpoints, 2 scan(s) not read at all"));
    // Touch scan 1's input and delete one of scan 0's outputs: both are redone, nothing else.
    std::filesystem::last_write_time(dir / "s1.pfm", std::filesystem::file_time_type::clock::now());
    std::filesystem::path removed;
    for (const auto& e : std::filesystem::directory_iterator(dir / "out"))
        if (e.path().filename().string().rfind("scan0_", 0) == 0) removed = e.path();
    REQUIRE(!removed.empty());
    std::filesystem::remove(removed);
    const std::string stale = cli("status");
    CHECK_THAT(stale, Catch::Contains("ply/scan1  stale  (the graph, a parameter"));
    CHECK_THAT(stale, Catch::Contains("read/scan1  stale  (feeds a stale unit below)"));
    CHECK_THAT(stale, Catch::Contains("ply/scan0  stale  (" + removed.string() + " is missing)"));
    CHECK_THAT(stale, Catch::Contains("bin/scan0  done") && Catch::Contains("read/scan0  done"));
    // Scan 0's shards come from bin's checkpoint; scan 1 is read again.
    CHECK_THAT(cli("run", {"-q"}), Catch::Contains("1 replayed from checkpoints, 1 scan(s) not "
                                                   "read at all"));
    CHECK(std::filesystem::exists(removed));
    CHECK_THAT(cli("run", {"-q", "--fresh"}),
               Catch::Contains("--fresh: discarded the journal of"));
    CHECK_THAT(cli("status"), Catch::Contains("ply (write_ply): 2 done ("));

    // Outputs are compared by their stat stamp first: one touched (the same bytes) is still
    // done, after one full read; one rewritten in place with the same size is not.
    std::filesystem::path touched, rewritten;
    for (const auto& e : std::filesystem::directory_iterator(dir / "out")) {
        const std::string name = e.path().filename().string();
        if (name.rfind("scan0_", 0) == 0) touched = e.path();
        if (name.rfind("scan1_", 0) == 0) rewritten = e.path();
    }
    REQUIRE(!touched.empty());
    REQUIRE(!rewritten.empty());
    std::filesystem::last_write_time(touched, std::filesystem::file_time_type::clock::now());
    std::string bytes = rf::test::readFileBytes(rewritten);
    bytes.back() = static_cast<char>(bytes.back() ^ 1);
    rf::test::writeFileBytes(rewritten, bytes);
    const std::string after = cli("status");
    CHECK_THAT(after, Catch::Contains("ply/scan1  stale  (" + rewritten.string() + " changed)"));
    CHECK_THAT(after, Catch::Contains("ply/scan0  done"));
}
