/// @file
/// @brief The merge half of the pipeline through the CLI, on four overlapping synthetic scans of
/// the temple's corner: seams (the union of 8 voxel meshes is exactly the mesh of one voxel
/// covering them all, and it welds into a manifold without cracks), re-merging one voxel alone,
/// determinism across threads and budgets, the shipped parthenon.yaml.
#include "engine/cli/cli.h"
#include "tests/cli/cli_kit.h"
#include "operators/formats/ply_format.h"
#include "tests/support/mesh_accuracy.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

using namespace rf;
using rf::test::readFileBytes;
using rf::test::runRangeflow;
using rf::test::TempDir;

namespace {

/// Four scanners around the platform's south-west corner, and a 3 × 3 × 3 grid of 2 m voxels
/// from kGridOrigin. Its first inner corner (-16.9, -7.9, 1.45) lies 0.1 m inside the top step's
/// corner (-17, -8, 1.5): the step's top and both risers cross the three voxel faces that meet
/// there, and the columns at (-16, -7), (-14, -7) and (-16, -5) (radius 0.8) cross more faces.
const std::vector<std::string> kScanners = {"-23,-13,1.7", "-13,-14,1.7", "-24,-5,1.7",
                                            "-21,-12,4"};
constexpr double kGridOrigin[3] = {-18.9, -9.9, -0.55};

/// A merge graph on the test's region: `n` × `n` × `n` voxels of `size` m from kGridOrigin.
std::string mergeGraph(int n, double size, const std::string& extraMergeParams = "") {
    std::ostringstream g;
    g << "nodes:\n"
      << "  - { id: read, op: read_pfm, params: { path: \"${scans}\" } }\n"
      << "  - { id: smooth, op: filter, inputs: [read], params: { threshold: 0.05, passes: 5 } }\n"
      << "  - { id: bin, op: bin_to_voxel, inputs: [smooth], params: { origin: [" << kGridOrigin[0]
      << ", " << kGridOrigin[1] << ", " << kGridOrigin[2] << "], size: " << size << ", counts: ["
      << n << ", " << n << ", " << n << "], overlap: 0.25 } }\n"
      << "  - { id: merge, op: merge, inputs: [bin], params: { resolution: 0.02, truncation: "
         "0.06, min_weight: 1.0" << extraMergeParams << " } }\n"
      << "  - { id: voxels, op: write_ply, inputs: [merge], params: { dir: \"${out}\" } }\n"
      << "  - { id: stitch, op: stitch, inputs: [merge], params: { file: \"${out}/merged.ply\" } }\n";
    return g.str();
}

/// The four scans (default noise: 0.5 cm at 0 m to 3 cm at 40 m), and the same scans without
/// noise or dropouts, whose returns are samples of exactly the surfaces the scans saw. Made once
/// for the whole test binary.
struct Scans {
    TempDir dir{"rfmerge"};
    std::string glob;
    std::vector<std::string> noiseless;
    Scans() {
        for (std::size_t k = 0; k < kScanners.size(); ++k) {
            const std::string name = std::to_string(k);
            const std::string path = (dir / ("s" + name + ".pfm")).string();
            const std::string truth = (dir / "truth" / ("t" + name + ".pfm")).string();
            std::filesystem::create_directories(dir / "truth");
            for (const auto& [out, noise] : {std::pair{path, std::string("0.005,0.03")},
                                             std::pair{truth, std::string("0,0")}})
                REQUIRE(runRangeflow({"synth", "--width", "3600", "--height", "640", "--scanner",
                                      kScanners[k], "--seed", std::to_string(k + 1), "--noise",
                                      noise, "--dropout", noise == "0,0" ? "0" : "0.003", "--out",
                                      out}) == 0);
            noiseless.push_back(truth);
        }
        glob = (dir / "s*.pfm").string();
    }
};

const Scans& scans() {
    static const Scans made;
    return made;
}

std::filesystem::path runMerge(const std::filesystem::path& dir, const std::string& name,
                               const std::string& graph, const std::string& threads = "2",
                               const std::string& memory = "1GiB") {
    const auto graphFile = dir / (name + ".yaml");
    std::ofstream(graphFile) << graph;
    const auto out = dir / name;
    REQUIRE(runRangeflow({"run", graphFile.string(), "--var", "scans=" + scans().glob, "--var",
                          "out=" + out.string(), "--threads", threads, "--memory", memory,
                          "--tile-rows", "16", "--work", (dir / ("work_" + name)).string(),
                          "-q"}) == 0);
    return out;
}

std::map<std::string, std::string> filesIn(const std::filesystem::path& dir) {
    std::map<std::string, std::string> files;
    for (const auto& e : std::filesystem::directory_iterator(dir))
        if (e.is_regular_file()) files[e.path().filename().string()] = readFileBytes(e.path());
    return files;
}

using Triangle = std::array<std::array<float, 3>, 3>;

/// Every triangle by its corner positions, rotated so the smallest corner comes first (keeps
/// the orientation): a mesh's geometry independent of vertex numbering.
std::multiset<Triangle> trianglesOf(const PlyMesh& mesh) {
    std::multiset<Triangle> out;
    for (const auto& f : mesh.faces) {
        Triangle t{mesh.vertices[f[0]], mesh.vertices[f[1]], mesh.vertices[f[2]]};
        const auto first = std::min_element(t.begin(), t.end()) - t.begin();
        std::rotate(t.begin(), t.begin() + first, t.end());
        out.insert(t);
    }
    return out;
}

std::multiset<Triangle> voxelTriangles(const std::filesystem::path& dir) {
    std::multiset<Triangle> all;
    for (const auto& e : std::filesystem::directory_iterator(dir))
        if (e.path().extension() == ".ply" && e.path().filename() != "merged.ply")
            for (const auto& t : trianglesOf(readPly(e.path()))) all.insert(t);
    return all;
}

/// Whether v lies on a face between two voxels of the 3 × 3 × 3 grid of 2 m.
/// Edge statistics of a welded mesh; boundary edges by their end positions (directed as in
/// their face), so two meshes with different numbering compare.
struct MeshEdges {
    std::size_t degenerateFaces = 0, duplicateFaces = 0, nonManifold = 0, misoriented = 0;
    std::set<std::pair<std::array<float, 3>, std::array<float, 3>>> boundary;
};

MeshEdges edgesOf(const PlyMesh& mesh) {
    MeshEdges out;
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
    std::set<std::array<std::uint32_t, 3>> seenFaces;
    for (const auto& f : mesh.faces) {
        if (f[0] == f[1] || f[1] == f[2] || f[0] == f[2]) ++out.degenerateFaces;
        auto sorted = f;
        std::sort(sorted.begin(), sorted.end());
        if (!seenFaces.insert(sorted).second) ++out.duplicateFaces;
        for (int e = 0; e < 3; ++e) directed[{f[e], f[(e + 1) % 3]}] += 1;
    }
    for (const auto& [edge, count] : directed) {
        if (count > 1) ++out.misoriented;  // the same directed edge twice: flipped or worse
        const auto reverse = directed.find({edge.second, edge.first});
        const int opposite = reverse == directed.end() ? 0 : reverse->second;
        if (count + opposite > 2) ++out.nonManifold;
        if (opposite == 0)
            out.boundary.insert({mesh.vertices[edge.first], mesh.vertices[edge.second]});
    }
    return out;
}

bool onInnerFace(const std::array<float, 3>& v) {
    for (int a = 0; a < 3; ++a)
        for (int k = 1; k < 3; ++k)
            if (std::abs(v[a] - (kGridOrigin[a] + 2.0 * k)) < 1e-4) return true;
    return false;
}

} // namespace

