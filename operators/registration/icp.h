/// @file
/// @brief Pairwise alignment of two scans' samples: multi-scale point-to-plane ICP with a robust
/// kernel, nearest neighbours from a nanoflann k-d tree over the target.
///
/// Conventions: `motion` maps the source's points into the target's frame (target ≈ motion ·
/// source). Correspondences: each source point s's nearest target sample t within the scale's
/// reach (max(scale distance, neighbourReach)), kept when their normals agree (angle below
/// maxNormalAngleDeg) and the point-to-plane residual r = (motion·s − t) · n_t is within the
/// scale's distance. Registration samples are sparse (decimetres apart), so the fine scales gate
/// the residual along the normal, not the distance to the nearest sample.
///
/// Each iteration solves the 6×6 normal equations of the linearized residuals for a
/// left-multiplied increment (rx, ry, rz, tx, ty, tz) of the target frame (p' ≈ p + ω × p + v)
/// with the robust kernel's weights, then re-orthonormalizes the rotation.
#pragma once

#include "operators/registration/point_samples.h"

#include <Eigen/Core>

#include <cstddef>
#include <memory>
#include <vector>

namespace rf {

enum class RobustKernel { Tukey, Huber, Trimmed };

/// The plane a correspondence's residual is measured against, through the target sample:
/// - PointToPlane: the target sample's normal;
/// - Symmetric: the mean of both samples' normals (Rusinkiewicz 2019), which is exact for two
///   points of one circle, so sparse samples on curved surfaces (columns) bias nothing; plain
///   point-to-plane pulls every source point inside a convex surface towards it. The plane
///   turns with the source's normal, and the linearization includes that turn.
enum class IcpObjective { PointToPlane, Symmetric };

struct IcpSettings {
    /// Residual gates (m, point-to-plane), coarse to fine; each scale runs until it converges or
    /// maxIterationsPerScale. Positive and non-increasing.
    std::vector<double> maxDistances{0.5, 0.2, 0.08, 0.03};
    /// Metres: how far a source point may be from its nearest target sample at any scale, for
    /// samples that lie this far apart on the surface (> 0).
    double neighbourReach = 0.3;
    /// At the finest scale, a correspondence's normals (target's, and source's moved by the
    /// motion) differ by less. Where they differ by more, the two samples lie on a curved surface (a column) or across
    /// an edge, which each scan's filtering and grid sample differently: on rendered temple
    /// scans those correspondences' mean residual is 4–9 mm, against ±0.6 mm for the rest, and
    /// 20° instead of 45° takes the neighbours' mean error from 1.6 to 1.2 mm (bench/RESULTS.md).
    double maxNormalAngleDeg = 20;
    /// The same before the finest scale, where the motion is still being found: a wide gate
    /// keeps the columns' correspondences that pull a start 1° off into place (with 20° there,
    /// plain point-to-plane and the trimmed kernel fail from such starts).
    double coarseNormalAngleDeg = 45;
    /// Pairs across a corner at 18000 columns take up to 40 iterations to settle at the finest
    /// scale; with 30 the full-size ring of 12 had no
    /// loop and its worst pose was 0.017° off, with 80 it closes and the worst is 0.0037°.
    int maxIterationsPerScale = 80;
    /// A scale has converged when the motion over its last step, or over any of its last 8 steps
    /// (a cycle between a few poses; icp_settling.h), is less than these (radians, metres).
    double convergedRotation = 1e-7;
    double convergedTranslation = 1e-5;
    RobustKernel kernel = RobustKernel::Tukey;
    IcpObjective objective = IcpObjective::Symmetric;
    /// Trimmed: the fraction of correspondences kept (smallest residuals), in (0, 1].
    double trimmedFraction = 0.8;
    /// Tukey and Huber scale their threshold (4.685 σ and 1.345 σ) by σ = 1.4826 × the median
    /// absolute residual, never below this (m): the samples' noise floor.
    double minResidualScale = 0.002;
    /// Below this fraction of source points with a correspondence at the finest scale, the
    /// result is not converged: too little overlap to trust. Low on purpose: normal-space
    /// samples sit mostly on columns and walls, which two scans across a corner see from
    /// different sides, so right pairs across the temple's corners at 18000 columns read
    /// 0.040–0.048; wrong alignments (the ground and a wall, 7–99 mm off) read 0.01–0.19 and
    /// are refused by maxMotionSigma (2.5–16 mm), not by this.
    double minInlierFraction = 0.02;
    /// Below this, the result is not converged: the geometry leaves a direction unconstrained
    /// (a plane alone, parallel walls); see IcpResult::conditioning. A ratio, so it also falls
    /// when the strong directions get stronger: a pair across a corner, whose ground holds many
    /// samples, reads 0.004–0.008 while its motion is as well determined as its neighbours'
    /// (see maxMotionSigma, the gate that measures that).
    double minConditioning = 0.002;
    /// Above this (m), the result is not converged: the standard deviation the inliers' own
    /// residuals leave in where the motion puts them (IcpResult::motionSigma). On rendered
    /// temple scans, right alignments read 0.08–0.36 mm and wrong ones that pass the other gates
    /// (a partial fit of the ground and one wall, 40 mm off) 1.4–3 mm.
    double maxMotionSigma = 0.001;
    /// Scales before the finest use every k-th source point, k = size / coarseSamples (>= 1).
    std::size_t coarseSamples = 10000;
};

/// @throw std::invalid_argument naming the first setting out of its documented range.
void checkIcpSettings(const IcpSettings& settings);

struct IcpResult {
    RigidMotion motion = RigidMotion::Identity(); ///< target ≈ motion · source
    double rmsBefore = 0;       ///< point-to-plane RMS at the finest distance, initial motion
    double rmsAfter = 0;        ///< the same at the result
    double inlierFraction = 0;  ///< source points with a correspondence at the finest distance
    std::size_t correspondences = 0;
    int iterations = 0;         ///< over all scales
    /// The finest scale settled (icp_settling.h) within maxIterationsPerScale, the
    /// inlier fraction reached minInlierFraction, the conditioning minConditioning and the
    /// motionSigma is at most maxMotionSigma. Before
    /// the finest scale, a result at less than half of either is given up.
    bool converged = false;
    /// Smallest over largest eigenvalue of the information about the inliers' centroid, with
    /// rotations scaled by the inliers' RMS distance from it (so metres against metres): near 0
    /// when a direction of motion changes no residual. 0 without inliers.
    double conditioning = 0;
    /// Weighted variance of the point-to-plane residuals at the result (m², the kernel's weights
    /// at the finest distance), never below minResidualScale².
    double residualVariance = 0;
    /// Metres: the RMS over the inliers (source points, moved) of the standard deviation of
    /// their position under the motion's covariance (information⁻¹): how far the inliers' own
    /// residuals leave the result free to move them. Infinite when a direction is unconstrained
    /// or there are no inliers. A statistical figure: it does not see biases the samples share
    /// (on rendered scans the true error is 3–8 times it).
    double motionSigma = 0;
    /// The mean over the inliers (source points, moved) of JᵀJ, J = ∂point/∂increment about the
    /// target frame's origin: eᵀ · leverage · e is the mean squared distance an increment e moves
    /// them (m²), whatever the pair's information claims.
    Eigen::Matrix<double, 6, 6> leverage = Eigen::Matrix<double, 6, 6>::Zero();
    /// JᵀWJ / residualVariance of the point-to-plane residuals at the result (W: the kernel's
    /// weights at the finest distance), over (rx, ry, rz, tx, ty, tz) of a left-multiplied
    /// increment of the target frame about its origin (rotations in 1/rad², translations in
    /// 1/m²): the pair's inverse covariance for the pose graph.
    Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();
};

/// A k-d tree over one scan's samples (held with the tree: a copy, or moved in), built once and
/// used for every pair it is the target of.
class PointIndex {
public:
    explicit PointIndex(PointSamples samples);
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

/// Aligns `source` to `target` from `initial`. Deterministic (no randomness, no threads, fixed
/// summation order). @throw std::invalid_argument for bad settings (checkIcpSettings).
IcpResult alignPointToPlane(const PointIndex& target, const PointSamples& source,
                            const RigidMotion& initial, const IcpSettings& settings);

} // namespace rf
