/// @file
/// @brief Initial estimates without pre-alignment for level scanners: the unknowns between two
/// scans are a yaw about z and a translation (4 DoF). A global search that converges from any
/// yaw and offsets of several metres; ICP refines its candidates.
///
/// The search: the samples on vertical surfaces (walls, columns; |n_z| below maxWallNormalZ) at
/// least minWallHeight tall where they stand (not steps' risers or kerbs) make each scan's 2D
/// footprint, an occupancy grid weighted by that height. For every yaw step the
/// source's footprint turns and an FFT cross-correlation with the target's (blurred by a cell)
/// scores every x/y shift within maxOffset at twice cellSize; the best yaws (local maxima, at
/// least minCandidateSeparationDeg apart), each with its 3 best x/y shifts at least 1 m apart
/// (a colonnade's pitch makes a shift by one column score almost as well), are refined at
/// cellSize, in yaw steps of
/// refineYawStepDeg within two global steps of each, with a parabolic sub-cell peak. z comes from the 1D
/// correlation of the heights of the up-facing samples (ground, steps; n_z above minUpNormalZ),
/// the same for every candidate.
#pragma once

#include "operators/registration/point_samples.h"

#include <vector>

namespace rf {

struct LevelAlignmentSettings {
    double cellSize = 0.25;      ///< metres: the 2D footprint's cells at refinement (> 0)
    double yawStepDeg = 1.0;     ///< the global yaw search's step, (0, 90]
    double refineYawStepDeg = 0.25; ///< the refinement's, (0, yawStepDeg]
    double maxOffset = 10.0;     ///< metres: the largest x/y offset searched (> 0)
    double maxZOffset = 3.0;     ///< metres: the largest z offset searched (> 0)
    double heightBin = 0.02;     ///< metres: the height histograms' bins (> 0)
    int candidates = 6;          ///< best distinct (yaw, x, y) kept for refinement (>= 1)
    double minCandidateSeparationDeg = 10.0; ///< candidates' yaws differ by at least this
    double maxWallNormalZ = 0.3; ///< |n_z| below: a vertical surface, in the footprint
    /// metres (>= 0): vertical surfaces lower than this where they stand (the extent of their
    /// samples in a 0.5 m cell) stay out of the footprint
    double minWallHeight = 2.0;
    double minUpNormalZ = 0.9;   ///< n_z above: an up-facing surface, in the heights
};

struct LevelCandidate {
    RigidMotion motion = RigidMotion::Identity(); ///< target ≈ motion · source (yaw + t)
    double score = 0; ///< higher is better; comparable between candidates of one pair only
};

/// @throw std::invalid_argument naming the first setting out of its documented range.
void checkLevelAlignmentSettings(const LevelAlignmentSettings& settings);

/// The best candidates, best first, at most settings.candidates, no two within 1 degree and
/// 0.5 m; none when either scan has no sample on a vertical surface. Deterministic (no
/// threads, fixed order). The best score is not always the truth: a shift by a colonnade's 2 m
/// pitch or a quarter turn can score higher, and ICP converges from them too, with as many
/// inliers. Judge the candidates by more than the score (registration: by free space,
/// alignLevelPair in scan_registration.h).
/// @throw std::invalid_argument for bad settings (checkLevelAlignmentSettings).
std::vector<LevelCandidate> levelAlignmentCandidates(const PointSamples& target,
                                                     const PointSamples& source,
                                                     const LevelAlignmentSettings& settings);

} // namespace rf
