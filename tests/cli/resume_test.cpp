/// @file
/// @brief Reruns as a user sees them: after a parameter change or a touched scan only the units
/// concerned run again (asserted from metrics.json and the journal), and runs killed at random
/// instants end, once resumed, with exactly the bytes of an uninterrupted run.
#include "tests/cli/cli_kit.h"

#include "engine/cli/cli.h"
#include "engine/journal.h"
#include "engine/stream_checkpoint.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <csignal>
#include <random>
#include <set>
#include <sstream>

using namespace rf::test;
namespace fs = std::filesystem;

namespace {

std::vector<nlohmann::json> journalRecords(const fs::path& work) {
    std::vector<nlohmann::json> records;
    if (!fs::exists(work / "journal")) return records;
    rf::Journal journal(work / "journal");
    for (const auto& text : journal.records()) records.push_back(nlohmann::json::parse(text));
    return records;
}

std::size_t recordsOf(const std::vector<nlohmann::json>& records, const std::string& node) {
    std::size_t n = 0;
    for (const auto& r : records) n += r["node"] == node;
    return n;
}

std::uint64_t chunksIn(const fs::path& work, const std::string& node) {
    return nodeMetrics(work, node)["chunks_in"].get<std::uint64_t>();
}

std::uint64_t counter(const fs::path& work, const std::string& node, const std::string& name) {
    const auto m = nodeMetrics(work, node);
    return m.contains("counters") && m["counters"].contains(name)
               ? m["counters"][name].get<std::uint64_t>()
               : 0;
}

void synth(const fs::path& file, const std::string& scanner, int seed, int width, int height) {
    std::ostringstream out, err;
    REQUIRE(rf::cli::runCli({"synth", "--width", std::to_string(width), "--height",
                             std::to_string(height), "--scanner", scanner, "--seed",
                             std::to_string(seed), "--out", file.string()},
                            out, err) == 0);
}

int run(const std::vector<std::string>& args) {
    std::ostringstream out, err;
    std::vector<std::string> all = args;
    all.push_back("-q");
    const int code = rf::cli::runCli(all, out, err);
    if (code != 0) FAIL_CHECK(err.str());
    return code;
}

/// A graph file in `dir`: `graph` with one text replaced.
fs::path editedGraph(const fs::path& dir, const std::string& graph, const std::string& from,
                     const std::string& to) {
    std::string text = readFileBytes(graphPath(graph));
    const auto at = text.find(from);
    REQUIRE(at != std::string::npos);
    text.replace(at, from.size(), to);
    const auto path = dir / ("edited-" + graph);
    writeFileBytes(path, text);
    return path;
}

const std::vector<std::string> kScanners = {"-20,-12,1.7", "20,12,1.7", "0,-15,1.7"};
/// parthenon.yaml's clean keeps every piece: scans this coarse merge into pieces of fewer than
/// the 100 triangles it drops by default.
const std::string kKeepPieces = "min_triangles=0";
/// Scans for parthenon.yaml here: at 1800 × 320 every merged piece is so small that fill_holes
/// closes it and decimate removes it whole, and no voxel file is left to compare.
constexpr int kMergeWidth = 2400, kMergeHeight = 426;

} // namespace