TEST_CASE("merge: the voxel meshes of a 3x3x3 grid are together exactly the mesh of one voxel "
          "covering them, and stitch welds them into a manifold without cracks",
          "[cli][merge][seams]") {
    TempDir dir("rfseams");
    const auto eight = runMerge(dir.path(), "grid", mergeGraph(3, 2.0));
    const auto one = runMerge(dir.path(), "one", mergeGraph(1, 6.0));

    const auto manifest = nlohmann::json::parse(readFileBytes(eight / "manifest.json"));
    REQUIRE(manifest["meshes"].size() >= 8);
    for (const auto& m : manifest["meshes"]) {
        CHECK(m["scans"].size() >= 3);  // each voxel is seen by three or four of the scans
        CHECK(m["faces"].get<std::uint64_t>() > 0);
    }

    const auto union8 = voxelTriangles(eight);
    const auto whole = voxelTriangles(one);
    REQUIRE(whole.size() > 10000);
    CHECK(union8.size() == whole.size());
    CHECK(union8 == whole);  // no triangle twice, none missing, every vertex bit-identical

    const PlyMesh welded = readPly(eight / "merged.ply");
    CHECK(welded.faces.size() == union8.size());
    // Welding by seam keys leaves no two vertices at one position.
    std::set<std::array<float, 3>> positions(welded.vertices.begin(), welded.vertices.end());
    CHECK(positions.size() == welded.vertices.size());

    const MeshEdges edges = edgesOf(welded);
    CHECK(edges.degenerateFaces == 0);
    CHECK(edges.duplicateFaces == 0);
    CHECK(edges.nonManifold == 0);
    CHECK(edges.misoriented == 0);
    // A crack would be a boundary edge the one-voxel mesh does not have. The surfaces have holes
    // where no scan saw them, and the 2 cm lattice puts the voxel faces on lattice planes, so
    // some hole borders do run along inner faces; they must be the same in both.
    const MeshEdges wholeEdges = edgesOf(readPly(one / "merged.ply"));
    CHECK(wholeEdges.nonManifold == 0);
    CHECK(edges.boundary == wholeEdges.boundary);
    std::size_t onInner = 0;
    for (const auto& [a, b] : edges.boundary)
        if (onInnerFace(a) && onInnerFace(b)) ++onInner;
    INFO("boundary edges: " << edges.boundary.size() << ", on inner voxel faces: " << onInner);
    CHECK(edges.boundary.size() > 0);
}

