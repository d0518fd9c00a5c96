/// @file
/// @brief `rangeflow-simplify`: the two measurements of the decimation comparison (issue 12,
/// bench/decimate-compare.sh): `whole` simplifies a welded mesh with one meshopt_simplify call,
/// nothing locked, as the baseline for decimate's per-voxel levels; `distance` measures how far
/// one mesh lies from another's surface (bench/README.md).
#include "bench/area_samples.h"
#include "bench/nearest_triangle_grid.h"
#include "bench/peak_rss.h"
#include "bench/whole_mesh_simplify.h"
#include "engine/errors.h"
#include "operators/formats/ply_format.h"
#include "operators/mesh/simplify_voxel_mesh.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

constexpr const char* kHelp =
    R"(usage: rangeflow-simplify whole --in FULL.ply --ratio R [--max-error M] --out OUT.ply
                                [--json]
       rangeflow-simplify distance --mesh A.ply --to B.ply [--samples N] [--seed S]
                                   [--json]

The two measurements of the decimation comparison (bench/decimate-compare.sh): decimate's
per-voxel levels, borders locked, against one simplification of the whole welded mesh.
`rangeflow-simplify whole --help` and `rangeflow-simplify distance --help` tell more.
Exit 0 on success, 1 for an unreadable or malformed input or a failed write, 2 for bad usage.
)";

constexpr const char* kWholeHelp =
    R"(usage: rangeflow-simplify whole --in FULL.ply --ratio R [--max-error M] --out OUT.ply
                                [--json]

