/// @file
/// @brief graphs/parthenon.yaml at scale, through the real binary: tens of thousands of
/// (scan, voxel) shards on a grid of 1 m voxels. Per-stream bookkeeping must be freed when a
/// stream ends and count in the budget (it was ~1.3 KB per node x every stream ever made, outside
/// the budget), and a node's spill queues must share one spill file set (it was one file and one
/// descriptor per queue): the run stays inside its --memory (peak RSS from wait4) under a limit
/// of 256 open descriptors, and outputs stay byte-identical across threads and budgets.
#include "tests/cli/cli_kit.h"

#include "engine/cli/cli.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <map>
#include <sstream>
#include <string>
#include <vector>

using namespace rf::test;
namespace fs = std::filesystem;

namespace {

constexpr double kPi = 3.14159265358979;
/// The 1 m grid over the temple's box (bench/scale-bench.sh): 38 x 21 x 13 = 10,374 voxels.
/// With clean keeping every piece: these coarse scans merge into pieces of fewer than the 100
/// triangles it drops by default.
const std::vector<std::string> kFineGrid = {"--var", "voxel_size=1", "--var", "nx=38",
                                            "--var", "ny=21",        "--var", "nz=13",
                                            "--var", "min_triangles=0"};
/// Nodes of parthenon.yaml: read, smooth, half, register, frame, bin, merge, clean, holes,
/// levels, voxels and the four stitches.
constexpr std::uint64_t kNodes = 15;
/// What the engine kept per node for every stream ever made, before it freed and accounted it.
constexpr std::uint64_t kOldBytesPerNodeStream = 1300;

int runInProcess(const std::vector<std::string>& args) {
    std::ostringstream out, err;
    const int code = rf::cli::runCli(args, out, err);
    if (code != 0) FAIL_CHECK(err.str());
    return code;
}

/// Scanners on rings around the temple as bench/scale-bench.sh places them: 30 a ring, ring r
/// 3 m wider, 0.8 m higher and half a slot further round than the one before; seed k + 1.
/// Writes `count` scans of `width` x `height` as r<ring>_s<slot>.pfm in `dir`.
void synthRings(const fs::path& dir, int count, int width, int height) {
    for (int k = 0; k < count; ++k) {
        const int ring = k / 30, slot = k % 30;
        const double a = 2 * kPi * (slot + 0.5 * ring) / 30;
        char scanner[96], name[32];
        std::snprintf(scanner, sizeof scanner, "%.3f,%.3f,%.3f", (23 + 3 * ring) * std::cos(a),
                      (14 + 3 * ring) * std::sin(a), 1.7 + 0.8 * ring);
        std::snprintf(name, sizeof name, "r%d_s%02d.pfm", ring, slot);
        REQUIRE(runInProcess({"synth", "--width", std::to_string(width), "--height",
                              std::to_string(height), "--scanner", scanner, "--seed",
                              std::to_string(k + 1), "--threads", "2", "--out",
                              (dir / name).string()}) == 0);
    }
}

/// A set of ring scans made once for the whole test binary.
struct RingScans {
    TempDir dir;
    std::string glob;
    RingScans(const std::string& tag, int count, int width, int height) : dir(tag) {
        synthRings(dir.path(), count, width, height);
        glob = (dir / "*.pfm").string();
    }
};

/// 30 scans of 600 x 107 on the first ring: ~12,000 (scan, voxel) shards on the 1 m grid.
const RingScans& oneRing() {
    static const RingScans made("rfscale30", 30, 600, 107);
    return made;
}

/// 120 scans of 600 x 107 on four rings: ~60,000 shards and 8 voxel meshes. Smaller scans
/// (360 x 64, 480 x 86) leave every voxel without a mesh: no voxel file, no manifest, nothing
/// to compare but an empty merged.ply.
const RingScans& fourRings() {
    static const RingScans made("rfscale120", 120, 600, 107);
    return made;
}

/// How a child ended, and its peak resident set from wait4().
struct ChildRun {
    int exitCode = -1;   ///< exit status, or 128 + the signal that ended it
    long maxRssKiB = 0;  ///< rusage.ru_maxrss: KiB on Linux
    std::string err;     ///< what it wrote on stderr
};

/// Exit statuses of the child before it becomes rangeflow (rangeflow uses 0, 1, 2, 130, 143).
constexpr int kChildNoStderr = 121;
constexpr int kChildNoLimit = 122;

/// Runs RANGEFLOW_BINARY with `args` as a child whose RLIMIT_NOFILE (soft and hard) is `nofile`
/// and which inherits no descriptor but 0, 1 and 2; stdout to `dir`/NAME.out, stderr to
/// `dir`/NAME.err. Fails the test if the limit cannot be set.
ChildRun runWithDescriptorLimit(const std::vector<std::string>& args, rlim_t nofile,
                                const fs::path& dir, const std::string& name) {
    // Everything the child needs is built before fork(): the test process may have threads
    // (synth's), so the child calls only async-signal-safe functions until execv().
    std::string binary = RANGEFLOW_BINARY;
    std::vector<std::string> copy = args;
    std::vector<char*> argv{binary.data()};
    for (auto& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    const std::string errPath = (dir / (name + ".err")).string();
    const std::string outPath = (dir / (name + ".out")).string();
    static const char kNoLimitMessage[] = "scale_test: setrlimit(RLIMIT_NOFILE) failed\n";

    const pid_t pid = ::fork();
    if (pid == 0) {
        const int errFd = ::open(errPath.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
        const int outFd = ::open(outPath.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
        if (errFd < 0 || outFd < 0 || ::dup2(errFd, 2) < 0 || ::dup2(outFd, 1) < 0)
            ::_exit(kChildNoStderr);
        // Descriptors the test process holds (ctest's pipes, Catch2's files) would take slots
        // below the limit: close them all.
        if (::close_range(3, ~0U, 0) != 0)
            for (int fd = 3; fd < 4096; ++fd) ::close(fd);
        const rlimit limit{nofile, nofile};
        rlimit set{};
        if (::setrlimit(RLIMIT_NOFILE, &limit) != 0 || ::getrlimit(RLIMIT_NOFILE, &set) != 0 ||
            set.rlim_cur != nofile || set.rlim_max != nofile) {
            [[maybe_unused]] const auto n = ::write(2, kNoLimitMessage, sizeof kNoLimitMessage - 1);
            ::_exit(kChildNoLimit);
        }
        ::execv(binary.c_str(), argv.data());
        ::_exit(127);
    }
    REQUIRE(pid > 0);
    int status = 0;
    rusage usage{};
    REQUIRE(::wait4(pid, &status, 0, &usage) == pid);
    ChildRun run;
    run.exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    run.maxRssKiB = usage.ru_maxrss;
    if (fs::exists(errPath)) run.err = readFileBytes(errPath);
    if (run.exitCode == kChildNoLimit)
        FAIL("cannot set RLIMIT_NOFILE to " << nofile << " in the child: " << run.err);
    if (run.exitCode == kChildNoStderr) FAIL("the child cannot open " << errPath);
    return run;
}

/// The peak resident set of this (the test) process in KiB: a forked child starts with a copy
/// of it, which counts in the child's ru_maxrss until execv().
long selfMaxRssKiB() {
    rusage usage{};
    ::getrusage(RUSAGE_SELF, &usage);
    return usage.ru_maxrss;
}

nlohmann::json metricsOf(const fs::path& work) {
    return nlohmann::json::parse(readFileBytes(work / "metrics.json"));
}

std::uint64_t nodeField(const fs::path& work, const std::string& node, const std::string& field) {
    const auto n = nodeMetrics(work, node);
    REQUIRE(n.contains(field));
    return n[field].get<std::uint64_t>();
}

std::uint64_t nodeCounter(const fs::path& work, const std::string& node, const std::string& name) {
    const auto n = nodeMetrics(work, node);
    REQUIRE(n.contains("counters"));
    return n["counters"].value(name, std::uint64_t{0});
}

/// Names of the files two runs' outputs do not share byte for byte (missing on one side or
/// different): a short message where comparing the maps would print every file's bytes.
std::vector<std::string> differingFiles(const std::map<std::string, std::string>& a,
                                        const std::map<std::string, std::string>& b) {
    std::vector<std::string> names;
    for (const auto& [name, bytes] : a) {
        const auto other = b.find(name);
        if (other == b.end()) names.push_back(name + " (missing)");
        else if (other->second != bytes) names.push_back(name);
    }
    for (const auto& [name, bytes] : b)
        if (a.count(name) == 0) names.push_back(name + " (extra)");
    return names;
}

} // namespace

TEST_CASE("a graph with more than 5,000 (scan, voxel) shards runs under a limit of 256 open "
          "descriptors, with a peak RSS within its --memory",
          "[cli][scale]") {
    const RingScans& scans = oneRing();
    TempDir dir("rfscalefd");
    const auto out = dir / "out";
    const auto work = dir / "work";
    // The streams of this run (~15,600) times 15 nodes times 1.3 KB is ~300 MB: the bookkeeping
    // kept before would not fit in 96 MiB (that engine peaked at ~240 MiB here).
    const std::uint64_t memoryBytes = 96ull << 20;
    std::vector<std::string> args = {"run", graphPath("parthenon.yaml"), "--var",
                                     "scans=" + scans.glob, "--var", "out=" + out.string()};
    args.insert(args.end(), kFineGrid.begin(), kFineGrid.end());
    for (const std::string a : {"--threads", "2", "--memory", "96MiB", "--progress", "never"})
        args.push_back(a);
    args.push_back("--work");
    args.push_back(work.string());
    args.push_back("-q");

    const long testRssKiB = selfMaxRssKiB();
    const ChildRun run = runWithDescriptorLimit(args, 256, dir.path(), "run");
    INFO("exit " << run.exitCode << ", peak RSS " << run.maxRssKiB << " KiB (the test process: "
                 << testRssKiB << " KiB), --memory " << (memoryBytes >> 10) << " KiB\n"
                 << run.err);
    REQUIRE(run.exitCode == 0);

    const auto metrics = metricsOf(work);
    const auto streams = metrics["run"]["streams"].get<std::uint64_t>();
    const auto shards = nodeField(work, "bin", "chunks_out");
    INFO("streams " << streams << ", (scan, voxel) shards " << shards);
    CHECK(shards > 5000);
    CHECK(metrics["run"]["memory_bytes"].get<std::uint64_t>() == memoryBytes);
    // The old per-stream bookkeeping alone would have exceeded this --memory.
    CHECK(streams * kNodes * kOldBytesPerNodeStream > memoryBytes);
    // merge's members waited in bin's checkpoints, not in queues: nothing of them was spilled
    // (written a second time), and every shard was read back from the checkpoints, one chunk
    // at a time, under the descriptor limit.
    CHECK(nodeField(work, "merge", "spilled_bytes") == 0);
    CHECK(nodeCounter(work, "merge", "shard_chunks_read") == shards);
    CHECK(metrics["run"]["peak_accounted_bytes"].get<std::uint64_t>() <=
          metrics["run"]["budget_bytes"].get<std::uint64_t>());
    CHECK(static_cast<std::uint64_t>(run.maxRssKiB) * 1024 <= memoryBytes);

    const auto manifestPath = out / "voxels" / "manifest.json";
    REQUIRE(fs::exists(manifestPath));
    const auto manifest = nlohmann::json::parse(readFileBytes(manifestPath));
    REQUIRE(manifest["meshes"].size() >= 1);
    std::size_t plyFiles = 0;  // one folder per level
    for (const auto& e : fs::recursive_directory_iterator(out / "voxels"))
        plyFiles += e.path().extension() == ".ply";
    CHECK(plyFiles == manifest["meshes"].size());
    for (const auto& m : manifest["meshes"]) {
        INFO(m["file"]);
        CHECK(fs::exists(out / "voxels" / m["file"].get<std::string>()));
    }
    for (const char* level : {"", "_20pct", "_10pct", "_5pct"})
        CHECK(fs::exists(out / ("merged" + std::string(level) + ".ply")));
}

TEST_CASE("120 scans through parthenon.yaml on a 1 m grid give byte-identical outputs with 1 and "
          "2 threads and with a large and a small budget",
          "[cli][scale][determinism]") {
    const RingScans& scans = fourRings();
    TempDir dir("rfscaledet");
    auto runWith = [&](const std::string& name, const std::string& threads,
                       const std::string& memory) {
        const auto out = dir / name;
        std::vector<std::string> args = {"run", graphPath("parthenon.yaml"), "--var",
                                         "scans=" + scans.glob, "--var", "out=" + out.string()};
        args.insert(args.end(), kFineGrid.begin(), kFineGrid.end());
        for (const std::string& a :
             {std::string("--threads"), threads, std::string("--memory"), memory,
              std::string("--work"), (dir / ("work_" + name)).string(), std::string("-q")})
            args.push_back(a);
        REQUIRE(runInProcess(args) == 0);
        // voxels/*.ply, voxels/manifest.json and merged.ply
        return outputFiles(out);
    };
    const auto reference = runWith("t2", "2", "1GiB");
    INFO("output files: " << reference.size());
    REQUIRE(reference.count("merged.ply") == 1);
    REQUIRE(reference.count("voxels/manifest.json") == 1);
    const auto manifest = nlohmann::json::parse(reference.at("voxels/manifest.json"));
    REQUIRE(manifest["meshes"].size() >= 1);
    // the voxel files of every level, the manifest and the union of each level
    CHECK(reference.size() == manifest["meshes"].size() + 5);

    const std::vector<std::string> none;
    CHECK(differingFiles(reference, runWith("t1", "1", "1GiB")) == none);
    // 256 MiB: every shard waits until the last scan is binned.
    CHECK(differingFiles(reference, runWith("small", "2", "256MiB")) == none);

    const auto shards = nodeField(dir / "work_t2", "bin", "chunks_out");
    INFO("(scan, voxel) shards: " << shards);
    CHECK(shards > 40000);
    // The shards wait in bin's checkpoints, whatever the budget: merge spills none of them and
    // reads each back once.
    for (const char* run : {"work_t2", "work_t1", "work_small"}) {
        INFO(run);
        CHECK(nodeField(dir / run, "merge", "spilled_bytes") == 0);
        CHECK(nodeCounter(dir / run, "merge", "shard_chunks_read") == shards);
    }
}
