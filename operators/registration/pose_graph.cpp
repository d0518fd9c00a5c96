/// @file
/// @brief The pose graph: Levenberg–Marquardt over SE(3) with left increments, sparse LDLT,
/// outlier edges dropped while the graph stays connected; the graph's centre by hop counts.
#include "operators/registration/pose_graph.h"

#include "operators/registration/overlap_graph.h"

#include <Eigen/Geometry>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <stdexcept>
#include <string>

namespace rf {

namespace {

using Matrix6 = Eigen::Matrix<double, 6, 6>;
using Vector6 = Eigen::Matrix<double, 6, 1>;

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
    Eigen::Matrix3d m;
    m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
    return m;
}

// m · exp(ξ) · m⁻¹ = exp(Ad(m) ξ) for ξ = (ω, v): moves an increment across a motion.
Matrix6 adjoint(const RigidMotion& m) {
    const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
    Matrix6 ad = Matrix6::Zero();
    ad.topLeftCorner<3, 3>() = r;
    ad.bottomRightCorner<3, 3>() = r;
    ad.bottomLeftCorner<3, 3>() = skew(m.topRightCorner<3, 1>()) * r;
    return ad;
}

// (rotation vector, translation) of a motion near the identity: the residual's coordinates, the
// same (rx, ry, rz, tx, ty, tz) as ICP's information.
Vector6 errorOf(const RigidMotion& m) {
    const Eigen::AngleAxisd angleAxis(Eigen::Matrix3d(m.topLeftCorner<3, 3>()));
    Vector6 e;
    e.head<3>() = angleAxis.angle() * angleAxis.axis();
    e.tail<3>() = m.topRightCorner<3, 1>();
    return e;
}

// Applies a left increment as ICP does: p' = δR p + v, the rotation re-orthonormalized.
RigidMotion incremented(const RigidMotion& m, const Vector6& step) {
    const Eigen::Vector3d omega = step.head<3>();
    const double angle = omega.norm();
    RigidMotion delta = RigidMotion::Identity();
    if (angle > 0)
        delta.topLeftCorner<3, 3>() = Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix();
    delta.topRightCorner<3, 1>() = step.tail<3>();
    RigidMotion result = delta * m;
    result.topLeftCorner<3, 3>() =
        Eigen::Quaterniond(Eigen::Matrix3d(result.topLeftCorner<3, 3>())).normalized().toRotationMatrix();
    return result;
}

// e = log(T_t⁻¹ T_s Z⁻¹): zero when the poses agree with the measurement.
Vector6 edgeError(const PoseGraphEdge& edge, const std::vector<RigidMotion>& poses) {
    return errorOf(rigidInverse(poses[edge.target]) * poses[edge.source] * rigidInverse(edge.relative));
}

double costOf(const std::vector<PoseGraphEdge>& edges, const std::vector<bool>& kept,
              const std::vector<RigidMotion>& poses) {
    double cost = 0;
    for (std::size_t k = 0; k < edges.size(); ++k) {
        if (!kept[k]) continue;
        const Vector6 e = edgeError(edges[k], poses);
        cost += e.dot(edges[k].information * e);
    }
    return cost;
}

bool isConnected(std::size_t scans, const std::vector<PoseGraphEdge>& edges,
                 const std::vector<bool>& kept) {
    std::vector<std::pair<std::size_t, std::size_t>> pairs;
    for (std::size_t k = 0; k < edges.size(); ++k)
        if (kept[k]) pairs.emplace_back(edges[k].target, edges[k].source);
    return connectedGroups(scans, pairs).size() <= 1;
}

void checkEdges(std::size_t scans, const std::vector<PoseGraphEdge>& edges) {
    for (std::size_t k = 0; k < edges.size(); ++k)
        if (edges[k].target >= scans || edges[k].source >= scans || edges[k].target == edges[k].source)
            throw std::invalid_argument(
                "pose graph edge " + std::to_string(k) + " (" + std::to_string(edges[k].target) +
                " ← " + std::to_string(edges[k].source) + "): its scans must be two different "
                "indices below " + std::to_string(scans));
    if (!isConnected(scans, edges, std::vector<bool>(edges.size(), true)))
        throw std::invalid_argument("pose graph of " + std::to_string(scans) +
                                    " scans is not connected: every scan needs a path of edges "
                                    "to every other");
}

// Levenberg–Marquardt over the kept edges, the anchor fixed; returns the iterations taken.
int solveKept(std::size_t anchor, const std::vector<PoseGraphEdge>& edges,
              const std::vector<bool>& kept, std::vector<RigidMotion>& poses,
              const PoseGraphSettings& settings) {
    const std::size_t scans = poses.size();
    if (scans < 2) return 0;
    const auto unknown = [&](std::size_t scan) {
        return static_cast<Eigen::Index>(6 * (scan < anchor ? scan : scan - 1));
    };
    const auto size = static_cast<Eigen::Index>(6 * (scans - 1));
    double cost = costOf(edges, kept, poses);
    double lambda = 1e-6;
    int iterations = 0;
    for (; iterations < settings.maxIterations; ++iterations) {
        std::vector<Eigen::Triplet<double>> triplets;
        Eigen::VectorXd gradient = Eigen::VectorXd::Zero(size);
        Eigen::VectorXd diagonal = Eigen::VectorXd::Zero(size);
        const auto add = [&](std::size_t a, std::size_t b, const Matrix6& block) {
            if (a == anchor || b == anchor) return;
            for (Eigen::Index i = 0; i < 6; ++i)
                for (Eigen::Index j = 0; j < 6; ++j)
                    if (block(i, j) != 0)
                        triplets.emplace_back(unknown(a) + i, unknown(b) + j, block(i, j));
        };
        for (std::size_t k = 0; k < edges.size(); ++k) {
            if (!kept[k]) continue;
            const PoseGraphEdge& edge = edges[k];
            const Vector6 e = edgeError(edge, poses);
            // e(δ) ≈ e + A (δ_source − δ_target), A = Ad(T_target⁻¹).
            const Matrix6 a = adjoint(rigidInverse(poses[edge.target]));
            const Matrix6 h = a.transpose() * edge.information * a;
            const Vector6 g = a.transpose() * (edge.information * e);
            add(edge.source, edge.source, h);
            add(edge.target, edge.target, h);
            add(edge.source, edge.target, -h);
            add(edge.target, edge.source, -h);
            if (edge.source != anchor) {
                gradient.segment<6>(unknown(edge.source)) += g;
                diagonal.segment<6>(unknown(edge.source)) += h.diagonal();
            }
            if (edge.target != anchor) {
                gradient.segment<6>(unknown(edge.target)) -= g;
                diagonal.segment<6>(unknown(edge.target)) += h.diagonal();
            }
        }
        bool improved = false;
        while (!improved && lambda < 1e12) {
            std::vector<Eigen::Triplet<double>> damped = triplets;
            for (Eigen::Index i = 0; i < size; ++i)
                damped.emplace_back(i, i, lambda * std::max(diagonal(i), 1e-12));
            Eigen::SparseMatrix<double> system(size, size);
            system.setFromTriplets(damped.begin(), damped.end());
            const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(system);
            if (ldlt.info() != Eigen::Success) {
                lambda *= 10;
                continue;
            }
            const Eigen::VectorXd step = ldlt.solve(-gradient);
            std::vector<RigidMotion> trial = poses;
            for (std::size_t s = 0; s < scans; ++s)
                if (s != anchor) trial[s] = incremented(poses[s], step.segment<6>(unknown(s)));
            const double trialCost = costOf(edges, kept, trial);
            if (trialCost <= cost) {
                const bool negligible = cost - trialCost <= 1e-15 * std::max(cost, 1e-300) ||
                                        step.lpNorm<Eigen::Infinity>() < 1e-12;
                poses = std::move(trial);
                cost = trialCost;
                lambda = std::max(lambda / 10, 1e-12);
                improved = true;
                if (negligible) return iterations + 1;
            } else {
                lambda *= 10;
            }
        }
        if (!improved) break;
    }
    return iterations;
}

} // namespace

