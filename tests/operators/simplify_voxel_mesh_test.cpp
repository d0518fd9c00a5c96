/// @file
/// @brief simplifyVoxelMesh on a wavy height field: levels shrink to their targets within the
/// error bound, borders and seams stay bit for bit, blocks weld inside the mesh, a mesh without
/// simplification passes through unchanged, seams off the border are refused, and
/// meshoptimizer's own allocations stay within the bound the operator declares.
#include "operators/mesh/simplify_voxel_mesh.h"

#include "engine/errors.h"

#include <catch2/catch.hpp>
#include <meshoptimizer.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <map>
#include <new>
#include <set>

namespace {

using namespace rf;

/// A height field over an n × n grid of cells of `step` m, two triangles per cell: flat for
/// x < 0.3 m, waves beyond. The vertices on its last column are seams (keyed by their row, as if
/// a neighbour voxel began there), the rest of the outer border is open terrain.
VoxelMesh wavyGrid(int n, double step) {
    VoxelMesh mesh;
    const auto at = [n](int i, int j) { return static_cast<std::uint32_t>(j * (n + 1) + i); };
    for (int j = 0; j <= n; ++j)
        for (int i = 0; i <= n; ++i) {
            const double x = i * step, y = j * step;
            const double z = x < 0.3 ? 0.0 : 0.03 * std::sin(12 * (x - 0.3)) * std::cos(10 * y);
            mesh.vertices.push_back(
                {static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)});
        }
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
            mesh.faces.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
            mesh.faces.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
        }
    for (int j = 0; j <= n; ++j) mesh.seams.push_back({at(n, j), 1000u + static_cast<unsigned>(j)});
    return mesh;
}

/// The same mesh with its vertices numbered in order of first use, as merge numbers them.
VoxelMesh inFirstUseOrder(const VoxelMesh& mesh) {
    VoxelMesh out;
    std::vector<std::uint32_t> renumbered(mesh.vertices.size(), ~0u);
    for (auto face : mesh.faces) {
        for (std::uint32_t& v : face) {
            if (renumbered[v] == ~0u) {
                renumbered[v] = static_cast<std::uint32_t>(out.vertices.size());
                out.vertices.push_back(mesh.vertices[v]);
            }
            v = renumbered[v];
        }
        out.faces.push_back(face);
    }
    for (const SeamVertex& s : mesh.seams) out.seams.push_back({renumbered[s.vertex], s.key});
    std::sort(out.seams.begin(), out.seams.end(),
              [](const SeamVertex& a, const SeamVertex& b) { return a.vertex < b.vertex; });
    return out;
}

std::vector<MeshLevel> levelsOf(const VoxelMesh& mesh, const SimplifySettings& settings,
                                SimplifyReport* report = nullptr) {
    std::vector<MeshLevel> levels;
    const SimplifyReport r =
        simplifyVoxelMesh(mesh, settings, [&](const MeshLevel& level) { levels.push_back(level); });
    if (report) *report = r;
    return levels;
}

/// Directed edges with no reverse edge, by their end positions.
std::set<std::pair<std::array<float, 3>, std::array<float, 3>>> borderEdges(const VoxelMesh& m) {
    std::set<std::pair<std::uint32_t, std::uint32_t>> directed;
    for (const auto& f : m.faces)
        for (int e = 0; e < 3; ++e) directed.insert({f[e], f[(e + 1) % 3]});
    std::set<std::pair<std::array<float, 3>, std::array<float, 3>>> border;
    for (const auto& [a, b] : directed)
        if (!directed.count({b, a})) border.insert({m.vertices[a], m.vertices[b]});
    return border;
}

