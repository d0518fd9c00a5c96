/// @file
/// @brief The HTML report of real runs, loaded in headless Chromium (Debian `chromium`, which
/// .ci/install-deps installs): its script runs without a console message or error, the timeline
/// has one lane per node, the memory chart's peak is metrics.json's, the unit map has one cell
/// per non-empty voxel. A screenshot of each goes to report-screenshots/ in the test's build
/// directory for a person to look at. Without chromium the tests say "not run" (ctest: skipped);
/// a chromium that is there but fails to load the page fails them.
#include "engine/cli/cli.h"
#include "tests/cli/cli_kit.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <regex>
#include <set>
#include <sstream>
#include <string>

using namespace rf;
using rf::test::readFileBytes;
using rf::test::runRangeflow;
using rf::test::TempDir;

namespace {

std::string chromiumPath() {
    for (const char* p : {"/usr/bin/chromium", "/usr/bin/chromium-browser"})
        if (std::filesystem::exists(p)) return p;
    return "";
}

std::string quoted(const std::string& s) { return "'" + s + "'"; }

/// What Chromium made of a page: the DOM after its scripts ran, and its log.
struct Loaded {
    std::string dom, log;
};

Loaded loadInChromium(const std::string& chromium, const std::filesystem::path& page,
                      const std::filesystem::path& scratch, const std::filesystem::path& screenshot) {
    const std::string common = "timeout 120 " + chromium +
                               " --headless --no-sandbox --disable-gpu --no-first-run "
                               "--enable-logging=stderr --v=0 --user-data-dir=" +
                               quoted((scratch / "profile").string());
    const std::string url = quoted("file://" + std::filesystem::absolute(page).string());
    const auto dom = scratch / "dom.html", log = scratch / "chromium.log";
    const int code = std::system((common + " --dump-dom " + url + " > " + quoted(dom.string()) +
                                  " 2> " + quoted(log.string()))
                                     .c_str());
    INFO(readFileBytes(log));
    REQUIRE(code == 0);
    std::filesystem::create_directories(screenshot.parent_path());
    const int shot = std::system((common + " --window-size=1280,2600 --screenshot=" +
                                  quoted(screenshot.string()) + " " + url + " > /dev/null 2>> " +
                                  quoted((scratch / "screenshot.log").string()))
                                     .c_str());
    CHECK(shot == 0);
    CHECK(std::filesystem::exists(screenshot));
    return {readFileBytes(dom), readFileBytes(log)};
}

std::size_t countOf(const std::string& text, const std::string& what) {
    std::size_t n = 0;
    for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
    return n;
}

/// The value of `attribute` on the element with id `id` in a DOM dump.
std::string attributeOf(const std::string& dom, const std::string& id, const std::string& attribute) {
    const std::size_t at = dom.find("id=\"" + id + "\"");
    if (at == std::string::npos) return "";
    const std::size_t open = dom.rfind('<', at), close = dom.find('>', at);
    const std::string tag = dom.substr(open, close - open);
    const std::regex value(attribute + "=\"([^\"]*)\"");
    std::smatch m;
    return std::regex_search(tag, m, value) ? m[1].str() : "";
}

/// The checks every report must pass; returns the DOM for more.
std::string checkReport(const std::filesystem::path& work, const std::string& name,
                        const std::filesystem::path& scratch) {
    const std::string chromium = chromiumPath();
    const auto page = work / "report.html";
    REQUIRE(std::filesystem::exists(page));
    const auto metrics = nlohmann::json::parse(readFileBytes(work / "metrics.json"));
    const Loaded loaded = loadInChromium(
        chromium, page, scratch,
        std::filesystem::path(RANGEFLOW_TEST_OUTPUT_DIR) / "report-screenshots" / (name + ".png"));
    INFO(loaded.log);
    CHECK(loaded.log.find(":CONSOLE") == std::string::npos);  // the page logs nothing
    CHECK(loaded.dom.find("data-rendered=\"1\"") != std::string::npos);
    CHECK(loaded.dom.find("data-errors=\"0\"") != std::string::npos);
    // One lane per node, in graph order.
    CHECK(countOf(loaded.dom, "class=\"lane\"") == metrics["nodes"].size());
    for (const auto& n : metrics["nodes"])
        CHECK(loaded.dom.find("class=\"lane\" data-node=\"" + n["id"].get<std::string>() + "\"") !=
              std::string::npos);
    const std::uint64_t peak = metrics["run"]["peak_accounted_bytes"];
    CHECK(attributeOf(loaded.dom, "memory-chart", "data-peak") == std::to_string(peak));
    const std::string sampled = attributeOf(loaded.dom, "memory-chart", "data-sampled-peak");
    REQUIRE_FALSE(sampled.empty());
    CHECK(std::stoull(sampled) <= peak);
    // Stacked by class (timeline.json's class_bytes): one area per class.
    CHECK(attributeOf(loaded.dom, "memory-chart", "data-classes") == "4");
    CHECK(countOf(loaded.dom, "class=\"class-area\"") == 4);
    // No read bandwidth given to these runs: the share is "unknown", never invented.
    CHECK(attributeOf(loaded.dom, "read-bandwidth", "data-mbps") == "unknown");
    CHECK(loaded.dom.find("id=\"spill-chart\"") != std::string::npos);
    CHECK(countOf(loaded.dom, "<tr>") >= metrics["nodes"].size());
    return loaded.dom;
}

} // namespace

