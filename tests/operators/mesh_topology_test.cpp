/// @file
/// @brief Mesh topology report: welding across files by exact coordinates, degenerate and
/// duplicate faces, edge classes and orientation, components, boundary loops and the boundary
/// edges on voxel faces, on meshes built by hand so every figure is known.
#include "tests/support/mesh_topology.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>
#include <vector>

using rf::MeshTopology;
using rf::MeshTopologyBuilder;
using rf::PlyMesh;
using rf::TopologyOptions;

namespace {

PlyMesh meshOf(const std::vector<std::array<double, 3>>& vertices,
               const std::vector<std::array<std::uint32_t, 3>>& faces) {
    PlyMesh mesh;
    for (const auto& v : vertices)
        mesh.vertices.push_back(
            {static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2])});
    mesh.faces = faces;
    return mesh;
}

MeshTopology topologyOf(const std::vector<PlyMesh>& meshes, const TopologyOptions& options = {}) {
    MeshTopologyBuilder builder;
    for (std::size_t i = 0; i < meshes.size(); ++i)
        builder.addMesh(meshes[i], "mesh" + std::to_string(i) + ".ply");
    return builder.result(options);
}

// Counter-clockwise seen from outside.
PlyMesh tetrahedron() {
    return meshOf({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}},
                  {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}});
}

// The unit square in z = 0 as two counter-clockwise triangles.
PlyMesh square() {
    return meshOf({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}, {{0, 1, 2}, {0, 2, 3}});
}

// cellsX × cellsY square cells of `step` in the plane z, from (x0, y0), every vertex of the lattice
// (kept cells or not), vertex (i, j) at j · (cellsX + 1) + i; each kept cell is two
// counter-clockwise triangles. Coordinates are x0 + i · step in double, then float, so two grids
// that meet on a line compute bit-identical vertices there.
PlyMesh grid(int cellsX, int cellsY, double x0, double y0, double step, double z = 0.5,
             const std::function<bool(int, int)>& keepCell = {}) {
    PlyMesh mesh;
    for (int j = 0; j <= cellsY; ++j)
        for (int i = 0; i <= cellsX; ++i)
            mesh.vertices.push_back({static_cast<float>(x0 + i * step),
                                     static_cast<float>(y0 + j * step), static_cast<float>(z)});
    const auto at = [&](int i, int j) { return static_cast<std::uint32_t>(j * (cellsX + 1) + i); };
    for (int j = 0; j < cellsY; ++j)
        for (int i = 0; i < cellsX; ++i) {
            if (keepCell && !keepCell(i, j)) continue;
            mesh.faces.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
            mesh.faces.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
        }
    return mesh;
}

// Component and loop histograms as comparable vectors.
std::vector<std::uint64_t> histogram(const std::array<std::uint64_t, 5>& buckets) {
    return {buckets.begin(), buckets.end()};
}
using Counts = std::vector<std::uint64_t>;

} // namespace

TEST_CASE("a closed tetrahedron has six manifold edges, one component and no boundary",
          "[mesh_topology]") {
    const MeshTopology t = topologyOf({tetrahedron()});
    CHECK(t.meshes == 1);
    CHECK(t.vertices == 4);
    CHECK(t.inputVertices == 4);
    CHECK(t.faces == 4);
    CHECK(t.unreferencedVertices == 0);
    CHECK(t.degenerateFaces == 0);
    CHECK(t.duplicateFaces == 0);
    CHECK(t.edges == 6);
    CHECK(t.manifoldEdges == 6);
    CHECK(t.boundaryEdges == 0);
    CHECK(t.nonManifoldEdges == 0);
    CHECK(t.inconsistentlyOrientedEdges == 0);
    CHECK(t.components == 1);
    CHECK(histogram(t.componentsByTriangles) == Counts{0, 1, 0, 0, 0});
    CHECK(t.boundaryLoops == 0);
    CHECK(t.longestBoundaryLoopEdges == 0);
    CHECK(t.openBoundaryChains == 0);
    CHECK_FALSE(t.boundaryEdgesOnVoxelFaces.has_value());
    CHECK_FALSE(t.componentsBelowMinTriangles.has_value());
    CHECK_FALSE(t.componentsBelowMinDiameter.has_value());
}

