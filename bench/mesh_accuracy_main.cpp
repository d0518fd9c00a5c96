/// @file
/// @brief `rangeflow-accuracy`: distances from merged meshes to the synthetic temple's true surface
/// and their completeness against noiseless scans (bench/README.md).
#include "engine/errors.h"
#include "tests/support/mesh_accuracy.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

constexpr const char* kHelp = R"(usage: rangeflow-accuracy --mesh FILE.ply... [options]

Measures meshes against the built-in temple scene (rangeflow synth):
  accuracy      mean, RMS, 95th percentile (nearest rank) and maximum of the distance from every
                mesh vertex to the true surface;
  completeness  (with --reference) the fraction of true-surface samples, the returns of noiseless
                scans (rangeflow synth --noise 0,0), within --radius of a mesh triangle.

  --mesh FILE...        PLY meshes (repeatable; every following argument up to the next option)
  --mesh-dir DIR        every *.ply file in DIR, in name order (repeatable)
  --reference FILE...   noiseless PFM scans, world frame (repeatable, like --mesh)
  --translate X,Y,Z     the meshes' frame: mesh = world + (X,Y,Z) metres; adjust_frame with
                        identity axes and anchor A gives -A (default 0,0,0)
  --box X0,Y0,Z0,X1,Y1,Z1
                        count only reference points in this closed world-frame box
  --stride N            count every N-th reference point (after the box; default 1)
  --radius M            completeness radius in metres (default 0.01)
  --json                print one JSON object instead of the table
  --help                this text

Meshes are read one at a time and freed. Memory: 4 bytes per vertex for the exact percentile,
and with --reference the triangles of every mesh in a grid (about 36 bytes per triangle plus
4 to 16 bytes per grid entry); the figures are printed. Exit 0 on success, 1 for an unreadable
or malformed input, 2 for bad usage.
)";

struct Options {
    std::vector<fs::path> meshes;
    std::vector<fs::path> references;
    Eigen::Vector3d translation = Eigen::Vector3d::Zero();
    rf::ReferenceFilter filter;
    double radiusM = 0.01;
    bool json = false;
};

std::vector<double> parseNumbers(const std::string& flag, const std::string& text,
                                 std::size_t count, const char* shape) {
    std::vector<double> values;
    std::size_t start = 0;
    while (true) {
        const std::size_t comma = text.find(',', start);
        const std::string part =
            text.substr(start, comma == std::string::npos ? comma : comma - start);
        std::size_t used = 0;
        double v = 0;
        try {
            v = std::stod(part, &used);
        } catch (const std::exception&) {
            used = 0;
        }
        if (part.empty() || used != part.size() || !std::isfinite(v))
            throw rf::UsageError(flag + " takes " + shape + " (finite numbers), got '" + text +
                                 "'");
        values.push_back(v);
        if (comma == std::string::npos) break;
        start = comma + 1;
    }
    if (values.size() != count)
        throw rf::UsageError(flag + " takes " + shape + " (" + std::to_string(count) +
                             " numbers), got '" + text + "'");
    return values;
}

std::vector<fs::path> plyFilesIn(const fs::path& dir) {
    std::error_code error;
    if (!fs::is_directory(dir, error))
        throw rf::InputError(dir.string(), 0, "--mesh-dir names no directory");
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(dir))
        if (entry.is_regular_file() && entry.path().extension() == ".ply")
            files.push_back(entry.path());
    std::sort(files.begin(), files.end());
    if (files.empty()) throw rf::InputError(dir.string(), 0, "--mesh-dir holds no *.ply file");
    return files;
}

Options parseOptions(int argc, char** argv) {
    Options o;
    const std::vector<std::string> args(argv + 1, argv + argc);
    const auto isFlag = [](const std::string& a) { return a.rfind("--", 0) == 0; };
    for (std::size_t i = 0; i < args.size(); ++i) {
        const std::string& flag = args[i];
        const auto value = [&]() -> const std::string & {
            if (i + 1 >= args.size() || isFlag(args[i + 1]))
                throw rf::UsageError(flag + " needs a value");
            return args[++i];
        };
        const auto values = [&](std::vector<fs::path>& into) {
            into.push_back(value());
            while (i + 1 < args.size() && !isFlag(args[i + 1])) into.push_back(args[++i]);
        };
        if (flag == "--help" || flag == "-h") {
            std::fputs(kHelp, stdout);
            std::exit(0);
        } else if (flag == "--mesh") {
            values(o.meshes);
        } else if (flag == "--mesh-dir") {
            for (const fs::path& p : plyFilesIn(value())) o.meshes.push_back(p);
        } else if (flag == "--reference") {
            values(o.references);
        } else if (flag == "--translate") {
            const auto t = parseNumbers(flag, value(), 3, "X,Y,Z");
            o.translation = {t[0], t[1], t[2]};
        } else if (flag == "--box") {
            const auto b = parseNumbers(flag, value(), 6, "minx,miny,minz,maxx,maxy,maxz");
            if (!(b[0] <= b[3] && b[1] <= b[4] && b[2] <= b[5]))
                throw rf::UsageError("--box needs each minimum <= its maximum, got '" + args[i] +
                                     "'");
            o.filter.box = rf::synth::Box{{b[0], b[1], b[2]}, {b[3], b[4], b[5]}};
        } else if (flag == "--stride") {
            const std::string& text = value();
            std::size_t used = 0;
            unsigned long long n = 0;
            try {
                n = std::stoull(text, &used);
            } catch (const std::exception&) {
                used = 0;
            }
            if (used != text.size() || n < 1 || text[0] == '-')
                throw rf::UsageError("--stride must be an integer >= 1, got '" + text + "'");
            o.filter.stride = n;
        } else if (flag == "--radius") {
            const double r = parseNumbers(flag, value(), 1, "a radius in metres")[0];
            if (!(r > 0))
                throw rf::UsageError("--radius must be > 0 metres, got '" + args[i] + "'");
            o.radiusM = r;
        } else if (flag == "--json") {
            o.json = true;
        } else {
            throw rf::UsageError("unknown argument '" + flag + "' (see --help)");
        }
    }
    if (o.meshes.empty())
        throw rf::UsageError("no mesh given: use --mesh FILE.ply or --mesh-dir DIR");
    return o;
}