TEST_CASE("reuse: a changed triangulate parameter reruns triangulate and write_ply only, the "
          "shards replayed from bin's checkpoint, with the bytes of a fresh run",
          "[cli][resume][reuse]") {
    TempDir dir("rfreuse");
    for (int k = 0; k < 2; ++k)
        synth(dir / ("s" + std::to_string(k) + ".pfm"), kScanners[static_cast<std::size_t>(k)], k, 900,
              300);
    const auto args = [&](const std::string& graph, const std::string& out, const std::string& work) {
        return std::vector<std::string>{"run", graph, "--var", "scans=" + (dir / "s*.pfm").string(),
                                        "--var", "out=" + (dir / out).string(), "--work",
                                        (dir / work).string()};
    };
    REQUIRE(run(args(graphPath("front.yaml"), "out", "w")) == 0);
    const auto edited = editedGraph(dir.path(), "front.yaml", "max_edge: 0.06", "max_edge: 0.045");
    REQUIRE(run(args(edited.string(), "out", "w")) == 0);
    const fs::path work = dir / "w";
    for (const std::string node : {"read", "smooth", "half", "register", "frame", "bin"}) {
        INFO(node);
        CHECK(chunksIn(work, node) == 0);
    }
    CHECK(counter(work, "bin", "units_replayed") == 2);
    CHECK(chunksIn(work, "mesh") > 0);
    CHECK(chunksIn(work, "ply") == chunksIn(work, "mesh"));
    REQUIRE(run(args(edited.string(), "fresh", "wf")) == 0);
    CHECK(outputFiles(dir / "out") == outputFiles(dir / "fresh"));
    // The old parameter's outputs are gone or rewritten: nothing of it is reused by mistake.
    REQUIRE(run(args(graphPath("front.yaml"), "out", "w")) == 0);
    CHECK(chunksIn(work, "mesh") > 0);
    REQUIRE(run(args(graphPath("front.yaml"), "first", "w1")) == 0);
    CHECK(outputFiles(dir / "out") == outputFiles(dir / "first"));
}

TEST_CASE("reuse: terrain.yaml reruns unchanged without reading, and a changed terrain parameter "
          "replays bin and rewrites the terrain only, with the bytes of a fresh run",
          "[cli][resume][reuse][terrain]") {
    TempDir dir("rfreuseterrain");
    for (int k = 0; k < 2; ++k)
        synth(dir / ("s" + std::to_string(k) + ".pfm"), kScanners[static_cast<std::size_t>(k)], k, 900,
              300);
    const auto args = [&](const std::string& graph, const std::string& out, const std::string& work) {
        return std::vector<std::string>{"run", graph, "--var", "scans=" + (dir / "s*.pfm").string(),
                                        "--var", "out=" + (dir / out).string(), "--work",
                                        (dir / work).string()};
    };
    const fs::path work = dir / "w";
    REQUIRE(run(args(graphPath("terrain.yaml"), "out", "w")) == 0);
    REQUIRE(run(args(graphPath("terrain.yaml"), "out", "w")) == 0);
    CHECK(chunksIn(work, "smooth") == 0);
    CHECK(chunksIn(work, "ground") == 0);
    CHECK(counter(work, "bin", "units_replayed") == 0);

    const auto edited = editedGraph(dir.path(), "terrain.yaml",
                                    "inputs: [bin.outside], params: { max_edge: 0.06",
                                    "inputs: [bin.outside], params: { max_edge: 0.09");
    const auto voxelsBefore = outputFiles(dir / "out" / "voxels");
    REQUIRE(run(args(edited.string(), "out", "w")) == 0);
    CHECK(chunksIn(work, "smooth") == 0);
    CHECK(counter(work, "bin", "units_replayed") == 2);
    CHECK(chunksIn(work, "mesh") == 0);
    CHECK(chunksIn(work, "ground") > 0);
    CHECK(outputFiles(dir / "out" / "voxels") == voxelsBefore);
    REQUIRE(run(args(edited.string(), "fresh", "wf")) == 0);
    CHECK(outputFiles(dir / "out") == outputFiles(dir / "fresh"));
}