TEST_CASE("merge: a voxel merged alone is byte-identical to the same voxel from the full run",
          "[cli][merge]") {
    TempDir dir("rfalone");
    const auto full = runMerge(dir.path(), "full", mergeGraph(2, 2.0));
    const auto alone = runMerge(dir.path(), "alone", mergeGraph(2, 2.0, ", voxels: [voxel_1_0_0]"));
    const auto files = filesIn(alone);
    REQUIRE(files.count("voxel_1_0_0.ply") == 1);
    CHECK(files.at("voxel_1_0_0.ply") == readFileBytes(full / "voxel_1_0_0.ply"));
    CHECK(nlohmann::json::parse(files.at("manifest.json"))["meshes"].size() == 1);
}

TEST_CASE("merge: identical bytes with 1 and 2 threads and with a budget that forces slabs and "
          "spilling",
          "[cli][merge][determinism]") {
    TempDir dir("rfmergedet");
    const auto reference = filesIn(runMerge(dir.path(), "t2", mergeGraph(2, 2.0)));
    REQUIRE(reference.size() == 9);  // 7 voxels (voxel_1_1_0 is inside the platform), 2 files
    CHECK(filesIn(runMerge(dir.path(), "t1", mergeGraph(2, 2.0), "1")) == reference);
    const auto small = runMerge(dir.path(), "small", mergeGraph(2, 2.0, ", block_memory: 1MiB"),
                                "2", "24MiB");
    CHECK(filesIn(small) == reference);
    auto figures = [&](const std::string& run) {
        const auto metrics = nlohmann::json::parse(readFileBytes(dir / ("work_" + run) / "metrics.json"));
        std::uint64_t spilled = 0, slabs = 0;
        for (const auto& n : metrics["nodes"])
            if (n["id"] == "merge") {
                // merge's input queues hold bin_to_voxel's (scan, voxel) shards until every scan
                // is binned: what spills there are the shards.
                spilled = n["spilled_bytes"].get<std::uint64_t>();
                slabs = n["counters"]["slabs"].get<std::uint64_t>();
            }
        return std::pair{spilled, slabs};
    };
    const auto [bigSpilled, bigSlabs] = figures("t2");
    const auto [smallSpilled, smallSlabs] = figures("small");
    CHECK(bigSpilled == 0);
    CHECK(smallSpilled > 0);
    INFO("slabs with 1 GiB: " << bigSlabs << ", with 24 MiB: " << smallSlabs);
    CHECK(smallSlabs > bigSlabs);  // some voxels were merged in several slabs
}