/// The border edges with an end at a seam vertex: what a neighbour welds to, kept in every level.
std::set<std::pair<std::array<float, 3>, std::array<float, 3>>> seamBorder(const VoxelMesh& m) {
    std::set<std::array<float, 3>> seams;
    for (const SeamVertex& s : m.seams) seams.insert(m.vertices[s.vertex]);
    std::set<std::pair<std::array<float, 3>, std::array<float, 3>>> out;
    for (const auto& edge : borderEdges(m))
        if (seams.count(edge.first) || seams.count(edge.second)) out.insert(edge);
    return out;
}

/// Whether every border edge of `m` lies on the outline of wavyGrid(n, step): the open terrain
/// border may simplify along itself, but no hole opens inside.
bool isBorderOnOutline(const VoxelMesh& m, int n, double step) {
    const float far = static_cast<float>(n * step);
    const auto onOutline = [&](const std::array<float, 3>& p) {
        return p[0] == 0 || p[1] == 0 || std::abs(p[0] - far) < 1e-6f || std::abs(p[1] - far) < 1e-6f;
    };
    for (const auto& [a, b] : borderEdges(m))
        if (!onOutline(a) || !onOutline(b)) return false;
    return true;
}

std::map<std::uint64_t, std::array<float, 3>> seamPositions(const VoxelMesh& m) {
    std::map<std::uint64_t, std::array<float, 3>> out;
    for (const SeamVertex& s : m.seams) out[s.key] = m.vertices[s.vertex];
    return out;
}

// meshoptimizer's allocations, counted (meshopt_setAllocator is process-wide: tests only).
std::atomic<std::size_t> gLiveBytes{0}, gPeakBytes{0};
void* countingAllocate(std::size_t bytes) {
    auto* block = static_cast<std::size_t*>(std::malloc(bytes + sizeof(std::size_t)));
    if (!block) throw std::bad_alloc();
    *block = bytes;
    const std::size_t live = gLiveBytes += bytes;
    std::size_t peak = gPeakBytes;
    while (live > peak && !gPeakBytes.compare_exchange_weak(peak, live)) {
    }
    return block + 1;
}
void countingDeallocate(void* pointer) {
    if (!pointer) return;
    auto* block = static_cast<std::size_t*>(pointer) - 1;
    gLiveBytes -= *block;
    std::free(block);
}
void* defaultAllocate(std::size_t bytes) { return ::operator new(bytes); }
void defaultDeallocate(void* pointer) { ::operator delete(pointer); }

} // namespace

TEST_CASE("simplifyVoxelMesh: each level has at most its share of the full level's faces, made "
          "from the one before, within max_error, with every seam vertex and its border edges "
          "kept and no hole opened",
          "[operators][simplify_voxel_mesh]") {
    const VoxelMesh mesh = wavyGrid(120, 0.01);
    SimplifySettings settings;
    settings.fullErrorM = 0.00002;
    settings.maxErrorM = 0.01;
    SimplifyReport report;
    const auto levels = levelsOf(mesh, settings, &report);
    CHECK(report.blocks == 1);
    REQUIRE(levels.size() == 4);
    const std::size_t fullFaces = levels[0].mesh.faces.size();
    CHECK(levels[0].inputFaces == mesh.faces.size());
    CHECK(double(fullFaces) < 0.9 * double(mesh.faces.size()));  // the flat part
    CHECK(double(fullFaces) > 0.5 * double(mesh.faces.size()));  // the waves
    CHECK(levels[0].errorM <= settings.fullErrorM);
    const auto border = seamBorder(mesh);
    for (std::size_t k = 0; k < levels.size(); ++k) {
        INFO("level " << k << ": " << levels[k].mesh.faces.size() << " faces, error "
                      << levels[k].errorM);
        CHECK(levels[k].index == k);
        CHECK(levels[k].errorM <= settings.maxErrorM);
        CHECK(seamBorder(levels[k].mesh) == border);
        CHECK(isBorderOnOutline(levels[k].mesh, 120, 0.01));
        CHECK(seamPositions(levels[k].mesh) == seamPositions(mesh));
        if (k == 0) continue;
        CHECK(levels[k].inputFaces == levels[k - 1].mesh.faces.size());
        CHECK(levels[k].errorM >= levels[k - 1].errorM);  // errors add up along the chain
        const double target = settings.ratios[k - 1] * double(fullFaces);
        CHECK(double(levels[k].mesh.faces.size()) <= target);
        CHECK(double(levels[k].mesh.faces.size()) > 0.8 * target);
    }
}

