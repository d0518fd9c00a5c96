/// @file
/// @brief rangeflow-registration-pairs: the accuracy of ICP on the pairs of a ring of rendered
/// temple scans, for the choices registration makes (filtering, which samples, the normal gate,
/// the gates on the result), against the known truth (bench/RESULTS.md, issue 13).
///
///   rangeflow-registration-pairs [--scans N] [--width W] [--height H] [--gap G] [--raw]
///       [--target nss|dense] [--source nss|dense] [--max-points M] [--normal-angle DEG]
///       [--min-conditioning C] [--min-inliers F] [--coarse-normal-angle DEG]
///       [--distances D1,D2,...] [--bias] [--ellipse A,B] [--phase F] [--start-degrees D]
///       [--start-metres M] [--site temple|ruins] [--level [--level-screened N]
///       [--level-refined N] [--violations]] [--pair K] [--positions X,Y;X,Y;...]
///       [--min-range R] [--noise S] [--raw-points] [--reverse]
///       (--target and --source also take uniform:S and power:A, below)
///
/// Scanners on an ellipse A × B m around the temple (default 26 × 15; N of them, default 16, the
/// k-th at 360° (k + F) / N, F default 0.5; F 0 puts 8 of them at the ends, corners and sides'
/// middles); each scan rendered with
/// its own noise, filtered as register.yaml filters (5 passes; --raw: not), subsampled by 2, grid
/// normals (reach 0.3 m), returns within 40 m (test::renderedSamples). Pair k is scan k (target) and scan k + G (source),
/// the source moved by a random motion of D° (default 1) about a random axis and up to M m per axis
/// (default 0.17; D = M = 0 starts from the truth), then
/// aligned back from the identity. nss: normal-space sampling to --max-points (50,000); dense:
/// every return; uniform:S: one return per cell of S m, the lowest pixel (as sample_points
/// chooses the dense target; uniform:0.05 is register.yaml's); power:A: --max-points returns,
/// each normal-space bucket's share growing as its count to the power A (0 is nss). Per pair:
/// converged, inlier fraction, conditioning, motion sigma, the error (RMS over the source's
/// returns of |result − truth|, and degrees), the rotation error's axis; and the error of where
/// the source's scanner lands, along the scanners' baseline and across it (horizontal), in mm
/// and per million of the baseline, with the yaw error: a bias shared along a ring (the baseline
/// shortened, or turned) is one no loop closure sees.
/// --site: synth's scene. --level: the source moved instead by any yaw about z and up to 5 m in x
/// and y (a seed of 77), and aligned as `initial: level` does (alignLevelPair: the search's
/// candidates screened by free space, the least violating through ICP's coarse scales, the most
/// consistent through all); per refined candidate its error where it starts and after the coarse
/// scales, its free-space violations, so a wrong choice shows which score misled it.
/// --pair K: only pair K (the same motion as among all pairs; two scans rendered).
/// --positions: the scanners at these x,y (m) instead of on the ellipse, as many scans.
/// --min-range R: returns nearer than R m to their scanner are left out before sampling.
/// --noise S: the scanner's range noise times S (0: exact ranges; with --raw, exact returns).
/// --raw-points: the unfiltered returns, with the normals of the filtered image.
/// --reverse: each pair also the other way round (the target's samples to the source's, from
/// the same start), that result's error, and the error of the mean of both motions.
/// --violations (with --level): at the truth, which samples violate the other scan's free space.
/// --bias: at the true motion, the mean residual of the correspondences by kind (ground,
/// vertical, other; "curved": normals more than 10° apart), and the step each kind's gradient
/// alone would take.
#include "operators/filter.h"
#include "operators/registration/free_space.h"
#include "operators/registration/icp.h"
#include "operators/registration/level_alignment.h"
#include "operators/registration/overlap_graph.h"
#include "operators/registration/scan_registration.h"
#include "operators/registration/uniform_surface_sampling.h"
#include "tests/registration/rendered_samples.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

