/// @file
/// @brief The run's report files through the CLI: timeline.json and report.html in the work
/// directory after every run, `rangeflow report WORKDIR` making the same page from the work
/// directory alone, `run --report PATH`, a clear error for a directory no run wrote, and
/// `--progress lines`.
#include "engine/cli/cli.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>

using namespace rf;
using rf::test::readFileBytes;
using rf::test::TempDir;

namespace {

struct Ran {
    int code = 0;
    std::string out, err;
};

Ran rangeflow(std::vector<std::string> args) {
    std::ostringstream out, err;
    const int code = rf::cli::runCli(args, out, err);
    return {code, out.str(), err.str()};
}

/// A small scan through graphs/resample.yaml, in `dir`/w; extra arguments appended.
Ran runResample(const std::filesystem::path& dir, std::vector<std::string> extra = {}) {
    const auto scan = dir / "scan.pfm";
    if (!std::filesystem::exists(scan))
        REQUIRE(rangeflow({"synth", "--width", "900", "--height", "160", "--out", scan.string()})
                    .code == 0);
    std::vector<std::string> args = {"run", std::string(RANGEFLOW_SOURCE_DIR) + "/graphs/resample.yaml",
                                     "--var", "in=" + scan.string(), "--var",
                                     "out=" + (dir / "half.pfm").string(), "--work",
                                     (dir / "w").string(), "-q"};
    args.insert(args.end(), extra.begin(), extra.end());
    return rangeflow(args);
}

} // namespace

TEST_CASE("report: every run leaves timeline.json and report.html, and rangeflow report makes "
          "the same page again from the work directory alone",
          "[cli][report]") {
    TempDir dir("rfreportcmd");
    const Ran ran = runResample(dir.path());
    INFO(ran.err);
    REQUIRE(ran.code == 0);
    const auto work = dir / "w";
    const auto timeline = nlohmann::json::parse(readFileBytes(work / "timeline.json"));
    const auto metrics = nlohmann::json::parse(readFileBytes(work / "metrics.json"));
    CHECK(timeline["nodes"].size() == metrics["nodes"].size());
    CHECK(timeline["samples"]["t"].size() >= 2);  // at least the start and the end
    CHECK(timeline["samples"]["t"].size() <= 2000);
    CHECK(timeline["busy_spans"].size() == metrics["nodes"].size());
    for (const auto& n : timeline["busy_spans"]) {
        std::size_t spans = 0;
        for (const auto& lane : n["lanes"]) spans += lane.size();
        CHECK(spans > 0);  // every node of resample ran
    }
    CHECK(metrics["described"]["graph"].size() == metrics["nodes"].size());
    CHECK(metrics["described"]["inputs"].size() == 1);

    const std::string first = readFileBytes(work / "report.html");
    CHECK(first.find("<script id=\"rf-timeline\"") != std::string::npos);
    // Self-contained: nothing is fetched (the only URL is SVG's namespace name).
    std::size_t urls = 0, namespaces = 0;
    for (std::size_t at = first.find("://"); at != std::string::npos; at = first.find("://", at + 1))
        ++urls;
    for (std::size_t at = first.find("http://www.w3.org/2000/svg"); at != std::string::npos;
         at = first.find("http://www.w3.org/2000/svg", at + 1))
        ++namespaces;
    CHECK(urls == namespaces);
    CHECK(first.find("<link") == std::string::npos);
    CHECK(first.find(" src=") == std::string::npos);
    std::filesystem::remove(work / "report.html");
    const Ran again = rangeflow({"report", work.string()});
    INFO(again.err);
    REQUIRE(again.code == 0);
    CHECK(readFileBytes(work / "report.html") == first);
    const Ran elsewhere = rangeflow({"report", work.string(), "--out", (dir / "copy.html").string()});
    REQUIRE(elsewhere.code == 0);
    CHECK(readFileBytes(dir / "copy.html") == first);
}

TEST_CASE("report: run --report PATH writes the page there instead of the work directory",
          "[cli][report]") {
    TempDir dir("rfreportpath");
    const auto page = dir / "pages" / "run.html";
    const Ran ran = runResample(dir.path(), {"--report", page.string()});
    INFO(ran.err);
    REQUIRE(ran.code == 0);
    CHECK(std::filesystem::exists(page));
    CHECK_FALSE(std::filesystem::exists(dir / "w" / "report.html"));
}