TEST_CASE("simplifyVoxelMesh simplifies a mesh that folds already, as merged meshes do where "
          "surfaces touch, and adds no fold of its own",
          "[operators][simplify_voxel_mesh]") {
    VoxelMesh mesh = wavyGrid(120, 0.01);
    // Two faces on one triangle, and so two half-edges used twice, in the middle of the waves.
    const std::size_t doubled = 2 * (60 * 120 + 60);
    mesh.faces.push_back(mesh.faces[doubled]);
    SimplifySettings settings;
    settings.fullErrorM = 0.00002;
    settings.maxErrorM = 0.01;
    SimplifyReport report;
    const auto levels = levelsOf(mesh, settings, &report);
    REQUIRE(levels.size() == 4);
    CHECK(report.unsimplifiedBlocks == 0);
    const std::size_t fullFaces = levels[0].mesh.faces.size();
    CHECK(double(fullFaces) < 0.9 * double(mesh.faces.size()));
    for (std::size_t k = 1; k < levels.size(); ++k) {
        INFO("level " << k);
        CHECK(double(levels[k].mesh.faces.size()) <= settings.ratios[k - 1] * double(fullFaces));
        // No half-edge is used more than twice: at most the one fold the input had.
        std::map<std::pair<std::uint32_t, std::uint32_t>, int> uses;
        for (const auto& f : levels[k].mesh.faces)
            for (int e = 0; e < 3; ++e) ++uses[{f[e], f[(e + 1) % 3]}];
        std::size_t folded = 0;
        for (const auto& [edge, count] : uses) {
            CHECK(count <= 2);
            folded += count > 1 ? 1 : 0;
        }
        CHECK(folded <= 3);
    }
}

TEST_CASE("simplifyVoxelMesh stops a level short of its share where max_error would be passed",
          "[operators][simplify_voxel_mesh]") {
    const VoxelMesh mesh = wavyGrid(120, 0.01);
    SimplifySettings settings;
    settings.fullErrorM = 0;
    settings.maxErrorM = 0.0002;
    settings.ratios = {0.02};
    const auto levels = levelsOf(mesh, settings);
    REQUIRE(levels.size() == 2);
    CHECK(levels[1].errorM <= settings.maxErrorM);
    CHECK(double(levels[1].mesh.faces.size()) > 0.02 * double(mesh.faces.size()));
}

TEST_CASE("simplifyVoxelMesh with full_error 0 passes a mesh numbered in order of first use "
          "through as it is",
          "[operators][simplify_voxel_mesh]") {
    const VoxelMesh mesh = inFirstUseOrder(wavyGrid(20, 0.01));
    SimplifySettings settings;
    settings.fullErrorM = 0;
    settings.ratios = {};
    const auto levels = levelsOf(mesh, settings);
    REQUIRE(levels.size() == 1);
    CHECK(levels[0].mesh.vertices == mesh.vertices);
    CHECK(levels[0].mesh.faces == mesh.faces);
    CHECK(levels[0].mesh.seams == mesh.seams);
    CHECK(levels[0].errorM == 0);
}

