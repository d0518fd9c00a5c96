/// @file
/// @brief The merge half of the pipeline through the CLI, on four overlapping synthetic scans of
/// the temple's corner: seams (the union of 8 voxel meshes is exactly the mesh of one voxel
/// covering them all, and it welds into a manifold without cracks), re-merging one voxel alone,
/// determinism across threads and budgets, the shipped parthenon.yaml.
#include "engine/cli/cli.h"
#include "operators/common/ply_format.h"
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
using rf::test::TempDir;

namespace {

int runRangeflow(std::vector<std::string> args) {
    std::ostringstream out, err;
    int code = rf::cli::runCli(args, out, err);
    if (code != 0) FAIL_CHECK(err.str());
    return code;
}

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
      << "  - { id: merge, op: merge, inputs: [bin], params: { resolution: 0.04, truncation: "
         "0.12, min_weight: 1.0" << extraMergeParams << " } }\n"
      << "  - { id: voxels, op: write_ply, inputs: [merge], params: { dir: \"${out}\" } }\n"
      << "  - { id: stitch, op: stitch, inputs: [merge], params: { file: \"${out}/merged.ply\" } }\n";
    return g.str();
}

/// The four scans, made once for the whole test binary.
struct Scans {
    TempDir dir{"rfmerge"};
    std::string glob;
    Scans() {
        for (std::size_t k = 0; k < kScanners.size(); ++k) {
            const std::string path = (dir / ("s" + std::to_string(k) + ".pfm")).string();
            REQUIRE(runRangeflow({"synth", "--width", "3600", "--height", "640", "--scanner",
                                  kScanners[k], "--seed", std::to_string(k + 1), "--out", path}) == 0);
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

    std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
    std::set<std::array<std::uint32_t, 3>> seenFaces;
    for (const auto& f : welded.faces) {
        CHECK((f[0] != f[1] && f[1] != f[2] && f[0] != f[2]));
        auto sorted = f;
        std::sort(sorted.begin(), sorted.end());
        CHECK(seenFaces.insert(sorted).second);
        for (int e = 0; e < 3; ++e) directed[{f[e], f[(e + 1) % 3]}] += 1;
    }
    std::size_t boundaryOnInnerFaces = 0, nonManifold = 0, misoriented = 0;
    for (const auto& [edge, count] : directed) {
        if (count > 1) ++misoriented;  // the same directed edge twice: flipped or non-manifold
        const auto reverse = directed.find({edge.second, edge.first});
        const int opposite = reverse == directed.end() ? 0 : reverse->second;
        if (count + opposite > 2) ++nonManifold;
        if (opposite == 0 && onInnerFace(welded.vertices[edge.first]) &&
            onInnerFace(welded.vertices[edge.second]))
            ++boundaryOnInnerFaces;
    }
    CHECK(nonManifold == 0);
    CHECK(misoriented == 0);
    CHECK(boundaryOnInnerFaces == 0);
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
        for (const auto& n : metrics["nodes"]) {
            spilled += n["spilled_bytes"].get<std::uint64_t>();
            if (n["id"] == "merge") slabs = n["counters"]["slabs"].get<std::uint64_t>();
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