std::size_t graphCentre(std::size_t scans, const std::vector<PoseGraphEdge>& edges) {
    checkEdges(scans, edges);
    std::vector<std::vector<std::size_t>> neighbours(scans);
    std::vector<double> information(scans, 0.0);
    for (const PoseGraphEdge& edge : edges) {
        neighbours[edge.target].push_back(edge.source);
        neighbours[edge.source].push_back(edge.target);
        information[edge.target] += edge.information.trace();
        information[edge.source] += edge.information.trace();
    }
    std::size_t best = 0;
    std::size_t bestEccentricity = std::numeric_limits<std::size_t>::max();
    for (std::size_t start = 0; start < scans; ++start) {
        std::vector<std::size_t> hops(scans, std::numeric_limits<std::size_t>::max());
        std::queue<std::size_t> queue;
        hops[start] = 0;
        queue.push(start);
        std::size_t eccentricity = 0;
        while (!queue.empty()) {
            const std::size_t at = queue.front();
            queue.pop();
            eccentricity = std::max(eccentricity, hops[at]);
            for (const std::size_t next : neighbours[at])
                if (hops[next] == std::numeric_limits<std::size_t>::max()) {
                    hops[next] = hops[at] + 1;
                    queue.push(next);
                }
        }
        if (eccentricity < bestEccentricity ||
            (eccentricity == bestEccentricity && information[start] > information[best])) {
            best = start;
            bestEccentricity = eccentricity;
        }
    }
    return best;
}