TEST_CASE("reuse: a changed merge parameter merges every voxel again from the shards in bin's "
          "checkpoints, reading no scan and replaying no bin unit, with the bytes of a fresh run",
          "[cli][resume][reuse][merge]") {
    TempDir dir("rfreusemergeparam");
    for (std::size_t k = 0; k < kScanners.size(); ++k)
        synth(dir / ("p" + std::to_string(k) + ".pfm"), kScanners[k], static_cast<int>(k),
              kMergeWidth, kMergeHeight);
    const auto args = [&](const fs::path& graph, const std::string& out, const std::string& work) {
        return std::vector<std::string>{"run", graph.string(), "--var", kKeepPieces, "--var",
                                        "scans=" + (dir / "p*.pfm").string(), "--var",
                                        "out=" + (dir / out).string(), "--work",
                                        (dir / work).string()};
    };
    const fs::path work = dir / "w";
    REQUIRE(run(args(graphPath("parthenon.yaml"), "out", "w")) == 0);
    const fs::path edited =
        editedGraph(dir.path(), "parthenon.yaml", "min_weight: 1.0", "min_weight: 0.5");
    REQUIRE(run(args(edited, "out", "w")) == 0);
    CHECK(chunksIn(work, "smooth") == 0);
    CHECK(counter(work, "bin", "units_replayed") == 0);
    CHECK(nodeMetrics(work, "bin")["chunks_out"].get<std::uint64_t>() == 0);
    CHECK(counter(work, "merge", "shard_indexes_read") == 3);
    const auto binShards = [&](const fs::path& w) {
        std::uint64_t n = 0;
        for (const auto& r : journalRecords(w))
            if (r["node"] == "bin")
                for (const auto& port : r.value("substreams", nlohmann::json::array()))
                    n += port.size();
        return n;
    };
    // Every shard of every voxel read back once, from the checkpoints, none spilled.
    CHECK(counter(work, "merge", "shard_chunks_read") >= binShards(work));
    CHECK(nodeMetrics(work, "merge")["spilled_bytes"].get<std::uint64_t>() == 0);
    REQUIRE(run(args(edited, "fresh", "wf")) == 0);
    CHECK(outputFiles(dir / "out") == outputFiles(dir / "fresh"));
}

TEST_CASE("reuse: touching one scan of the merge graph redoes that scan and the voxels it feeds: "
          "the other scans' shards are read from their checkpoints, the other voxels are replayed "
          "or skipped",
          "[cli][resume][reuse][merge]") {
    TempDir dir("rfreusemerge");
    for (std::size_t k = 0; k < kScanners.size(); ++k)
        synth(dir / ("p" + std::to_string(k) + ".pfm"), kScanners[k], static_cast<int>(k),
              kMergeWidth, kMergeHeight);
    const auto args = [&](const std::string& graph, const std::string& out, const std::string& work) {
        return std::vector<std::string>{"run", graph, "--var", kKeepPieces, "--var",
                                        "scans=" + (dir / "p*.pfm").string(),
                                        "--var", "out=" + (dir / out).string(), "--work",
                                        (dir / work).string()};
    };
    const fs::path work = dir / "w";
    REQUIRE(run(args(graphPath("parthenon.yaml"), "out", "w")) == 0);
    const auto first = journalRecords(work);
    const std::size_t voxels = recordsOf(first, "merge");
    REQUIRE(voxels > 3);
    CHECK(recordsOf(first, "bin") == 3);

    // Nothing changed: nothing is read, merged or written again.
    REQUIRE(run(args(graphPath("parthenon.yaml"), "out", "w")) == 0);
    CHECK(chunksIn(work, "smooth") == 0);
    CHECK(chunksIn(work, "merge") == 0);
    CHECK(chunksIn(work, "stitch") == 0);
    // merge's voxels are predicted from bin's journal records: no shard is replayed either.
    CHECK(counter(work, "bin", "units_replayed") == 0);
    CHECK(nodeMetrics(work, "bin")["chunks_out"].get<std::uint64_t>() == 0);
    CHECK(nodeMetrics(work, "merge")["spilled_bytes"].get<std::uint64_t>() == 0);
    CHECK(journalRecords(work).size() == first.size());
    // The same paths written another way are the same units.
    REQUIRE(run({"run", graphPath("parthenon.yaml"), "--var", kKeepPieces, "--var",
                 "scans=" + (dir / "." / "p*.pfm").string(), "--var",
                 "out=" + (dir / "w" / ".." / "out").string(), "--work", work.string()}) == 0);
    CHECK(chunksIn(work, "smooth") == 0);
    CHECK(nodeMetrics(work, "bin")["chunks_out"].get<std::uint64_t>() == 0);
    CHECK(journalRecords(work).size() == first.size());

    // The voxels scan p1 feeds: the sub-streams of its bin checkpoint.
    std::string checkpoint;
    for (const auto& r : first)
        if (r["node"] == "bin" && r["unit"] == "p1") checkpoint = r["checkpoint"]["path"];
    REQUIRE(!checkpoint.empty());
    std::size_t fedByP1 = 0;
    {
        rf::CheckpointReader reader(checkpoint, rf::cli::registry().codecs());
        while (auto item = reader.next())
            fedByP1 += item->type == rf::CheckpointItem::Type::Stream && !item->relativeName.empty();
    }
    REQUIRE(fedByP1 > 0);
    REQUIRE(fedByP1 < voxels);

    fs::last_write_time(dir / "p1.pfm", fs::file_time_type::clock::now());
    REQUIRE(run(args(graphPath("parthenon.yaml"), "out", "w")) == 0);
    const auto after = journalRecords(work);
    CHECK(nodeMetrics(work, "read")["chunks_out"].get<std::uint64_t>() > 0);
    // p0 and p2 are not read, nor replayed: merge reads their shards for the voxels it redoes
    // from their checkpoints, found through the checkpoints' index records.
    CHECK(counter(work, "bin", "units_replayed") == 0);
    CHECK(counter(work, "merge", "shard_indexes_read") == 2);
    CHECK(recordsOf(after, "bin") - recordsOf(first, "bin") == 1);  // p1 binned again
    CHECK(recordsOf(after, "merge") - voxels == fedByP1);        // only p1's voxels merged
    // stitch needs every voxel: the others come from merge's checkpoints.
    CHECK(counter(work, "merge", "units_replayed") == voxels - fedByP1);
    // p1's checkpoints under its old key are gone: one per scan and one per voxel are left.
    auto filesUnder = [](const fs::path& folder) {
        std::size_t n = 0;
        for (const auto& e : fs::directory_iterator(folder)) n += e.is_regular_file();
        return n;
    };
    CHECK(filesUnder(work / "checkpoints" / "bin") == 3);
    CHECK(filesUnder(work / "checkpoints" / "merge") == voxels);
    REQUIRE(run(args(graphPath("parthenon.yaml"), "fresh", "wf")) == 0);
    CHECK(outputFiles(dir / "out") == outputFiles(dir / "fresh"));
}

