/// @file
/// @brief simplifyWholeMesh: meshopt_simplify over every face at once, then compaction.
#include "bench/whole_mesh_simplify.h"

#include "engine/errors.h"

#include <meshoptimizer.h>

#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

namespace rf {

namespace {

constexpr std::uint32_t kUnused = std::numeric_limits<std::uint32_t>::max();

// The faces are handed to meshoptimizer as they lie in memory: 3 unsigned ints each, packed.
static_assert(std::is_same_v<std::uint32_t, unsigned int>);
static_assert(sizeof(std::array<std::uint32_t, 3>) == 3 * sizeof(unsigned int));
static_assert(sizeof(std::array<float, 3>) == 3 * sizeof(float));

/// Keeps the vertices the faces use, in order of first use, and renumbers the faces.
void compactVertices(PlyMesh& mesh) {
    std::vector<std::uint32_t> newIndex(mesh.vertices.size(), kUnused);
    std::vector<std::array<float, 3>> vertices;
    for (auto& face : mesh.faces)
        for (std::uint32_t& v : face) {
            if (newIndex[v] == kUnused) {
                newIndex[v] = static_cast<std::uint32_t>(vertices.size());
                vertices.push_back(mesh.vertices[v]);
            }
            v = newIndex[v];
        }
    mesh.vertices = std::move(vertices);
    mesh.normals.clear();
    mesh.confidence.clear();
}

} // namespace

WholeMeshSimplification simplifyWholeMesh(PlyMesh& mesh, double ratio, double maxErrorM) {
    if (!(ratio > 0 && ratio <= 1))
        throw RuntimeError("the ratio must be in (0, 1], got " + std::to_string(ratio));
    if (!(maxErrorM >= 0) || !std::isfinite(maxErrorM))
        throw RuntimeError("the error limit must be a finite number >= 0 m, got " +
                           std::to_string(maxErrorM));
    if (mesh.faces.empty()) throw RuntimeError("the mesh has no faces to simplify");

    WholeMeshSimplification result;
    result.inputVertices = mesh.vertices.size();
    result.inputFaces = mesh.faces.size();
    result.targetFaces = static_cast<std::uint64_t>(
        std::floor(ratio * static_cast<double>(result.inputFaces)));
    result.errorLimitM = maxErrorM;
    result.scaleM = meshopt_simplifyScale(mesh.vertices[0].data(), mesh.vertices.size(),
                                          sizeof(mesh.vertices[0]));

    unsigned int* indices = mesh.faces[0].data();
    const std::size_t indexCount = 3 * mesh.faces.size();
    // A mesh whose vertices all coincide has no extent to be relative to: nothing to simplify.
    std::size_t kept = indexCount;
    float relativeError = 0;
    const auto start = std::chrono::steady_clock::now();
    if (result.scaleM > 0)
        // In place: meshoptimizer copies the indices into the destination before it collapses
        // anything, and skips the copy when they are the same buffer.
        kept = meshopt_simplify(indices, indices, indexCount, mesh.vertices[0].data(),
                                mesh.vertices.size(), sizeof(mesh.vertices[0]),
                                3 * result.targetFaces,
                                static_cast<float>(maxErrorM / result.scaleM), 0,
                                &relativeError);
    result.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    result.errorM = static_cast<double>(relativeError) * result.scaleM;

    mesh.faces.resize(kept / 3);
    mesh.faces.shrink_to_fit();
    compactVertices(mesh);
    result.vertices = mesh.vertices.size();
    result.faces = mesh.faces.size();
    return result;
}

} // namespace rf