TEST_CASE("report: the barrier graph with spilling, in headless chromium", "[cli][report][browser]") {
    if (chromiumPath().empty()) {
        WARN("not run: chromium is not installed (.ci/install-deps installs Debian's chromium)");
        return;
    }
    ::unsetenv("RANGEFLOW_READ_BANDWIDTH");  // checkReport expects the share "unknown"
    TempDir dir("rfreportbarrier");
    const auto scan = dir / "scan.pfm";
    REQUIRE(runRangeflow({"synth", "--width", "1800", "--height", "320", "--out", scan.string()}) == 0);
    const auto work = dir / "w";
    REQUIRE(runRangeflow({"run", std::string(RANGEFLOW_SOURCE_DIR) + "/graphs/barrier.yaml", "--var",
                          "in=" + scan.string(), "--var", "out=" + (dir / "out.pfm").string(),
                          "--memory", "3MiB", "--tile-rows", "16", "--work", work.string(), "-q"}) == 0);
    const auto metrics = nlohmann::json::parse(readFileBytes(work / "metrics.json"));
    std::uint64_t spilled = 0;
    for (const auto& n : metrics["nodes"]) spilled += n["spilled_bytes"].get<std::uint64_t>();
    REQUIRE(spilled > 0);
    const std::string dom = checkReport(work, "barrier", dir.path());
    CHECK(dom.find("id=\"unitmap-empty\"") != std::string::npos);  // a scan is not a grid unit
    CHECK(dom.find("Nothing was reused") != std::string::npos);
    // An unchanged rerun reads nothing; its report says what it reused.
    REQUIRE(runRangeflow({"run", std::string(RANGEFLOW_SOURCE_DIR) + "/graphs/barrier.yaml", "--var",
                          "in=" + scan.string(), "--var", "out=" + (dir / "out.pfm").string(),
                          "--memory", "3MiB", "--tile-rows", "16", "--work", work.string(), "-q"}) == 0);
    const std::string rerun = checkReport(work, "barrier-rerun", dir.path());
    CHECK(rerun.find("Reused from the journal") != std::string::npos);
}

TEST_CASE("report: parthenon.yaml on two small scans, in headless chromium: one map cell per "
          "non-empty voxel",
          "[cli][report][browser]") {
    if (chromiumPath().empty()) {
        WARN("not run: chromium is not installed (.ci/install-deps installs Debian's chromium)");
        return;
    }
    ::unsetenv("RANGEFLOW_READ_BANDWIDTH");  // checkReport expects the share "unknown"
    TempDir dir("rfreportparthenon");
    for (const std::string k : {"0", "1"})
        REQUIRE(runRangeflow({"synth", "--width", "3600", "--height", "640", "--scanner",
                              k == "0" ? "-20,-12,1.7" : "20,12,1.7", "--seed", k, "--out",
                              (dir / ("p" + k + ".pfm")).string()}) == 0);
    const auto work = dir / "w", out = dir / "out";
    REQUIRE(runRangeflow({"run", std::string(RANGEFLOW_SOURCE_DIR) + "/graphs/parthenon.yaml",
                          "--var", "scans=" + (dir / "p*.pfm").string(), "--var",
                          "out=" + out.string(), "--work", work.string(), "--var",
                          "min_triangles=0", "-q"}) == 0);
    const std::string dom = checkReport(work, "parthenon", dir.path());
    // The non-empty voxels: merge's units (one per voxel that received points).
    const auto timeline = nlohmann::json::parse(readFileBytes(work / "timeline.json"));
    std::set<std::string> voxels;
    for (const auto& node : timeline["units"])
        if (node["node"] == "merge")
            for (const auto& u : node["units"])
                if (u["points_in"].get<std::uint64_t>() > 0) voxels.insert(u["name"].get<std::string>());
    REQUIRE_FALSE(voxels.empty());
    CHECK(countOf(dom, "class=\"voxel-cell\"") == voxels.size());
    for (const auto& v : voxels) CHECK(dom.find("data-unit=\"" + v + "\"") != std::string::npos);
    // Every voxel the manifest lists has its cell.
    const auto manifest = nlohmann::json::parse(readFileBytes(out / "voxels" / "manifest.json"));
    INFO(manifest.dump().substr(0, 400));
    std::set<std::string> listed;
    for (const auto& m : manifest["meshes"])
        if (m.contains("voxel") && m["voxel"].is_array())
            listed.insert("voxel_" + std::to_string(m["voxel"][0].get<int>()) + "_" +
                          std::to_string(m["voxel"][1].get<int>()) + "_" +
                          std::to_string(m["voxel"][2].get<int>()));
    REQUIRE_FALSE(listed.empty());
    for (const auto& v : listed) CHECK(voxels.count(v) == 1);
}