namespace {

struct KillReport {
    std::size_t killedMidRun = 0, scansReread = 0, unitsJournaled = 0, duplicateUnits = 0;
};

/// Kills `graph` at `trials` seeded instants, resumes each to completion and compares bytes.
KillReport killAndResume(const fs::path& dir, const std::string& graph, const std::string& scans,
                         std::size_t scanCount, int signal, int trials) {
    const auto args = [&](const fs::path& outDir, const fs::path& work) {
        std::vector<std::string> a{"run", graphPath(graph), "--var", "scans=" + scans,
                                   "--var", "out=" + outDir.string(), "--work", work.string(),
                                   "--threads", "2", "-q", "--progress", "never"};
        if (graph == "parthenon.yaml") a.insert(a.end(), {"--var", kKeepPieces});
        return a;
    };
    // The uninterrupted run, and how long it takes (only to spread the kill instants over it).
    const auto started = std::chrono::steady_clock::now();
    REQUIRE(waitExit(spawnRangeflow(args(dir / "reference", dir / "w0"), dir / "err0.txt",
                                    dir / "out0.txt")) == 0);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    const auto reference = outputFiles(dir / "reference");
    REQUIRE(reference.size() > 2);
    if (graph == "parthenon.yaml") {
        // Voxel files of the levels, not only the welded unions: the finish operators' units
        // (clean, fill_holes, decimate) must have something to resume.
        std::size_t voxelFiles = 0;
        for (const auto& [name, bytes] : reference)
            if (name.find("voxels/full/voxel_") != std::string::npos) ++voxelFiles;
        REQUIRE(voxelFiles > 0);
    }

    std::mt19937 random(20261215);
    KillReport report;
    for (int trial = 0; trial < trials; ++trial) {
        INFO("trial " << trial);
        const auto outDir = dir / ("out" + std::to_string(trial));
        const auto work = dir / ("w" + std::to_string(trial + 1));
        // Within the first 70 % of the uninterrupted time: later runs may be faster (warm cache).
        const double at = std::uniform_real_distribution<double>(0.02, 0.7)(random) * seconds;
        const pid_t pid = spawnRangeflow(args(outDir, work), dir / "err.txt", dir / "out.txt");
        ::usleep(static_cast<useconds_t>(at * 1e6));
        ::kill(pid, signal);
        const int code = waitExit(pid);
        CHECK((code == 0 || code == 128 + signal));
        if (code != 0) ++report.killedMidRun;
        REQUIRE(waitExit(spawnRangeflow(args(outDir, work), dir / "err.txt", dir / "out.txt")) == 0);
        const auto metrics = nlohmann::json::parse(readFileBytes(work / "metrics.json"));
        report.scansReread += scanCount - metrics["run"]["reused_streams"].get<std::size_t>();
        // A unit journaled once is never done again: what a resume redoes is what was in flight.
        std::set<std::string> keys;
        for (const auto& r : journalRecords(work)) {
            ++report.unitsJournaled;
            if (!keys.insert(r["key"].get<std::string>()).second) ++report.duplicateUnits;
        }
        CHECK(outputFiles(outDir) == reference);
        std::error_code ec;
        fs::remove_all(outDir, ec);
        fs::remove_all(work, ec);
    }
    WARN(graph << ", signal " << signal << ": " << report.killedMidRun << " of " << trials
               << " runs stopped mid-way; resumes read " << report.scansReread << " of "
               << trials * scanCount << " scans again; " << report.duplicateUnits << " of "
               << report.unitsJournaled << " journaled units were done twice (uninterrupted run "
               << seconds << " s)");
    return report;
}

} // namespace