using namespace rf;

namespace {

struct Options {
    int scans = 16, width = 1800, height = 320, gap = 1;
    bool raw = false, bias = false, level = false, violations = false, reverse = false;
    std::string site = "temple";
    std::string target = "nss", source = "nss";
    std::size_t maxPoints = 50'000;
    double startDegrees = 1.0, startMetres = 0.17;
    double ellipseX = 26, ellipseY = 15, phase = 0.5;
    IcpSettings icp;
    LevelAlignmentSettings levelSettings;
    int levelScreened = 0, levelRefined = 0; // 0: registration's defaults
    int onlyPair = -1;                       // --pair K: align pair K alone (-1: every pair)
    std::vector<Eigen::Vector2d> positions;
    bool rawPoints = false; // --raw-points: unfiltered points, filtered normals
    double noiseScale = 1; // --noise S: times the scanner's range noise
    double minRange = 0; // --min-range: returns nearer their scanner than this are left out  // --positions: the scanners' x,y instead of the ellipse
};

// The scan's returns within 40 m of its scanner.
PointSamples renderScan(const Options& o, int k) {
    const double angle = 2 * std::numbers::pi * (k + o.phase) / o.scans;
    test::RenderedScan rendered;
    rendered.name = "s" + std::to_string(k);
    rendered.site = o.site;
    rendered.scanner = {o.ellipseX * std::cos(angle), o.ellipseY * std::sin(angle), 1.7};
    if (!o.positions.empty()) rendered.scanner = {o.positions[static_cast<std::size_t>(k)].x(), o.positions[static_cast<std::size_t>(k)].y(), 1.7};
    rendered.width = o.width;
    rendered.height = o.height;
    rendered.seed = static_cast<std::uint64_t>(k + 1);
    rendered.stride = 2;
    rendered.noiseScale = o.noiseScale;
    rendered.rawPoints = o.rawPoints;
    rendered.normalReach = 0.3;
    rendered.filterPasses = o.raw ? 0 : FilterSettings{}.passes;
    PointSamples returns = test::withinRange(test::renderedSamples(rendered));
    if (o.minRange <= 0) return returns;
    PointSamples far;
    far.scan = returns.scan;
    far.scanner = returns.scanner;
    const Eigen::Vector3d scanner(returns.scanner[0], returns.scanner[1], returns.scanner[2]);
    for (std::size_t i = 0; i < returns.size(); ++i)
        if ((returns.points[i].cast<double>() - scanner).norm() >= o.minRange) {
            far.points.push_back(returns.points[i]);
            far.normals.push_back(returns.normals[i]);
        }
    return far;
}

// Normal-space buckets whose shares grow as their counts to the power alpha (0: normal-space
// sampling's equal shares; towards 1 every return alike), at most maxPoints, each bucket its
// lowest-ranked returns.
PointSamples powerSubset(const PointSamples& samples, std::size_t maxPoints, double alpha) {
    const test::RankedBuckets buckets = test::rankedNormalBuckets(samples);
    const auto quota = [alpha](double lambda, std::size_t count) {
        return std::min<std::size_t>(
            count, static_cast<std::size_t>(lambda * std::pow(static_cast<double>(count), alpha)));
    };
    const auto total = [&](double lambda) {
        std::size_t t = 0;
        for (const auto& [bucket, members] : buckets) t += quota(lambda, members.size());
        return t;
    };
    // The largest λ whose shares fit, by bisection: above max count^(1 − α) every bucket is whole.
    double low = 0, high = 1;
    for (const auto& [bucket, members] : buckets)
        high = std::max(high, std::pow(static_cast<double>(members.size()), 1 - alpha));
    for (int step = 0; step < 100; ++step) {
        const double mid = 0.5 * (low + high);
        (total(mid) <= maxPoints ? low : high) = mid;
    }
    return test::takeFromBuckets(samples, buckets,
                                 [&](std::size_t count) { return quota(low, count); });
}

// nss, dense, uniform:S (one return per S m cell, the lowest pixel, as register's dense target
// is chosen) or power:A.
PointSamples samplesOf(const Options& o, const PointSamples& returns, const std::string& how) {
    if (how.rfind("power:", 0) == 0) return powerSubset(returns, o.maxPoints, std::stod(how.substr(6)));
    if (how.rfind("uniform:", 0) == 0) {
        UniformSurfaceSamplingSettings settings;
        settings.spacing = std::stod(how.substr(8));
        settings.maxPoints = 100'000'000;
        UniformSurfaceSampler sampler(returns.scan, returns.scanner, settings);
        for (std::size_t i = 0; i < returns.size(); ++i) {
            const Eigen::Vector3f& n = returns.normals[i];
            sampler.offer(i, returns.points[i].data(), {n.x(), n.y(), n.z()});
            if (i % 1'000'000 == 999'999) sampler.flush();
        }
        sampler.flush();
        return sampler.finish();
    }
    return how == "dense" ? returns : test::normalSpaceSubset(returns, o.maxPoints);
}

// The residuals at the true motion, by kind of surface, and the step each kind's gradient
// alone takes through the whole system: where a bias comes from.
void printBias(const Options& o, const PointIndex& index, const PointSamples& source,
               const RigidMotion& truth) {
    const PointSamples& target = index.samples();
    struct Match {
        Eigen::Vector3d point, normal;
        double residual;
        int kind;
    };
    std::vector<Match> matches;
    const Eigen::Matrix3d rotation = truth.topLeftCorner<3, 3>();
    const Eigen::Vector3d translation = truth.topRightCorner<3, 1>();
    const double finest = o.icp.maxDistances.back();
    const double cosGate = std::cos(o.icp.maxNormalAngleDeg * std::numbers::pi / 180);
    for (std::size_t i = 0; i < source.size(); ++i) {
        const Eigen::Vector3d p = rotation * source.points[i].cast<double>() + translation;
        const std::ptrdiff_t j = index.nearest(p.cast<float>(), o.icp.neighbourReach);
        if (j < 0) continue;
        const Eigen::Vector3d nt = target.normals[static_cast<std::size_t>(j)].cast<double>();
        const Eigen::Vector3d ns = rotation * source.normals[i].cast<double>();
        if (nt.dot(ns) < cosGate) continue;
        const Eigen::Vector3d n = (nt + ns).normalized();
        const double r = (p - target.points[static_cast<std::size_t>(j)].cast<double>()).dot(n);
        if (std::abs(r) > finest) continue;
        int kind = std::abs(n.z()) > 0.9 ? 0 : std::abs(n.z()) < 0.2 ? 1 : 2;
        if (nt.dot(ns) < std::cos(std::numbers::pi / 18)) kind = 3;
        matches.push_back({p, n, r, kind});
    }
    if (matches.size() < 6) return;
    std::vector<double> absolute;
    for (const Match& m : matches) absolute.push_back(std::abs(m.residual));
    std::nth_element(absolute.begin(), absolute.begin() + static_cast<std::ptrdiff_t>(absolute.size() / 2),
                     absolute.end());
    const double scale = 4.685 * std::max(1.4826 * absolute[absolute.size() / 2], 0.002);
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    for (const Match& m : matches) centre += m.point;
    centre /= static_cast<double>(matches.size());
    using Matrix6 = Eigen::Matrix<double, 6, 6>;
    using Vector6 = Eigen::Matrix<double, 6, 1>;
    std::array<Matrix6, 5> h;
    std::array<Vector6, 5> g;
    std::array<double, 5> count{}, sum{};
    for (int k = 0; k < 5; ++k) h[static_cast<std::size_t>(k)].setZero(), g[static_cast<std::size_t>(k)].setZero();
    for (const Match& m : matches) {
        const double u = std::abs(m.residual) / scale;
        const double w = u < 1 ? (1 - u * u) * (1 - u * u) : 0;
        Vector6 j;
        j.head<3>() = (m.point - centre).cross(m.normal);
        j.tail<3>() = m.normal;
        for (const int k : {m.kind, 4}) {
            const auto at = static_cast<std::size_t>(k);
            h[at] += w * j * j.transpose();
            g[at] += w * m.residual * j;
            count[at] += 1;
            sum[at] += m.residual;
        }
    }
    const char* names[5] = {"ground", "vertical", "other", "curved", "all"};
    for (std::size_t k = 0; k < 5; ++k) {
        const Vector6 step = h[4].ldlt().solve(-g[k]);
        std::printf("    %-8s %6.0f matches, mean residual %+.3f mm; its step %.4f deg, %.3f mm\n",
                    names[k], count[k], count[k] > 0 ? 1000 * sum[k] / count[k] : 0.0,
                    step.head<3>().norm() * 180 / std::numbers::pi, 1000 * step.tail<3>().norm());
    }
}


// --violations: which points violate a scan's free space at the truth, by kind, by how far
// before the bin's range, by elevation and by their range from their own scanner. Each bin is
// read alone and every sample counts (neighbourBins 0, minOwnRangeM 0): what the panorama's
// rules are there to exclude.
void printViolations(const PointSamples& space, const PointSamples& points, const RigidMotion& motion,
                     const char* label) {
    const FreeSpaceSettings fs;
    const Eigen::Vector3d scanner(space.scanner[0], space.scanner[1], space.scanner[2]);
    const int az = 360, el = 180;
    std::vector<float> nearest(static_cast<std::size_t>(az * el), std::numeric_limits<float>::infinity());
    std::vector<std::size_t> who(nearest.size(), 0);
    const double minCos = std::cos(fs.maxIncidenceDeg * std::numbers::pi / 180);
    const auto bin = [&](const Eigen::Vector3d& d) {
        const double a = std::atan2(d.y(), d.x()) * 180 / std::numbers::pi + 180;
        const double e = std::atan2(d.z(), std::hypot(d.x(), d.y())) * 180 / std::numbers::pi + 90;
        return static_cast<std::size_t>(std::clamp(static_cast<int>(e), 0, el - 1) * az +
                                        std::clamp(static_cast<int>(a), 0, az - 1));
    };
    for (std::size_t i = 0; i < space.size(); ++i) {
        const Eigen::Vector3d d = space.points[i].cast<double>() - scanner;
        const double r = d.norm();
        if (std::abs(space.normals[i].cast<double>().dot(d)) < minCos * r) continue;
        const std::size_t b = bin(d);
        if (r < nearest[b]) nearest[b] = static_cast<float>(r), who[b] = i;
    }
    const Eigen::Matrix3d R = motion.topLeftCorner<3, 3>();
    const Eigen::Vector3d t = motion.topRightCorner<3, 1>();
    std::size_t tested = 0, bad = 0;
    std::array<std::size_t, 4> byKind{}, byClaim{}, byDeficit{}, byElevation{}, byOwn{};
    for (std::size_t i = 0; i < points.size(); ++i) {
        const Eigen::Vector3d d = R * points.points[i].cast<double>() + t - scanner;
        const double r = d.norm();
        const Eigen::Vector3d n = R * points.normals[i].cast<double>();
        if (std::abs(n.dot(d)) < minCos * r) continue;
        const std::size_t b = bin(d);
        if (!std::isfinite(nearest[b])) continue;
        ++tested;
        const double margin = std::max(fs.marginM, fs.marginFraction * nearest[b]);
        if (r >= nearest[b] - margin) continue;
        ++bad;
        const auto kind = [](double nz) { nz = std::abs(nz); return nz > 0.9 ? 0 : nz < 0.3 ? 1 : 2; };
        ++byKind[static_cast<std::size_t>(kind(n.z()))];
        ++byClaim[static_cast<std::size_t>(kind(space.normals[who[b]].z()))];
        const double deficit = nearest[b] - r;
        ++byDeficit[deficit < 1 ? 0 : deficit < 3 ? 1 : deficit < 10 ? 2 : 3];
        const double e = std::atan2(d.z(), std::hypot(d.x(), d.y())) * 180 / std::numbers::pi;
        ++byElevation[e < -10 ? 0 : e < 0 ? 1 : e < 10 ? 2 : 3];
        const double own = (points.points[i].cast<double>() - Eigen::Vector3d(points.scanner[0], points.scanner[1], points.scanner[2])).norm();
        ++byOwn[own < 3 ? 0 : own < 5 ? 1 : own < 10 ? 2 : 3];
        if (bad % 40 == 1)
            std::printf("      %s viol: range %.2f nearest %.2f nz %.2f claim nz %.2f elev %.1f at (%.2f %.2f %.2f) claim (%.2f %.2f %.2f)\n",
                        label, r, nearest[b], n.z(), space.normals[who[b]].z(), e,
                        d.x() + scanner.x(), d.y() + scanner.y(), d.z() + scanner.z(),
                        space.points[who[b]].x(), space.points[who[b]].y(), space.points[who[b]].z());
    }
    std::printf("    %s: %zu of %zu violate; point kind ground/vertical/other %zu/%zu/%zu; bin claimed by "
                "%zu/%zu/%zu; deficit <1/1-3/3-10/>10 m %zu/%zu/%zu/%zu; elevation <-10/-10-0/0-10/>10 %zu/%zu/%zu/%zu\n",
                label, bad, tested, byKind[0], byKind[1], byKind[2], byClaim[0], byClaim[1], byClaim[2],
                byDeficit[0], byDeficit[1], byDeficit[2], byDeficit[3], byElevation[0], byElevation[1],
                byElevation[2], byElevation[3]);
    std::printf("      own range <3/3-5/5-10/>10 m %zu/%zu/%zu/%zu\n", byOwn[0], byOwn[1], byOwn[2], byOwn[3]);
}

// registration's alignLevelPair, printing each refined candidate against the truth.
IcpResult alignLevelPrinted(const Options& o, const PointIndex& index, const PointSamples& source,
                            const RigidMotion& truth) {
    ScanRegistrationSettings settings;
    settings.initial = InitialPoses::Level;
    settings.icp = o.icp;
    settings.level = o.levelSettings;
    if (o.levelScreened > 0) settings.levelScreened = o.levelScreened;
    if (o.levelRefined > 0) settings.levelRefined = o.levelRefined;
    std::vector<LevelTrial> trials;
    const PairRegistration pair = alignLevelPair(
        index, index.samples(), source,
        occupiedCells(index.samples(), RigidMotion::Identity(), settings.overlapCell),
        occupiedCells(source, RigidMotion::Identity(), settings.overlapCell), settings, &trials);
    for (const LevelTrial& t : trials)
        std::printf("    candidate free %.3f agree %.3f: start %7.2f deg %8.0f mm -> %d inliers %.3f rms "
                    "%.1f mm sigma %.2f mm free %.3f agree %.3f: %7.3f deg %8.1f mm\n",
                    t.startViolation, t.startAgreement, test::rotationDifferenceDeg(t.start, truth),
                    1000 * test::motionDifferenceRms(source, t.start, truth),
                    t.coarse.converged ? 1 : 0, t.coarse.inlierFraction, 1000 * t.coarse.rmsAfter,
                    1000 * t.coarse.motionSigma, t.violation, t.agreement,
                    test::rotationDifferenceDeg(t.coarse.motion, truth),
                    1000 * test::motionDifferenceRms(source, t.coarse.motion, truth));
    // Against the truth: the search's candidate nearest to it (by the error where it starts),
    // and ICP from the truth itself with free space at its result; a pair whose truth reads
    // above the gate is refused whatever the search finds.
    {
        LevelAlignmentSettings search = settings.level;
        search.candidates = settings.levelScreened;
        const std::vector<LevelCandidate> all =
            levelAlignmentCandidates(index.samples(), source, search);
        std::size_t nearest = 0;
        double nearestError = std::numeric_limits<double>::infinity();
        for (std::size_t k = 0; k < all.size(); ++k) {
            const double e = test::motionDifferenceRms(source, all[k].motion, truth);
            if (e < nearestError) nearestError = e, nearest = k;
        }
        if (!all.empty())
            std::printf("    nearest candidate to the truth: rank %zu of %zu (score %.3g, best %.3g): "
                        "%.2f deg, %.0f mm\n",
                        nearest + 1, all.size(), all[nearest].score, all[0].score,
                        test::rotationDifferenceDeg(all[nearest].motion, truth), 1000 * nearestError);
        const FreeSpacePanorama targetSpace(index.samples(), settings.freeSpace);
        const FreeSpacePanorama sourceSpace(source, settings.freeSpace);
        const IcpResult fromTruth = alignPointToPlane(index, source, truth, settings.icp);
        const FreeSpaceTally into = targetSpace.test(source, fromTruth.motion);
        const FreeSpaceTally back = sourceSpace.test(index.samples(), rigidInverse(fromTruth.motion));
        std::printf("    ICP from the truth: converged %d, inliers %.3f, conditioning %.4f, sigma %.3f mm, "
                    "%d iterations, %.3f mm; free space %.3f (into %.3f of %zu, back %.3f of %zu)\n",
                    fromTruth.converged ? 1 : 0, fromTruth.inlierFraction, fromTruth.conditioning,
                    1000 * fromTruth.motionSigma, fromTruth.iterations,
                    1000 * test::motionDifferenceRms(source, fromTruth.motion, truth),
                    std::max(into.fraction(), back.fraction()), into.fraction(), into.tested,
                    back.fraction(), back.tested);
        if (o.violations) {
            printViolations(index.samples(), source, truth, "into");
            printViolations(source, index.samples(), rigidInverse(truth), "back");
        }
    }
    std::printf("    %d candidates screened; %s, free-space violation %.3f; truth: yaw %.4f deg, "
                "x %.4f m, y %.4f m\n",
                pair.candidates, pairStatusName(pair.status), pair.freeSpaceViolation,
                std::atan2(truth(1, 0), truth(0, 0)) * 180 / std::numbers::pi, truth(0, 3), truth(1, 3));
    return pair.icp;
}

} // namespace

int main(int argc, char** argv) {
    Options o;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        const auto value = [&] {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "rangeflow-registration-pairs: %s needs a value\n", a.c_str());
                std::exit(2);
            }
            return std::string(argv[++i]);
        };
        if (a == "--scans") o.scans = std::stoi(value());
        else if (a == "--width") o.width = std::stoi(value());
        else if (a == "--height") o.height = std::stoi(value());
        else if (a == "--gap") o.gap = std::stoi(value());
        else if (a == "--raw") o.raw = true;
        else if (a == "--pair") o.onlyPair = std::stoi(value());
        else if (a == "--bias") o.bias = true;
        else if (a == "--violations") o.violations = true;
        else if (a == "--min-range") o.minRange = std::stod(value());
        else if (a == "--level") o.level = true;
        else if (a == "--site") o.site = value();
        else if (a == "--level-screened") o.levelScreened = std::stoi(value());
        else if (a == "--level-refined") o.levelRefined = std::stoi(value());
        else if (a == "--target") o.target = value();
        else if (a == "--source") o.source = value();
        else if (a == "--max-points") o.maxPoints = std::stoul(value());
        else if (a == "--ellipse") {
            const std::string v = value();
            o.ellipseX = std::stod(v.substr(0, v.find(',')));
            o.ellipseY = std::stod(v.substr(v.find(',') + 1));
        } else if (a == "--positions") {
            std::stringstream list(value());
            for (std::string xy; std::getline(list, xy, ';');)
                o.positions.emplace_back(std::stod(xy.substr(0, xy.find(','))), std::stod(xy.substr(xy.find(',') + 1)));
            o.scans = static_cast<int>(o.positions.size());
        } else if (a == "--reverse") o.reverse = true;
        else if (a == "--raw-points") o.rawPoints = true;
        else if (a == "--noise") o.noiseScale = std::stod(value());
        else if (a == "--phase") o.phase = std::stod(value());
        else if (a == "--start-degrees") o.startDegrees = std::stod(value());
        else if (a == "--start-metres") o.startMetres = std::stod(value());
        else if (a == "--normal-angle") o.icp.maxNormalAngleDeg = std::stod(value());
        else if (a == "--min-conditioning") o.icp.minConditioning = std::stod(value());
        else if (a == "--min-inliers") o.icp.minInlierFraction = std::stod(value());
        else if (a == "--coarse-normal-angle") o.icp.coarseNormalAngleDeg = std::stod(value());
        else if (a == "--distances") {
            o.icp.maxDistances.clear();
            std::stringstream list(value());
            for (std::string d; std::getline(list, d, ',');) o.icp.maxDistances.push_back(std::stod(d));
        }
        else {
            std::fprintf(stderr, "rangeflow-registration-pairs: unknown argument '%s' (see the "
                                 "file comment of bench/registration_pairs_main.cpp)\n", a.c_str());
            return 2;
        }
    }
    // Rendered when a pair first needs them, so --pair renders two scans.
    std::vector<std::optional<PointSamples>> rendered(static_cast<std::size_t>(o.scans));
    const auto scan = [&](int k) -> const PointSamples& {
        auto& slot = rendered[static_cast<std::size_t>(k)];
        if (!slot) slot = renderScan(o, k);
        return *slot;
    };
    std::mt19937_64 random(77);
    std::uniform_real_distribution<double> unit(-1, 1), offset(-1, 1);
    std::vector<double> errors, degrees;
    int converged = 0;
    for (int k = 0; k < o.scans; ++k) {
        const int j = (k + o.gap) % o.scans;
        // Every pair's motion is drawn, so pair K moves the same way alone or among the others.
        const Eigen::Vector3d axis(unit(random), unit(random), unit(random));
        const RigidMotion motion =
            o.level ? test::levelMotion(180 * unit(random), 5 * Eigen::Vector3d(offset(random), offset(random), 0))
                    : test::rigidMotion(axis, o.startDegrees,
                                                   o.startMetres * Eigen::Vector3d(offset(random), offset(random), offset(random)));
        if (o.onlyPair >= 0 && k != o.onlyPair) continue;
        const PointSamples target = samplesOf(o, scan(k), o.target);
        const PointSamples source = samplesOf(o, scan(j), o.source);
        const PointSamples moved = transformed(source, motion);
        const PointIndex index(target);
        const RigidMotion truth = rigidInverse(motion);
        const IcpResult r = o.level ? alignLevelPrinted(o, index, moved, truth)
                                    : alignPointToPlane(index, moved, RigidMotion::Identity(), o.icp);
        const double error = 1000 * test::motionDifferenceRms(moved, r.motion, truth);
        const double deg = test::rotationDifferenceDeg(r.motion, truth);
        const Eigen::AngleAxisd difference(Eigen::Matrix3d(r.motion.topLeftCorner<3, 3>().transpose() *
                                                           truth.topLeftCorner<3, 3>()));
        const Eigen::Vector3d axisDeg = difference.axis() * difference.angle() * 180 / std::numbers::pi;
        std::printf("%s-%s: converged %d, inliers %.3f, conditioning %.4f, sigma %.3f mm, error "
                    "%.3f mm %.4f deg (x %+.4f y %+.4f z %+.4f)\n",
                    target.scan.c_str(), source.scan.c_str(), r.converged ? 1 : 0,
                    r.inlierFraction, r.conditioning, 1000 * r.motionSigma, error, deg,
                    axisDeg.x(), axisDeg.y(), axisDeg.z());
        {
            // Where the source's scanner lands, along the scanners' baseline and across it: a
            // pair that shortens, lengthens or turns the baseline shrinks, grows or turns a ring
            // of scans, which no loop closure sees.
            const Eigen::Vector4d sourceScanner(moved.scanner[0], moved.scanner[1], moved.scanner[2], 1);
            const Eigen::Vector3d estimated = (r.motion * sourceScanner).head<3>();
            const Eigen::Vector3d trueScanner = (truth * sourceScanner).head<3>();
            const Eigen::Vector3d baseline =
                trueScanner - Eigen::Vector3d(target.scanner[0], target.scanner[1], target.scanner[2]);
            const double along = (estimated - trueScanner).dot(baseline.normalized());
            const Eigen::Vector3d side = Eigen::Vector3d::UnitZ().cross(baseline).normalized();
            const double across = (estimated - trueScanner).dot(side);
            const Eigen::AngleAxisd turn(Eigen::Matrix3d(truth.topLeftCorner<3, 3>().transpose() *
                                                         r.motion.topLeftCorner<3, 3>()));
            const double yaw = turn.angle() * turn.axis().z();
            std::printf("  baseline %.2f m: along it %+.3f mm (%+.1f ppm), across %+.3f mm (%+.1f ppm), yaw %+.2f mdeg\n",
                        baseline.norm(), 1000 * along, 1e6 * along / baseline.norm(), 1000 * across,
                        1e6 * across / baseline.norm(), yaw * 180e3 / std::numbers::pi);
        }
        if (o.bias) printBias(o, index, moved, truth);
        if (o.reverse) {
            // The other way round, in the scans' true frames from the same start: the target's
            // samples to the source's, read back as a motion of the moved source.
            const PointSamples backTarget = samplesOf(o, scan(j), o.target);
            const PointSamples backSource = samplesOf(o, scan(k), o.source);
            const PointIndex backIndex(backTarget);
            const IcpResult b = alignPointToPlane(backIndex, backSource, motion, o.icp);
            const RigidMotion fromBack = rigidInverse(b.motion) * truth;
            const RigidMotion step = fromBack * rigidInverse(r.motion);
            const Eigen::AngleAxisd turn(Eigen::Matrix3d(step.topLeftCorner<3, 3>()));
            RigidMotion half = RigidMotion::Identity();
            half.topLeftCorner<3, 3>() = Eigen::AngleAxisd(turn.angle() / 2, turn.axis()).toRotationMatrix();
            half.topRightCorner<3, 1>() = step.topRightCorner<3, 1>() / 2;
            const RigidMotion mean = half * r.motion;
            std::printf("  reverse: converged %d, inliers %.3f, sigma %.3f mm, error %.3f mm; mean of both %.3f mm\n",
                        b.converged ? 1 : 0, b.inlierFraction, 1000 * b.motionSigma,
                        1000 * test::motionDifferenceRms(moved, fromBack, truth),
                        1000 * test::motionDifferenceRms(moved, mean, truth));
        }
        errors.push_back(error);
        degrees.push_back(deg);
        converged += r.converged ? 1 : 0;
    }
    double sum = 0;
    for (const double e : errors) sum += e;
    std::printf("%d pairs (gap %d) of %dx%d: mean error %.3f mm, worst %.3f mm, worst %.4f deg, "
                "converged %d\n",
                o.scans, o.gap, o.width, o.height, sum / static_cast<double>(errors.size()),
                *std::max_element(errors.begin(), errors.end()),
                *std::max_element(degrees.begin(), degrees.end()), converged);
    return 0;
}
