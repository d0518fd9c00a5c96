/// @file
/// @brief `rangeflow-accuracy`: distances from merged meshes to the synthetic temple's true
/// surface, their completeness against noiseless scans, and the topology of their welded union
/// (bench/README.md).
#include "engine/errors.h"
#include "tests/support/mesh_accuracy.h"
#include "tests/support/mesh_topology.h"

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
                scans (rangeflow synth --noise 0,0), within --radius of a mesh triangle;
  topology      (with --topology, any meshes) of the union of all meshes, vertices with equal
                coordinates welded across files: unreferenced vertices, degenerate and
                duplicate faces; boundary, manifold and non-manifold edges and inconsistently
                oriented ones; connected components by triangle count; boundary loops by edge
                count; with --grid, the boundary edges lying on a voxel face (cracks between
                voxel files, or where the surface itself ends on a face).

  --mesh FILE...        PLY meshes (repeatable; every following argument up to the next option)
  --mesh-dir DIR        every *.ply file in DIR, in name order (repeatable)
  --reference FILE...   noiseless PFM scans, world frame (repeatable, like --mesh)
  --translate X,Y,Z     the meshes' frame: mesh = world + (X,Y,Z) metres; adjust_frame with
                        identity axes and anchor A gives -A (default 0,0,0)
  --box X0,Y0,Z0,X1,Y1,Z1
                        count only reference points in this closed world-frame box
  --stride N            count every N-th reference point (after the box; default 1)
  --radius M            completeness radius in metres (default 0.01)
  --topology            add the topology report
  --grid X0,Y0,Z0,SIZE  voxel grid of the meshes' frame (origin and voxel size in metres): count
                        boundary edges with both ends within 1e-6 SIZE of one plane
                        x = X0 + k SIZE (or y, z likewise); needs --topology
  --min-triangles N     also count components of fewer than N triangles; needs --topology
  --min-diameter M      also count components whose bounding-box diagonal is below M metres;
                        needs --topology
  --json                print one JSON object instead of the table (the topology report as its
                        "topology" object)
  --help                this text

Meshes are read one at a time and freed. Memory: 4 bytes per vertex for the exact percentile,
and with --reference the triangles of every mesh in a grid (about 36 bytes per triangle plus
4 to 16 bytes per grid entry); the figures are printed. --topology keeps the welded union in
memory: about 28 bytes per welded vertex and 12 per face, plus at its peak 24 per face and 8 per
vertex while analysing. Exit 0 on success, 1 for an unreadable or malformed input, 2 for bad
usage.
)";

struct Options {
    std::vector<fs::path> meshes;
    std::vector<fs::path> references;
    Eigen::Vector3d translation = Eigen::Vector3d::Zero();
    rf::ReferenceFilter filter;
    double radiusM = 0.01;
    bool json = false;
    bool topology = false;
    rf::TopologyOptions topologyOptions;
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

std::uint64_t parseCount(const std::string& flag, const std::string& text) {
    std::size_t used = 0;
    unsigned long long n = 0;
    try {
        n = std::stoull(text, &used);
    } catch (const std::exception&) {
        used = 0;
    }
    if (used != text.size() || n < 1 || text[0] == '-')
        throw rf::UsageError(flag + " must be an integer >= 1, got '" + text + "'");
    return n;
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
            o.filter.stride = parseCount(flag, value());
        } else if (flag == "--radius") {
            const double r = parseNumbers(flag, value(), 1, "a radius in metres")[0];
            if (!(r > 0))
                throw rf::UsageError("--radius must be > 0 metres, got '" + args[i] + "'");
            o.radiusM = r;
        } else if (flag == "--topology") {
            o.topology = true;
        } else if (flag == "--grid") {
            const auto g = parseNumbers(flag, value(), 4, "X0,Y0,Z0,SIZE");
            if (!(g[3] > 0))
                throw rf::UsageError("--grid needs a voxel size > 0 metres, got '" + args[i] +
                                     "'");
            o.topologyOptions.voxelFaces = rf::VoxelFacePlanes{{g[0], g[1], g[2]}, g[3]};
        } else if (flag == "--min-triangles") {
            o.topologyOptions.minTriangles = parseCount(flag, value());
        } else if (flag == "--min-diameter") {
            const double d = parseNumbers(flag, value(), 1, "a diameter in metres")[0];
            if (!(d > 0))
                throw rf::UsageError("--min-diameter must be > 0 metres, got '" + args[i] + "'");
            o.topologyOptions.minDiameterM = d;
        } else if (flag == "--json") {
            o.json = true;
        } else {
            throw rf::UsageError("unknown argument '" + flag + "' (see --help)");
        }
    }
    if (o.meshes.empty())
        throw rf::UsageError("no mesh given: use --mesh FILE.ply or --mesh-dir DIR");
    if (!o.topology) {
        const rf::TopologyOptions& t = o.topologyOptions;
        for (const auto& [given, flag] : {std::pair{t.voxelFaces.has_value(), "--grid"},
                                          std::pair{t.minTriangles.has_value(), "--min-triangles"},
                                          std::pair{t.minDiameterM.has_value(), "--min-diameter"}})
            if (given) throw rf::UsageError(std::string(flag) + " needs --topology");
    }
    return o;
}