TEST_CASE("killed at 30 seeded random instants (SIGKILL, then SIGINT) and resumed each time, "
          "the front graph ends with exactly the bytes of an uninterrupted run",
          "[cli][resume][kill]") {
    const int signal = GENERATE(SIGKILL, SIGINT);
    TempDir dir("rfkill");
    for (int k = 0; k < 6; ++k)
        synth(dir / ("k" + std::to_string(k) + ".pfm"), std::to_string(-24 + 8 * k) + ",-12,1.7",
              k + 1, 1500, 500);
    const KillReport report = killAndResume(dir.path(), "front.yaml", (dir / "k*.pfm").string(), 6, signal, 30);
    CHECK(report.duplicateUnits == 0);
    // Loose on purpose (timing decides it): the test is about the bytes, but must not pass
    // without having stopped runs mid-way.
    CHECK(report.killedMidRun >= 10);
}

TEST_CASE("killed at 30 seeded random instants (SIGKILL, then SIGINT) and resumed each time, "
          "the merge graph ends with exactly the bytes of an uninterrupted run",
          "[cli][resume][kill][merge]") {
    const int signal = GENERATE(SIGKILL, SIGINT);
    TempDir dir("rfkillmerge");
    for (std::size_t k = 0; k < kScanners.size(); ++k)
        synth(dir / ("p" + std::to_string(k) + ".pfm"), kScanners[k], static_cast<int>(k),
              kMergeWidth, kMergeHeight);
    const KillReport report =
        killAndResume(dir.path(), "parthenon.yaml", (dir / "p*.pfm").string(), 3, signal, 30);
    CHECK(report.duplicateUnits == 0);
    CHECK(report.killedMidRun >= 10);
}

TEST_CASE("killed at 20 seeded random instants (SIGKILL) and resumed each time, the terrain graph "
          "(both ports of a checkpointed bin) ends with exactly the bytes of an uninterrupted run",
          "[cli][resume][kill][terrain]") {
    TempDir dir("rfkillterrain");
    for (int k = 0; k < 4; ++k)
        synth(dir / ("t" + std::to_string(k) + ".pfm"), std::to_string(-24 + 12 * k) + ",-12,1.7",
              k + 1, 1500, 500);
    const KillReport report =
        killAndResume(dir.path(), "terrain.yaml", (dir / "t*.pfm").string(), 4, SIGKILL, 20);
    CHECK(report.duplicateUnits == 0);
    CHECK(report.killedMidRun >= 6);
}
