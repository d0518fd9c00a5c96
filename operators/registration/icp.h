/// @file
/// @brief Pairwise alignment of two scans' samples: multi-scale point-to-plane ICP with a robust
/// kernel, nearest neighbours from a nanoflann k-d tree over the target.
///
/// Conventions: `motion` maps the source's points into the target's frame (target ≈ motion ·
/// source). Correspondences: each source point's nearest target point within the scale's
/// distance; residual = (motion·s − t) · n_t.
#pragma once

#include "operators/registration/point_samples.h"

#include <Eigen/Core>

#include <cstddef>
#include <memory>
#include <vector>

namespace rf {

enum class RobustKernel { Tukey, Huber, Trimmed };

struct IcpSettings {
    /// Correspondence distances (m), coarse to fine; each scale runs until it converges or
    /// maxIterationsPerScale.
    std::vector<double> maxDistances{0.5, 0.2, 0.08, 0.03};
    int maxIterationsPerScale = 30;
    /// A scale has converged when one step moves less than these (radians, metres).
    double convergedRotation = 1e-7;
    double convergedTranslation = 1e-5;
    RobustKernel kernel = RobustKernel::Tukey;
    /// Trimmed: the fraction of correspondences kept (smallest residuals).
    double trimmedFraction = 0.8;
    /// Below this fraction of source points with a correspondence at the finest scale, the
    /// result is not converged (too little overlap to trust).
    double minInlierFraction = 0.05;
};

struct IcpResult {
    RigidMotion motion = RigidMotion::Identity(); ///< target ≈ motion · source
    double rmsBefore = 0;       ///< point-to-plane RMS at the finest distance, initial motion
    double rmsAfter = 0;        ///< the same at the result
    double inlierFraction = 0;  ///< source points with a correspondence at the finest distance
    std::size_t correspondences = 0;
    int iterations = 0;         ///< over all scales
    bool converged = false;
    /// JᵀJ of the point-to-plane residuals at the result, over (rx, ry, rz, tx, ty, tz) of a
    /// left-multiplied increment: the pair's information for the pose graph.
    Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();
};

/// A k-d tree over one scan's samples, built once and used for every pair it is the target of.
class PointIndex {
public:
    explicit PointIndex(const PointSamples& samples);
    ~PointIndex();
    PointIndex(const PointIndex&) = delete;
    PointIndex& operator=(const PointIndex&) = delete;
    const PointSamples& samples() const;
    /// Index of the nearest sample to `query` within `maxDistance`, or -1.
    std::ptrdiff_t nearest(const Eigen::Vector3f& query, double maxDistance) const;

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
};

/// Aligns `source` to `target` from `initial`. Deterministic (no randomness, no threads).
IcpResult alignPointToPlane(const PointIndex& target, const PointSamples& source,
                            const RigidMotion& initial, const IcpSettings& settings);

} // namespace rf