namespace {

struct Quality {
    VertexAccuracy accuracy;
    Completeness completeness;
};

/// Accuracy of every vertex of the PLY files in `dir`, and completeness against all four
/// noiseless scans' returns inside the grid's own boxes.
Quality qualityOf(const std::filesystem::path& dir, const synth::Scene& scene) {
    VertexAccuracyMeter meter(scene, Eigen::Vector3d::Zero());
    TriangleGrid grid(0.01, 0, Eigen::Vector3d::Zero());
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(dir))
        if (e.path().extension() == ".ply" && e.path().filename() != "merged.ply")
            files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
        const PlyMesh mesh = readPly(f);
        meter.addVertices(mesh.vertices);
        grid.addMesh(mesh, f.string());
    }
    grid.finish();
    ReferenceFilter filter;
    filter.box = synth::Box{{kGridOrigin[0], kGridOrigin[1], kGridOrigin[2]},
                            {kGridOrigin[0] + 4, kGridOrigin[1] + 4, kGridOrigin[2] + 4}};
    CompletenessMeter completeness(grid, filter);
    for (const auto& truth : scans().noiseless) completeness.addReferenceScan(truth);
    return {meter.result(), completeness.result()};
}

} // namespace

TEST_CASE("merge: the merged mesh is closer to the true surface than the best single filtered "
          "scan's triangulation and more complete than any single scan",
          "[cli][merge][accuracy]") {
    TempDir dir("rfaccuracy");
    const synth::Scene scene = synth::Scene::makeDefault();
    const Quality merged = qualityOf(runMerge(dir.path(), "merged", mergeGraph(2, 2.0)), scene);

    // Each scan alone, as the front half of the pipeline meshes it (seed table 4.2 thresholds
    // at full resolution), on the same grid.
    std::ostringstream single;
    single << "nodes:\n"
           << "  - { id: read, op: read_pfm, params: { path: \"${scans}\" } }\n"
           << "  - { id: smooth, op: filter, inputs: [read], params: { threshold: 0.05, passes: 5 } }\n"
           << "  - { id: bin, op: bin_to_voxel, inputs: [smooth], params: { origin: ["
           << kGridOrigin[0] << ", " << kGridOrigin[1] << ", " << kGridOrigin[2]
           << "], size: 2, counts: [2, 2, 2], overlap: 0 } }\n"
           << "  - { id: mesh, op: triangulate, inputs: [bin], params: { max_edge: 0.03, "
              "max_edge_ratio: 0.0002 } }\n"
           << "  - { id: ply, op: write_ply, inputs: [mesh], params: { dir: \"${out}/{scan}\" } }\n";
    const auto singles = runMerge(dir.path(), "single", single.str());
    double bestMean = 1e9, bestRms = 1e9, bestCompleteness = 0;
    for (std::size_t k = 0; k < kScanners.size(); ++k) {
        const Quality q = qualityOf(singles / ("s" + std::to_string(k)), scene);
        INFO("scan " << k << ": mean " << q.accuracy.meanM * 1e3 << " mm, rms "
                     << q.accuracy.rmsM * 1e3 << " mm, completeness " << q.completeness.fraction);
        CHECK(q.accuracy.vertices > 10000);
        bestMean = std::min(bestMean, q.accuracy.meanM);
        bestRms = std::min(bestRms, q.accuracy.rmsM);
        bestCompleteness = std::max(bestCompleteness, q.completeness.fraction);
    }
    INFO("merged: mean " << merged.accuracy.meanM * 1e3 << " mm, rms " << merged.accuracy.rmsM * 1e3
                         << " mm, p95 " << merged.accuracy.p95M * 1e3 << " mm, completeness "
                         << merged.completeness.fraction << "; best single: mean " << bestMean * 1e3
                         << " mm, rms " << bestRms * 1e3 << " mm, completeness "
                         << bestCompleteness);
    // Measured (bench/RESULTS.md): merged 0.76 mm mean, 1.37 mm RMS, 96 % complete; the best
    // single scan 1.28 mm, 2.22 mm, 73 %. The margins leave room for noise, not for a regression.
    CHECK(merged.completeness.referencePoints > 100000);
    CHECK(merged.accuracy.meanM < 0.8 * bestMean);
    CHECK(merged.accuracy.rmsM < 0.9 * bestRms);
    CHECK(merged.accuracy.p95M < 0.004);
    CHECK(merged.completeness.fraction > bestCompleteness + 0.1);
    CHECK(merged.completeness.fraction > 0.9);
}