TEST_CASE("a square of two triangles has four boundary edges in one loop of four",
          "[mesh_topology]") {
    const MeshTopology t = topologyOf({square()});
    CHECK(t.edges == 5);
    CHECK(t.boundaryEdges == 4);
    CHECK(t.manifoldEdges == 1);
    CHECK(t.inconsistentlyOrientedEdges == 0);
    CHECK(t.components == 1);
    CHECK(t.boundaryLoops == 1);
    CHECK(histogram(t.boundaryLoopsByEdges) == Counts{1, 0, 0, 0, 0});
    CHECK(t.longestBoundaryLoopEdges == 4);
    CHECK(t.openBoundaryChains == 0);
}

TEST_CASE("a grid with a punched hole has an outer loop and a hole loop of the right lengths",
          "[mesh_topology]") {
    // 10 × 10 cells without the 3 × 3 cells from (4, 3): the outer loop runs 40 edges, the hole's
    // 12, and the hole's 2 × 2 inner lattice vertices are left unreferenced.
    const PlyMesh mesh = grid(10, 10, 0, 0, 0.1, 0.5, [](int i, int j) {
        return !(i >= 4 && i < 7 && j >= 3 && j < 6);
    });
    const MeshTopology t = topologyOf({mesh});
    CHECK(t.vertices == 121);
    CHECK(t.faces == 2 * (100 - 9));
    CHECK(t.unreferencedVertices == 4);
    CHECK(t.boundaryEdges == 52);
    CHECK(t.nonManifoldEdges == 0);
    CHECK(t.inconsistentlyOrientedEdges == 0);
    CHECK(t.components == 1);
    CHECK(histogram(t.componentsByTriangles) == Counts{0, 0, 0, 1, 0});
    CHECK(t.boundaryLoops == 2);
    CHECK(histogram(t.boundaryLoopsByEdges) == Counts{0, 1, 1, 0, 0});  // 12 and 40
    CHECK(t.longestBoundaryLoopEdges == 40);
    CHECK(t.openBoundaryChains == 0);
}

TEST_CASE("two files sharing an edge by bit-identical coordinates weld into one component and "
          "one ulp apart stay two", "[mesh_topology]") {
    // Coordinates that are not round in binary, as a mesher's would be.
    const std::array<double, 3> a{0.1, 0.2, 0.3}, b{0.7, 0.2, 0.3}, c{0.1, 0.9, 0.3},
        d{0.7, 0.9, 0.3};
    const PlyMesh first = meshOf({a, b, c}, {{0, 1, 2}});
    PlyMesh second = meshOf({b, d, c}, {{0, 1, 2}});

    SECTION("bit-identical") {
        const MeshTopology t = topologyOf({first, second});
        CHECK(t.meshes == 2);
        CHECK(t.inputVertices == 6);
        CHECK(t.vertices == 4);
        CHECK(t.components == 1);
        CHECK(t.manifoldEdges == 1);
        CHECK(t.boundaryEdges == 4);
        CHECK(t.boundaryLoops == 1);
        CHECK(t.longestBoundaryLoopEdges == 4);
    }
    SECTION("both shared vertices one ulp off") {
        for (std::size_t v : {0, 2}) {
            float& x = second.vertices[v][0];
            x = std::nextafter(x, std::numeric_limits<float>::infinity());
        }
        const MeshTopology t = topologyOf({first, second});
        CHECK(t.vertices == 6);
        CHECK(t.components == 2);
        CHECK(t.manifoldEdges == 0);
        CHECK(t.boundaryEdges == 6);
        CHECK(t.boundaryLoops == 2);
        CHECK(t.longestBoundaryLoopEdges == 3);
    }
    SECTION("one shared vertex one ulp off: a pinch vertex, traced as two loops of three") {
        float& y = second.vertices[2][1];
        y = std::nextafter(y, 0.0f);
        const MeshTopology t = topologyOf({first, second});
        CHECK(t.vertices == 5);
        CHECK(t.components == 1);  // joined at vertex b
        CHECK(t.boundaryEdges == 6);
        CHECK(t.boundaryLoops == 2);
        CHECK(histogram(t.boundaryLoopsByEdges) == Counts{2, 0, 0, 0, 0});
        CHECK(t.longestBoundaryLoopEdges == 3);
        CHECK(t.openBoundaryChains == 0);
    }
}

