/// @file
/// @brief graphs/parthenon_site.yaml through the CLI on two small synthetic scans: the structure's
/// outputs are parthenon.yaml's, byte for byte; the terrain's voxel files of every level, their
/// manifest and the welded terrain files are written, with no terrain vertex inside the
/// structure's grid box, and the crop changes none of them; the same bytes with 1 and 2 threads;
/// crop_box's and merge's bad boxes refused when the graph loads.
#include "engine/cli/cli.h"
#include "operators/formats/ply_format.h"
#include "tests/cli/cli_kit.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <fstream>
#include <map>
#include <sstream>

using namespace rf;
using rf::test::outputFiles;
using rf::test::readFileBytes;
using rf::test::TempDir;

namespace {

using Result = rf::test::CliResult;

Result runRangeflow(const std::vector<std::string>& args) { return rf::test::runCliInProcess(args); }

using rf::test::graphPath;

/// The structure's grid box, in the frame after adjust_frame: 9 × 5 × 3 voxels of 4.2 m.
constexpr std::array<double, 3> kBoxMin = {0, 0, 0};
constexpr std::array<double, 3> kBoxMax = {37.8, 21.0, 12.6};
/// A vertex on a face of the box is stored as a float: 37.8 reads 37.79999924, 7.6e-7 m inside.
constexpr double kFloatRounding = 1e-5;

/// How far p lies inside the box (0 when outside or on a face).
double depthInside(const std::array<float, 3>& p) {
    double depth = 1e300;
    for (std::size_t a = 0; a < 3; ++a)
        depth = std::min({depth, double(p[a]) - kBoxMin[a], kBoxMax[a] - double(p[a])});
    return std::max(depth, 0.0);
}

/// How far p lies outside the box (0 when inside or on a face).
double distanceOutside(const std::array<float, 3>& p) {
    double distance = 0;
    for (std::size_t a = 0; a < 3; ++a)
        distance = std::max({distance, kBoxMin[a] - double(p[a]), double(p[a]) - kBoxMax[a]});
    return distance;
}


/// Two coarse scans from opposite corners of the temple, as parthenon.yaml's CLI test takes.
struct Scans {
    TempDir dir{"rfsite"};
    std::string glob;
    Scans() {
        for (const std::string k : {"0", "1"})
            REQUIRE(runRangeflow({"synth", "--width", "1800", "--height", "320", "--scanner",
                                  k == "0" ? "-20,-12,1.7" : "20,12,1.7", "--seed", k, "--out",
                                  (dir / ("p" + k + ".pfm")).string()})
                        .code == 0);
        glob = (dir / "p*.pfm").string();
    }
};

const Scans& scans() {
    static const Scans made;
    return made;
}

/// Runs the graph file `graph` on the scans into <scans dir>/<name>; scans this coarse merge
/// into pieces smaller than clean drops by default, so both branches keep every piece.
std::filesystem::path runGraph(const std::string& graph, const std::string& name,
                               const std::string& threads) {
    const auto out = scans().dir / name;
    const Result r = runRangeflow(
        {"run", graph, "--var", "scans=" + scans().glob, "--var", "out=" + out.string(),
         "--var", "min_triangles=0", "--var", "terrain_min_triangles=0", "--threads", threads,
         "--work", (scans().dir / ("work_" + name)).string(), "-q"});
    INFO(r.err);
    REQUIRE(r.code == 0);
    return out;
}

/// The 2-thread run of the site graph, made once for the tests that read it.
const std::filesystem::path& siteRun() {
    static const std::filesystem::path out =
        runGraph(graphPath("parthenon_site.yaml"), "site2", "2");
    return out;
}

} // namespace

