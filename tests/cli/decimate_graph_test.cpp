/// @file
/// @brief decimate through the CLI, behind merge on three synthetic scans of the temple's corner:
/// a folder per level with its voxel files, one manifest listing every level, stitch welding one
/// level, a checkerboard mix of levels from the files welding without cracks, the same bytes with
/// 1 and 2 threads and a small budget, and bad levels refused when the graph loads.
#include "engine/cli/cli.h"
#include "operators/formats/ply_format.h"
#include "tests/cli/cli_kit.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

using namespace rf;
using rf::test::outputFiles;
using rf::test::readFileBytes;
using rf::test::TempDir;

namespace {

using Result = rf::test::CliResult;

Result runRangeflow(const std::vector<std::string>& args) { return rf::test::runCliInProcess(args); }

/// A 2 × 2 × 2 grid of 2 m voxels at the platform's south-west corner (merge_graph_test's
/// region), seen by three scanners.
const std::vector<std::string> kScanners = {"-23,-13,1.7", "-13,-14,1.7", "-24,-5,1.7"};
constexpr double kGridOrigin[3] = {-18.9, -9.9, -0.55};
const std::vector<std::string> kLevels = {"full", "20pct", "10pct", "5pct"};

std::string levelsGraph(const std::string& decimateParams = "full_error: 0.005, max_error: 0.02") {
    std::ostringstream g;
    g << "nodes:\n"
      << "  - { id: read, op: read_pfm, params: { path: \"${scans}\" } }\n"
      << "  - { id: smooth, op: filter, inputs: [read], params: { threshold: 0.05, passes: 5 } }\n"
      << "  - { id: bin, op: bin_to_voxel, inputs: [smooth], params: { origin: [" << kGridOrigin[0]
      << ", " << kGridOrigin[1] << ", " << kGridOrigin[2]
      << "], size: 2, counts: [2, 2, 2], overlap: 0.25 } }\n"
      << "  - { id: merge, op: merge, inputs: [bin], params: { resolution: 0.02, truncation: 0.06 "
         "} }\n"
      << "  - { id: levels, op: decimate, inputs: [merge], params: { " << decimateParams
      << " } }\n"
      << "  - { id: ply, op: write_ply, inputs: [levels], params: { dir: \"${out}/levels\" } }\n"
      << "  - { id: low, op: stitch, inputs: [levels], params: { file: \"${out}/low.ply\", "
         "level: 5pct } }\n"
      << "  - { id: whole, op: stitch, inputs: [levels], params: { file: \"${out}/full.ply\", "
         "level: full } }\n";
    return g.str();
}

struct Scans {
    TempDir dir{"rfdecimate"};
    std::string glob;
    Scans() {
        for (std::size_t k = 0; k < kScanners.size(); ++k)
            REQUIRE(runRangeflow({"synth", "--width", "3600", "--height", "640", "--scanner",
                                  kScanners[k], "--seed", std::to_string(k + 1), "--out",
                                  (dir / ("s" + std::to_string(k) + ".pfm")).string()})
                        .code == 0);
        glob = (dir / "s*.pfm").string();
    }
};

const Scans& scans() {
    static const Scans made;
    return made;
}

std::filesystem::path runLevels(const std::filesystem::path& dir, const std::string& name,
                                const std::string& threads = "2",
                                const std::string& memory = "1GiB") {
    const auto graphFile = dir / (name + ".yaml");
    std::ofstream(graphFile) << levelsGraph();
    const auto out = dir / name;
    const Result r = runRangeflow({"run", graphFile.string(), "--var", "scans=" + scans().glob,
                                   "--var", "out=" + out.string(), "--threads", threads,
                                   "--memory", memory, "--tile-rows", "16", "--work",
                                   (dir / ("work_" + name)).string(), "-q"});
    INFO(r.err);
    REQUIRE(r.code == 0);
    return out;
}


bool onInnerFace(const std::array<float, 3>& v) {
    for (int a = 0; a < 3; ++a)
        if (std::abs(v[a] - (kGridOrigin[a] + 2.0)) < 1e-4) return true;
    return false;
}

/// Edge figures of voxel meshes welded by position: seam vertices are bit-identical in
/// neighbouring voxels, and no two other vertices share a position.
struct Welded {
    std::size_t faces = 0, duplicateFaces = 0, nonManifoldEdges = 0, innerBoundaryEdges = 0;
};

Welded weldFiles(const std::vector<std::filesystem::path>& files) {
    std::map<std::array<float, 3>, std::uint32_t> ids;
    std::vector<std::array<float, 3>> positions;
    std::vector<std::array<std::uint32_t, 3>> faces;
    for (const auto& file : files) {
        const PlyMesh mesh = readPly(file);
        std::vector<std::uint32_t> id;
        for (const auto& v : mesh.vertices) {
            const auto next = static_cast<std::uint32_t>(positions.size());
            const auto [it, isNew] = ids.try_emplace(v, next);
            if (isNew) positions.push_back(v);
            id.push_back(it->second);
        }
        for (const auto& f : mesh.faces) faces.push_back({id[f[0]], id[f[1]], id[f[2]]});
    }
    Welded w;
    w.faces = faces.size();
    std::set<std::array<std::uint32_t, 3>> seen;
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
    for (const auto& f : faces) {
        auto sorted = f;
        std::sort(sorted.begin(), sorted.end());
        if (!seen.insert(sorted).second) ++w.duplicateFaces;
        for (int e = 0; e < 3; ++e) directed[{f[e], f[(e + 1) % 3]}] += 1;
    }
    for (const auto& [edge, count] : directed) {
        const auto reverse = directed.find({edge.second, edge.first});
        const int opposite = reverse == directed.end() ? 0 : reverse->second;
        if (count + opposite > 2 || count > 1) ++w.nonManifoldEdges;
        if (opposite == 0 && onInnerFace(positions[edge.first]) &&
            onInnerFace(positions[edge.second]))
            ++w.innerBoundaryEdges;
    }
    return w;
}

} // namespace

