/// @file
/// @brief Registration of a set of scans from their samples (seed §3.3): which pairs overlap,
/// each pair's initial estimate and point-to-plane ICP, the identity scan at the graph's centre
/// (§3.3.3) and a least-squares pose graph over every aligned pair, so loops spread the error
/// instead of accumulating it along chains.
///
/// Initial estimates:
///   - Given: the scans' current frames are the common frame (sidecar transforms, a transform
///     node, an .aln applied before): ICP starts at the identity, and the overlap graph is the
///     scans' coarse occupancy in that frame (pairs at or above minOverlap; of those, each
///     scan's maxPartners largest and a tree that joins them, pair_selection.h).
///   - Level: the scans are in unrelated frames (no pre-alignment), from a level scanner. Their
///     frames say nothing about which pairs overlap, so the pairs tried are those near in survey
///     order (levelPartners; 0: every pair): the level search's
///     candidates (yaw + translation), each refined by ICP's coarse scales, the best (converged,
///     most inliers, then the lowest RMS) refined through all of them; the pair's overlap is then
///     measured under that motion, and a pair below minOverlap is not used. A scene that is the
///     same turned about z (the synthetic temple, by 180°) matches two scans from opposite sides
///     as well as it matches neighbours; free space and the pose graph's outlier test stand
///     against that. Every pair tried costs one level search: n · levelPartners for n scans.
///     Once those pairs join every scan, the pairs that overlap under the solved poses and were
///     not kept (or not tried) are aligned again by ICP from the poses, the loops closed, and
///     the pose graph solved again (closeLoops): one ICP per such pair, no search.
/// A pair whose ICP did not converge is reported and not used; so is one the pose graph drops as
/// an outlier. Deterministic: pairs in (target, source) index order, each a pure function of its
/// two scans (those of one target may run at once), no randomness.
#pragma once

#include "operators/registration/icp.h"
#include "operators/registration/free_space.h"
#include "operators/registration/level_alignment.h"
#include "operators/registration/overlap_graph.h"
#include "operators/registration/point_samples.h"
#include "operators/registration/pose_graph.h"

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

