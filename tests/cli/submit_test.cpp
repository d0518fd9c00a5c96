/// @file
/// @brief `rangeflow submit --slurm` without a cluster: the sbatch scripts it writes (run as
/// Slurm would run them, they give the bytes of a local run), and what it submits, to an sbatch
/// stand-in on PATH that logs its arguments: the phases chained by afterok, and on a second
/// submit only the parts whose units are not all journaled. tests/cli/slurm_parts_test.sh does
/// the same on a real cluster.
#include "tests/cli/cli_kit.h"

#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <sys/stat.h>

#include <cstdlib>

using namespace rf::test;
namespace fs = std::filesystem;

namespace {

struct ThreeScans {
    TempDir dir{"rfsubmitscans"};
    std::string glob;
    ThreeScans() {
        const std::vector<std::string> scanners = {"-20,-12,1.7", "20,12,1.7", "0,-15,1.7"};
        for (std::size_t k = 0; k < scanners.size(); ++k)
            REQUIRE(runRangeflow({"synth", "--width", "2400", "--height", "426", "--scanner",
                                  scanners[k], "--seed", std::to_string(k + 1), "--threads", "2",
                                  "--out", (dir / ("s" + std::to_string(k) + ".pfm")).string()}) == 0);
        glob = (dir / "s*.pfm").string();
    }
};

const ThreeScans& threeScans() {
    static const ThreeScans made;
    return made;
}

/// The flags every command here shares: the graph, its variables, the work directory.
std::vector<std::string> graphArgs(const fs::path& out, const fs::path& work) {
    return {graphPath("parthenon.yaml"), "--var", "scans=" + threeScans().glob, "--var",
            "min_triangles=0", "--var", "out=" + out.string(), "--work", work.string()};
}

struct Submitted {
    int code = 0;
    std::string out, err;
};

Submitted submit(const std::vector<std::string>& graph, const std::vector<std::string>& more) {
    std::vector<std::string> args{"submit"};
    args.insert(args.end(), graph.begin(), graph.end());
    args.insert(args.end(), more.begin(), more.end());
    std::ostringstream out, err;
    const int code = rf::cli::runCli(args, out, err);
    return {code, out.str(), err.str()};
}

/// PATH with `dir` first while alive, where an `sbatch` stand-in logs each call's arguments to
/// `dir/calls` and prints job ids 101, 102, ... (or fails, if `dir/fail` exists).
class FakeSbatch {
public:
    explicit FakeSbatch(const fs::path& dir) : mDir(dir), mOldPath(std::getenv("PATH")) {
        const fs::path script = dir / "sbatch";
        writeFileBytes(script,
                       "#!/bin/sh\n"
                       "if [ -e '" + (dir / "fail").string() + "' ]; then echo 'sbatch: error: "
                       "Batch job submission failed: Invalid partition name specified'; exit 1; fi\n"
                       "echo \"$*\" >> '" + (dir / "calls").string() + "'\n"
                       "n=$(wc -l < '" + (dir / "calls").string() + "')\n"
                       "echo $((100 + n))\n");
        ::chmod(script.c_str(), 0755);
        ::setenv("PATH", (dir.string() + ":" + mOldPath).c_str(), 1);
    }
    ~FakeSbatch() { ::setenv("PATH", mOldPath.c_str(), 1); }
    FakeSbatch(const FakeSbatch&) = delete;
    FakeSbatch& operator=(const FakeSbatch&) = delete;
    std::string calls() const {
        return fs::exists(mDir / "calls") ? readFileBytes(mDir / "calls") : std::string();
    }

private:
    fs::path mDir;
    std::string mOldPath;
};

} // namespace

