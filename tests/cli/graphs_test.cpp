/// @file
/// @brief The shipped graphs on synthetic scans: exact outputs against an in-core reference and
/// byte-identical results across threads and memory budgets.
#include "engine/cli/cli.h"
#include "tests/cli/cli_kit.h"
#include "operators/formats/pfm_format.h"
#include "operators/adjust_frame.h"
#include "operators/bin_to_voxel.h"
#include "operators/formats/ply_format.h"
#include "operators/range_image/range_image.h"
#include "operators/formats/scan_sidecar.h"
#include "operators/filter.h"
#include "operators/subsample.h"
#include "operators/transform.h"
#include "operators/triangulate.h"
#include "operators/voxels/voxel_shard.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <fstream>
#include <sstream>

using namespace rf;
using rf::test::readFileBytes;
using rf::test::runRangeflow;
using rf::test::TempDir;

namespace {

std::string graphPath(const std::string& name) {
    return std::string(RANGEFLOW_SOURCE_DIR) + "/graphs/" + name;
}

nlohmann::json metricsOf(const std::filesystem::path& work) {
    return nlohmann::json::parse(readFileBytes(work / "metrics.json"));
}

nlohmann::json nodeMetrics(const nlohmann::json& m, const std::string& id) {
    for (const auto& n : m["nodes"])
        if (n["id"] == id) return n;
    return {};
}

/// Whole image in memory, top row first.
std::vector<float> readWhole(const std::string& path, std::int64_t& width, std::int64_t& height) {
    PfmReader reader(path);
    width = reader.header().width;
    height = reader.header().height;
    std::vector<float> xyz(static_cast<std::size_t>(3 * width * height));
    reader.readRows(0, static_cast<int>(height), xyz.data());
    return xyz;
}

} // namespace

TEST_CASE("resample: identical bytes across threads {1,2} x tile rows {1,7,64} and equal to the "
          "in-core subsample",
          "[cli][graphs]") {
    TempDir dir("rfgraphs");
    const std::string scan = (dir / "scan.pfm").string();
    REQUIRE(runRangeflow({"synth", "--width", "301", "--height", "77", "--out", scan, "--seed", "7"}) == 0);

    std::int64_t w = 0, h = 0;
    const std::vector<float> whole = readWhole(scan, w, h);
    std::vector<float> expected;
    for (std::int64_t j = 0; j < h; j += 2)
        for (std::int64_t i = 0; i < w; i += 2)
            for (int c = 0; c < 3; ++c) expected.push_back(whole[static_cast<std::size_t>(3 * (j * w + i) + c)]);

    std::string first;
    for (std::string threads : {"1", "2"})
        for (std::string tileRows : {"1", "7", "64"}) {
            INFO("threads " << threads << " tile rows " << tileRows);
            const std::string out = (dir / ("half_" + threads + "_" + tileRows + ".pfm")).string();
            REQUIRE(runRangeflow({"run", graphPath("resample.yaml"), "--var", "in=" + scan, "--var",
                         "out=" + out, "--threads", threads, "--tile-rows", tileRows, "--work",
                         (dir / "w").string(), "-q"}) == 0);
            std::int64_t hw = 0, hh = 0;
            CHECK(readWhole(out, hw, hh) == expected);
            CHECK(hw == 151);
            CHECK(hh == 39);
            const std::string bytes = readFileBytes(out);
            if (first.empty()) first = bytes;
            CHECK(bytes == first);
            CHECK(readFileBytes(out + ".json") == readFileBytes((dir / "half_1_1.pfm.json")));
        }
}

