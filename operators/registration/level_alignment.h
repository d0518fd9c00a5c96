/// @file
/// @brief Initial estimates without pre-alignment for level scanners: the unknowns between two
/// scans are a yaw about z and a translation (4 DoF). A global search that converges from any
/// yaw and offsets of several metres; ICP refines its candidates.
#pragma once

#include "operators/registration/point_samples.h"

#include <vector>

namespace rf {

struct LevelAlignmentSettings {
    double cellSize = 0.25;      ///< metres: the 2D footprint's cells
    double yawStepDeg = 1.0;     ///< the yaw search's step
    double maxOffset = 10.0;     ///< metres: the largest x/y offset searched
    int candidates = 4;          ///< best distinct (yaw, x, y) kept for refinement
};

struct LevelCandidate {
    RigidMotion motion = RigidMotion::Identity(); ///< target ≈ motion · source (yaw + t)
    double score = 0; ///< higher is better; comparable between candidates of one pair only
};

/// The best candidates, best first. Deterministic.
std::vector<LevelCandidate> levelAlignmentCandidates(const PointSamples& target,
                                                     const PointSamples& source,
                                                     const LevelAlignmentSettings& settings);

} // namespace rf