TEST_CASE("report: a directory no run wrote is refused with the file it lacks", "[cli][report]") {
    TempDir dir("rfreportnone");
    const Ran ran = rangeflow({"report", dir.path().string()});
    CHECK(ran.code == 1);
    CHECK(ran.err.find("metrics.json") != std::string::npos);
    CHECK(ran.err.find("run the graph again") != std::string::npos);
    const Ran missing = rangeflow({"report"});
    CHECK(missing.code == 2);
    CHECK(missing.err.find("WORKDIR") != std::string::npos);
}

TEST_CASE("report: --progress lines prints each stage on its own line, stamped, without escape "
          "sequences",
          "[cli][report][progress]") {
    TempDir dir("rfreportlines");
    const Ran ran = runResample(dir.path(), {"--progress", "lines", "--progress-every", "0.1"});
    INFO(ran.err);
    REQUIRE(ran.code == 0);
    CHECK(ran.err.find("\x1b") == std::string::npos);
    CHECK(ran.err.find("] rangeflow: memory") != std::string::npos);
    const auto metrics = nlohmann::json::parse(readFileBytes(dir / "w" / "metrics.json"));
    for (const auto& n : metrics["nodes"])
        CHECK(ran.err.find("]   " + n["id"].get<std::string>() + " (") != std::string::npos);
    const Ran bad = runResample(dir.path(), {"--progress", "lines", "--progress-every", "0"});
    CHECK(bad.code == 2);
    CHECK(bad.err.find("--progress-every") != std::string::npos);
}

TEST_CASE("report: a stage's MB/s as a share of the read bandwidth RANGEFLOW_READ_BANDWIDTH "
          "gives, 'unknown' without it or with a value that is not MB/s, and report "
          "--read-bandwidth to give it afterwards",
          "[cli][report]") {
    TempDir dir("rfreportbw");
    const auto work = dir / "w";
    auto described = [&] {
        return nlohmann::json::parse(readFileBytes(work / "metrics.json"))["described"];
    };
    ::unsetenv("RANGEFLOW_READ_BANDWIDTH");
    REQUIRE(runResample(dir.path()).code == 0);
    CHECK(described()["read_bandwidth_mbytes_per_second"].is_null());
    CHECK(described()["read_bandwidth_from"].get<std::string>().starts_with(
        "unknown: RANGEFLOW_READ_BANDWIDTH is not set"));

    ::setenv("RANGEFLOW_READ_BANDWIDTH", "480MB/s", 1);
    const Ran given = runResample(dir.path());
    ::unsetenv("RANGEFLOW_READ_BANDWIDTH");
    REQUIRE(given.code == 0);
    CHECK(described()["read_bandwidth_mbytes_per_second"].get<double>() == 480.0);
    CHECK(described()["read_bandwidth_from"] == "RANGEFLOW_READ_BANDWIDTH");
    CHECK(readFileBytes(work / "report.html").find("\"read_bandwidth_mbytes_per_second\":480") !=
          std::string::npos);

    ::setenv("RANGEFLOW_READ_BANDWIDTH", "fast", 1);
    const Ran bad = runResample(dir.path());
    ::unsetenv("RANGEFLOW_READ_BANDWIDTH");
    REQUIRE(bad.code == 0);  // a figure for the report: never a reason to fail the run
    CHECK(described()["read_bandwidth_mbytes_per_second"].is_null());
    CHECK(described()["read_bandwidth_from"].get<std::string>().find(
              "RANGEFLOW_READ_BANDWIDTH='fast' is not a read bandwidth in MB/s") !=
          std::string::npos);

    const Ran later = rangeflow({"report", work.string(), "--read-bandwidth", "250"});
    INFO(later.err);
    REQUIRE(later.code == 0);
    const std::string page = readFileBytes(work / "report.html");
    CHECK(page.find("\"read_bandwidth_mbytes_per_second\":250") != std::string::npos);
    CHECK(page.find("rangeflow report --read-bandwidth") != std::string::npos);
    // metrics.json is the run's record: the report's override does not rewrite it.
    CHECK(described()["read_bandwidth_mbytes_per_second"].is_null());
    const Ran refused = rangeflow({"report", work.string(), "--read-bandwidth", "0"});
    CHECK(refused.code == 2);
    CHECK(refused.err.find("--read-bandwidth '0' is not a read bandwidth in MB/s") !=
          std::string::npos);
}