TEST_CASE("simplifyVoxelMesh in blocks: the blocks share their cut vertices, so every level is "
          "as closed inside as the mesh, and the result is the same every time",
          "[operators][simplify_voxel_mesh]") {
    const VoxelMesh mesh = wavyGrid(120, 0.01);
    SimplifySettings settings;
    settings.fullErrorM = 0.00002;
    settings.blockFaces = 4000;
    SimplifyReport report;
    const auto levels = levelsOf(mesh, settings, &report);
    CHECK(report.blocks == 8);  // 28,800 faces halved three times
    const auto border = seamBorder(mesh);
    REQUIRE(levels.size() == 4);
    for (const auto& level : levels) {
        INFO("level " << level.index << ": " << level.mesh.faces.size() << " faces");
        CHECK(seamBorder(level.mesh) == border);
        CHECK(isBorderOnOutline(level.mesh, 120, 0.01));
        CHECK(seamPositions(level.mesh) == seamPositions(mesh));
        std::set<std::array<float, 3>> positions(level.mesh.vertices.begin(),
                                                 level.mesh.vertices.end());
        CHECK(positions.size() == level.mesh.vertices.size());  // no cut vertex twice
    }
    const double target = 0.05 * double(levels[0].mesh.faces.size());
    // The cuts are locked like borders: blocks this small keep many of their vertices.
    CHECK(double(levels[3].mesh.faces.size()) < 2 * target);

    const auto again = levelsOf(mesh, settings);
    for (std::size_t k = 0; k < levels.size(); ++k) {
        CHECK(again[k].mesh.vertices == levels[k].mesh.vertices);
        CHECK(again[k].mesh.faces == levels[k].mesh.faces);
        CHECK(again[k].errorM == levels[k].errorM);
    }
}

/// A flat grid of n × n cells of `step` m at x0 ≤ x, in the plane z = 0, appended to `mesh`.
void appendFlatGrid(VoxelMesh& mesh, int n, double step, double x0) {
    const auto first = static_cast<std::uint32_t>(mesh.vertices.size());
    const auto at = [&](int i, int j) { return first + static_cast<std::uint32_t>(j * (n + 1) + i); };
    for (int j = 0; j <= n; ++j)
        for (int i = 0; i <= n; ++i)
            mesh.vertices.push_back({static_cast<float>(x0 + i * step), static_cast<float>(j * step), 0});
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
            mesh.faces.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
            mesh.faces.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
        }
}

/// A cone of `sides` faces around apex vertex 0 (at the origin), opening towards x = `side`:
/// every edge at the apex has two faces, so the apex is inside the cone's fan.
void appendCone(VoxelMesh& mesh, int sides, float side) {
    const auto first = static_cast<std::uint32_t>(mesh.vertices.size());
    for (int k = 0; k < sides; ++k) {
        const double a = 2 * 3.14159265358979 * k / sides;
        mesh.vertices.push_back({side, static_cast<float>(0.5 * std::cos(a)), static_cast<float>(0.5 * std::sin(a))});
    }
    for (int k = 0; k < sides; ++k) {
        const std::uint32_t rim = first + static_cast<std::uint32_t>(k);
        const std::uint32_t next = first + static_cast<std::uint32_t>((k + 1) % sides);
        mesh.faces.push_back(side < 0 ? std::array{0u, rim, next} : std::array{0u, next, rim});
    }
}

TEST_CASE("simplifyVoxelMesh in blocks keeps a vertex where two closed fans meet, when the "
          "median cut puts one fan in each block (it moves one fan to the other block)",
          "[operators][simplify_voxel_mesh]") {
    // Two cones joined at their apex (a bowtie, as where two filled holes touched), each beside a
    // flat grid: the median cut along x gives each block one cone, whose apex is inside its fan
    // there, so neither block could lock it.
    VoxelMesh mesh;
    mesh.vertices.push_back({0, 0, 0});
    appendFlatGrid(mesh, 6, 1.0 / 6, -3.0);
    appendCone(mesh, 8, -1.0f);
    appendFlatGrid(mesh, 6, 1.0 / 6, 2.0);
    appendCone(mesh, 8, 1.0f);
    REQUIRE(mesh.faces.size() == 160);
    SimplifySettings settings;
    settings.blockFaces = 100;
    SimplifyReport report;
    std::vector<MeshLevel> levels;
    REQUIRE_NOTHROW(report = simplifyVoxelMesh(mesh, settings,
                                               [&](const MeshLevel& level) { levels.push_back(level); }));
    CHECK(report.blocks == 2);
    REQUIRE(levels.size() == 4);
    for (const auto& level : levels) {
        INFO("level " << level.index);
        const std::array<float, 3> apex{0, 0, 0};
        const auto uses = std::count_if(level.mesh.faces.begin(), level.mesh.faces.end(), [&](const auto& f) {
            return std::any_of(f.begin(), f.end(), [&](std::uint32_t v) { return level.mesh.vertices[v] == apex; });
        });
        CHECK(uses >= 6);  // both cones still meet at the apex, in place
    }
}