TEST_CASE("parthenon.yaml runs the whole pipeline: voxel files of every level, their manifest "
          "and the welded union of each level, whose faces are that level's voxel faces",
          "[cli][merge][graphs]") {
    TempDir dir("rfparthenon");
    // 3600 × 640: coarser scans merge into a few dozen faces of tiny pieces, which fill_holes
    // closes and decimate then removes whole, leaving no voxel file to check.
    for (const std::string k : {"0", "1"})
        REQUIRE(runRangeflow({"synth", "--width", "3600", "--height", "640", "--scanner",
                              k == "0" ? "-20,-12,1.7" : "20,12,1.7", "--seed", k, "--out",
                              (dir / ("p" + k + ".pfm")).string()}) == 0);
    const auto out = dir / "out";
    REQUIRE(runRangeflow({"run", std::string(RANGEFLOW_SOURCE_DIR) + "/graphs/parthenon.yaml",
                          "--var", "scans=" + (dir / "p*.pfm").string(), "--var",
                          "out=" + out.string(), "--work", (dir / "w").string(), "--var",
                          "min_triangles=0", "-q"}) == 0);
    const auto manifest = nlohmann::json::parse(readFileBytes(out / "voxels" / "manifest.json"));
    // Scans this coarse (0.2 degrees after subsampling) touch all 8 corners of few 1.2 cm cubes,
    // in pieces smaller than clean drops by default (so min_triangles=0): a smoke test of the
    // graph, not of coverage (the [seams] and [accuracy] tests are).
    // Coarser levels of pieces this small can lose every face (a level with no faces writes no
    // voxel file, but its union is still written, empty).
    REQUIRE(manifest["meshes"].size() >= 1);
    std::map<std::string, std::uint64_t> faces;
    for (const auto& m : manifest["meshes"]) {
        const std::string file = m["file"].get<std::string>();
        CHECK(std::filesystem::exists(out / "voxels" / file));
        faces[file.substr(0, file.find('/'))] += m["faces"].get<std::uint64_t>();
    }
    CHECK(faces["full"] > 0);
    CHECK(readPly(out / "merged.ply").faces.size() == faces["full"]);
    for (const std::string level : {"20pct", "10pct", "5pct"})
        CHECK(readPly(out / ("merged_" + level + ".ply")).faces.size() == faces[level]);
}