double mm(double metres) { return metres * 1000.0; }
double mb(std::uint64_t bytes) { return static_cast<double>(bytes) / 1e6; }

int run(const Options& o) {
    const rf::synth::Scene scene = rf::synth::Scene::makeDefault();
    rf::VertexAccuracyMeter vertexMeter(scene, o.translation);
    std::optional<rf::TriangleGrid> grid;
    if (!o.references.empty()) grid.emplace(o.radiusM, 0, o.translation);

    std::uint64_t triangles = 0, largestMeshBytes = 0;
    for (const fs::path& path : o.meshes) {
        const rf::PlyMesh mesh = rf::readPly(path);
        largestMeshBytes = std::max<std::uint64_t>(
            largestMeshBytes, mesh.vertices.size() * sizeof(mesh.vertices[0]) +
                                  mesh.faces.size() * sizeof(mesh.faces[0]));
        triangles += mesh.faces.size();
        vertexMeter.addVertices(mesh.vertices);
        if (grid) grid->addMesh(mesh, path.string());
    }
    const std::uint64_t gridBuildingBytes = grid ? grid->heldBytes() : 0;
    const std::uint64_t distanceBytes = vertexMeter.heldBytes();
    const rf::VertexAccuracy accuracy = vertexMeter.result();

    std::optional<rf::Completeness> completeness;
    std::uint64_t gridCompactBytes = 0;
    if (grid) {
        grid->finish();
        gridCompactBytes = grid->heldBytes();
        rf::CompletenessMeter meter(*grid, o.filter);
        for (const fs::path& path : o.references) meter.addReferenceScan(path);
        completeness = meter.result();
    }

    if (o.json) {
        std::printf("{\"meshes\": %zu, \"vertices\": %llu, \"triangles\": %llu, "
                    "\"mean_mm\": %.6f, \"rms_mm\": %.6f, \"p95_mm\": %.6f, \"max_mm\": %.6f",
                    o.meshes.size(), static_cast<unsigned long long>(accuracy.vertices),
                    static_cast<unsigned long long>(triangles), mm(accuracy.meanM),
                    mm(accuracy.rmsM), mm(accuracy.p95M), mm(accuracy.maxM));
        if (completeness)
            std::printf(", \"completeness\": %.6f, \"reference_points\": %llu, \"covered\": %llu, "
                        "\"radius_mm\": %.6f",
                        completeness->fraction,
                        static_cast<unsigned long long>(completeness->referencePoints),
                        static_cast<unsigned long long>(completeness->covered),
                        mm(completeness->radiusM));
        std::printf(", \"largest_mesh_mb\": %.3f, \"distances_mb\": %.3f, "
                    "\"triangle_grid_building_mb\": %.3f, \"triangle_grid_mb\": %.3f}\n",
                    mb(largestMeshBytes), mb(distanceBytes), mb(gridBuildingBytes),
                    mb(gridCompactBytes));
        return 0;
    }
    std::printf("meshes           %zu files, %llu vertices, %llu triangles\n", o.meshes.size(),
                static_cast<unsigned long long>(accuracy.vertices),
                static_cast<unsigned long long>(triangles));
    std::printf("vertex distance  mean %.3f mm  rms %.3f mm  p95 %.3f mm  max %.3f mm\n",
                mm(accuracy.meanM), mm(accuracy.rmsM), mm(accuracy.p95M), mm(accuracy.maxM));
    if (completeness)
        std::printf("completeness     %.4f (%llu of %llu reference points within %.3f mm)\n",
                    completeness->fraction,
                    static_cast<unsigned long long>(completeness->covered),
                    static_cast<unsigned long long>(completeness->referencePoints),
                    mm(completeness->radiusM));
    std::printf("memory           largest mesh %.1f MB, distances %.1f MB, triangle grid %.1f MB "
                "while building (peak adds the compacted %.1f MB)\n",
                mb(largestMeshBytes), mb(distanceBytes), mb(gridBuildingBytes),
                mb(gridCompactBytes));
    return 0;
}

} // namespace

int main(int argc, char** argv) {
    Options options;
    try {
        options = parseOptions(argc, argv);
    } catch (const rf::UsageError& e) {
        std::fprintf(stderr, "rangeflow-accuracy: %s\n", e.what());
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "rangeflow-accuracy: %s\n", e.what());
        return 1;
    }
    try {
        return run(options);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "rangeflow-accuracy: %s\n", e.what());
        return 1;
    }
}