TEST_CASE("submit: --dry-run writes one sbatch script per phase, sized from the scans and the "
          "settings, and run as Slurm runs them they give the bytes of a local run",
          "[cli][parts][submit]") {
    TempDir dir("rfsubmitdry");
    const fs::path work = dir / "work", out = dir / "out";
    FakeSbatch sbatch(dir.path());
    const Submitted dry = submit(graphArgs(out, work),
                                 {"--slurm", "--dry-run", "--scans-per-task", "2", "--voxel-tasks",
                                  "3", "--threads", "2", "--memory", "512MiB", "--sbatch",
                                  "--partition=long", "--rangeflow", RANGEFLOW_BINARY});
    INFO(dry.err);
    REQUIRE(dry.code == 0);
    CHECK_THAT(dry.out, Catch::Contains("scans: " + (work / "slurm" / "scans.sbatch").string() +
                                        ", 2 of 2 tasks (1,2)\n") &&
                            Catch::Contains("voxels: " + (work / "slurm" / "voxels.sbatch").string() +
                                            ", 3 of 3 tasks (1,2,3), after the scans job\n") &&
                            Catch::Contains("final: " + (work / "slurm" / "final.sbatch").string() +
                                            ", 1 task, after the voxels job\n") &&
                            Catch::Contains("submitted nothing"));
    CHECK(sbatch.calls().empty());

    const std::string scans = readFileBytes(work / "slurm" / "scans.sbatch");
    CHECK_THAT(scans, Catch::StartsWith("#!/bin/bash\n") &&
                          Catch::Contains("exec '" + std::string(RANGEFLOW_BINARY) + "' 'run' '") &&
                          Catch::Contains("#SBATCH --job-name=rangeflow-scans\n") &&
                          Catch::Contains("#SBATCH --array=1,2\n") &&
                          Catch::Contains("#SBATCH --cpus-per-task=2\n") &&
                          Catch::Contains("#SBATCH --mem=640M\n") &&
                          Catch::Contains("#SBATCH --chdir=" + fs::current_path().string() + "\n") &&
                          Catch::Contains("#SBATCH --output=" + (work / "slurm").string() +
                                          "/scans-%a.out\n") &&
                          Catch::Contains("#SBATCH --partition=long\n") &&
                          Catch::Contains("'--work' '" + work.string() + "' '--memory' '512MiB'") &&
                          Catch::Contains("'--var' 'scans=" + threeScans().glob + "'") &&
                          Catch::EndsWith(" --threads 2 --progress lines --part "
                                          "\"scans:${SLURM_ARRAY_TASK_ID}/2\"\n"));
    const std::string voxels = readFileBytes(work / "slurm" / "voxels.sbatch");
    CHECK_THAT(voxels, Catch::Contains("#SBATCH --array=1,2,3\n") &&
                           Catch::EndsWith("--part \"voxels:${SLURM_ARRAY_TASK_ID}/3\"\n"));
    const std::string final = readFileBytes(work / "slurm" / "final.sbatch");
    CHECK(final.find("--array") == std::string::npos);
    CHECK_THAT(final, Catch::EndsWith("--part \"final\"\n"));

    // Each script, each array task, as Slurm would start them, one phase after the other.
    const std::string shell = "cd " + dir.path().string() +
                              " && for k in 1 2; do SLURM_ARRAY_TASK_ID=$k bash " +
                              (work / "slurm" / "scans.sbatch").string() +
                              " || exit 1; done && for k in 1 2 3; do SLURM_ARRAY_TASK_ID=$k bash " +
                              (work / "slurm" / "voxels.sbatch").string() + " || exit 1; done && bash " +
                              (work / "slurm" / "final.sbatch").string() + " >" +
                              (dir / "tasks.log").string() + " 2>&1";
    REQUIRE(std::system(shell.c_str()) == 0);
    std::vector<std::string> local{"run"};
    for (const auto& a : graphArgs(dir / "local", dir / "local_work")) local.push_back(a);
    local.insert(local.end(), {"--threads", "2", "-q"});
    REQUIRE(runRangeflow(local) == 0);
    const auto expected = outputFiles(dir / "local");
    REQUIRE(expected.count("merged.ply") == 1);
    CHECK(outputFiles(out) == expected);

    const Submitted again = submit(graphArgs(out, work), {"--slurm", "--dry-run"});
    CHECK(again.code == 0);
    CHECK_THAT(again.out, Catch::Contains("nothing to submit: every part"));
}

