/// @file
/// @brief The panorama's wrap through a shipped graph: front.yaml on a synthetic 360° scan whose
/// wrap falls on the temple meshes across it, with no vertical crack, and the same scan without
/// the sidecar's field of view keeps its crack (the bytes it had before the field existed).
#include "operators/formats/ply_format.h"
#include "operators/formats/scan_sidecar.h"
#include "tests/cli/cli_kit.h"

#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <numbers>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

using namespace rf;
using rf::test::CliResult;
using rf::test::graphPath;
using rf::test::outputFiles;
using rf::test::runCliInProcess;
using rf::test::TempDir;

namespace {

// The scanner looks along +x at azimuth 0, where the wrap falls: from here it sees the ground
// and the platform's front inside front.yaml's grid.
constexpr std::array<double, 3> kScanner = {-20, 0, 1.7};
// front.yaml's adjust_frame moves every point, and so the scanner, by minus its anchor.
constexpr std::array<double, 3> kAnchor = {-18.9, -10.5, -0.5};
// 0.3° either side of the wrap: subsampling keeps the scan's columns 0, 2, ..., 1998, which
// look along 0.09°, 0.45°, ..., 359.37°, 359.73°, so this holds the first and last kept columns
// and no others.
constexpr double kNearWrapRad = 0.3 * std::numbers::pi / 180;

/// What the welded union of a run's PLY files shows at the wrap.
struct WrapFigures {
    std::uint64_t faces = 0;
    std::uint64_t facesAcross = 0;            ///< with corners on both sides of the wrap
    /// Boundary edges with both ends within kNearWrapRad of the wrap and on one side of it: the
    /// two sides of a crack along it (joining the first and last columns closes them).
    std::uint64_t boundaryEdgesAlongWrap = 0;
};

/// The azimuth around the scanner, in (-π, π]: the wrap is where it changes sign near 0.
double azimuthOf(const std::array<float, 3>& p) {
    return std::atan2(p[1] - (kScanner[1] - kAnchor[1]), p[0] - (kScanner[0] - kAnchor[0]));
}

WrapFigures wrapFigures(const std::filesystem::path& dir) {
    // Voxel files share the vertices of their overlap bit for bit, so weld by exact coordinates.
    std::map<std::array<float, 3>, std::uint32_t> welded;
    std::vector<double> azimuth;
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> edgeUses;
    WrapFigures figures;
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
        if (entry.path().extension() != ".ply") continue;
        const PlyMesh mesh = readPly(entry.path());
        std::vector<std::uint32_t> index;
        for (const auto& v : mesh.vertices) {
            const auto [it, isNew] = welded.emplace(v, static_cast<std::uint32_t>(welded.size()));
            if (isNew) azimuth.push_back(azimuthOf(v));
            index.push_back(it->second);
        }
        for (const auto& f : mesh.faces) {
            ++figures.faces;
            bool before = false, after = false;
            for (std::size_t c = 0; c < 3; ++c) {
                const double a = azimuth[index[f[c]]];
                before = before || (a < 0 && a > -kNearWrapRad);
                after = after || (a >= 0 && a < kNearWrapRad);
                ++edgeUses[std::minmax(index[f[c]], index[f[(c + 1) % 3]])];
            }
            figures.facesAcross += before && after ? 1 : 0;
        }
    }
    for (const auto& [edge, uses] : edgeUses)
        if (uses == 1 && std::abs(azimuth[edge.first]) < kNearWrapRad &&
            std::abs(azimuth[edge.second]) < kNearWrapRad &&
            (azimuth[edge.first] < 0) == (azimuth[edge.second] < 0))
            ++figures.boundaryEdgesAlongWrap;
    return figures;
}