TEST_CASE("simplifyVoxelMesh refuses a seam vertex that is not on the mesh's border, which "
          "meshoptimizer 0.18 could not keep in place",
          "[operators][simplify_voxel_mesh]") {
    VoxelMesh mesh = wavyGrid(4, 0.01);
    mesh.seams.push_back({12, 77});  // the grid's centre vertex, (2, 2)
    std::sort(mesh.seams.begin(), mesh.seams.end(),
              [](const SeamVertex& a, const SeamVertex& b) { return a.vertex < b.vertex; });
    CHECK_THROWS_MATCHES(
        simplifyVoxelMesh(mesh, SimplifySettings{}, [](const MeshLevel&) {}), RuntimeError,
        Catch::Matchers::Message("seam vertex 12 (lattice edge key 77) is not on the border of "
                                 "its mesh; meshoptimizer 0.18 keeps only border vertices in "
                                 "place, so simplifying would move it and crack the seam"));
}

TEST_CASE("simplifyVoxelMesh refuses a face naming a vertex the mesh does not have",
          "[operators][simplify_voxel_mesh]") {
    VoxelMesh mesh = wavyGrid(2, 0.01);
    mesh.faces.push_back({0, 1, 9});
    CHECK_THROWS_WITH(simplifyVoxelMesh(mesh, SimplifySettings{}, [](const MeshLevel&) {}),
                      "face 8 names vertex 9 but the mesh has 9 vertices");
}

TEST_CASE("meshopt_simplify's own allocations stay within meshoptSimplifyBytes, which "
          "simplifyWorkingBytes counts per block",
          "[operators][simplify_voxel_mesh]") {
    const VoxelMesh mesh = wavyGrid(200, 0.01);
    std::vector<unsigned> indices, destination(3 * mesh.faces.size());
    for (const auto& f : mesh.faces) indices.insert(indices.end(), f.begin(), f.end());
    gLiveBytes = 0;
    gPeakBytes = 0;
    meshopt_setAllocator(countingAllocate, countingDeallocate);
    float error = 0;
    const float target = GENERATE(0.0f, 0.01f);
    meshopt_simplify(destination.data(), indices.data(), indices.size(), mesh.vertices[0].data(),
                     mesh.vertices.size(), sizeof(mesh.vertices[0]),
                     target > 0 ? 0 : indices.size() / 20, target > 0 ? target : 1.0f,
                     meshopt_SimplifyLockBorder, &error);
    meshopt_setAllocator(defaultAllocate, defaultDeallocate);
    const std::size_t peak = gPeakBytes;
    INFO("peak " << peak << " B for " << mesh.vertices.size() << " vertices, "
                 << mesh.faces.size() << " faces: "
                 << double(peak) / double(mesh.vertices.size()) << " B per vertex");
    CHECK(gLiveBytes == 0);
    CHECK(peak > 0);
    CHECK(peak <= meshoptSimplifyBytes(mesh.vertices.size(), mesh.faces.size()));
    CHECK(simplifyWorkingBytes(mesh.vertices.size(), mesh.faces.size(), mesh.seams.size(),
                               500000) >
          peak + VoxelMesh::bytesFor(mesh.vertices.size(), mesh.faces.size(),
                                     mesh.seams.size()));
}