TEST_CASE("submit: submits the phases with sbatch chained by afterok, and again only the parts "
          "whose units are not all journaled, and reports a failing sbatch with its message",
          "[cli][parts][submit]") {
    TempDir dir("rfsubmitreal");
    const fs::path work = dir / "work", out = dir / "out";
    FakeSbatch sbatch(dir.path());
    const std::vector<std::string> flags{"--slurm", "--scans-per-task", "2", "--voxel-tasks", "3",
                                         "--voxels-per-task", "100000", "--threads", "1"};
    const Submitted first = submit(graphArgs(out, work), flags);
    INFO(first.err);
    REQUIRE(first.code == 0);
    CHECK(first.out == "scans: job 101, 2 of 2 tasks (1,2)\n"
                       "voxels: job 102, 3 of 3 tasks (1,2,3), after job 101\n"
                       "final: job 103, 1 task, after job 102\n");
    const fs::path slurm = work / "slurm";
    CHECK(sbatch.calls() == "--parsable " + (slurm / "scans.sbatch").string() + "\n" +
                                "--parsable --dependency=afterok:101 " +
                                (slurm / "voxels.sbatch").string() + "\n" +
                                "--parsable --dependency=afterok:102 " +
                                (slurm / "final.sbatch").string() + "\n");

    // The jobs ran, but voxels task 2 died: submit again sends it and final, after it.
    const auto part = [&](const std::string& which) {
        std::vector<std::string> args{"run"};
        for (const auto& a : graphArgs(out, work)) args.push_back(a);
        args.insert(args.end(), {"--threads", "1", "-q", "--part", which});
        return runRangeflow(args);
    };
    for (const std::string p : {"scans:1/2", "scans:2/2", "voxels:1/3", "voxels:3/3"})
        REQUIRE(part(p) == 0);
    const Submitted second = submit(graphArgs(out, work), flags);
    INFO(second.err);
    REQUIRE(second.code == 0);
    CHECK(second.out == "rangeflow submit: the voxels phase is already split into 3 parts in the "
                        "work directory: keeping 3 (not 1)\n"
                        "voxels: job 104, 1 of 3 tasks (2)\n"
                        "final: job 105, 1 task, after job 104\n");
    CHECK_THAT(readFileBytes(slurm / "voxels.sbatch"), Catch::Contains("#SBATCH --array=2\n"));

    REQUIRE(part("voxels:2/3") == 0);
    writeFileBytes(dir / "fail", "");
    const Submitted failing = submit(graphArgs(out, work), flags);
    CHECK(failing.code == 1);
    CHECK_THAT(failing.err, Catch::Contains("sbatch " + (slurm / "final.sbatch").string() +
                                            " failed (exit 1): sbatch: error: Batch job "
                                            "submission failed: Invalid partition name specified"));
}

TEST_CASE("submit: refuses to run without --slurm, and with flags that choose parts itself",
          "[cli][parts][submit]") {
    TempDir dir("rfsubmitusage");
    const auto graph = graphArgs(dir / "out", dir / "work");
    const Submitted none = submit(graph, {});
    CHECK(none.code == 2);
    CHECK_THAT(none.err, Catch::Contains("submit needs a scheduler: --slurm"));
    const Submitted withPart = submit(graph, {"--slurm", "--part", "final"});
    CHECK(withPart.code == 2);
    CHECK_THAT(withPart.err, Catch::Contains("--part is not for submit"));
    const Submitted badCount = submit(graph, {"--slurm", "--scans-per-task", "0"});
    CHECK(badCount.code == 2);
    CHECK_THAT(badCount.err, Catch::Contains("--scans-per-task must be an integer 1..100000"));
    CHECK(!std::filesystem::exists(dir / "work" / "slurm"));
}

TEST_CASE("submit: asks for at most 4096 voxel tasks, as many as the hash buckets voxels are dealt "
          "to",
          "[cli][parts][submit]") {
    TempDir dir("rfsubmitcap");
    const fs::path work = dir / "work", out = dir / "out";
    const Submitted dry = submit(graphArgs(out, work),
                                 {"--slurm", "--dry-run", "--voxel-tasks", "5000", "--rangeflow",
                                  RANGEFLOW_BINARY});
    INFO(dry.err);
    REQUIRE(dry.code == 0);
    const std::string voxels = readFileBytes(work / "slurm" / "voxels.sbatch");
    CHECK_THAT(voxels, Catch::EndsWith("--part \"voxels:${SLURM_ARRAY_TASK_ID}/4096\"\n"));
    CHECK(voxels.find("/5000") == std::string::npos);
}