namespace rf {

enum class InitialPoses { Given, Level };

struct ScanRegistrationSettings {
    InitialPoses initial = InitialPoses::Given;
    double minOverlap = 0.3;  ///< shared coarse cells over the smaller scan's cells
    double overlapCell = 1.0; ///< m: the occupancy grid's cells (those of the CellSets given)
    /// A pair's edge in the pose graph carries ICP's information times inlierFraction^this
    /// (>= 0). The information assumes independent residuals; pairs that explain less of the
    /// source (far or oblique views: 12 m apart on the facade, 0.2–0.47 against 0.6–0.8 for
    /// neighbours) are also the ones off by a bias it cannot see (4 mm against 0.2–0.8 mm), so
    /// they count for less. Measured (bench/RESULTS.md, issue 13): 2 takes the facade's worst
    /// pose from 5.8 to 4.6 mm; 4 to 4.0 mm, and a loop of such pairs would then count for
    /// almost nothing.
    double inlierWeightExponent = 2;
    IcpSettings icp;
    LevelAlignmentSettings level;
    /// Level: the candidates, and the result, against each scan's free space (free_space.h).
    FreeSpaceSettings freeSpace;
    /// Level: a candidate where fewer than this fraction of either scan's tested samples lie on
    /// what the other saw (free_space.h's agreements) is no pose: a source moved off the target
    /// meets no free space either. Screened where it starts, and again after coarse ICP.
    double minCandidateAgreement = 0.05;
    /// Level: the search's best candidates (this many, at most) are screened by free space where
    /// they start, and the `levelRefined` least violating go through ICP. The footprint's order
    /// is a poor guide (on the ruin the truth ranked 1st–35th of 40, behind quarter turns); the
    /// violation at the start already tells them apart (truth 0.001–0.013, the wrong ones that
    /// ICP would take 0.046 and more), and costs far less than ICP.
    int levelScreened = 40;
    int levelRefined = 8;
    /// Level: the margins (m, fraction of the range) of the screening where candidates start.
    /// A right candidate is the search's cells and yaw steps away from the truth (up to 3.6°
    /// and 0.8 m measured), so its far walls stand a metre off where they belong; with the
    /// result's margins (FreeSpaceSettings, 0.3 m / 3 %) that reads as violations, and on the
    /// ruin such candidates ranked 24th–26th of 40, behind quarter turns, and were never
    /// refined. With 1 m / 5 % they rank among the first 8 (8 of 9 rendered ruin pairs right,
    /// against 6).
    double levelScreenMarginM = 1.0;
    double levelScreenMarginFraction = 0.05;
    /// Level: a pair whose result puts more than this fraction of either scan's samples where
    /// the other saw through (the larger of the two) is refused, free_space_conflict. Measured on
    /// the ruined temple (bench/RESULTS.md, issue 13, session 15), with free space claimed
    /// around each bin (FreeSpaceSettings::neighbourBins): right poses 0.000–0.008 at 3600 × 640
    /// and at the seed's size; wrong ones that converge 0.011 and more, mostly 0.03–0.12, but
    /// one half turn at 3600 × 640 reads 0.007. The pose graph's outlier test is the next guard
    /// for a wrong pose below the gate.
    double maxFreeSpaceViolation = 0.01;
    /// Level: a scan is searched against the scans at most this many places before or after it
    /// in survey order (survey_order.h: by name, numbers by value, so s2 before s10 and s100
    /// after s99), taken around (the last and the first are neighbours); 0: every pair.
    /// The frames say nothing about which scans overlap, so the order a survey took them in is
    /// the best guide there is: each scan overlaps
    /// the ones taken just before and after it. Every pair would be n(n−1)/2 searches, 7,140 for
    /// the seed's 120 scans, against 480 with 4; up to 9 scans, 4 tries every pair anyway.
    int levelPartners = 4;
    /// Level: once the searched pairs join every scan, the pairs that overlap (minOverlap) under
    /// the solved poses but were not kept, or not tried, are aligned again by ICP from those
    /// poses, judged as the searched ones, and the pose graph is solved again with them. They
    /// close the loops the search missed: a shift by a colonnade's pitch can fit a pair as well
    /// as the truth, but the chain of pairs around it says where the truth is.
    bool closeLoops = true;
    /// Given, and Level's loop closures: of the pairs that overlap, only each scan's this many
    /// largest overlaps are aligned (and a tree of the largest that joins every scan;
    /// pair_selection.h); 0: every overlapping pair. Scans around one object all overlap: a ring
    /// of 120 around the synthetic temple has 3,705 overlapping pairs, an ICP each, against at
    /// most 120 × this.
    int maxPartners = 6;
    PoseGraphSettings poseGraph;
};

enum class PairStatus {
    Kept,            ///< an edge of the final pose graph
    DroppedOutlier,  ///< its residual after the global solve was an outlier
    NotConverged,    ///< ICP did not converge (from any candidate)
    NoOverlap,       ///< Level: below minOverlap under the aligned motion
    FreeSpaceConflict, ///< Level: puts surfaces where the other scan saw through
};

/// "kept", "dropped_outlier", "not_converged", "no_overlap", "free_space_conflict".
const char* pairStatusName(PairStatus status);

struct PairRegistration {
    std::size_t target = 0, source = 0;  ///< scan indices, target < source
    /// Given: under the initial poses; Level: under the aligned motion.
    double overlap = 0;
    IcpResult icp;  ///< target ≈ icp.motion · source
    PairStatus status = PairStatus::NotConverged;
    double residual = 0;  ///< after the global solve; only for Kept and DroppedOutlier
    int candidates = 0;   ///< Level: the search's candidates screened; Given: 0
    /// Level: the larger fraction of either scan's samples the result puts in the other's free
    /// space; Given: 0 (not measured)
    double freeSpaceViolation = 0;
    /// Level: ICP started from the poses the searched pairs gave (closeLoops), not from the
    /// search; `candidates` is then 0. A searched pair keeps the search's record unless the
    /// closure kept it.
    bool fromPoses = false;
};

/// The pair's weight in the global solve: ICP's information times its inlier fraction to
/// settings.inlierWeightExponent (registration.json gives it as graph_information).
Eigen::Matrix<double, 6, 6> graphInformation(const IcpResult& icp,
                                             const ScanRegistrationSettings& settings);

/// Level: one refined candidate, for bench/ and tests (alignLevelPair's `trials`).
struct LevelTrial {
    RigidMotion start = RigidMotion::Identity(); ///< the search's candidate
    double startViolation = 0;  ///< free-space violation there
    double startAgreement = 0;  ///< the smaller of the two agreement fractions there
    IcpResult coarse;           ///< ICP through the coarse scales from there
    double violation = 0;       ///< free-space violation at coarse.motion
    double agreement = 0;       ///< the smaller agreement fraction at coarse.motion
};

struct ScanRegistration {
    std::vector<std::string> scans;   ///< PointSamples::scan, in input order
    std::size_t identityScan = 0;     ///< the anchor: its pose is the identity
    std::vector<RigidMotion> poses;   ///< per scan: its frame → the identity scan's frame
    std::vector<PairRegistration> pairs;  ///< every pair considered, in (target, source) order
    int poseGraphIterations = 0;
    /// Empty when registered. Else why not (the scans do not join up: the groups, the pairs
    /// that did not converge, what to do); `pairs` then holds what was tried, and the poses are
    /// the identity.
    std::string failure;
};

/// A scan's dense ICP target (uniform_surface_sampling.h), in the frame of its samples.
/// registerScans asks for targets in increasing scan index, each at most once per pass, and
/// holds one at a time, so they can wait on disk until then. Level with closeLoops makes a
/// second pass: its first request is for an index no greater than the last one before.
using TargetLoader = std::function<PointSamples(std::size_t scan)>;

/// Runs body(k) for every k in [0, count), possibly several at once (Context::forEachIndex).
using ForEachIndex =
    std::function<void(std::size_t count, const std::function<void(std::size_t)>& body)>;

/// Called after each pair is aligned (from any thread that aligned it): how many are, of how many
/// planned so far (the loop closures add theirs once the first pass is done).
using PairProgress = std::function<void(std::size_t aligned, std::size_t planned)>;

/// Level: aligns `source` to `target` (its index, and the samples the search and free space
/// use) from any yaw: the search's candidates screened by free space with the screening's
/// margins (agreeing with it at least minCandidateAgreement, then the least violating),
/// levelRefined of them through ICP's coarse scales, and the best of those through all: among
/// those free space accepts (within maxFreeSpaceViolation), the better fit, else the least
/// violating; status Kept, NotConverged,
/// NoOverlap (against the cells) or FreeSpaceConflict. `trials`, if given, receives every refined candidate.
PairRegistration alignLevelPair(const PointIndex& target, const PointSamples& targetSamples,
                                const PointSamples& source, const CellSet& targetCells,
                                const CellSet& sourceCells,
                                const ScanRegistrationSettings& settings,
                                std::vector<LevelTrial>* trials = nullptr);

/// Level: aligns `source` to `target` by ICP from `start` (the solved poses' relative motion),
/// judged as alignLevelPair judges its result; fromPoses is set.
PairRegistration alignPairFromPoses(const PointIndex& target, const PointSamples& targetSamples,
                                    const PointSamples& source, const CellSet& targetCells,
                                    const CellSet& sourceCells, const RigidMotion& start,
                                    const ScanRegistrationSettings& settings);

/// Registers `scans` (at least one; names unique), each with its occupancy in its own frame
/// (`occupancy[k]`, cells of settings.overlapCell; empty: the samples' cells). When the scans do
/// not form one connected graph of overlapping pairs (Given) or of aligned pairs (both), the
/// result's `failure` names the groups of scans, the pairs that did not converge and what to do
/// (lower min_overlap, add scans that overlap both). Each pair aligns the source's samples to
/// the target's dense target from `loadTarget`, or to the target's samples when it is empty;
/// the level search works on the samples either way. Level with closeLoops: once they join up,
/// a second pass of pairs from the solved poses (ScanRegistrationSettings::closeLoops), then the
/// pose graph again over every kept pair, anchored at that graph's centre. The pairs of one target are aligned
/// through `forEach` (serial when empty), each a pure function of its two scans, so the result
/// is the same however many run at once; `progress`, if given, hears of each.
/// @throw RuntimeError if there are no scans or the names repeat.
ScanRegistration registerScans(const std::vector<PointSamples>& scans,
                               const std::vector<CellSet>& occupancy,
                               const ScanRegistrationSettings& settings,
                               const TargetLoader& loadTarget = {},
                               const ForEachIndex& forEach = {},
                               const PairProgress& progress = {});

} // namespace rf
