/// @file
/// @brief clean through the CLI, after merge on synthetic scans: the welded cleaned model holds
/// exactly the merged model's components that pass both checks (so components are the model's,
/// joined across voxel faces), and its bytes are the same with 1 or 2 threads and under a budget
/// that makes clean's held pieces spill.
#include "engine/cli/cli.h"
#include "tests/cli/cli_kit.h"
#include "operators/formats/ply_format.h"
#include "operators/mesh/mesh_components.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/voxels/voxel_shard.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <fstream>
#include <map>
#include <memory>
#include <sstream>

using namespace rf;
using rf::test::readFileBytes;
using rf::test::runRangeflow;
using rf::test::TempDir;

namespace {

constexpr std::int64_t kMinTriangles = 60;
constexpr double kMinDiameter = 0.06;

/// Two noisy scans of the temple's south-west corner, merged on 2 × 2 × 2 voxels of 2 m; the raw
/// voxel meshes and their union (`raw/`), and the cleaned ones and their union (`clean/`).
/// With `checkpoints`, bin, merge and clean keep what they send.
std::string cleanGraph(bool checkpoints = false) {
    const std::string keep = checkpoints ? " checkpoint: true," : "";
    std::ostringstream g;
    g << "nodes:\n"
      << "  - { id: read, op: read_pfm, params: { path: \"${scans}\" } }\n"
      << "  - { id: bin, op: bin_to_voxel, inputs: [read]," << keep
      << " params: { origin: [-18.9, -9.9, -0.55], size: 2, counts: [2, 2, 2], overlap: 0.25 } }\n"
      << "  - { id: merge, op: merge, inputs: [bin]," << keep
      << " params: { resolution: 0.02, truncation: 0.06, min_weight: 1.0 } }\n"
      << "  - { id: raw, op: write_ply, inputs: [merge], params: { dir: \"${out}/raw\" } }\n"
      << "  - { id: raw_union, op: stitch, inputs: [merge], params: { file: "
         "\"${out}/raw/merged.ply\" } }\n"
      << "  - { id: clean, op: clean, inputs: [merge]," << keep
      << " params: { min_triangles: " << kMinTriangles
      << ", min_diameter: " << kMinDiameter << " } }\n"
      << "  - { id: voxels, op: write_ply, inputs: [clean], params: { dir: \"${out}/clean\" } }\n"
      << "  - { id: union, op: stitch, inputs: [clean], params: { file: "
         "\"${out}/clean/merged.ply\" } }\n";
    return g.str();
}

struct Scans {
    TempDir dir{"rfclean"};
    std::string glob;
    Scans() {
        const std::vector<std::string> scanners = {"-23,-13,1.7", "-13,-14,1.7"};
        for (std::size_t k = 0; k < scanners.size(); ++k)
            REQUIRE(runRangeflow({"synth", "--width", "2400", "--height", "420", "--scanner",
                                  scanners[k], "--seed", std::to_string(k + 1), "--out",
                                  (dir / ("s" + std::to_string(k) + ".pfm")).string()}) == 0);
        glob = (dir / "s*.pfm").string();
    }
};

const Scans& scans() {
    static const Scans made;
    return made;
}

std::filesystem::path runClean(const std::filesystem::path& dir, const std::string& name,
                               const std::string& threads, const std::string& memory,
                               bool checkpoints = false) {
    const auto graphFile = dir / (name + ".yaml");
    std::ofstream(graphFile) << cleanGraph(checkpoints);
    const auto out = dir / name;
    REQUIRE(runRangeflow({"run", graphFile.string(), "--var", "scans=" + scans().glob, "--var",
                          "out=" + out.string(), "--threads", threads, "--memory", memory,
                          "--tile-rows", "16", "--work", (dir / ("work_" + name)).string(),
                          "-q"}) == 0);
    return out;
}

/// The 2-thread, 1 GiB run, made once for the test binary.
const std::filesystem::path& referenceRun() {
    static const TempDir dir("rfcleanrun");
    static const std::filesystem::path out = runClean(dir.path(), "t2", "2", "1GiB");
    return out;
}

std::map<std::string, std::string> filesIn(const std::filesystem::path& dir) {
    std::map<std::string, std::string> files;
    for (const auto& e : std::filesystem::directory_iterator(dir))
        if (e.is_regular_file()) files[e.path().filename().string()] = readFileBytes(e.path());
    return files;
}

/// The components of a welded PLY (one voxel's worth of ranks: the whole file).
std::vector<ComponentSummary> componentsOf(const std::filesystem::path& ply) {
    PlyMesh mesh = readPly(ply);
    auto info = std::make_shared<VoxelInfo>();
    VoxelComponentLabeler labeler;
    labeler.addPiece(MeshPiece(info, 0, std::move(mesh.vertices), std::move(mesh.faces)));
    return labeler.finish().components;
}

nlohmann::json metricsOf(const std::filesystem::path& work, const std::string& id) {
    const auto metrics = nlohmann::json::parse(readFileBytes(work / "metrics.json"));
    for (const auto& n : metrics["nodes"])
        if (n["id"] == id) return n;
    FAIL("no metrics for node " << id);
    return {};
}

} // namespace