TEST_CASE("barrier: same bytes with 1GiB and with a budget that forces spilling", "[cli][graphs]") {
    TempDir dir("rfgraphs");
    const std::string scan = (dir / "scan.pfm").string();
    // 400 x 300 x 12 bytes = 1.4 MiB, far above the 1 MiB budget below.
    REQUIRE(runRangeflow({"synth", "--width", "400", "--height", "300", "--out", scan}) == 0);
    const std::string roomy = (dir / "roomy.pfm").string();
    const std::string tight = (dir / "tight.pfm").string();
    REQUIRE(runRangeflow({"run", graphPath("barrier.yaml"), "--var", "in=" + scan, "--var", "out=" + roomy,
                 "--memory", "1GiB", "--threads", "2", "--work", (dir / "w1").string(), "-q"}) == 0);
    REQUIRE(runRangeflow({"run", graphPath("barrier.yaml"), "--var", "in=" + scan, "--var", "out=" + tight,
                 "--memory", "1MiB", "--tile-rows", "4", "--threads", "2", "--work",
                 (dir / "w2").string(), "-q"}) == 0);
    CHECK(readFileBytes(roomy) == readFileBytes(scan));
    CHECK(readFileBytes(tight) == readFileBytes(roomy));
    const auto roomyHold = nodeMetrics(metricsOf(dir / "w1"), "hold");
    const auto tightHold = nodeMetrics(metricsOf(dir / "w2"), "hold");
    CHECK(roomyHold["spilled_bytes"].get<std::uint64_t>() == 0);
    CHECK(tightHold["spilled_bytes"].get<std::uint64_t>() > 0);
    CHECK(tightHold["read_back_bytes"].get<std::uint64_t>() > 0);
    const auto run = metricsOf(dir / "w2")["run"];
    CHECK(run["peak_accounted_bytes"].get<std::uint64_t>() <= run["budget_bytes"].get<std::uint64_t>());
}

TEST_CASE("preprocess: streamed filter x5 + subsample equals the in-core reference, across "
          "threads {1,2} x tile rows {1,7,64} x budget {tiny,1GiB}",
          "[cli][graphs][filter]") {
    TempDir dir("rfgraphs");
    const std::string scan = (dir / "scan.pfm").string();
    REQUIRE(runRangeflow({"synth", "--width", "240", "--height", "90", "--out", scan, "--seed", "3"}) == 0);
    std::int64_t w = 0, h = 0;
    const std::vector<float> whole = readWhole(scan, w, h);
    const std::vector<float> filtered =
        filterImage(whole, static_cast<int>(w), static_cast<int>(h), FilterSettings{},
                    readScanSidecar(scan, w, h).wrapsAround());
    std::vector<float> expected;
    for (std::int64_t j = 0; j < h; j += 2)
        for (std::int64_t i = 0; i < w; i += 2)
            for (int c = 0; c < 3; ++c)
                expected.push_back(filtered[static_cast<std::size_t>(3 * (j * w + i) + c)]);
    for (std::string threads : {"1", "2"})
        for (std::string tileRows : {"1", "7", "64"})
            for (std::string memory : {"3MiB", "1GiB"}) {
                INFO("threads " << threads << " tile rows " << tileRows << " memory " << memory);
                const std::string out = (dir / "pre.pfm").string();
                REQUIRE(runRangeflow({"run", graphPath("preprocess.yaml"), "--var", "in=" + scan,
                                      "--var", "out=" + out, "--threads", threads, "--tile-rows",
                                      tileRows, "--memory", memory, "--work",
                                      (dir / "w").string(), "-q"}) == 0);
                std::int64_t hw = 0, hh = 0;
                CHECK(readWhole(out, hw, hh) == expected);
            }
}