TEST_CASE("negative and positive zero weld as equal floats", "[mesh_topology]") {
    const PlyMesh first = meshOf({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 2}});
    const PlyMesh second = meshOf({{1, 0, -0.0}, {1, 1, 0}, {-0.0, 1, -0.0}}, {{0, 1, 2}});
    REQUIRE(std::signbit(second.vertices[0][2]));
    const MeshTopology t = topologyOf({first, second});
    CHECK(t.vertices == 4);
    CHECK(t.components == 1);
}

TEST_CASE("a duplicate face in either orientation is counted and makes its shared edge "
          "non-manifold", "[mesh_topology]") {
    PlyMesh mesh = square();
    mesh.faces.push_back({2, 1, 0});  // face 0 reversed
    const MeshTopology t = topologyOf({mesh});
    CHECK(t.duplicateFaces == 1);
    CHECK(t.degenerateFaces == 0);
    CHECK(t.nonManifoldEdges == 1);  // the diagonal 0-2: three faces
    CHECK(t.manifoldEdges == 2);     // 0-1 and 1-2, each by face 0 and its reverse
    CHECK(t.inconsistentlyOrientedEdges == 0);
    CHECK(t.boundaryEdges == 2);     // 2-3 and 3-0
    // The boundary ends at 0 and 2 (one boundary edge each): an open chain, no loop.
    CHECK(t.boundaryLoops == 0);
    CHECK(t.openBoundaryChains == 1);
    CHECK(t.openBoundaryChainEdges == 2);

    mesh.faces.push_back({1, 2, 0});  // face 0 again, rotated
    CHECK(topologyOf({mesh}).duplicateFaces == 2);
}

TEST_CASE("three faces on one edge make it non-manifold and the odd boundary vertices end an "
          "open chain", "[mesh_topology]") {
    // Fins 2, 3 and 4 on the edge 0-1.
    const PlyMesh mesh = meshOf({{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, -1, 0}, {0.5, 0, 1}},
                                {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}});
    const MeshTopology t = topologyOf({mesh});
    CHECK(t.edges == 7);
    CHECK(t.nonManifoldEdges == 1);
    CHECK(t.manifoldEdges == 0);
    CHECK(t.boundaryEdges == 6);
    CHECK(t.inconsistentlyOrientedEdges == 0);  // orientation is not judged on 3 faces
    CHECK(t.components == 1);
    // From vertex 0 (three boundary edges): 0-2-1-3-0 closes a loop of 4, then 0-4-1 is left.
    CHECK(t.boundaryLoops == 1);
    CHECK(t.longestBoundaryLoopEdges == 4);
    CHECK(t.openBoundaryChains == 1);
    CHECK(t.openBoundaryChainEdges == 2);
}

TEST_CASE("faces that disagree on orientation are counted per shared edge", "[mesh_topology]") {
    PlyMesh flippedSquare = square();
    flippedSquare.faces[1] = {0, 3, 2};
    const MeshTopology t = topologyOf({flippedSquare});
    CHECK(t.inconsistentlyOrientedEdges == 1);
    CHECK(t.manifoldEdges == 1);
    CHECK(t.boundaryLoops == 1);  // loops are traced regardless of orientation
    CHECK(t.longestBoundaryLoopEdges == 4);

    PlyMesh flippedTetrahedron = tetrahedron();
    std::swap(flippedTetrahedron.faces[3][0], flippedTetrahedron.faces[3][1]);
    const MeshTopology u = topologyOf({flippedTetrahedron});
    CHECK(u.inconsistentlyOrientedEdges == 3);
    CHECK(u.manifoldEdges == 6);
    CHECK(u.boundaryEdges == 0);
}