TEST_CASE("parthenon_site.yaml writes parthenon.yaml's structure outputs byte for byte, and the "
          "terrain's levels, manifest and welded files, which end on the structure's grid box "
          "without a vertex inside it",
          "[cli][graphs][terrain]") {
    const auto site = siteRun();
    // parthenon.yaml takes no terrain_min_triangles: a variable no node uses is ignored.
    const auto structure = runGraph(graphPath("parthenon.yaml"), "structure", "2");
    CHECK(outputFiles(site / "voxels") == outputFiles(structure / "voxels"));
    for (const std::string file :
         {"merged.ply", "merged_20pct.ply", "merged_10pct.ply", "merged_5pct.ply"})
        CHECK(readFileBytes(site / file) == readFileBytes(structure / file));

    const auto manifest = nlohmann::json::parse(readFileBytes(site / "terrain" / "manifest.json"));
    std::map<std::string, std::uint64_t> faces, files;
    for (const auto& m : manifest["meshes"]) {
        const std::string file = m["file"].get<std::string>();
        CHECK(std::filesystem::exists(site / "terrain" / file));
        const std::string level = file.substr(0, file.find('/'));
        faces[level] += m["faces"].get<std::uint64_t>();
        files[level] += 1;
    }
    REQUIRE(faces.size() == 4);
    for (const std::string level : {"full", "20pct", "10pct", "5pct"}) {
        INFO("level " << level);
        // Both scans see ground in voxels of their own: at least four voxels each.
        CHECK(files[level] >= 8);
        CHECK(faces[level] > 1000);
    }
    CHECK(readPly(site / "terrain.ply").faces.size() == faces["full"]);
    CHECK(readPly(site / "terrain_5pct.ply").faces.size() == faces["5pct"]);

    // No terrain vertex inside the structure's grid box, in any file of any level.
    std::vector<std::filesystem::path> meshes = {site / "terrain.ply", site / "terrain_5pct.ply"};
    for (const auto& e : std::filesystem::recursive_directory_iterator(site / "terrain"))
        if (e.path().extension() == ".ply") meshes.push_back(e.path());
    REQUIRE(meshes.size() >= 2 + 4 * 8);
    for (const auto& path : meshes) {
        INFO(path.string());
        const PlyMesh mesh = readPly(path);
        double deepest = 0;
        for (const auto& v : mesh.vertices) deepest = std::max(deepest, depthInside(v));
        CHECK(deepest <= kFloatRounding);
    }
    // The exclusion ends the terrain on the box's faces, not a truncation (1 m) short of them.
    const PlyMesh terrain = readPly(site / "terrain.ply");
    const auto nearFaces = std::count_if(terrain.vertices.begin(), terrain.vertices.end(),
                                         [](const auto& v) { return distanceOutside(v) < 0.05; });
    CHECK(nearFaces > 100);
}

TEST_CASE("parthenon_site.yaml's crop leaves the terrain byte for byte as merging every return "
          "makes it", "[cli][graphs][terrain]") {
    const auto site = siteRun();
    // The same graph with terrain_bin taking frame's output: the structure's points go in too.
    std::string graph = readFileBytes(graphPath("parthenon_site.yaml"));
    const std::string cropped = "inputs: [terrain_crop]";
    REQUIRE(graph.find(cropped) != std::string::npos);
    graph.replace(graph.find(cropped), cropped.size(), "inputs: [frame]");
    const auto file = scans().dir / "uncropped.yaml";
    std::ofstream(file) << graph;
    const auto uncropped = runGraph(file.string(), "uncropped", "2");
    CHECK(readFileBytes(uncropped / "terrain.ply") == readFileBytes(site / "terrain.ply"));
    CHECK(outputFiles(uncropped / "terrain") == outputFiles(site / "terrain"));
}

TEST_CASE("parthenon_site.yaml gives the same bytes with 1 and 2 threads",
          "[cli][graphs][terrain]") {
    const auto two = siteRun();
    const auto one = runGraph(graphPath("parthenon_site.yaml"), "site1", "1");
    const auto a = outputFiles(one);
    const auto b = outputFiles(two);
    CHECK(a.size() == b.size());
    CHECK(a.count("terrain.ply") == 1);
    for (const auto& [file, bytes] : b) {
        INFO(file);
        CHECK((a.count(file) == 1 && a.at(file) == bytes));
    }
}

TEST_CASE("crop_box's and merge's excluded box are checked when the graph loads, naming the "
          "parameter", "[cli][graphs][terrain]") {
    TempDir dir("rfsitebad");
    const auto check = [&](const std::string& from, const std::string& to,
                           const std::string& message) {
        std::string graph = readFileBytes(graphPath("parthenon_site.yaml"));
        const auto at = graph.find(from);
        REQUIRE(at != std::string::npos);
        graph.replace(at, from.size(), to);
        const auto file = dir / "bad.yaml";
        std::ofstream(file) << graph;
        const Result r = runRangeflow({"validate", file.string(), "--var", "scans=x.pfm", "--var",
                                       "out=o"});
        INFO(r.err);
        CHECK(r.code == 2);
        CHECK_THAT(r.err, Catch::Contains(message));
    };
    check("max: [35.6, 18.8, 10.4]", "max: [35.6, 2.2, 10.4]",
          "node 'terrain_crop': op 'crop_box' rejects parameter 'max': y = 2.2 must be above "
          "min's y = 2.2");
    check("min: [2.2, 2.2, 2.2]", "min: [2.2, 2.2]",
          "op 'crop_box' rejects parameter 'min': expected 3 numbers (x, y, z), got 2");
    check("keep: outside", "keep: beyond", "keep");
    check("exclude_max: [37.8, 21, 12.6]", "exclude_max: [37.8, 21, -1]",
          "node 'terrain_merge': op 'merge' rejects parameter 'exclude_max': z = -1 must be "
          "above exclude_min's z = 0");
    check("exclude_max: [37.8, 21, 12.6]", "exclude_max: []",
          "rejects parameter 'exclude_max': expected 3 numbers (x, y, z), got 0");
}