TEST_CASE("decimate behind merge: a folder per level, one manifest listing every level with its "
          "errors, stitch welding one level, and a checkerboard mix of levels without cracks",
          "[cli][decimate]") {
    TempDir dir("rflevels");
    const auto out = runLevels(dir.path(), "t2");
    const auto manifest = nlohmann::json::parse(readFileBytes(out / "levels" / "manifest.json"));

    REQUIRE(manifest.contains("levels"));
    std::vector<std::string> listed;
    for (const auto& [name, totals] : manifest["levels"].items()) listed.push_back(name);
    CHECK(listed == std::vector<std::string>{"10pct", "20pct", "5pct", "full"});
    std::map<std::string, std::uint64_t> faces;
    std::map<std::string, std::vector<std::string>> voxelsAt;
    for (const auto& m : manifest["meshes"]) {
        const std::string level = m["level"], file = m["file"];
        INFO(file);
        CHECK(file.rfind(level + "/voxel_", 0) == 0);
        CHECK(std::filesystem::exists(out / "levels" / file));
        CHECK(m["error"].get<double>() >= 0);
        CHECK(m["error"].get<double>() <= 0.02);
        CHECK(m["scans"].size() >= 1);
        faces[level] += m["faces"].get<std::uint64_t>();
        voxelsAt[level].push_back(file.substr(level.size() + 1));
    }
    REQUIRE(voxelsAt["full"].size() >= 6);
    for (const auto& level : kLevels) {
        INFO(level << ": " << faces[level] << " faces");
        CHECK(voxelsAt[level] == voxelsAt["full"]);  // every voxel at every level
        CHECK(manifest["levels"][level]["faces"] == faces[level]);
    }
    // The full level already removes all that costs less than 5 mm of this blocky scene's steps
    // and walls, so the levels stop where their error would pass max_error, short of their
    // shares.
    CHECK(faces["20pct"] < faces["full"]);
    CHECK(faces["10pct"] <= faces["20pct"]);
    CHECK(faces["5pct"] <= faces["10pct"]);
    CHECK(readPly(out / "low.ply").faces.size() == faces["5pct"]);
    CHECK(readPly(out / "full.ply").faces.size() == faces["full"]);

    const auto metrics = nlohmann::json::parse(readFileBytes(dir / "work_t2" / "metrics.json"));
    for (const auto& n : metrics["nodes"])
        if (n["id"] == "levels") {
            const auto& c = n["counters"];
            INFO(c.dump());
            // Most of marching tetrahedra's thin triangles go at a quarter of the lattice.
            CHECK(c["full_removed_faces"].get<std::uint64_t>() >
                  c["full_faces_in"].get<std::uint64_t>() / 2);
            CHECK(c["full_faces_out"].get<std::uint64_t>() == faces["full"]);
            CHECK(c["5pct_max_error_um"].get<std::uint64_t>() <= 20000);
            CHECK(c["5pct_max_error_um"].get<std::uint64_t>() >=
                  c["full_max_error_um"].get<std::uint64_t>());
        }

    // Cracks: the full levels' union has boundary edges on inner voxel faces only where no scan
    // saw the surface; any mix of levels must have no more.
    const auto filesAt = [&](const std::string& even, const std::string& odd) {
        std::vector<std::filesystem::path> files;
        for (const auto& name : voxelsAt["full"]) {
            int x = 0, y = 0, z = 0;
            REQUIRE(std::sscanf(name.c_str(), "voxel_%d_%d_%d.ply", &x, &y, &z) == 3);
            files.push_back(out / "levels" / ((x + y + z) % 2 ? odd : even) / name);
        }
        return files;
    };
    const Welded reference = weldFiles(filesAt("full", "full"));
    CHECK(reference.nonManifoldEdges == 0);
    for (const auto& [even, odd] : std::vector<std::pair<std::string, std::string>>{
             {"5pct", "full"}, {"full", "5pct"}, {"20pct", "10pct"}, {"5pct", "5pct"}}) {
        const Welded w = weldFiles(filesAt(even, odd));
        INFO("even voxels " << even << ", odd ones " << odd << ": " << w.innerBoundaryEdges
                            << " boundary edges on inner faces, full levels "
                            << reference.innerBoundaryEdges);
        CHECK(w.innerBoundaryEdges <= reference.innerBoundaryEdges);
        CHECK(w.duplicateFaces == 0);
        CHECK(w.nonManifoldEdges == 0);
    }
}