Simplifies the whole mesh of FULL.ply (e.g. parthenon.yaml's merged.ply) with one
meshopt_simplify call (meshoptimizer 0.18), no option set, so that nothing is locked: borders
may slide along themselves, and no voxel seam or block cut holds vertices in place as in
decimate. Then drops the vertices no face uses and writes OUT.ply (binary little-endian, x y z
only, like stitch's files).

  --in FILE       the welded mesh to simplify (PLY, as rangeflow writes them)
  --ratio R       target share of its faces, in (0, 1]: floor(R x faces) faces, as decimate
                  targets each voxel's block
  --max-error M   error limit in metres (default 0.01, decimate's max_error), handed to
                  meshoptimizer as decimate does: M / meshopt_simplifyScale (the mesh's extent),
                  and the achieved error multiplied back; the call stops short of the target
                  where it would pass M. decimate's levels share max_error with the full level
                  (its full_error pass comes first); here FULL.ply is the full level itself
  --out FILE      where to write the result
  --json          print one JSON object instead of the lines

Prints faces and vertices in and out, the error limit and meshoptimizer's achieved error (m),
the wall seconds of the meshopt_simplify call alone, and the process's peak resident set
(getrusage) after reading the input and at the end, next to meshoptimizer's own need as
decimate estimates it (meshoptSimplifyBytes). Memory: the mesh as read (12 bytes per vertex and
per face; while reading, the file's bytes besides) plus meshoptimizer's state (about 96 bytes
per vertex and 80 per face); the indices are simplified in place. Run it under
../shared/tools/memcap --limit 1G to see what a 1 GB machine does.
)";

constexpr const char* kDistanceHelp =
    R"(usage: rangeflow-simplify distance --mesh A.ply --to B.ply [--samples N] [--seed S]
                                   [--json]

One-sided distance from mesh A to the surface of mesh B: from every vertex of A and from N
points spread over A's triangles by area (a fixed pseudo-random sequence, the same on every
machine for the same A and seed), the exact distance to the nearest point of B's triangles.
For a decimated A and its full mesh B the samples are what counts: a decimated mesh keeps a
subset of the full mesh's vertices, so its vertices lie on B, and it departs from B inside its
triangles. Swap the meshes for the other side (detail of B that A lost).

  --mesh FILE     A, the mesh measured
  --to FILE       B, the surface measured to
  --samples N     points sampled on A's triangles (default 1000000; 0 = vertices only)
  --seed S        seed of the sample sequence (default 12)
  --json          print one JSON object instead of the lines

Prints, for A's vertices, the samples and both together: count, mean, RMS, 95th percentile
(nearest rank, exact) and maximum, in mm; B's grid; the seconds taken; the peak resident set.
The search: B's triangles in a uniform grid of cells twice B's mean edge length, each triangle
listed in every cell its bounding box touches; a query visits growing shells of cells around
its own until no unvisited cell can be nearer than the nearest triangle found, so every
distance is exact (double precision). Memory: both meshes, 12 bytes per vertex and per face;
8 per face of A (areas); 4 per point measured (the exact percentile); B's grid, about 16 bytes
per triangle and 16 per occupied cell, and 16 per grid entry while building it.
)";

double parseNumber(const std::string& flag, const std::string& text, const char* what) {
    std::size_t used = 0;
    double v = 0;
    try {
        v = std::stod(text, &used);
    } catch (const std::exception&) {
        used = 0;
    }
    if (text.empty() || used != text.size() || !std::isfinite(v))
        throw rf::UsageError(flag + " takes " + what + " (a finite number), got '" + text + "'");
    return v;
}

std::uint64_t parseCount(const std::string& flag, const std::string& text) {
    std::size_t used = 0;
    unsigned long long n = 0;
    try {
        n = std::stoull(text, &used);
    } catch (const std::exception&) {
        used = 0;
    }
    if (text.empty() || used != text.size() || text[0] == '-' || text[0] == '+')
        throw rf::UsageError(flag + " must be an integer >= 0, got '" + text + "'");
    return n;
}

/// Flags and their values, after the subcommand; `help` is printed for --help.
class Arguments {
public:
    Arguments(int argc, char** argv, const char* help)
        : mArgs(argv + 2, argv + argc), mHelp(help) {}

    bool done() const { return mNext >= mArgs.size(); }
    /// The next flag; --help prints the subcommand's help and exits.
    std::string flag() {
        const std::string& f = mArgs[mNext++];
        if (f == "--help" || f == "-h") {
            std::fputs(mHelp, stdout);
            std::exit(0);
        }
        return f;
    }
    std::string value(const std::string& flag) {
        if (mNext >= mArgs.size() || mArgs[mNext].rfind("--", 0) == 0)
            throw rf::UsageError(flag + " needs a value");
        return mArgs[mNext++];
    }

private:
    std::vector<std::string> mArgs;
    const char* mHelp;
    std::size_t mNext = 0;
};

double mm(double metres) { return metres * 1000.0; }
double mib(std::uint64_t bytes) { return static_cast<double>(bytes) / (1024.0 * 1024.0); }
unsigned long long ull(std::uint64_t n) { return static_cast<unsigned long long>(n); }

template <typename Clock>
double secondsSince(typename Clock::time_point start) {
    return std::chrono::duration<double>(Clock::now() - start).count();
}

// --- whole ----------------------------------------------------------------------------------

struct WholeOptions {
    fs::path in, out;
    double ratio = 0;
    double maxErrorM = 0.01;
    bool json = false;
};

WholeOptions parseWhole(int argc, char** argv) {
    WholeOptions o;
    Arguments args(argc, argv, kWholeHelp);
    bool hasRatio = false;
    while (!args.done()) {
        const std::string flag = args.flag();
        if (flag == "--in") {
            o.in = args.value(flag);
        } else if (flag == "--out") {
            o.out = args.value(flag);
        } else if (flag == "--ratio") {
            o.ratio = parseNumber(flag, args.value(flag), "a share of the faces");
            if (!(o.ratio > 0 && o.ratio <= 1))
                throw rf::UsageError("--ratio must be in (0, 1], got " + std::to_string(o.ratio));
            hasRatio = true;
        } else if (flag == "--max-error") {
            o.maxErrorM = parseNumber(flag, args.value(flag), "metres");
            if (!(o.maxErrorM >= 0))
                throw rf::UsageError("--max-error must be >= 0 metres");
        } else if (flag == "--json") {
            o.json = true;
        } else {
            throw rf::UsageError("whole: unknown argument '" + flag + "' (see whole --help)");
        }
    }
    if (o.in.empty()) throw rf::UsageError("whole needs --in FULL.ply");
    if (o.out.empty()) throw rf::UsageError("whole needs --out OUT.ply");
    if (!hasRatio) throw rf::UsageError("whole needs --ratio R");
    return o;
}

int runWhole(const WholeOptions& o) {
    rf::PlyMesh mesh = rf::readPly(o.in);
    if (mesh.faces.empty())
        throw rf::InputError(o.in.string(), 0, "has no faces to simplify");
    const std::uint64_t readRss = rf::peakRssBytes();
    const std::uint64_t meshoptBytes =
        rf::meshoptSimplifyBytes(mesh.vertices.size(), mesh.faces.size());
    const rf::WholeMeshSimplification s = rf::simplifyWholeMesh(mesh, o.ratio, o.maxErrorM);
    const std::uint64_t simplifiedRss = rf::peakRssBytes();

    rf::PlyWriter writer(o.out, rf::PlyEncoding::BinaryLittleEndian);
    writer.addVertices(mesh.vertices);
    writer.addFaces(mesh.faces);
    writer.commit();
    const std::uint64_t peakRss = rf::peakRssBytes();

    const double achieved =
        static_cast<double>(s.faces) / static_cast<double>(s.inputFaces);
    if (o.json) {
        std::printf("{\"input_vertices\": %llu, \"input_faces\": %llu, \"ratio\": %.9g, "
                    "\"target_faces\": %llu, \"vertices\": %llu, \"faces\": %llu, "
                    "\"achieved_ratio\": %.9g, \"scale_m\": %.9g, \"max_error_m\": %.9g, "
                    "\"error_m\": %.9g, \"simplify_seconds\": %.6f, "
                    "\"meshopt_estimate_mib\": %.3f, \"peak_rss_after_read_mib\": %.3f, "
                    "\"peak_rss_after_simplify_mib\": %.3f, \"peak_rss_mib\": %.3f}\n",
                    ull(s.inputVertices), ull(s.inputFaces), o.ratio, ull(s.targetFaces),
                    ull(s.vertices), ull(s.faces), achieved, s.scaleM, s.errorLimitM, s.errorM,
                    s.seconds, mib(meshoptBytes), mib(readRss), mib(simplifiedRss),
                    mib(peakRss));
        return 0;
    }
    std::printf("input        %s: %llu vertices, %llu faces\n", o.in.string().c_str(),
                ull(s.inputVertices), ull(s.inputFaces));
    std::printf("target       ratio %.6g: %llu faces, error at most %.6g m (%.6g relative to "
                "the extent %.6g m)\n",
                o.ratio, ull(s.targetFaces), s.errorLimitM,
                s.scaleM > 0 ? s.errorLimitM / s.scaleM : 0.0, s.scaleM);
    std::printf("output       %s: %llu vertices, %llu faces (ratio %.4f)\n",
                o.out.string().c_str(), ull(s.vertices), ull(s.faces), achieved);
    std::printf("error        %.6g m (meshoptimizer's estimate)\n", s.errorM);
    std::printf("time         %.3f s (the meshopt_simplify call)\n", s.seconds);
    std::printf("peak RSS     %.1f MiB (after reading %.1f MiB, after simplifying %.1f MiB; "
                "meshoptimizer's state estimated at %.1f MiB)\n",
                mib(peakRss), mib(readRss), mib(simplifiedRss), mib(meshoptBytes));
    return 0;
}

// --- distance -------------------------------------------------------------------------------

struct DistanceOptions {
    fs::path mesh, to;
    std::uint64_t samples = 1'000'000;
    std::uint64_t seed = 12;
    bool json = false;
};

DistanceOptions parseDistance(int argc, char** argv) {
    DistanceOptions o;
    Arguments args(argc, argv, kDistanceHelp);
    while (!args.done()) {
        const std::string flag = args.flag();
        if (flag == "--mesh") {
            o.mesh = args.value(flag);
        } else if (flag == "--to") {
            o.to = args.value(flag);
        } else if (flag == "--samples") {
            o.samples = parseCount(flag, args.value(flag));
        } else if (flag == "--seed") {
            o.seed = parseCount(flag, args.value(flag));
        } else if (flag == "--json") {
            o.json = true;
        } else {
            throw rf::UsageError("distance: unknown argument '" + flag +
                                 "' (see distance --help)");
        }
    }
    if (o.mesh.empty()) throw rf::UsageError("distance needs --mesh A.ply");
    if (o.to.empty()) throw rf::UsageError("distance needs --to B.ply");
    return o;
}

/// Statistics of a set of distances; all zero for an empty set.
struct DistanceSummary {
    std::uint64_t count = 0;
    double meanM = 0, rmsM = 0;
    double p95M = 0;  ///< nearest rank: the ceil(0.95 n)-th smallest
    double maxM = 0;
};

/// Distances as they are measured: sums in double, each kept as a float for the percentile.
class DistanceSet {
public:
    void add(double d) {
        mSum += d;
        mSumSquares += d * d;
        mMax = std::max(mMax, d);
        mDistances.push_back(static_cast<float>(d));
    }
    void add(const DistanceSet& other) {
        mSum += other.mSum;
        mSumSquares += other.mSumSquares;
        mMax = std::max(mMax, other.mMax);
        mDistances.insert(mDistances.end(), other.mDistances.begin(), other.mDistances.end());
    }
    DistanceSummary summary() {
        DistanceSummary s;
        s.count = mDistances.size();
        if (s.count == 0) return s;
        const double n = static_cast<double>(s.count);
        s.meanM = mSum / n;
        s.rmsM = std::sqrt(mSumSquares / n);
        s.maxM = mMax;
        const auto rank = static_cast<std::size_t>(std::ceil(0.95 * n)) - 1;
        std::nth_element(mDistances.begin(), mDistances.begin() + static_cast<std::ptrdiff_t>(rank),
                         mDistances.end());
        s.p95M = mDistances[rank];
        return s;
    }

private:
    std::vector<float> mDistances;
    double mSum = 0, mSumSquares = 0, mMax = 0;
};

int runDistance(const DistanceOptions& o) {
    const auto start = std::chrono::steady_clock::now();
    const rf::PlyMesh mesh = rf::readPly(o.mesh);
    if (mesh.vertices.empty()) throw rf::InputError(o.mesh.string(), 0, "has no vertices");
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v)
        for (float c : mesh.vertices[v])
            if (!std::isfinite(c))
                throw rf::InputError(o.mesh.string(), 0,
                                     "vertex " + std::to_string(v) + " is not finite");
    rf::PlyMesh target = rf::readPly(o.to);
    const std::uint64_t targetVertices = target.vertices.size();
    rf::NearestTriangleGrid grid(std::move(target), o.to.string());
    const double buildSeconds = secondsSince<std::chrono::steady_clock>(start);

    DistanceSet vertices, samples;
    for (const auto& v : mesh.vertices) vertices.add(grid.distanceTo({v[0], v[1], v[2]}));
    rf::AreaSampler sampler(mesh, o.seed);
    const bool canSample = sampler.totalAreaM2() > 0;
    if (canSample)
        for (std::uint64_t k = 0; k < o.samples; ++k) samples.add(grid.distanceTo(sampler.next()));
    DistanceSet all;
    all.add(vertices);
    all.add(samples);
    const DistanceSummary byVertex = vertices.summary(), bySample = samples.summary(),
                          overall = all.summary();
    const double seconds = secondsSince<std::chrono::steady_clock>(start);
    const std::uint64_t peakRss = rf::peakRssBytes();

    if (o.json) {
        const auto object = [](const char* name, const DistanceSummary& s) {
            std::printf("\"%s\": {\"count\": %llu, \"mean_mm\": %.9g, \"rms_mm\": %.9g, "
                        "\"p95_mm\": %.9g, \"max_mm\": %.9g}, ",
                        name, ull(s.count), mm(s.meanM), mm(s.rmsM), mm(s.p95M), mm(s.maxM));
        };
        std::printf("{\"mesh_vertices\": %llu, \"mesh_faces\": %llu, \"mesh_area_m2\": %.9g, "
                    "\"to_vertices\": %llu, \"to_faces\": %llu, ",
                    ull(mesh.vertices.size()), ull(mesh.faces.size()), sampler.totalAreaM2(),
                    ull(targetVertices), ull(grid.triangles()));
        object("vertices", byVertex);
        object("samples", bySample);
        object("all", overall);
        std::printf("\"grid_cell_m\": %.9g, \"grid_cells\": %llu, \"grid_entries\": %llu, "
                    "\"grid_mib\": %.3f, \"seconds\": %.3f, \"peak_rss_mib\": %.3f}\n",
                    grid.cellSizeM(), ull(grid.occupiedCells()), ull(grid.entries()),
                    mib(grid.heldBytes()), seconds, mib(peakRss));
        return 0;
    }
    std::printf("mesh       %s: %llu vertices, %llu faces, %.6g m2\n", o.mesh.string().c_str(),
                ull(mesh.vertices.size()), ull(mesh.faces.size()), sampler.totalAreaM2());
    std::printf("to         %s: %llu vertices, %llu faces\n", o.to.string().c_str(),
                ull(targetVertices), ull(grid.triangles()));
    const auto row = [](const char* label, const DistanceSummary& s) {
        std::printf("%-10s %10llu points  mean %.4f mm  rms %.4f mm  p95 %.4f mm  max %.4f mm\n",
                    label, ull(s.count), mm(s.meanM), mm(s.rmsM), mm(s.p95M), mm(s.maxM));
    };
    row("vertices", byVertex);
    row("samples", bySample);
    if (!canSample && o.samples > 0)
        std::printf("           (no samples: the mesh's triangles have no area)\n");
    row("all", overall);
    std::printf("grid       cells of %.4g m: %llu occupied, %llu entries, %.1f MiB (built in "
                "%.2f s)\n",
                grid.cellSizeM(), ull(grid.occupiedCells()), ull(grid.entries()),
                mib(grid.heldBytes()), buildSeconds);
    std::printf("time       %.2f s\n", seconds);
    std::printf("peak RSS   %.1f MiB\n", mib(peakRss));
    return 0;
}

} // namespace

int main(int argc, char** argv) {
    const std::string command = argc > 1 ? argv[1] : "";
    try {
        if (command == "--help" || command == "-h") {
            std::fputs(kHelp, stdout);
            return 0;
        }
        if (command == "whole") return runWhole(parseWhole(argc, argv));
        if (command == "distance") return runDistance(parseDistance(argc, argv));
        throw rf::UsageError(command.empty()
                                 ? "no subcommand: use 'whole' or 'distance' (see --help)"
                                 : "unknown subcommand '" + command +
                                       "': use 'whole' or 'distance' (see --help)");
    } catch (const rf::UsageError& e) {
        std::fprintf(stderr, "rangeflow-simplify: %s\n", e.what());
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "rangeflow-simplify: %s\n", e.what());
        return 1;
    }
}
