/// @file
/// @brief registerScans: overlap graph, pairwise ICP, graph centre, pose graph.
#include "operators/registration/scan_registration.h"

#include "engine/errors.h"
#include "operators/registration/overlap_graph.h"
#include "operators/registration/pair_selection.h"
#include "operators/registration/survey_order.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <deque>
#include <map>
#include <memory>
#include <set>
#include <utility>

namespace rf {

namespace {

using Edges = std::vector<std::pair<std::size_t, std::size_t>>;

// Level: a coarse result with fewer inliers than this is not supported by the target.
constexpr double kMinCoarseInliers = 0.01;

// Higher is better: most inliers, then the lowest RMS; unconverged results lose to any converged.
bool isBetter(const IcpResult& a, const IcpResult& b) {
    if (a.converged != b.converged) return a.converged;
    if (a.inlierFraction != b.inlierFraction) return a.inlierFraction > b.inlierFraction;
    return a.rmsAfter < b.rmsAfter;
}

void requireUniqueNames(const std::vector<PointSamples>& scans) {
    std::map<std::string, std::size_t> seen;
    for (std::size_t k = 0; k < scans.size(); ++k)
        if (!seen.emplace(scans[k].scan, k).second)
            throw RuntimeError("register: two scans are named '" + scans[k].scan +
                               "'; the .aln names each scan once, so give them distinct names "
                               "(their sidecars' \"name\", or their file names)");
}

std::string pairName(const std::vector<std::string>& names, const PairRegistration& pair) {
    return names[pair.target] + "–" + names[pair.source];
}

std::string numberText(double value) {
    char text[32];
    std::snprintf(text, sizeof text, "%g", value);
    return text;
}

enum class Stage { Overlap, Aligned };

std::string disconnection(Stage stage, const std::vector<std::vector<std::size_t>>& groups,
                                   const std::vector<std::string>& names,
                                   const std::vector<PairRegistration>& pairs,
                                   const ScanRegistrationSettings& settings) {
    std::string unconverged, conflicting;
    for (const PairRegistration& pair : pairs) {
        if (pair.status == PairStatus::NotConverged)
            unconverged += (unconverged.empty() ? "" : ", ") + pairName(names, pair);
        if (pair.status == PairStatus::FreeSpaceConflict)
            conflicting += (conflicting.empty() ? "" : ", ") + pairName(names, pair);
    }
    const bool isGiven = settings.initial == InitialPoses::Given;
    const std::string minOverlap = "min_overlap " + numberText(settings.minOverlap);
    std::string message = "register: the scans fall into " + std::to_string(groups.size()) +
                          " groups that no pair joins: " + describeGroups(groups, names) + ". ";
    if (stage == Stage::Overlap)
        message += "Under the given poses no pair across them shares at least " + minOverlap +
                   " of its occupied cells";
    else if (isGiven)
        message += "No pair across them that overlaps converged in ICP";
    else
        message += "No pair across them converged in ICP with at least " + minOverlap +
                   " once aligned";
    if (!unconverged.empty()) message += " (not converged: " + unconverged + ")";
    if (!conflicting.empty())
        message += "; the pairs " + conflicting + " converged but were refused: their pose puts " +
                   "surfaces where the other scan saw through (more than max free-space " +
                   "violation " + numberText(settings.maxFreeSpaceViolation) +
                   "), the mark of a wrong turn or a shift by a repeated structure's pitch";
    message += ". Lower min_overlap, add scans that overlap both groups, or register each group "
               "on its own";
    // Level's searched pairs are chosen by levelPartners; max_partners caps only Given's.
    if (isGiven && stage == Stage::Aligned && settings.maxPartners > 0 &&
        static_cast<std::size_t>(settings.maxPartners + 1) < names.size())
        message += "; only each scan's max_partners " + std::to_string(settings.maxPartners) +
                   " largest overlaps were aligned: raise max_partners (0: every overlapping "
                   "pair)";
    if (isGiven) message += " (or use `initial: level` if the scans are not pre-aligned)";
    else if (settings.levelPartners > 0 &&
             static_cast<std::size_t>(2 * settings.levelPartners + 1) < names.size())
        message += "; only scans at most level_partners " +
                   std::to_string(settings.levelPartners) + " apart in name order were paired: "
                   "name the scans in the order they were taken, or raise level_partners (0: "
                   "every pair)";
    return message;
}

PairRegistration alignGiven(const PointIndex& target, const PointSamples& source,
                            const ScanRegistrationSettings& settings) {
    PairRegistration pair;
    pair.icp = alignPointToPlane(target, source, RigidMotion::Identity(), settings.icp);
    pair.status = pair.icp.converged ? PairStatus::Kept : PairStatus::NotConverged;
    return pair;
}

// Free space both ways at `motion`: the larger violation fraction, the smaller agreement one.
struct Consistency {
    double violation = 0, agreement = 0;
    bool supported = false;
};

// With these margins (m, fraction of the range): the result's, or the looser screening's.
Consistency consistency(const FreeSpacePanorama& targetSpace, const PointSamples& targetSamples,
                        const FreeSpacePanorama& sourceSpace, const PointSamples& source,
                        const RigidMotion& motion, double marginM, double marginFraction) {
    const FreeSpaceTally into = targetSpace.test(source, motion, marginM, marginFraction);
    const FreeSpaceTally back =
        sourceSpace.test(targetSamples, rigidInverse(motion), marginM, marginFraction);
    return {std::max(into.fraction(), back.fraction()),
            std::min(into.agreementFraction(), back.agreementFraction())};
}

// a before b: supported first (agreeing at least minCandidateAgreement, and after ICP some
// inliers), then the lesser violation (ties: neither).
bool moreConsistent(const Consistency& a, const Consistency& b) {
    if (a.supported != b.supported) return a.supported;
    return a.violation < b.violation;
}

// Level: a before b among refined candidates. Those free space accepts (supported, violating no
// more than the pair's gate) come first, and among them the better fit: a shift below free
// space's margin (0.3 m) violates as little as the truth, but fits less of the source. Among
// the others, the least violating, so that a refused pair reports its best reading.
bool betterRefined(const Consistency& ca, const IcpResult& a, const Consistency& cb,
                   const IcpResult& b, double maxViolation) {
    const bool acceptedA = ca.supported && ca.violation <= maxViolation;
    const bool acceptedB = cb.supported && cb.violation <= maxViolation;
    if (acceptedA != acceptedB) return acceptedA;
    if (acceptedA) return isBetter(a, b);
    return moreConsistent(ca, cb) || (!moreConsistent(cb, ca) && isBetter(a, b));
}

// Level: the status of pair.icp: not converged, without overlap (against the cells), refused by
// free space (with the result's margins), or kept.
void judgeLevelResult(PairRegistration& pair, const FreeSpacePanorama& targetSpace,
                      const PointSamples& targetSamples, const FreeSpacePanorama& sourceSpace,
                      const PointSamples& source, const CellSet& targetCells,
                      const CellSet& sourceCells, const ScanRegistrationSettings& settings) {
    if (!pair.icp.converged) {
        pair.status = PairStatus::NotConverged;
        return;
    }
    pair.freeSpaceViolation =
        consistency(targetSpace, targetSamples, sourceSpace, source, pair.icp.motion,
                    settings.freeSpace.marginM, settings.freeSpace.marginFraction)
            .violation;
    pair.overlap = overlapFraction(
        targetCells, movedCells(sourceCells, settings.overlapCell, pair.icp.motion));
    pair.status = pair.overlap < settings.minOverlap ? PairStatus::NoOverlap
                  : pair.freeSpaceViolation > settings.maxFreeSpaceViolation
                      ? PairStatus::FreeSpaceConflict
                      : PairStatus::Kept;
}

// Level: poses by composing the edges outward from the anchor, breadth first in edge order.
std::vector<RigidMotion> chainedPoses(std::size_t scans, std::size_t anchor,
                                      const std::vector<PoseGraphEdge>& edges) {
    std::vector<RigidMotion> poses(scans, RigidMotion::Identity());
    std::vector<bool> isPlaced(scans, false);
    isPlaced[anchor] = true;
    std::deque<std::size_t> queue{anchor};
    while (!queue.empty()) {
        const std::size_t at = queue.front();
        queue.pop_front();
        for (const PoseGraphEdge& e : edges) {
            // x_target = relative · x_source, so pose_source = pose_target · relative.
            if (e.target == at && !isPlaced[e.source]) {
                poses[e.source] = poses[at] * e.relative;
                isPlaced[e.source] = true;
                queue.push_back(e.source);
            } else if (e.source == at && !isPlaced[e.target]) {
                poses[e.target] = poses[at] * rigidInverse(e.relative);
                isPlaced[e.target] = true;
                queue.push_back(e.target);
            }
        }
    }
    return poses;
}

using AlignPair = std::function<PairRegistration(const PointIndex&, const PairRegistration&)>;

// Aligns every pair by `align`, by target, so each target's k-d tree is built once and freed
// after its last pair: one target is held at a time (dense targets are large). The pairs of one
// target share its tree (read only) and may run at once.
void alignByTarget(std::vector<PairRegistration>& pairs, const std::vector<PointSamples>& scans,
                   const TargetLoader& loadTarget, const ForEachIndex& eachPair,
                   const AlignPair& align) {
    std::stable_sort(pairs.begin(), pairs.end(),
                     [](const PairRegistration& a, const PairRegistration& b) {
                         return a.target != b.target ? a.target < b.target : a.source < b.source;
                     });
    for (std::size_t begin = 0; begin < pairs.size();) {
        const std::size_t target = pairs[begin].target;
        std::size_t end = begin;
        while (end < pairs.size() && pairs[end].target == target) ++end;
        const PointIndex index(loadTarget ? loadTarget(target) : scans[target]);
        eachPair(end - begin, [&](std::size_t k) {
            PairRegistration& pair = pairs[begin + k];
            PairRegistration aligned = align(index, pair);
            aligned.target = pair.target, aligned.source = pair.source;
            pair = std::move(aligned);
        });
        begin = end;
    }
}

struct GraphSolution {
    std::vector<std::vector<std::size_t>> groups; ///< when the kept pairs do not join up
    std::size_t identityScan = 0;
    std::vector<RigidMotion> poses;
    int iterations = 0;
};

// The pose graph over the kept pairs, anchored at its centre, from `start` (per scan, into any
// one frame) or, when empty, from the edges composed outward from the anchor. Marks the pairs
// it drops as outliers, and sets every graph pair's residual.
GraphSolution solveKeptPairs(std::size_t n, std::vector<PairRegistration>& pairs,
                        const ScanRegistrationSettings& settings,
                        const std::vector<RigidMotion>& start) {
    std::vector<PoseGraphEdge> edges;
    std::vector<std::size_t> pairOfEdge;
    Edges aligned;
    for (std::size_t k = 0; k < pairs.size(); ++k) {
        const PairRegistration& p = pairs[k];
        if (p.status != PairStatus::Kept) continue;
        PoseGraphEdge edge{p.target, p.source, p.icp.motion, graphInformation(p.icp, settings)};
        edge.leverage = p.icp.leverage;
        edges.push_back(edge);
        pairOfEdge.push_back(k);
        aligned.emplace_back(p.target, p.source);
    }
    GraphSolution solution;
    solution.poses.assign(n, RigidMotion::Identity());
    auto groups = connectedGroups(n, aligned);
    if (groups.size() > 1) {
        solution.groups = std::move(groups);
        return solution;
    }
    solution.identityScan = n == 1 ? 0 : graphCentre(n, edges);
    if (edges.empty()) return solution;
    const bool isGiven = settings.initial == InitialPoses::Given;
    std::vector<RigidMotion> initial =
        !start.empty() ? start
        : isGiven      ? std::vector<RigidMotion>(n, RigidMotion::Identity())
                       : chainedPoses(n, solution.identityScan, edges);
    // The start's frame need not be the anchor's (Given: the common frame); re-anchor it there.
    const RigidMotion toAnchor = rigidInverse(initial[solution.identityScan]);
    for (RigidMotion& pose : initial) pose = toAnchor * pose;
    const PoseGraphResult solved =
        solvePoseGraph(solution.identityScan, edges, initial, settings.poseGraph);
    solution.poses = solved.poses;
    solution.iterations = solved.iterations;
    for (std::size_t e = 0; e < edges.size(); ++e) {
        PairRegistration& pair = pairs[pairOfEdge[e]];
        pair.residual = solved.edgeResiduals[e];
        pair.status = solved.edgeKept[e] ? PairStatus::Kept : PairStatus::DroppedOutlier;
    }
    return solution;
}

// Level, closeLoops: the pairs that overlap under the solved poses (their occupancies moved
// into the anchor's frame) and were not kept by the first pass, or not tried, in (target,
// source) order.
std::vector<PairRegistration> pairsToClose(const std::vector<PairRegistration>& pairs,
                                           const std::vector<CellSet>& cells,
                                           const std::vector<RigidMotion>& poses,
                                           const ScanRegistrationSettings& settings) {
    std::set<std::pair<std::size_t, std::size_t>> kept;
    for (const PairRegistration& p : pairs)
        if (p.status == PairStatus::Kept) kept.emplace(p.target, p.source);
    std::vector<CellSet> placed;
    placed.reserve(cells.size());
    for (std::size_t k = 0; k < cells.size(); ++k)
        placed.push_back(movedCells(cells[k], settings.overlapCell, poses[k]));
    std::vector<PairRegistration> closing;
    for (const OverlapPair& o :
         strongestPairs(cells.size(), overlappingPairs(placed, settings.minOverlap),
                        static_cast<std::size_t>(settings.maxPartners))) {
        if (kept.count({o.first, o.second})) continue;
        PairRegistration pair;
        pair.target = o.first, pair.source = o.second;
        closing.push_back(pair);
    }
    return closing;
}

// The first pass's pairs and the second's, in (target, source) order. A pair both tried keeps
// the first's record unless the second kept it: why the search failed says more than a closure
// that failed too.
std::vector<PairRegistration> mergedPairs(std::vector<PairRegistration> first,
                                          std::vector<PairRegistration> second) {
    std::map<std::pair<std::size_t, std::size_t>, PairRegistration> byPair;
    for (PairRegistration& p : first) byPair[{p.target, p.source}] = std::move(p);
    for (PairRegistration& p : second) {
        const auto [at, isNew] = byPair.try_emplace({p.target, p.source}, p);
        if (!isNew && p.status == PairStatus::Kept) at->second = std::move(p);
    }
    std::vector<PairRegistration> merged;
    merged.reserve(byPair.size());
    for (auto& [key, p] : byPair) merged.push_back(std::move(p));
    return merged;
}

} // namespace

PairRegistration alignLevelPair(const PointIndex& target, const PointSamples& targetSamples,
                                const PointSamples& source, const CellSet& targetCells,
                                const CellSet& sourceCells,
                                const ScanRegistrationSettings& settings,
                                std::vector<LevelTrial>* trials) {
    PairRegistration pair;
    const FreeSpacePanorama targetSpace(targetSamples, settings.freeSpace);
    const FreeSpacePanorama sourceSpace(source, settings.freeSpace);
    const double minAgreement = settings.minCandidateAgreement;
    const double resultMarginM = settings.freeSpace.marginM;
    const double resultMarginFraction = settings.freeSpace.marginFraction;
    LevelAlignmentSettings search = settings.level;
    search.candidates = std::max(settings.levelScreened, 1);
    const std::vector<LevelCandidate> candidates =
        levelAlignmentCandidates(targetSamples, source, search);
    pair.candidates = static_cast<int>(candidates.size());
    // The footprint's order is a poor guide; free space where a candidate starts is a good one
    // (ties keep the footprint's order).
    std::vector<std::pair<Consistency, std::size_t>> screened;
    for (std::size_t k = 0; k < candidates.size(); ++k) {
        Consistency c = consistency(targetSpace, targetSamples, sourceSpace, source,
                                    candidates[k].motion, settings.levelScreenMarginM,
                                    settings.levelScreenMarginFraction);
        c.supported = c.agreement >= minAgreement;
        screened.emplace_back(c, k);
    }
    std::stable_sort(screened.begin(), screened.end(), [](const auto& a, const auto& b) {
        return moreConsistent(a.first, b.first);
    });
    screened.resize(std::min(screened.size(), static_cast<std::size_t>(std::max(settings.levelRefined, 1))));
    // The refined through the coarse scales only (on a subset of the source, cheap); the best
    // one then through all of them. A wrong yaw shows at the coarse scales already, but not in
    // the inlier fraction: a quarter turn that puts both scanners' dense near ground together
    // explains more of the source than the truth. It shows in free space: the rest of the
    // source lands where the target saw through. So free space accepts or refuses first, and
    // only then does the fit decide (betterRefined).
    IcpSettings coarse = settings.icp;
    if (coarse.maxDistances.size() > 1) coarse.maxDistances.pop_back();
    bool hasResult = false;
    Consistency bestConsistency;
    IcpResult best;
    for (const auto& [start, k] : screened) {
        IcpResult result = alignPointToPlane(target, source, candidates[k].motion, coarse);
        Consistency c = consistency(targetSpace, targetSamples, sourceSpace, source, result.motion,
                                    resultMarginM, resultMarginFraction);
        // A source moved off the target agrees with a little near ground and violates nothing;
        // ICP then finds no correspondence at all.
        c.supported = c.agreement >= minAgreement && result.inlierFraction >= kMinCoarseInliers;
        if (trials)
            trials->push_back({candidates[k].motion, start.violation, start.agreement, result,
                               c.violation, c.agreement});
        const bool better =
            !hasResult || betterRefined(c, result, bestConsistency, best, settings.maxFreeSpaceViolation);
        if (better) {
            best = std::move(result);
            bestConsistency = c;
        }
        hasResult = true;
    }
    if (hasResult) {
        const int coarseIterations = best.iterations;
        pair.icp = settings.icp.maxDistances.size() > 1
                       ? alignPointToPlane(target, source, best.motion, settings.icp)
                       : best;
        if (settings.icp.maxDistances.size() > 1) pair.icp.iterations += coarseIterations;
    }
    judgeLevelResult(pair, targetSpace, targetSamples, sourceSpace, source, targetCells,
                     sourceCells, settings);
    return pair;
}

PairRegistration alignPairFromPoses(const PointIndex& target, const PointSamples& targetSamples,
                                    const PointSamples& source, const CellSet& targetCells,
                                    const CellSet& sourceCells, const RigidMotion& start,
                                    const ScanRegistrationSettings& settings) {
    PairRegistration pair;
    pair.fromPoses = true;
    pair.icp = alignPointToPlane(target, source, start, settings.icp);
    const FreeSpacePanorama targetSpace(targetSamples, settings.freeSpace);
    const FreeSpacePanorama sourceSpace(source, settings.freeSpace);
    judgeLevelResult(pair, targetSpace, targetSamples, sourceSpace, source, targetCells,
                     sourceCells, settings);
    return pair;
}

const char* pairStatusName(PairStatus status) {
    switch (status) {
    case PairStatus::Kept: return "kept";
    case PairStatus::DroppedOutlier: return "dropped_outlier";
    case PairStatus::NotConverged: return "not_converged";
    case PairStatus::NoOverlap: return "no_overlap";
    case PairStatus::FreeSpaceConflict: return "free_space_conflict";
    }
    return "unknown";
}

Eigen::Matrix<double, 6, 6> graphInformation(const IcpResult& icp,
                                             const ScanRegistrationSettings& settings) {
    return icp.information * std::pow(icp.inlierFraction, settings.inlierWeightExponent);
}

ScanRegistration registerScans(const std::vector<PointSamples>& scans,
                               const std::vector<CellSet>& occupancy,
                               const ScanRegistrationSettings& settings,
                               const TargetLoader& loadTarget, const ForEachIndex& forEach,
                               const PairProgress& progress) {
    if (scans.empty()) throw RuntimeError("register: no scans to register");
    if (settings.maxPartners < 0)
        throw RuntimeError("register: maxPartners must be >= 0 (0: every overlapping pair), got " +
                           std::to_string(settings.maxPartners));
    if (settings.levelPartners < 0)
        throw RuntimeError("register: levelPartners must be >= 0 (0: every pair), got " +
                           std::to_string(settings.levelPartners));
    if (!(settings.inlierWeightExponent >= 0) || !std::isfinite(settings.inlierWeightExponent))
        throw RuntimeError("register: inlierWeightExponent must be a finite number >= 0, got " +
                           numberText(settings.inlierWeightExponent));
    requireUniqueNames(scans);
    ScanRegistration result;
    for (const PointSamples& s : scans) result.scans.push_back(s.scan);
    const std::size_t n = scans.size();
    const bool isGiven = settings.initial == InitialPoses::Given;

    std::vector<CellSet> cells;
    cells.reserve(n);
    for (std::size_t k = 0; k < n; ++k)
        cells.push_back(k < occupancy.size() && !occupancy[k].empty()
                            ? occupancy[k]
                            : occupiedCells(scans[k], RigidMotion::Identity(),
                                            settings.overlapCell));

    std::vector<PairRegistration> pairs;
    if (isGiven) {
        const std::vector<OverlapPair> overlapping = overlappingPairs(cells, settings.minOverlap);
        for (const OverlapPair& p :
             strongestPairs(n, overlapping, static_cast<std::size_t>(settings.maxPartners))) {
            PairRegistration pair;
            pair.target = p.first, pair.source = p.second, pair.overlap = p.overlap;
            pairs.push_back(pair);
        }
        Edges overlappingEdges;
        for (const OverlapPair& p : overlapping) overlappingEdges.emplace_back(p.first, p.second);
        const auto groups = connectedGroups(n, overlappingEdges);
        if (groups.size() > 1) {
            result.poses.assign(n, RigidMotion::Identity());
            result.failure = disconnection(Stage::Overlap, groups, result.scans, pairs, settings);
            result.pairs = std::move(pairs);
            return result;
        }
    } else {
        // Neighbours in the order the survey took the scans, as their names number them (s2
        // before s10), whatever order they arrive in.
        const auto partners = static_cast<std::size_t>(std::max(settings.levelPartners, 0));
        const std::vector<std::size_t> order = surveyOrder(result.scans);
        std::vector<std::size_t> place(n);
        for (std::size_t k = 0; k < n; ++k) place[order[k]] = k;
        for (std::size_t i = 0; i < n; ++i)
            for (std::size_t j = i + 1; j < n; ++j) {
                const std::size_t a = std::min(place[i], place[j]), b = std::max(place[i], place[j]);
                const std::size_t apart = std::min(b - a, n - (b - a));  // around the order
                if (partners != 0 && apart > partners) continue;
                PairRegistration pair;
                pair.target = i, pair.source = j;
                pairs.push_back(pair);
            }
    }

    const ForEachIndex spread =
        forEach ? forEach
                : [](std::size_t count, const std::function<void(std::size_t)>& body) {
                      for (std::size_t k = 0; k < count; ++k) body(k);
                  };
    // Pairs are the unit of a registration's minutes; `planned` grows once, by the closures.
    std::atomic<std::size_t> pairsAligned{0}, pairsPlanned{pairs.size()};
    const ForEachIndex eachPair = [&](std::size_t count,
                                      const std::function<void(std::size_t)>& body) {
        spread(count, [&](std::size_t k) {
            body(k);
            const std::size_t done = ++pairsAligned;
            if (progress) progress(done, pairsPlanned.load());
        });
    };
    if (progress) progress(0, pairs.size());
    alignByTarget(pairs, scans, loadTarget, eachPair,
                  [&](const PointIndex& index, const PairRegistration& pair) {
                      if (!isGiven)
                          return alignLevelPair(index, scans[pair.target], scans[pair.source],
                                                cells[pair.target], cells[pair.source], settings);
                      // The overlap stays the one under the given poses, which chose the pair.
                      PairRegistration aligned = alignGiven(index, scans[pair.source], settings);
                      aligned.overlap = pair.overlap;
                      return aligned;
                  });
    GraphSolution solution = solveKeptPairs(n, pairs, settings, {});
    if (!solution.groups.empty()) {
        result.poses.assign(n, RigidMotion::Identity());
        result.failure = disconnection(Stage::Aligned, solution.groups, result.scans, pairs, settings);
        result.pairs = std::move(pairs);
        return result;
    }
    if (!isGiven && settings.closeLoops) {
        std::vector<PairRegistration> closing =
            pairsToClose(pairs, cells, solution.poses, settings);
        if (!closing.empty()) {
            pairsPlanned += closing.size();
            if (progress) progress(pairsAligned.load(), pairsPlanned.load());
            alignByTarget(closing, scans, loadTarget, eachPair,
                          [&](const PointIndex& index, const PairRegistration& pair) {
                              const RigidMotion start = rigidInverse(solution.poses[pair.target]) *
                                                        solution.poses[pair.source];
                              return alignPairFromPoses(index, scans[pair.target],
                                                        scans[pair.source], cells[pair.target],
                                                        cells[pair.source], start, settings);
                          });
            const bool anyKept = std::any_of(closing.begin(), closing.end(), [](const auto& p) {
                return p.status == PairStatus::Kept;
            });
            pairs = mergedPairs(std::move(pairs), std::move(closing));
            if (anyKept) solution = solveKeptPairs(n, pairs, settings, solution.poses);
        }
    }
    result.identityScan = solution.identityScan;
    result.poses = std::move(solution.poses);
    result.poseGraphIterations = solution.iterations;
    result.pairs = std::move(pairs);
    return result;
}

} // namespace rf