TEST_CASE("clean: the welded cleaned model is exactly the merged model's components that pass "
          "both checks, and the voxel files hold the same faces",
          "[cli][clean]") {
    const auto& out = referenceRun();

    const auto raw = componentsOf(out / "raw" / "merged.ply");
    const auto cleaned = componentsOf(out / "clean" / "merged.ply");
    std::size_t passing = 0, small = 0;
    std::uint64_t passingTriangles = 0;
    for (const auto& c : raw) {
        const bool passes = c.triangles >= std::uint64_t(kMinTriangles) &&
                            c.diameter() >= kMinDiameter;
        passing += passes ? 1 : 0;
        passingTriangles += passes ? c.triangles : 0;
        small += c.triangles < std::uint64_t(kMinTriangles) ? 1 : 0;
    }
    INFO("raw components: " << raw.size() << ", passing: " << passing << ", cleaned: "
                            << cleaned.size());
    REQUIRE(small > 0);         // the merged model has floaters to drop
    REQUIRE(passing > 0);
    CHECK(cleaned.size() == passing);
    std::uint64_t cleanedTriangles = 0;
    for (const auto& c : cleaned) {
        CHECK(c.triangles >= std::uint64_t(kMinTriangles));
        CHECK(c.diameter() >= kMinDiameter);
        cleanedTriangles += c.triangles;
    }
    CHECK(cleanedTriangles == passingTriangles);
    // Some voxel's part of a kept component is below the thresholds on its own: it was kept
    // because the component it belongs to crosses voxel faces.
    std::size_t smallParts = 0;
    for (const auto& e : std::filesystem::directory_iterator(out / "clean"))
        if (e.path().extension() == ".ply" && e.path().filename() != "merged.ply")
            for (const auto& c : componentsOf(e.path()))
                smallParts += c.triangles < std::uint64_t(kMinTriangles) ? 1 : 0;
    CHECK(smallParts > 0);

    // clean's counters say the same, and its voxel files hold the welded model's faces.
    const auto metrics = metricsOf(out.parent_path() / "work_t2", "clean");
    CHECK(metrics["counters"]["components"] == raw.size());
    CHECK(metrics["counters"]["components_dropped"] == raw.size() - passing);
    CHECK(metrics["counters"]["faces_kept"] == cleanedTriangles);
    const auto manifest = nlohmann::json::parse(readFileBytes(out / "clean" / "manifest.json"));
    std::uint64_t faces = 0;
    for (const auto& m : manifest["meshes"]) {
        CHECK(m["scans"].size() == 2);
        faces += m["faces"].get<std::uint64_t>();
    }
    CHECK(faces == cleanedTriangles);
}

TEST_CASE("clean: identical bytes with 1 and 2 threads and with a budget that makes its held "
          "pieces spill",
          "[cli][clean][determinism]") {
    TempDir dir("rfcleandet");
    const auto referenceFiles = filesIn(referenceRun() / "clean");
    REQUIRE(referenceFiles.size() >= 3);  // voxel files, the union and the manifest
    CHECK(filesIn(runClean(dir.path(), "t1", "1", "1GiB") / "clean") == referenceFiles);
    CHECK(filesIn(runClean(dir.path(), "small", "2", "24MiB") / "clean") == referenceFiles);
    CHECK(metricsOf(referenceRun().parent_path() / "work_t2", "clean")["spilled_bytes"] == 0);
    CHECK(metricsOf(dir / "work_small", "clean")["spilled_bytes"].get<std::uint64_t>() > 0);
}

TEST_CASE("clean: an unchanged rerun predicts stitch below clean from clean's journal record "
          "and does nothing, and a changed stitch replays clean's checkpoint, to the same bytes",
          "[cli][clean][rerun]") {
    TempDir dir("rfcleanrerun");
    const auto out = runClean(dir.path(), "kept", "2", "1GiB", true);
    const auto first = filesIn(out / "clean");
    CHECK(first == filesIn(referenceRun() / "clean"));
    // Clean's record names the sub-streams it made, so the rerun knows stitch's stream and its
    // key before reading anything, finds it done, and neither merge nor clean replays.
    runClean(dir.path(), "kept", "2", "1GiB", true);
    CHECK(filesIn(out / "clean") == first);
    for (const char* id : {"merge", "clean", "union"}) {
        const auto metrics = metricsOf(dir / "work_kept", id);
        INFO(id);
        CHECK(metrics["chunks_in"] == 0);
        CHECK(metrics["counters"].value("units_replayed", 0) == 0);
    }
    // With the union gone, stitch runs again from clean's checkpoint, and clean needs nothing.
    std::filesystem::remove(out / "clean" / "merged.ply");
    runClean(dir.path(), "kept", "2", "1GiB", true);
    CHECK(filesIn(out / "clean") == first);
    CHECK(metricsOf(dir / "work_kept", "clean")["counters"]["units_replayed"] == 1);
    CHECK(metricsOf(dir / "work_kept", "clean")["chunks_in"] == 0);
    CHECK(metricsOf(dir / "work_kept", "merge")["chunks_in"] == 0);
}