TEST_CASE("faces with a repeated vertex after welding and zero-area faces are degenerate and only "
          "the first are left out of edges and components", "[mesh_topology]") {
    // Vertices 3 and 4 hold the same coordinates, so face {1, 3, 4} collapses to an edge once
    // welded; face {0, 5, 1} is collinear (5 lies on 0-1), a real sliver.
    const PlyMesh mesh = meshOf(
        {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {5, 5, 5}, {5, 5, 5}, {0.5, 0, 0}},
        {{0, 1, 2}, {1, 3, 4}, {0, 5, 1}});
    const MeshTopology t = topologyOf({mesh});
    CHECK(t.vertices == 5);
    CHECK(t.degenerateFaces == 2);
    CHECK(t.facesWithRepeatedVertex == 1);
    CHECK(t.unreferencedVertices == 0);  // the collapsed face still names vertex 3
    // Face 0's edges and the sliver's 0-5 and 5-1 (0-1 is shared); nothing of vertex 3.
    CHECK(t.edges == 5);
    CHECK(t.manifoldEdges == 1);
    CHECK(t.boundaryEdges == 4);
    CHECK(t.components == 1);
}

TEST_CASE("components are counted by triangles and the small and short ones on request",
          "[mesh_topology]") {
    // 1 triangle, 2 triangles (the unit square) and 16 × 32 cells = 1024 triangles of 1 cm.
    const PlyMesh single = meshOf({{10, 0, 0}, {10.01, 0, 0}, {10, 0.01, 0}}, {{0, 1, 2}});
    const PlyMesh big = grid(16, 32, -5, -5, 0.01);
    TopologyOptions options;
    options.minTriangles = 2;
    options.minDiameterM = 1.5;  // the square's diagonal is 1.414, the big grid's 0.358
    const MeshTopology t = topologyOf({single, square(), big}, options);
    CHECK(t.components == 3);
    CHECK(histogram(t.componentsByTriangles) == Counts{1, 1, 0, 0, 1});
    CHECK(t.componentsBelowMinTriangles == 1);
    CHECK(t.componentsBelowMinDiameter == 3);

    options.minTriangles = 1025;
    options.minDiameterM = 0.3;
    const MeshTopology u = topologyOf({single, square(), big}, options);
    CHECK(u.componentsBelowMinTriangles == 3);
    CHECK(u.componentsBelowMinDiameter == 1);
}

TEST_CASE("boundary edges on voxel faces count edges lying in a grid plane within 1e-6 of the "
          "size", "[mesh_topology]") {
    // x from 0.25 to 1.0 in 3 cells, y from 0.3 to 0.8 in 2, at z = 0.5: the mesh is cut at
    // x = 1.0. Boundary: 2 edges at x = 1, 2 at x = 0.25, 3 each at y = 0.3 and y = 0.8.
    // An edge of y = 0.3 that ends at x = 1 has one endpoint on the plane only: not counted.
    PlyMesh cut = grid(3, 2, 0.25, 0.3, 0.25, 0.5);
    const auto onFaces = [](const PlyMesh& mesh, double origin, double size) {
        TopologyOptions options;
        options.voxelFaces = rf::VoxelFacePlanes{{origin, origin, origin}, size};
        return topologyOf({mesh}, options);
    };
    const MeshTopology t = onFaces(cut, 0, 1);
    CHECK(t.boundaryEdges == 10);
    CHECK(t.boundaryEdgesOnVoxelFaces == 2);
    CHECK(onFaces(cut, 0.25, 1).boundaryEdgesOnVoxelFaces == 2);      // the side at x = 0.25
    CHECK(onFaces(cut, 0.25, 0.25).boundaryEdgesOnVoxelFaces == 10);  // z = 0.5 is a plane too
    CHECK(onFaces(cut, 0.1, 1).boundaryEdgesOnVoxelFaces == 0);

    // Within the tolerance of x = 1 and just beyond it.
    const auto moveLastColumn = [&](float x) {
        PlyMesh moved = cut;
        for (auto& v : moved.vertices)
            if (v[0] == 1.0f) v[0] = x;
        return moved;
    };
    CHECK(onFaces(moveLastColumn(1.0f + 0.5e-6f), 0, 1).boundaryEdgesOnVoxelFaces == 2);
    CHECK(onFaces(moveLastColumn(1.0f + 2e-6f), 0, 1).boundaryEdgesOnVoxelFaces == 0);
    // The tolerance scales with the size: the column moved to 2e-6 beyond x = 4 is within
    // 1e-6 · 4 of that plane of a grid of size 4.
    CHECK(onFaces(moveLastColumn(4.0f + 2e-6f), 0, 4).boundaryEdgesOnVoxelFaces == 2);
}