PoseGraphResult solvePoseGraph(std::size_t anchor, const std::vector<PoseGraphEdge>& edges,
                               const std::vector<RigidMotion>& initialPoses,
                               const PoseGraphSettings& settings) {
    const std::size_t scans = initialPoses.size();
    if (anchor >= scans)
        throw std::invalid_argument("pose graph anchor " + std::to_string(anchor) +
                                    " is not one of the " + std::to_string(scans) + " scans");
    if (settings.maxIterations < 1 || !(settings.outlierFactor > 1) ||
        !(settings.outlierMinDistance >= 0))
        throw std::invalid_argument("pose graph settings: maxIterations must be at least 1, "
                                    "outlierFactor more than 1 and outlierMinDistance >= 0");
    checkEdges(scans, edges);
    PoseGraphResult result;
    // Every pose relative to the anchor's: the anchor's frame is the answer's frame.
    const RigidMotion toAnchor = rigidInverse(initialPoses[anchor]);
    for (const RigidMotion& pose : initialPoses) result.poses.push_back(toAnchor * pose);
    result.poses[anchor] = RigidMotion::Identity();
    result.edgeKept.assign(edges.size(), true);
    result.iterations += solveKept(anchor, edges, result.edgeKept, result.poses, settings);

    // Drop the worst outlier whose removal keeps the graph connected, solve again, repeat.
    for (std::size_t round = 0; round < edges.size(); ++round) {
        std::vector<double> residuals(edges.size()), tested(edges.size());
        std::vector<double> keptResiduals;
        for (std::size_t k = 0; k < edges.size(); ++k) {
            const Vector6 e = edgeError(edges[k], result.poses);
            residuals[k] = std::sqrt(std::max(0.0, e.dot(edges[k].information * e)));
            tested[k] = edges[k].leverage.isZero()
                            ? residuals[k]
                            : std::sqrt(std::max(0.0, e.dot(edges[k].leverage * e)));
            if (result.edgeKept[k]) keptResiduals.push_back(tested[k]);
        }
        std::nth_element(keptResiduals.begin(),
                         keptResiduals.begin() + static_cast<std::ptrdiff_t>(keptResiduals.size() / 2),
                         keptResiduals.end());
        const double median = keptResiduals[keptResiduals.size() / 2];
        std::vector<std::size_t> outliers;
        for (std::size_t k = 0; k < edges.size(); ++k)
            if (result.edgeKept[k] && tested[k] > settings.outlierFactor * median &&
                tested[k] > (edges[k].leverage.isZero() ? 1e-9 : settings.outlierMinDistance))
                outliers.push_back(k);
        std::stable_sort(outliers.begin(), outliers.end(),
                         [&](std::size_t a, std::size_t b) { return tested[a] > tested[b]; });
        bool dropped = false;
        for (const std::size_t k : outliers) {
            result.edgeKept[k] = false;
            if (isConnected(scans, edges, result.edgeKept)) {
                dropped = true;
                break;
            }
            result.edgeKept[k] = true;
        }
        result.edgeResiduals = residuals;
        if (!dropped) break;
        result.iterations += solveKept(anchor, edges, result.edgeKept, result.poses, settings);
    }
    return result;
}

} // namespace rf