double mm(double metres) { return metres * 1000.0; }
double mb(std::uint64_t bytes) { return static_cast<double>(bytes) / 1e6; }
unsigned long long ull(std::uint64_t n) { return static_cast<unsigned long long>(n); }

/// The topology report as the members of a JSON object (no braces), keys as the table's rows.
void printTopologyJson(const rf::MeshTopology& t, std::uint64_t bytes) {
    std::printf("\"vertices\": %llu, \"input_vertices\": %llu, \"faces\": %llu, "
                "\"unreferenced_vertices\": %llu, \"degenerate_faces\": %llu, "
                "\"faces_with_repeated_vertex\": %llu, \"duplicate_faces\": %llu, "
                "\"edges\": %llu, \"boundary_edges\": %llu, \"manifold_edges\": %llu, "
                "\"non_manifold_edges\": %llu, \"inconsistently_oriented_edges\": %llu, "
                "\"components\": %llu, \"components_by_triangles\": {",
                ull(t.vertices), ull(t.inputVertices), ull(t.faces), ull(t.unreferencedVertices),
                ull(t.degenerateFaces), ull(t.facesWithRepeatedVertex), ull(t.duplicateFaces),
                ull(t.edges), ull(t.boundaryEdges), ull(t.manifoldEdges),
                ull(t.nonManifoldEdges), ull(t.inconsistentlyOrientedEdges), ull(t.components));
    for (std::size_t b = 0; b < t.componentsByTriangles.size(); ++b)
        std::printf("%s\"%s\": %llu", b ? ", " : "", rf::kComponentTriangleBuckets[b],
                    ull(t.componentsByTriangles[b]));
    std::printf("}");
    if (t.componentsBelowMinTriangles)
        std::printf(", \"components_below_min_triangles\": %llu",
                    ull(*t.componentsBelowMinTriangles));
    if (t.componentsBelowMinDiameter)
        std::printf(", \"components_below_min_diameter\": %llu",
                    ull(*t.componentsBelowMinDiameter));
    std::printf(", \"boundary_loops\": %llu, \"boundary_loops_by_edges\": {",
                ull(t.boundaryLoops));
    for (std::size_t b = 0; b < t.boundaryLoopsByEdges.size(); ++b)
        std::printf("%s\"%s\": %llu", b ? ", " : "", rf::kBoundaryLoopEdgeBuckets[b],
                    ull(t.boundaryLoopsByEdges[b]));
    std::printf("}, \"longest_boundary_loop_edges\": %llu, \"open_boundary_chains\": %llu, "
                "\"open_boundary_chain_edges\": %llu",
                ull(t.longestBoundaryLoopEdges), ull(t.openBoundaryChains),
                ull(t.openBoundaryChainEdges));
    if (t.boundaryEdgesOnVoxelFaces)
        std::printf(", \"boundary_edges_on_voxel_faces\": %llu",
                    ull(*t.boundaryEdgesOnVoxelFaces));
    std::printf(", \"memory_mb\": %.3f", mb(bytes));
}