namespace {

/// The front graph without the engine: each stage's kernel on the whole image as one tile, one
/// shard per voxel triangulated whole, written with the PLY writer. Settings mirror front.yaml.
void frontReference(const std::string& scanPath, const std::filesystem::path& outDir,
                    const std::filesystem::path& terrainDir = {}) {
    std::int64_t w = 0, h = 0;
    const std::vector<float> whole = readWhole(scanPath, w, h);
    auto scan = std::make_shared<ScanInfo>(readScanSidecar(scanPath, w, h));
    auto filtered = std::make_shared<ImageTile>(
        scan, 0, static_cast<int>(h), 0, 0,
        filterImage(whole, static_cast<int>(w), static_cast<int>(h), FilterSettings{},
                    scan->wrapsAround()));
    auto halfScan = std::make_shared<ScanInfo>(*scan);
    halfScan->width = (w + 1) / 2;
    halfScan->height = (h + 1) / 2;
    if (w % 2 != 0) halfScan->horizontalFovDeg = 0;  // subsample drops an odd panorama's wrap
    auto half = subsampleTile(*filtered, 2, halfScan);
    const Matrix4 frame =
        adjustFrameMatrix({1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {-18.9, -10.5, -0.5});
    std::shared_ptr<const ScanInfo> framedScan = transformedScan(*halfScan, frame);
    auto framed = transformTile(*half, frame, framedScan);
    VoxelGrid grid;
    grid.counts = {9, 5, 3};
    grid.overlapMeters = 0.05;
    std::vector<ShardPoint> outside;
    for (auto& [key, points] : binTile(*framed, grid, nullptr, kDefaultNormalReach,
                                       terrainDir.empty() ? nullptr : &outside)) {
        auto info = std::make_shared<VoxelInfo>();
        info->scan = framedScan;
        info->voxel = key;
        info->extendedBox = grid.extendedBox(key);
        VoxelShard shard(info, 0, static_cast<int>(framedScan->height), 0, points, 0, 0);
        auto mesh = triangulateShard(shard, TriangulateSettings{0.06, 0.0004});
        PlyWriter writer(outDir / (scan->name + "_" + key.name() + ".ply"),
                         PlyEncoding::BinaryLittleEndian);
        writer.addVertices(mesh->vertices());
        writer.addFaces(mesh->faces());
        writer.commit();
    }
    if (terrainDir.empty() || outside.empty()) return;
    auto info = std::make_shared<VoxelInfo>();
    info->scan = framedScan;
    info->isOutside = true;
    VoxelShard shard(info, 0, static_cast<int>(framedScan->height), 0, outside, 0, 0);
    auto mesh = triangulateShard(shard, TriangulateSettings{0.06, 0.0004});
    std::filesystem::create_directories(terrainDir);
    PlyWriter writer(terrainDir / (scan->name + "_outside.ply"), PlyEncoding::BinaryLittleEndian);
    writer.addVertices(mesh->vertices());
    writer.addFaces(mesh->faces());
    writer.commit();
}

std::map<std::string, std::string> plyFilesIn(const std::filesystem::path& dir) {
    std::map<std::string, std::string> files;
    for (const auto& e : std::filesystem::directory_iterator(dir))
        if (e.path().extension() == ".ply") files[e.path().filename().string()] = readFileBytes(e.path());
    return files;
}

} // namespace

TEST_CASE("front: the streamed graph writes exactly the in-core reference PLY files, across "
          "threads {1,2} x budget {3MiB,1GiB}",
          "[cli][graphs][front]") {
    TempDir dir("rfgraphs");
    const std::string scan = (dir / "scan.pfm").string();
    REQUIRE(runRangeflow({"synth", "--width", "1000", "--height", "400", "--out", scan, "--name",
                          "a"}) == 0);
    frontReference(scan, dir / "reference");
    const auto expected = plyFilesIn(dir / "reference");
    REQUIRE(expected.size() > 10);
    std::string manifest;
    for (std::string threads : {"1", "2"})
        for (std::string memory : {"3MiB", "1GiB"}) {
            INFO("threads " << threads << " memory " << memory);
            const auto out = dir / ("out_" + threads + "_" + memory);
            REQUIRE(runRangeflow({"run", graphPath("front.yaml"), "--var", "scans=" + scan, "--var",
                                  "out=" + out.string(), "--threads", threads, "--memory", memory,
                                  "--tile-rows", "16", "--work", (dir / "w").string(), "-q"}) == 0);
            CHECK(plyFilesIn(out) == expected);
            const std::string m = readFileBytes(out / "manifest.json");
            if (manifest.empty()) manifest = m;
            CHECK(m == manifest);
            const auto run = metricsOf(dir / "w")["run"];
            CHECK(run["peak_accounted_bytes"].get<std::uint64_t>() <=
                  run["budget_bytes"].get<std::uint64_t>());
        }
}

TEST_CASE("terrain: one bin_to_voxel node feeds both its ports: the voxel files equal front's "
          "reference and <scan>_outside.ply the in-core mesh of the returns in no voxel, across "
          "threads {1,2} x budget {3MiB,1GiB}",
          "[cli][graphs][terrain]") {
    TempDir dir("rfterrain");
    const std::string scan = (dir / "scan.pfm").string();
    REQUIRE(runRangeflow({"synth", "--width", "1000", "--height", "400", "--out", scan, "--name",
                          "a"}) == 0);
    frontReference(scan, dir / "reference", dir / "reference_terrain");
    const auto voxels = plyFilesIn(dir / "reference");
    const auto terrain = plyFilesIn(dir / "reference_terrain");
    REQUIRE(voxels.size() > 10);
    REQUIRE(terrain.size() == 1);
    REQUIRE(terrain.count("a_outside.ply") == 1);
    for (std::string threads : {"1", "2"})
        for (std::string memory : {"3MiB", "1GiB"}) {
            INFO("threads " << threads << " memory " << memory);
            const auto out = dir / ("out_" + threads + "_" + memory);
            REQUIRE(runRangeflow({"run", graphPath("terrain.yaml"), "--var", "scans=" + scan,
                                  "--var", "out=" + out.string(), "--threads", threads,
                                  "--memory", memory, "--tile-rows", "16", "--work",
                                  (dir / "w").string(), "--fresh", "-q"}) == 0);
            CHECK(plyFilesIn(out / "voxels") == voxels);
            CHECK(plyFilesIn(out / "terrain") == terrain);
            const auto m = metricsOf(dir / "w");
            const auto bin = nodeMetrics(m, "bin");
            const auto ground = nodeMetrics(m, "ground");
            // Every return outside the grid reaches the terrain mesh, each exactly once.
            CHECK(ground["points_in"].get<std::uint64_t>() ==
                  bin["counters"]["outside_points"].get<std::uint64_t>());
            CHECK(bin["counters"]["outside_points"].get<std::uint64_t>() > 1000);
            const auto manifest = nlohmann::json::parse(readFileBytes(out / "terrain" / "manifest.json"));
            REQUIRE(manifest["meshes"].size() == 1);
            CHECK(manifest["meshes"][0]["voxel"] == "outside");
            CHECK(manifest["meshes"][0]["scan"] == "a");
            const auto run = m["run"];
            CHECK(run["peak_accounted_bytes"].get<std::uint64_t>() <=
                  run["budget_bytes"].get<std::uint64_t>());
        }
}

namespace {

/// The PFM scan (and its sidecar's scanner position) as a Leica PTX file: column by column, each
/// column from the bottom row up, identity matrix, every return with intensity `level`.
void writePtxOf(const std::string& pfm, const std::filesystem::path& ptx, float level) {
    std::int64_t w = 0, h = 0;
    const std::vector<float> xyz = readWhole(pfm, w, h);
    const ScanInfo scan = readScanSidecar(pfm, w, h);
    std::ofstream out(ptx);
    char line[160];
    out << w << "\n" << h << "\n";
    std::snprintf(line, sizeof line, "%.17g %.17g %.17g\n", scan.scanner[0], scan.scanner[1],
                  scan.scanner[2]);
    out << line << "1 0 0\n0 1 0\n0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
    for (std::int64_t c = 0; c < w; ++c)
        for (std::int64_t k = 0; k < h; ++k) {
            const float* p = xyz.data() + 3 * ((h - 1 - k) * w + c);
            if (p[0] == 0 && p[1] == 0 && p[2] == 0) {
                out << "0 0 0 0.5\n";
                continue;
            }
            std::snprintf(line, sizeof line, "%.9g %.9g %.9g %.9g\n", p[0], p[1], p[2], level);
            out << line;
        }
}

} // namespace

TEST_CASE("front_ptx: a PTX scan meshes exactly like the same scan as PFM, its intensity reaches "
          "the vertices' confidence, and angle_intensity is the product of the two",
          "[cli][graphs][ptx]") {
    TempDir dir("rfptx");
    const std::string pfm = (dir / "a.pfm").string();
    REQUIRE(runRangeflow({"synth", "--width", "600", "--height", "240", "--out", pfm, "--name",
                          "a"}) == 0);
    writePtxOf(pfm, dir / "a.ptx", 0.6f);
    REQUIRE(runRangeflow({"run", graphPath("front.yaml"), "--var", "scans=" + pfm, "--var",
                          "out=" + (dir / "pfm").string(), "--work", (dir / "w").string(),
                          "--fresh", "-q"}) == 0);
    auto runPtx = [&](const std::string& confidence, const std::string& threads,
                      const std::string& memory) {
        const auto out = dir / ("ptx_" + confidence + "_" + threads + "_" + memory);
        REQUIRE(runRangeflow({"run", graphPath("front_ptx.yaml"), "--var",
                              "scans=" + (dir / "a.ptx").string(), "--var", "out=" + out.string(),
                              "--var", "confidence=" + confidence, "--threads", threads,
                              "--memory", memory, "--tile-rows", "16", "--work",
                              (dir / "w").string(), "--fresh", "-q"}) == 0);
        return out;
    };
    const auto angle = runPtx("angle", "2", "1GiB");
    const auto intensity = runPtx("intensity", "2", "1GiB");
    const auto product = runPtx("angle_intensity", "2", "1GiB");
    CHECK(plyFilesIn(runPtx("angle_intensity", "1", "3MiB")) == plyFilesIn(product));

    const auto files = plyFilesIn(dir / "pfm");
    REQUIRE(files.size() > 5);
    const float level = static_cast<float>(packIntensity(0.6f)) / 65535.0f;
    std::size_t vertices = 0, unmeasured = 0;
    for (const auto& [name, bytes] : files) {
        INFO(name);
        const PlyMesh reference = readPly(dir / "pfm" / name);
        const PlyMesh a = readPly(angle / name), i = readPly(intensity / name),
                      p = readPly(product / name);
        CHECK(a.vertices == reference.vertices);
        CHECK(a.faces == reference.faces);
        CHECK(i.vertices == reference.vertices);
        CHECK(p.faces == reference.faces);
        REQUIRE(a.confidence.size() == reference.vertices.size());
        REQUIRE(i.confidence.size() == reference.vertices.size());
        REQUIRE(p.confidence.size() == reference.vertices.size());
        for (std::size_t k = 0; k < reference.vertices.size(); ++k) {
            // Every return carries 0.6; a pixel the filter filled carries 0.
            CHECK((i.confidence[k] == level || i.confidence[k] == 0.0f));
            unmeasured += i.confidence[k] == 0.0f ? 1 : 0;
            CHECK(p.confidence[k] ==
                  Approx(double(a.confidence[k]) * double(i.confidence[k])).margin(1e-6));
        }
        vertices += reference.vertices.size();
    }
    CHECK(vertices > 3000);
    CHECK(unmeasured < vertices / 10);
}

TEST_CASE("front: a scan with no point in the grid ends at bin_to_voxel and writes nothing",
          "[cli][graphs][front]") {
    TempDir dir("rffar");
    const std::string scan = (dir / "far.pfm").string();
    // 100 m from the temple, with a 40 m range: every return is terrain outside the grid.
    REQUIRE(runRangeflow({"synth", "--width", "200", "--height", "50", "--scanner", "100,100,1.7",
                          "--out", scan}) == 0);
    REQUIRE(runRangeflow({"run", graphPath("front.yaml"), "--var", "scans=" + scan, "--var",
                          "out=" + (dir / "out").string(), "--work", (dir / "w").string(),
                          "-q"}) == 0);
    const auto bin = nodeMetrics(metricsOf(dir / "w"), "bin");
    CHECK(bin["counters"]["binned_points"].get<std::uint64_t>() == 0);
    CHECK(bin["counters"]["outside_points"].get<std::uint64_t>() > 0);
    CHECK_FALSE(std::filesystem::exists(dir / "out" / "manifest.json"));
}

TEST_CASE("dynamic grid: extent.yaml writes the grid of every scan's extent, and front.yaml with "
          "that grid_file bins every return",
          "[cli][graphs][extent]") {
    TempDir dir("rfextent");
    for (const std::string k : {"0", "1"})
        REQUIRE(runRangeflow({"synth", "--width", "400", "--height", "120", "--scanner",
                              k == "0" ? "-20,-12,1.7" : "20,12,1.7", "--seed", k, "--out",
                              (dir / ("e" + k + ".pfm")).string()}) == 0);
    // The in-core reference: min and max over both scans' returns, moved by adjust_frame's
    // anchor (-18.9, -10.5, -0.5) as the graph does, in float then double.
    std::array<double, 3> lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
    const float anchor[3] = {-18.9f, -10.5f, -0.5f};
    std::uint64_t returns = 0;
    for (const std::string k : {"0", "1"}) {
        std::int64_t w = 0, h = 0;
        const auto xyz = readWhole((dir / ("e" + k + ".pfm")).string(), w, h);
        for (std::size_t p = 0; p < xyz.size(); p += 3) {
            if (xyz[p] == 0 && xyz[p + 1] == 0 && xyz[p + 2] == 0) continue;
            ++returns;
            for (std::size_t a = 0; a < 3; ++a) {
                const double v = static_cast<double>(static_cast<float>(xyz[p + a] - anchor[a]));
                lo[a] = std::min(lo[a], v);
                hi[a] = std::max(hi[a], v);
            }
        }
    }
    const auto grid = dir / "grid.json";
    REQUIRE(runRangeflow({"run", graphPath("extent.yaml"), "--var",
                          "scans=" + (dir / "e*.pfm").string(), "--var", "grid=" + grid.string(),
                          "--work", (dir / "w1").string(), "-q"}) == 0);
    const auto doc = nlohmann::json::parse(readFileBytes(grid));
    CHECK(doc["returns"].get<std::uint64_t>() == returns);
    // Tiles are reduced as they stream by: what the gathering node waits for is one small
    // extent per scan, not the scans' tiles (before the split it held both whole scans).
    {
        const auto metrics = metricsOf(dir / "w1");
        const auto extent = nodeMetrics(metrics, "extent");
        const auto gather = nodeMetrics(metrics, "grid");
        CHECK(extent["chunks_out"].get<std::uint64_t>() == 2);
        CHECK(extent["counters"]["returns"].get<std::uint64_t>() == returns);
        CHECK(gather["chunks_in"].get<std::uint64_t>() == 2);
        CHECK(gather["bytes_in"].get<std::uint64_t>() < 1024);
        CHECK(gather["peak_accounted_bytes"].get<std::uint64_t>() < 64 * 1024);
        CHECK(gather["spilled_bytes"].get<std::uint64_t>() == 0);
        CHECK(gather["counters"]["returns"].get<std::uint64_t>() == returns);
    }
    // The extents are checkpointed: a lost grid file is written again, the same bytes, from
    // them alone.
    const std::string written = readFileBytes(grid);
    std::filesystem::remove(grid);
    REQUIRE(runRangeflow({"run", graphPath("extent.yaml"), "--var",
                          "scans=" + (dir / "e*.pfm").string(), "--var", "grid=" + grid.string(),
                          "--work", (dir / "w1").string(), "-q"}) == 0);
    CHECK(readFileBytes(grid) == written);
    CHECK(nodeMetrics(metricsOf(dir / "w1"), "frame")["chunks_in"].get<std::uint64_t>() == 0);
    CHECK(nodeMetrics(metricsOf(dir / "w1"), "grid")["chunks_in"].get<std::uint64_t>() == 2);
    for (std::size_t a = 0; a < 3; ++a) {
        CHECK(doc["extent"]["min"][a].get<double>() == Approx(lo[a]).margin(1e-5));
        CHECK(doc["extent"]["max"][a].get<double>() == Approx(hi[a]).margin(1e-5));
        CHECK(doc["origin"][a].get<double>() == Approx(lo[a] - 0.01).margin(1e-5));
        // Cubes of `size` cover the extent plus the margin, along every axis.
        CHECK(doc["counts"][a].get<double>() * doc["size"].get<double>() >= hi[a] - lo[a] + 0.02 - 1e-9);
    }
    int full = 0;
    for (std::size_t a = 0; a < 3; ++a) {
        const double span = hi[a] - lo[a] + 0.02;
        if (std::abs(span / doc["size"].get<double>() - doc["counts"][a].get<double>()) < 1e-9) ++full;
    }
    CHECK(full >= 1);  // the longest axis (relative to its count) sets the size
    REQUIRE(runRangeflow({"run", graphPath("front.yaml"), "--var",
                          "scans=" + (dir / "e*.pfm").string(), "--var",
                          "out=" + (dir / "out").string(), "--var", "grid=" + grid.string(),
                          "--work", (dir / "w2").string(), "-q"}) == 0);
    const auto bin = nodeMetrics(metricsOf(dir / "w2"), "bin");
    CHECK(bin["counters"]["outside_points"].get<std::uint64_t>() == 0);
    CHECK(bin["counters"]["returns_in"].get<std::uint64_t>() > 0);
}

TEST_CASE("a grid_file that is missing or malformed is a clear error before any work",
          "[cli][graphs][extent]") {
    TempDir dir("rfextentbad");
    REQUIRE(runRangeflow({"synth", "--width", "40", "--height", "12", "--out",
                          (dir / "e.pfm").string()}) == 0);
    std::ostringstream out, err;
    const auto run = [&](const std::string& grid) {
        err.str("");
        return rf::cli::runCli({"run", graphPath("front.yaml"), "--var",
                                "scans=" + (dir / "e.pfm").string(), "--var",
                                "out=" + (dir / "out").string(), "--var", "grid=" + grid, "--work",
                                (dir / "w").string(), "-q"},
                               out, err);
    };
    CHECK(run((dir / "none.json").string()) == 2);
    CHECK_THAT(err.str(), Catch::Contains("grid_file") && Catch::Contains("cannot open") &&
                              Catch::Contains("write_grid"));
    std::ofstream(dir / "bad.json") << "{\"origin\": [0, 0], \"size\": 1, \"counts\": [1, 1, 1]}";
    CHECK(run((dir / "bad.json").string()) == 2);
    CHECK_THAT(err.str(), Catch::Contains("no 'origin' list of 3 numbers"));
    CHECK_FALSE(std::filesystem::exists(dir / "out"));
}
