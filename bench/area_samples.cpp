/// @file
/// @brief AreaSampler: a cumulative area table searched by bisection.
#include "bench/area_samples.h"

#include <algorithm>
#include <cmath>

namespace rf {

namespace {

Eigen::Vector3d toVector(const std::array<float, 3>& v) { return {v[0], v[1], v[2]}; }

} // namespace

AreaSampler::AreaSampler(const PlyMesh& mesh, std::uint64_t seed) : mMesh(mesh), mRandom(seed) {
    mCumulativeArea.reserve(mesh.faces.size());
    double sum = 0;
    for (const auto& [a, b, c] : mesh.faces) {
        const Eigen::Vector3d pa = toVector(mesh.vertices[a]);
        const Eigen::Vector3d ab = toVector(mesh.vertices[b]) - pa;
        sum += 0.5 * ab.cross(toVector(mesh.vertices[c]) - pa).norm();
        mCumulativeArea.push_back(sum);
    }
}

double AreaSampler::uniform() {
    return static_cast<double>(mRandom() >> 11) * 0x1.0p-53;
}

Eigen::Vector3d AreaSampler::next() {
    // The first face whose running total passes the draw: a face of no area is never drawn.
    const double draw = uniform() * totalAreaM2();
    const auto found = std::upper_bound(mCumulativeArea.begin(), mCumulativeArea.end(), draw);
    const auto face = static_cast<std::size_t>(
        std::min<std::ptrdiff_t>(found - mCumulativeArea.begin(),
                                 static_cast<std::ptrdiff_t>(mCumulativeArea.size()) - 1));
    const auto& [a, b, c] = mMesh.faces[face];
    // Uniform over the triangle: barycentric (1 - √u, √u (1 - v), √u v).
    const double root = std::sqrt(uniform()), v = uniform();
    return (1 - root) * toVector(mMesh.vertices[a]) + root * (1 - v) * toVector(mMesh.vertices[b]) +
           root * v * toVector(mMesh.vertices[c]);
}

} // namespace rf