TEST_CASE("decimate behind merge: identical bytes with 1 and 2 threads, with a small budget and "
          "in a rerun with nothing changed",
          "[cli][decimate][determinism]") {
    TempDir dir("rflevelsdet");
    const auto reference = outputFiles(runLevels(dir.path(), "t2"));
    REQUIRE(reference.size() > 4 * 6 + 3);
    CHECK(outputFiles(runLevels(dir.path(), "t1", "1")) == reference);
    CHECK(outputFiles(runLevels(dir.path(), "small", "2", "48MiB")) == reference);
    // The unchanged rerun: bin's and decimate's journal records name the sub-streams they made,
    // so the streams of merge and both stitches are predicted and found done; nothing is read.
    CHECK(outputFiles(runLevels(dir.path(), "t2")) == reference);
    const auto metrics = nlohmann::json::parse(readFileBytes(dir / "work_t2" / "metrics.json"));
    for (const auto& n : metrics["nodes"]) {
        INFO(n["id"]);
        CHECK(n["chunks_in"] == 0);
        CHECK(n["chunks_out"] == 0);
    }
}

TEST_CASE("decimate's bad parameters are refused when the graph loads, naming the parameter",
          "[cli][decimate]") {
    TempDir dir("rflevelsbad");
    const auto check = [&](const std::string& params, const std::string& message) {
        const auto graph = dir / "bad.yaml";
        std::ofstream(graph) << levelsGraph(params);
        const Result r = runRangeflow({"validate", graph.string(), "--var", "scans=x.pfm",
                                       "--var", "out=o"});
        INFO(r.err);
        CHECK(r.code == 2);
        CHECK_THAT(r.err, Catch::Contains(message));
    };
    check("levels: [0.1, 0.2]",
          "node 'levels': op 'decimate' rejects parameter 'levels': must be strictly decreasing");
    check("levels: [0.2, 0]", "rejects parameter 'levels': every level must be a share of the "
                              "full level's faces in (0, 1], got [0.2, 0]");
    check("levels: [2]", "in (0, 1], got [2]");
    check("full_error: -0.001", "parameter 'full_error' of op 'decimate' must be at least 0");
    check("max_error: -1", "parameter 'max_error' of op 'decimate' must be at least 0");
    check("full_error: 0.02", "rejects parameter 'full_error': must be at most max_error");
    check("block_faces: 10", "parameter 'block_faces' of op 'decimate' must be between 64 and");
}
