/// @file
/// @brief Global registration: a least-squares pose graph over every aligned pair, anchored at
/// the identity scan, so that loops spread the error instead of accumulating it along chains
/// (seed §3.3.3).
///
/// An edge's residual is e = log(T_target⁻¹ · T_source · relative⁻¹) in (rx, ry, rz, tx, ty,
/// tz) — a rotation vector and a translation, as ICP's information is — and the solve minimizes
/// Σ eᵀ · information · e by Levenberg–Marquardt on a left-multiplied increment per pose
/// (T ← exp(δ) T, the linearization taking log's Jacobian as the identity, exact at the
/// solution for consistent measurements), the 6(N−1) × 6(N−1) normal equations by sparse LDLT.
/// An edge's normalized residual is sqrt(eᵀ · information · e).
#pragma once

#include "operators/registration/point_samples.h"

#include <Eigen/Core>

#include <cstddef>
#include <vector>

namespace rf {

struct PoseGraphEdge {
    std::size_t target = 0, source = 0; ///< scan indices
    RigidMotion relative = RigidMotion::Identity(); ///< x_target = relative · x_source (from ICP)
    Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Identity();
    /// eᵀ · leverage · e: the mean squared distance the error e moves the edge's data (m²;
    /// IcpResult::leverage). When set (not zero), the outlier test measures the edge by
    /// sqrt(eᵀ · leverage · e), metres at its data, instead of its normalized residual: pairs
    /// whose information claims more than their biases allow then do not look like outliers
    /// for an error of the size every pair has.
    Eigen::Matrix<double, 6, 6> leverage = Eigen::Matrix<double, 6, 6>::Zero();
};

struct PoseGraphSettings {
    int maxIterations = 50; ///< per solve (>= 1)
    /// After a solve, an edge whose normalized residual (or its distance at the data, see
    /// PoseGraphEdge::leverage) is more than this many times the median is an outlier: it is dropped and the graph solved again (as long as it stays connected).
    /// One edge at a time, the worst first; an edge whose removal would disconnect the graph
    /// stays. (> 1)
    double outlierFactor = 5.0;
    /// Metres: an edge with a leverage is an outlier only if it also misses the solution by
    /// more than this at its data. Right pairs of rendered temple scans are off by 0.4–2.6 mm
    /// (biases their statistics do not show), wrong ones that pass ICP's gates by 7–40 mm; the
    /// ratio alone drops a ring's loop pairs one by one until a tree is left, which then
    /// accumulates the error like a chain (bench/RESULTS.md, issue 13, session 7).
    double outlierMinDistance = 0.005;
};

struct PoseGraphResult {
    /// Per scan: its frame → the anchor's frame (the anchor's is the identity).
    std::vector<RigidMotion> poses;
    std::vector<double> edgeResiduals; ///< per input edge, after the final solve
    std::vector<bool> edgeKept;        ///< false: dropped as an outlier
    int iterations = 0;
};

/// The scan to hold fixed: the centre of the graph of edges (smallest greatest hop count to
/// every other scan; ties by the larger sum of the edges' information traces, then the lower
/// index). @throw std::invalid_argument when an edge names a scan outside [0, scans) or the
/// same scan twice, or the graph is not connected.
std::size_t graphCentre(std::size_t scans, const std::vector<PoseGraphEdge>& edges);

/// Solves for every pose from `initialPoses` (scan frame → anchor frame; the anchor's is
/// ignored and held at identity; the others are first expressed relative to it). Deterministic.
/// @throw std::invalid_argument for bad edges or a disconnected graph (as graphCentre), an
/// anchor outside the scans, or settings out of range.
PoseGraphResult solvePoseGraph(std::size_t anchor, const std::vector<PoseGraphEdge>& edges,
                               const std::vector<RigidMotion>& initialPoses,
                               const PoseGraphSettings& settings);

} // namespace rf
