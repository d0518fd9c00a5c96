/// @file
/// @brief Points spread over a mesh's surface by area, the same for the same mesh and seed on
/// any machine (for rangeflow-simplify distance: a decimated mesh departs from the full one
/// inside its triangles, while its vertices are the full mesh's own).
#pragma once

#include "operators/formats/ply_format.h"

#include <Eigen/Dense>

#include <cstdint>
#include <random>
#include <vector>

namespace rf {

class AreaSampler {
public:
    /// Keeps a reference to `mesh`, which must outlive the sampler. Memory: 8 bytes per face.
    AreaSampler(const PlyMesh& mesh, std::uint64_t seed);

    /// Total area of the mesh's triangles (m²); 0 when it has none or all are degenerate, and
    /// then next() must not be called.
    double totalAreaM2() const { return mCumulativeArea.empty() ? 0 : mCumulativeArea.back(); }

    /// A point uniformly distributed over the surface: a triangle drawn with probability
    /// proportional to its area, then a uniform point in it.
    Eigen::Vector3d next();

private:
    /// Uniform in [0, 1) from the top 53 bits of the generator (the standard distributions may
    /// differ between library implementations; this does not).
    double uniform();

    const PlyMesh& mMesh;
    std::vector<double> mCumulativeArea;
    std::mt19937_64 mRandom;
};

} // namespace rf