void printTopologyTable(const rf::MeshTopology& t, const rf::TopologyOptions& options,
                        std::uint64_t bytes) {
    const auto row = [](const std::string& label, unsigned long long n, const std::string& note) {
        std::printf("  %-34s %12llu%s%s\n", label.c_str(), n, note.empty() ? "" : "  ",
                    note.c_str());
    };
    std::printf("topology of the welded union\n");
    row("vertices", t.vertices,
        "welded from " + std::to_string(t.inputVertices) + " in " + std::to_string(t.meshes) +
            (t.meshes == 1 ? " file" : " files"));
    row("faces", t.faces, "");
    row("unreferenced vertices", t.unreferencedVertices, "");
    row("degenerate faces", t.degenerateFaces,
        std::to_string(t.facesWithRepeatedVertex) +
            " with a repeated vertex, left out of the rows below");
    row("duplicate faces", t.duplicateFaces, "");
    row("edges", t.edges, "");
    row("  boundary (1 face)", t.boundaryEdges, "");
    row("  manifold (2 faces)", t.manifoldEdges, "");
    row("  non-manifold (3 or more faces)", t.nonManifoldEdges, "");
    row("  inconsistently oriented", t.inconsistentlyOrientedEdges, "of the manifold edges");
    row("components", t.components, "");
    for (std::size_t b = 0; b < t.componentsByTriangles.size(); ++b)
        row(std::string("  ") + rf::kComponentTriangleBuckets[b] +
                (b == 0 ? " triangle" : " triangles"),
            t.componentsByTriangles[b], "");
    if (t.componentsBelowMinTriangles)
        row("  below " + std::to_string(*options.minTriangles) + " triangles",
            *t.componentsBelowMinTriangles, "");
    if (t.componentsBelowMinDiameter) {
        char diameter[64];
        std::snprintf(diameter, sizeof diameter, "%g", *options.minDiameterM);
        row(std::string("  below ") + diameter + " m diameter", *t.componentsBelowMinDiameter,
            "bounding-box diagonal");
    }
    row("boundary loops", t.boundaryLoops, "");
    for (std::size_t b = 0; b < t.boundaryLoopsByEdges.size(); ++b)
        row(std::string("  ") + rf::kBoundaryLoopEdgeBuckets[b] + " edges",
            t.boundaryLoopsByEdges[b], "");
    row("  longest (edges)", t.longestBoundaryLoopEdges, "");
    row("open boundary chains", t.openBoundaryChains,
        std::to_string(t.openBoundaryChainEdges) + " edges, ends at non-manifold edges");
    if (t.boundaryEdgesOnVoxelFaces) {
        const rf::VoxelFacePlanes& g = *options.voxelFaces;
        char grid[160];
        std::snprintf(grid, sizeof grid, "grid origin %g,%g,%g size %g", g.origin[0], g.origin[1],
                      g.origin[2], g.size);
        row("boundary edges on voxel faces", *t.boundaryEdgesOnVoxelFaces, grid);
    }
    std::printf("  %-34s %9.1f MB  peak, welded union and analysis\n", "memory", mb(bytes));
}

int run(const Options& o) {
    const rf::synth::Scene scene = rf::synth::Scene::makeDefault();
    rf::VertexAccuracyMeter vertexMeter(scene, o.translation);
    std::optional<rf::TriangleGrid> grid;
    if (!o.references.empty()) grid.emplace(o.radiusM, 0, o.translation);

    std::optional<rf::MeshTopologyBuilder> topologyBuilder;
    if (o.topology) topologyBuilder.emplace();

    std::uint64_t triangles = 0, largestMeshBytes = 0;
    for (const fs::path& path : o.meshes) {
        const rf::PlyMesh mesh = rf::readPly(path);
        if (topologyBuilder) topologyBuilder->addMesh(mesh, path.string());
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

    std::optional<rf::MeshTopology> topology;
    std::uint64_t topologyBytes = 0;
    if (topologyBuilder) {
        topology = topologyBuilder->result(o.topologyOptions);
        topologyBytes = topologyBuilder->heldBytes() + topology->analysisBytes;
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
                    "\"triangle_grid_building_mb\": %.3f, \"triangle_grid_mb\": %.3f",
                    mb(largestMeshBytes), mb(distanceBytes), mb(gridBuildingBytes),
                    mb(gridCompactBytes));
        if (topology) {
            std::printf(", \"topology\": {");
            printTopologyJson(*topology, topologyBytes);
            std::printf("}");
        }
        std::printf("}\n");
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
    if (topology) printTopologyTable(*topology, o.topologyOptions, topologyBytes);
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
