/// @file
/// @brief Global registration: a least-squares pose graph over every aligned pair, anchored at
/// the identity scan, so that loops spread the error instead of accumulating it along chains
/// (seed §3.3.3).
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
};

struct PoseGraphSettings {
    int maxIterations = 50;
    /// After a solve, an edge whose normalized residual is more than this many times the median
    /// is an outlier: it is dropped and the graph solved again (as long as it stays connected).
    double outlierFactor = 5.0;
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
/// index). @pre the graph is connected.
std::size_t graphCentre(std::size_t scans, const std::vector<PoseGraphEdge>& edges);

/// Solves for every pose from `initialPoses` (scan frame → anchor frame; the anchor's is
/// ignored and held at identity). Deterministic. @pre the graph is connected.
PoseGraphResult solvePoseGraph(std::size_t anchor, const std::vector<PoseGraphEdge>& edges,
                               const std::vector<RigidMotion>& initialPoses,
                               const PoseGraphSettings& settings);

} // namespace rf