TEST_CASE("voxel files that share their face vertices bit for bit show no boundary on the face "
          "and a one-ulp crack shows every seam edge", "[mesh_topology]") {
    // Two voxels of size 1 meet at x = 1; each file holds its side of a surface at z = 0.5.
    const PlyMesh left = grid(4, 4, 0.5, 0.25, 0.125, 0.5);
    PlyMesh right = grid(4, 4, 1.0, 0.25, 0.125, 0.5);
    TopologyOptions options;
    options.voxelFaces = rf::VoxelFacePlanes{{0, 0, 0}, 1};

    const MeshTopology sealed = topologyOf({left, right}, options);
    CHECK(sealed.vertices == 2 * 25 - 5);
    CHECK(sealed.components == 1);
    CHECK(sealed.boundaryLoops == 1);
    CHECK(sealed.boundaryEdgesOnVoxelFaces == 0);

    for (auto& v : right.vertices)
        if (v[0] == 1.0f) v[0] = std::nextafter(1.0f, 2.0f);
    const MeshTopology cracked = topologyOf({left, right}, options);
    CHECK(cracked.components == 2);
    CHECK(cracked.boundaryLoops == 2);
    CHECK(cracked.boundaryEdgesOnVoxelFaces == 8);  // 4 seam edges on each side
}

TEST_CASE("two files give the same report in either order across several weld table growths",
          "[mesh_topology]") {
    // Enough vertices to grow the weld table several times, added in two orders.
    const PlyMesh a = grid(40, 30, 0, 0, 0.01), b = grid(40, 30, 0.4, 0, 0.01);
    const MeshTopology ab = topologyOf({a, b}), ba = topologyOf({b, a});
    CHECK(ab.vertices == 2 * 41 * 31 - 31);
    CHECK(ab.vertices == ba.vertices);
    CHECK(ab.components == 1);
    CHECK(ab.boundaryLoops == ba.boundaryLoops);
    CHECK(ab.longestBoundaryLoopEdges == 2 * (80 + 30));
    CHECK(ba.longestBoundaryLoopEdges == ab.longestBoundaryLoopEdges);
}

TEST_CASE("an empty union reports zeros", "[mesh_topology]") {
    const MeshTopology t = MeshTopologyBuilder().result();
    CHECK(t.vertices == 0);
    CHECK(t.edges == 0);
    CHECK(t.components == 0);
    CHECK(t.boundaryLoops == 0);
}

TEST_CASE("a mesh with a non-finite vertex or a face beyond its vertices fails naming the file "
          "and adds nothing", "[mesh_topology]") {
    MeshTopologyBuilder builder;
    builder.addMesh(square(), "good.ply");
    PlyMesh nan = square();
    nan.vertices[2][1] = std::numeric_limits<float>::quiet_NaN();
    CHECK_THROWS_WITH(builder.addMesh(nan, "nan.ply"),
                      Catch::StartsWith("nan.ply: vertex 2: a coordinate is not finite"));
    PlyMesh beyond = square();
    beyond.faces.push_back({0, 3, 4});
    CHECK_THROWS_WITH(builder.addMesh(beyond, "beyond.ply"),
                      Catch::StartsWith("beyond.ply: face 2: names vertex 4, the mesh has 4"));
    CHECK(builder.vertices() == 4);
    CHECK(builder.faces() == 2);
    CHECK(builder.result().meshes == 1);
}

TEST_CASE("a report refuses voxel planes without a positive size and a non-finite diameter",
          "[mesh_topology]") {
    MeshTopologyBuilder builder;
    builder.addMesh(square(), "square.ply");
    TopologyOptions zeroSize;
    zeroSize.voxelFaces = rf::VoxelFacePlanes{{0, 0, 0}, 0};
    CHECK_THROWS_AS(builder.result(zeroSize), std::invalid_argument);
    TopologyOptions infiniteDiameter;
    infiniteDiameter.minDiameterM = std::numeric_limits<double>::infinity();
    CHECK_THROWS_AS(builder.result(infiniteDiameter), std::invalid_argument);
}
