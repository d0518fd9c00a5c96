/// @file
/// @brief `rangeflow synth --move` writes the scan a scanner that was not pre-aligned gives, and
/// `--truth` the motion back into the world, which `transform aln:` applies.
#include "engine/cli/cli.h"
#include "operators/formats/aln_format.h"
#include "operators/formats/pfm_format.h"
#include "operators/formats/scan_sidecar.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <Eigen/Dense>

#include <cmath>
#include <fstream>
#include <sstream>

using namespace rf;
using rf::test::TempDir;

namespace {

int runRangeflow(const std::vector<std::string>& args, std::string* errText = nullptr) {
    std::ostringstream out, err;
    const int code = rf::cli::runCli(args, out, err);
    if (errText) *errText = err.str();
    return code;
}

std::vector<float> readImage(const std::filesystem::path& path) {
    PfmReader reader(path);
    std::vector<float> xyz(3 * static_cast<std::size_t>(reader.header().width) *
                           static_cast<std::size_t>(reader.header().height));
    reader.readRows(0, static_cast<int>(reader.header().height), xyz.data());
    return xyz;
}

Eigen::Matrix4d matrixOf(const Matrix4& m) {
    Eigen::Matrix4d e;
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) e(r, c) = m[static_cast<std::size_t>(4 * r + c)];
    return e;
}

// Largest distance between the two images' pixels, after mapping `moved` by m; -1 if their
// returns are not the same pixels.
double largestDistance(const std::vector<float>& world, const std::vector<float>& moved,
                       const Eigen::Matrix4d& m) {
    if (world.size() != moved.size()) return -1;
    double most = 0;
    for (std::size_t k = 0; k < world.size(); k += 3) {
        const bool isWorld = world[k] != 0 || world[k + 1] != 0 || world[k + 2] != 0;
        const bool isMoved = moved[k] != 0 || moved[k + 1] != 0 || moved[k + 2] != 0;
        if (isWorld != isMoved) return -1;
        if (!isWorld) continue;
        const Eigen::Vector4d back = m * Eigen::Vector4d(moved[k], moved[k + 1], moved[k + 2], 1);
        most = std::max(most, (back.head<3>() - Eigen::Vector3d(world[k], world[k + 1],
                                                                world[k + 2])).norm());
    }
    return most;
}

} // namespace

TEST_CASE("synth --move writes the moved scan and --truth the motion back", "[registration]") {
    TempDir dir("rfsynthmove");
    const std::string world = (dir / "w.pfm").string(), moved = (dir / "m.pfm").string();
    const std::string truth = (dir / "m_truth.aln").string();
    const std::vector<std::string> common{"synth", "--width", "360", "--height", "64",
                                          "--scanner=-20,-12,1.7", "--seed", "3"};
    auto args = common;
    args.insert(args.end(), {"--out", world});
    REQUIRE(runRangeflow(args) == 0);
    args = common;
    args.insert(args.end(), {"--out", moved, "--move", "137.5,4.5,-3.25,0.5,0.75,-0.5", "--truth",
                             truth});
    REQUIRE(runRangeflow(args) == 0);

    const auto entries = readAln(truth);
    REQUIRE(entries.size() == 1);
    CHECK(entries[0].written == "m.ply");
    const Eigen::Matrix4d back = matrixOf(entries[0].matrix);
    CHECK((back.topLeftCorner<3, 3>() * back.topLeftCorner<3, 3>().transpose() -
           Eigen::Matrix3d::Identity()).norm() < 1e-12);
    // The truth is not the identity: the scan really moved.
    CHECK((back - Eigen::Matrix4d::Identity()).norm() > 1);

    const double most = largestDistance(readImage(world), readImage(moved), back);
    CHECK(most >= 0);
    CHECK(most < 2e-5);  // float rounding of points up to 40 m away, twice

    const ScanInfo movedScan = readScanSidecar(moved, 360, 64);
    const Eigen::Vector4d scanner = back * Eigen::Vector4d(movedScan.scanner[0],
                                                           movedScan.scanner[1],
                                                           movedScan.scanner[2], 1);
    CHECK((scanner.head<3>() - Eigen::Vector3d(-20, -12, 1.7)).norm() < 1e-9);
    CHECK(movedScan.transform == kIdentity4);

    // transform's aln takes the truth by the scan's name and puts the points back.
    const auto graph = dir / "back.yaml";
    std::ofstream(graph) << "nodes:\n"
                            "  - { id: read, op: read_pfm, params: { path: \"" << moved << "\" } }\n"
                            "  - { id: back, op: transform, inputs: [read], params: { aln: \""
                         << truth << "\" } }\n"
                            "  - { id: write, op: write_pfm, inputs: [back], params: { path: \""
                         << (dir / "back.pfm").string() << "\" } }\n";
    std::string err;
    REQUIRE(runRangeflow({"run", graph.string(), "--work", (dir / "work").string()}, &err) == 0);
    const double restored =
        largestDistance(readImage(world), readImage(dir / "back.pfm"), Eigen::Matrix4d::Identity());
    CHECK(restored >= 0);
    CHECK(restored < 2e-5);
}

TEST_CASE("synth refuses --truth without --move and malformed motions", "[registration]") {
    TempDir dir("rfsynthbad");
    const std::string out = (dir / "s.pfm").string();
    std::string err;
    CHECK(runRangeflow({"synth", "--width", "8", "--height", "4", "--out", out, "--truth",
                        (dir / "t.aln").string()}, &err) == 2);
    CHECK_THAT(err, Catch::Contains("--truth") && Catch::Contains("--move"));
    CHECK(runRangeflow({"synth", "--width", "8", "--height", "4", "--out", out, "--move",
                        "1,2,3,4,5"}, &err) == 2);
    CHECK_THAT(err, Catch::Contains("YAW,TX,TY,TZ[,ROLL,PITCH]"));
    CHECK(runRangeflow({"synth", "--width", "8", "--height", "4", "--out", out, "--move",
                        "1,2,3,4", "--truth", (dir / "t.txt").string()}, &err) == 2);
    CHECK_THAT(err, Catch::Contains(".aln"));
    CHECK_FALSE(std::filesystem::exists(out));
}