void runFront(const std::string& scan, const std::filesystem::path& out,
              const std::filesystem::path& work, const std::string& threads,
              const std::string& memory) {
    const CliResult run = runCliInProcess(
        {"run", graphPath("front.yaml"), "--var", "scans=" + scan, "--var", "out=" + out.string(),
         "--threads", threads, "--memory", memory, "--tile-rows", "16", "--work", work.string(),
         "--fresh", "-q"});
    INFO(run.err);
    REQUIRE(run.code == 0);
}

} // namespace

TEST_CASE("front.yaml meshes a full panorama across its wrap with no vertical crack, the same "
          "bytes with 1 and 2 threads and a tight budget, and without the field of view keeps "
          "the crack",
          "[cli][graphs][front][wrap]") {
    TempDir dir("rfwrap");
    const std::string scan = (dir / "wrap.pfm").string();
    const CliResult synth =
        runCliInProcess({"synth", "--width", "2000", "--height", "400", "--scanner", "-20,0,1.7",
                         "--dropout", "0", "--out", scan});
    INFO(synth.err);
    REQUIRE(synth.code == 0);
    ScanInfo info = readScanSidecar(scan, 2000, 400);
    REQUIRE(info.wrapsAround());

    runFront(scan, dir / "wrapped", dir / "w", "2", "1GiB");
    runFront(scan, dir / "wrapped_tight", dir / "w", "1", "8MiB");
    CHECK(outputFiles(dir / "wrapped_tight") == outputFiles(dir / "wrapped"));

    info.horizontalFovDeg = 0;
    writeScanSidecar(scan, info);
    runFront(scan, dir / "cracked", dir / "w", "2", "1GiB");

    const WrapFigures wrapped = wrapFigures(dir / "wrapped");
    const WrapFigures cracked = wrapFigures(dir / "cracked");
    INFO("wrapped: " << wrapped.faces << " faces, " << wrapped.facesAcross << " across, "
                     << wrapped.boundaryEdgesAlongWrap << " boundary edges along the wrap");
    INFO("cracked: " << cracked.faces << " faces, " << cracked.facesAcross << " across, "
                     << cracked.boundaryEdgesAlongWrap << " boundary edges along the wrap");
    CHECK(cracked.facesAcross == 0);
    CHECK(cracked.boundaryEdgesAlongWrap > 60);
    CHECK(wrapped.facesAcross > 100);
    CHECK(wrapped.faces > cracked.faces);
    // What stays open at the wrap is where the surface itself breaks, as anywhere else (here one
    // edge, on the top step, where the quad across the wrap does not connect).
    CHECK(wrapped.boundaryEdgesAlongWrap * 20 < cracked.boundaryEdgesAlongWrap);
}

TEST_CASE("rangeflow synth says in the sidecar that its scan is a full panorama, or the field "
          "of view --horizontal-fov gives, and rejects one not above 0 and up to 360",
          "[cli][synth][wrap]") {
    TempDir dir("rfwrapsynth");
    const std::string full = (dir / "full.pfm").string();
    REQUIRE(runCliInProcess({"synth", "--width", "30", "--height", "8", "--out", full}).code == 0);
    CHECK(readScanSidecar(full, 30, 8).horizontalFovDeg == 360);
    CHECK(readScanSidecar(full, 30, 8).wrapsAround());

    const std::string part = (dir / "part.pfm").string();
    REQUIRE(runCliInProcess({"synth", "--width", "30", "--height", "8", "--horizontal-fov",
                             "90.5", "--out", part})
                .code == 0);
    CHECK(readScanSidecar(part, 30, 8).horizontalFovDeg == 90.5);
    CHECK_FALSE(readScanSidecar(part, 30, 8).wrapsAround());

    for (const std::string bad : {"0", "-10", "360.1", "wide"}) {
        INFO(bad);
        const CliResult run = runCliInProcess({"synth", "--width", "30", "--height", "8",
                                               "--horizontal-fov", bad, "--out", part});
        CHECK(run.code == 2);
        CHECK_THAT(run.err, Catch::Contains("--horizontal-fov must be a number of degrees more "
                                            "than 0 and at most 360, got '" + bad + "'"));
    }
}
