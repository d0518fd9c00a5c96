/// @file
/// @brief Multi-scale point-to-plane ICP with a robust kernel over a nanoflann k-d tree.
#include "operators/registration/icp.h"

#include "operators/registration/icp_settling.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <nanoflann.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

namespace rf {

namespace {

using Matrix6 = Eigen::Matrix<double, 6, 6>;
using Vector6 = Eigen::Matrix<double, 6, 1>;

// nanoflann reads the points through this adaptor: no copy into its own layout.
struct SampleCloud {
    const std::vector<Eigen::Vector3f>* points = nullptr;

    std::size_t kdtree_get_point_count() const { return points->size(); }
    float kdtree_get_pt(std::size_t index, std::size_t dim) const {
        return (*points)[index][static_cast<Eigen::Index>(dim)];
    }
    template <class Box> bool kdtree_get_bbox(Box&) const { return false; }
};

using KdTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, SampleCloud>,
                                                   SampleCloud, 3, std::uint32_t>;

struct Correspondence {
    std::uint32_t source = 0;
    std::uint32_t target = 0;
    Eigen::Vector3d normal; ///< the plane's: the target's, or both points' mean (symmetric)
    double residual = 0;
};

struct Pose {
    Eigen::Matrix3d rotation;
    Eigen::Vector3d translation;
};

Pose poseOf(const RigidMotion& motion) {
    return {motion.topLeftCorner<3, 3>(), motion.topRightCorner<3, 1>()};
}

RigidMotion motionOf(const Pose& pose) {
    RigidMotion motion = RigidMotion::Identity();
    motion.topLeftCorner<3, 3>() = pose.rotation;
    motion.topRightCorner<3, 1>() = pose.translation;
    return motion;
}

// Products of many small rotations drift off SO(3); the nearest rotation keeps them rigid.
Eigen::Matrix3d orthonormalized(const Eigen::Matrix3d& rotation) {
    return Eigen::Quaterniond(rotation).normalized().toRotationMatrix();
}

double medianOf(std::vector<double> values) {
    if (values.empty()) return 0;
    const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
    std::nth_element(values.begin(), middle, values.end());
    return *middle;
}

class Aligner {
public:
    Aligner(const PointIndex& target, const PointSamples& source, const IcpSettings& settings)
        : mTarget(target), mSource(source), mSettings(settings),
          mCosFine(std::cos(settings.maxNormalAngleDeg * std::numbers::pi / 180.0)),
          mCosCoarse(std::cos(settings.coarseNormalAngleDeg * std::numbers::pi / 180.0)) {}

    // The correspondences of every `stride`-th source point under `pose` at one scale, in
    // source order.
    void match(const Pose& pose, double maxDistance, std::vector<Correspondence>& out,
               std::size_t stride = 1) const {
        out.clear();
        const PointSamples& target = mTarget.samples();
        const double reach = std::max(maxDistance, mSettings.neighbourReach);
        const double cosNormal =
            maxDistance <= mSettings.maxDistances.back() ? mCosFine : mCosCoarse;
        for (std::size_t i = 0; i < mSource.size(); i += stride) {
            const Eigen::Vector3d p = pose.rotation * mSource.points[i].cast<double>() +
                                      pose.translation;
            const std::ptrdiff_t j = mTarget.nearest(p.cast<float>(), reach);
            if (j < 0) continue;
            const auto at = static_cast<std::size_t>(j);
            const Eigen::Vector3d n = target.normals[at].cast<double>();
            const Eigen::Vector3d sourceNormal = pose.rotation * mSource.normals[i].cast<double>();
            if (n.dot(sourceNormal) < cosNormal) continue;
            const Eigen::Vector3d plane =
                mSettings.objective == IcpObjective::Symmetric ? (n + sourceNormal).normalized() : n;
            const double r = (p - target.points[at].cast<double>()).dot(plane);
            if (std::abs(r) > maxDistance) continue;
            out.push_back({static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(at), plane, r});
        }
    }

    // One weight per correspondence from the kernel; the robust scale comes from the MAD.
    void weigh(const std::vector<Correspondence>& matches, std::vector<double>& weights) const {
        weights.assign(matches.size(), 1.0);
        if (matches.empty()) return;
        std::vector<double> absolute(matches.size());
        for (std::size_t k = 0; k < matches.size(); ++k) absolute[k] = std::abs(matches[k].residual);
        switch (mSettings.kernel) {
        case RobustKernel::Tukey: {
            const double c = 4.685 * robustScale(absolute);
            for (std::size_t k = 0; k < matches.size(); ++k) {
                const double u = absolute[k] / c;
                weights[k] = u < 1 ? (1 - u * u) * (1 - u * u) : 0.0;
            }
            break;
        }
        case RobustKernel::Huber: {
            const double c = 1.345 * robustScale(absolute);
            for (std::size_t k = 0; k < matches.size(); ++k)
                weights[k] = absolute[k] <= c ? 1.0 : c / absolute[k];
            break;
        }
        case RobustKernel::Trimmed: {
            // Keep the smallest residuals; ties at the cut go by source order, so the kept set
            // does not depend on the sort's implementation.
            std::vector<std::size_t> order(matches.size());
            for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
            std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
                return absolute[a] < absolute[b];
            });
            const auto kept = static_cast<std::size_t>(
                std::ceil(mSettings.trimmedFraction * static_cast<double>(matches.size())));
            for (std::size_t k = kept; k < order.size(); ++k) weights[order[k]] = 0.0;
            break;
        }
        }
    }

    // Accumulates JᵀWJ and JᵀWr over the correspondences under `pose`, rotations about `centre`.
    void normalEquations(const Pose& pose, const std::vector<Correspondence>& matches,
                         const std::vector<double>& weights, const Eigen::Vector3d& centre,
                         Matrix6& h, Vector6& g) const {
        h.setZero();
        g.setZero();
        for (std::size_t k = 0; k < matches.size(); ++k) {
            if (weights[k] == 0) continue;
            const Eigen::Vector3d moved =
                pose.rotation * mSource.points[matches[k].source].cast<double>() +
                pose.translation;
            const Eigen::Vector3d p = moved - centre;
            const Eigen::Vector3d& n = matches[k].normal;
            Vector6 j;
            j.head<3>() = p.cross(n);
            j.tail<3>() = n;
            // The symmetric plane turns with the source's normal, and the residual with it:
            // d/dω of d · (n_t + R n_s)/|n_t + R n_s|. Taking the plane as fixed leaves a step
            // that the next iteration repeats (the finest scale never settles, and pairs with a
            // weak direction walk along it: 74° from the truth on rendered pairs 45° apart).
            if (mSettings.objective == IcpObjective::Symmetric) {
                const Eigen::Vector3d sourceNormal =
                    pose.rotation * mSource.normals[matches[k].source].cast<double>();
                const Eigen::Vector3d sum =
                    mTarget.samples().normals[matches[k].target].cast<double>() + sourceNormal;
                const double length = sum.norm();
                const Eigen::Vector3d d =
                    moved - mTarget.samples().points[matches[k].target].cast<double>();
                j.head<3>() += (sourceNormal.cross(d) - matches[k].residual * sourceNormal.cross(n)) /
                               length;
            }
            h.selfadjointView<Eigen::Lower>().rankUpdate(j, weights[k]);
            g += weights[k] * matches[k].residual * j;
        }
        h.triangularView<Eigen::Upper>() = h.transpose();
    }

    double rmsOf(const std::vector<Correspondence>& matches) const {
        if (matches.empty()) return 0;
        double sum = 0;
        for (const Correspondence& c : matches) sum += c.residual * c.residual;
        return std::sqrt(sum / static_cast<double>(matches.size()));
    }

    Eigen::Vector3d centroidOf(const Pose& pose, const std::vector<Correspondence>& matches) const {
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        for (const Correspondence& c : matches)
            sum += pose.rotation * mSource.points[c.source].cast<double>() + pose.translation;
        return matches.empty() ? sum : Eigen::Vector3d(sum / static_cast<double>(matches.size()));
    }

    // Smallest over largest eigenvalue of the information about the centroid, rotations in
    // metres at the inliers' RMS radius.
    double conditioningOf(const Pose& pose, const std::vector<Correspondence>& matches,
                          const std::vector<double>& weights) const {
        if (matches.size() < 6) return 0;
        const Eigen::Vector3d centre = centroidOf(pose, matches);
        double radiusSquared = 0;
        for (const Correspondence& c : matches)
            radiusSquared += (pose.rotation * mSource.points[c.source].cast<double>() +
                              pose.translation - centre)
                                 .squaredNorm();
        const double radius = std::sqrt(radiusSquared / static_cast<double>(matches.size()));
        if (!(radius > 0)) return 0;
        Matrix6 h;
        Vector6 g;
        normalEquations(pose, matches, weights, centre, h, g);
        Vector6 scale = Vector6::Ones();
        scale.head<3>().setConstant(1.0 / radius);
        const Matrix6 scaled = scale.asDiagonal() * h * scale.asDiagonal();
        const Eigen::SelfAdjointEigenSolver<Matrix6> eigen(scaled, Eigen::EigenvaluesOnly);
        const double largest = eigen.eigenvalues()(5);
        return largest > 0 ? std::max(0.0, eigen.eigenvalues()(0)) / largest : 0.0;
    }

    // The mean over the matches' moved source points of JᵀJ, J = ∂point/∂increment =
    // [−[p]× | I] about the origin.
    Matrix6 leverageOf(const Pose& pose, const std::vector<Correspondence>& matches) const {
        Matrix6 spread = Matrix6::Zero();
        for (const Correspondence& c : matches) {
            const Eigen::Vector3d p =
                pose.rotation * mSource.points[c.source].cast<double>() + pose.translation;
            Eigen::Matrix<double, 3, 6> j;
            j.leftCols<3>() << 0, p.z(), -p.y(), -p.z(), 0, p.x(), p.y(), -p.x(), 0;
            j.rightCols<3>().setIdentity();
            spread.noalias() += j.transpose() * j;
        }
        return matches.empty() ? spread : Matrix6(spread / static_cast<double>(matches.size()));
    }

    // RMS over the matches of sqrt(trace(J Σ Jᵀ)), Σ = information⁻¹: the mean of
    // trace(Σ JᵀJ) is trace(Σ · leverage).
    static double motionSigmaOf(std::size_t matches, const Matrix6& leverage,
                                const Matrix6& information) {
        constexpr double kFree = std::numeric_limits<double>::infinity();
        if (matches < 6) return kFree;
        const Eigen::LDLT<Matrix6> ldlt(information);
        if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return kFree;
        const double variance = ldlt.solve(leverage).trace();
        return variance >= 0 && std::isfinite(variance) ? std::sqrt(variance) : kFree;
    }

private:
    double robustScale(const std::vector<double>& absolute) const {
        return std::max(1.4826 * medianOf(absolute), mSettings.minResidualScale);
    }

    const PointIndex& mTarget;
    const PointSamples& mSource;
    const IcpSettings& mSettings;
    double mCosFine, mCosCoarse;
};

[[noreturn]] void badSetting(const std::string& what) {
    throw std::invalid_argument("ICP setting " + what);
}

// Before the finest scale's full-size iterations: a wrong start that coarse scales have led
// to a partial fit (the ground alone, one wall) shows it on a subset already, at half the
// thresholds, and is given up instead of iterated.
bool isHopeless(const Aligner& aligner, const Pose& pose, const IcpSettings& settings,
                std::size_t sourceSize, std::vector<Correspondence>& matches,
                std::vector<double>& weights) {
    const std::size_t stride = std::max<std::size_t>(1, sourceSize / settings.coarseSamples);
    aligner.match(pose, settings.maxDistances.back(), matches, stride);
    aligner.weigh(matches, weights);
    const double sampled = std::ceil(static_cast<double>(sourceSize) / static_cast<double>(stride));
    const double inliers = sampled > 0 ? static_cast<double>(matches.size()) / sampled : 0.0;
    return inliers < 0.5 * settings.minInlierFraction ||
           aligner.conditioningOf(pose, matches, weights) < 0.5 * settings.minConditioning;
}

} // namespace

void checkIcpSettings(const IcpSettings& s) {
    if (s.maxDistances.empty()) badSetting("maxDistances is empty: give at least one distance");
    for (std::size_t k = 0; k < s.maxDistances.size(); ++k) {
        const double d = s.maxDistances[k];
        if (!(d > 0) || !std::isfinite(d))
            badSetting("maxDistances[" + std::to_string(k) + "] = " + std::to_string(d) +
                       ": must be a positive number of metres");
        if (k > 0 && d > s.maxDistances[k - 1])
            badSetting("maxDistances must not increase (coarse to fine): [" +
                       std::to_string(k) + "] = " + std::to_string(d) + " after " +
                       std::to_string(s.maxDistances[k - 1]));
    }
    if (!(s.neighbourReach > 0) || !std::isfinite(s.neighbourReach))
        badSetting("neighbourReach = " + std::to_string(s.neighbourReach) +
                   ": must be a positive number of metres");
    if (!(s.coarseNormalAngleDeg > 0 && s.coarseNormalAngleDeg <= 180))
        badSetting("coarseNormalAngleDeg = " + std::to_string(s.coarseNormalAngleDeg) +
                   ": must be in (0, 180]");
    if (!(s.maxNormalAngleDeg > 0 && s.maxNormalAngleDeg <= 180))
        badSetting("maxNormalAngleDeg = " + std::to_string(s.maxNormalAngleDeg) +
                   ": must be in (0, 180]");
    if (s.maxIterationsPerScale < 1)
        badSetting("maxIterationsPerScale = " + std::to_string(s.maxIterationsPerScale) +
                   ": must be at least 1");
    if (!(s.convergedRotation >= 0) || !(s.convergedTranslation >= 0))
        badSetting("convergedRotation and convergedTranslation must be >= 0");
    if (!(s.trimmedFraction > 0 && s.trimmedFraction <= 1))
        badSetting("trimmedFraction = " + std::to_string(s.trimmedFraction) +
                   ": must be in (0, 1]");
    if (!(s.minResidualScale > 0))
        badSetting("minResidualScale = " + std::to_string(s.minResidualScale) +
                   ": must be a positive number of metres");
    if (!(s.minInlierFraction >= 0 && s.minInlierFraction <= 1))
        badSetting("minInlierFraction = " + std::to_string(s.minInlierFraction) +
                   ": must be in [0, 1]");
    if (s.coarseSamples < 1) badSetting("coarseSamples = 0: must be at least 1");
    if (!(s.maxMotionSigma > 0))
        badSetting("maxMotionSigma = " + std::to_string(s.maxMotionSigma) +
                   ": must be a positive number of metres");
    if (!(s.minConditioning >= 0 && s.minConditioning <= 1))
        badSetting("minConditioning = " + std::to_string(s.minConditioning) +
                   ": must be in [0, 1]");
}

struct PointIndex::Impl {
    PointSamples samples;
    SampleCloud cloud;
    KdTree tree;

    explicit Impl(PointSamples s)
        : samples(std::move(s)), cloud{&samples.points},
          tree(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {}
};

PointIndex::PointIndex(PointSamples samples) {
    if (samples.normals.size() != samples.points.size())
        throw std::invalid_argument("samples of scan '" + samples.scan + "': " +
                                    std::to_string(samples.points.size()) + " points but " +
                                    std::to_string(samples.normals.size()) +
                                    " normals; they must be as many");
    mImpl = std::make_unique<Impl>(std::move(samples));
}

PointIndex::~PointIndex() = default;

const PointSamples& PointIndex::samples() const { return mImpl->samples; }

std::ptrdiff_t PointIndex::nearest(const Eigen::Vector3f& query, double maxDistance) const {
    if (mImpl->samples.points.empty()) return -1;
    std::uint32_t index = 0;
    float distanceSquared = 0;
    nanoflann::KNNResultSet<float, std::uint32_t> result(1);
    result.init(&index, &distanceSquared);
    mImpl->tree.findNeighbors(result, query.data(), nanoflann::SearchParams());
    if (result.size() == 0 ||
        static_cast<double>(distanceSquared) > maxDistance * maxDistance)
        return -1;
    return static_cast<std::ptrdiff_t>(index);
}

IcpResult alignPointToPlane(const PointIndex& target, const PointSamples& source,
                            const RigidMotion& initial, const IcpSettings& settings) {
    checkIcpSettings(settings);
    if (source.normals.size() != source.points.size())
        throw std::invalid_argument("samples of scan '" + source.scan + "': " +
                                    std::to_string(source.points.size()) + " points but " +
                                    std::to_string(source.normals.size()) +
                                    " normals; they must be as many");
    const Aligner aligner(target, source, settings);
    const double finest = settings.maxDistances.back();
    IcpResult result;
    Pose pose = poseOf(initial);
    pose.rotation = orthonormalized(pose.rotation);

    std::vector<Correspondence> matches;
    std::vector<double> weights;
    aligner.match(pose, finest, matches);
    result.rmsBefore = aligner.rmsOf(matches);

    // Coarse scales only bring the motion within reach of the next; the result stands or falls
    // with the finest.
    bool finestConverged = false;
    for (std::size_t scale = 0; scale < settings.maxDistances.size(); ++scale) {
        const double distance = settings.maxDistances[scale];
        // Coarse scales only need the motion roughly: a subset of the source is enough.
        const bool finestScale = scale + 1 == settings.maxDistances.size();
        const std::size_t stride =
            finestScale ? 1 : std::max<std::size_t>(1, source.size() / settings.coarseSamples);
        if (finestScale && scale > 0 &&
            isHopeless(aligner, pose, settings, source.size(), matches, weights))
            break;
        bool scaleConverged = false;
        SettlingWindow recent;
        for (int iteration = 0; iteration < settings.maxIterationsPerScale; ++iteration) {
            aligner.match(pose, distance, matches, stride);
            if (matches.size() < 6) break;
            aligner.weigh(matches, weights);
            // Rotations about the matches' centroid keep the 6×6 system well scaled however far
            // the frame's origin is from the data.
            const Eigen::Vector3d centre = aligner.centroidOf(pose, matches);
            Matrix6 h;
            Vector6 g;
            aligner.normalEquations(pose, matches, weights, centre, h, g);
            // A direction no residual constrains (a plane's slide) gets no step instead of a
            // singular system: a damping far below any constrained direction's curvature.
            h.diagonal().array() += 1e-9 * h.diagonal().maxCoeff();
            const Eigen::LDLT<Matrix6> ldlt(h);
            if (ldlt.info() != Eigen::Success) break;
            const Vector6 step = ldlt.solve(-g);
            if (!step.allFinite()) break;
            ++result.iterations;
            const Eigen::Vector3d omega = step.head<3>();
            const double angle = omega.norm();
            const Eigen::Matrix3d delta =
                angle > 0 ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix()
                          : Eigen::Matrix3d::Identity();
            // p' = centre + δR (p − centre) + v, applied on the left of the current motion.
            const RigidMotion before = motionOf(pose);
            pose.rotation = orthonormalized(delta * pose.rotation);
            pose.translation = delta * (pose.translation - centre) + centre + step.tail<3>();
            if (recent.step(before, motionOf(pose), centre, settings.convergedRotation,
                            settings.convergedTranslation)) {
                scaleConverged = true;
                break;
            }
        }
        finestConverged = scaleConverged;
    }

    aligner.match(pose, finest, matches);
    aligner.weigh(matches, weights);
    result.motion = motionOf(pose);
    result.rmsAfter = aligner.rmsOf(matches);
    result.correspondences = matches.size();
    result.inlierFraction =
        source.size() == 0 ? 0.0
                           : static_cast<double>(matches.size()) / static_cast<double>(source.size());
    Vector6 unused;
    aligner.normalEquations(pose, matches, weights, Eigen::Vector3d::Zero(), result.information,
                            unused);
    // JᵀWJ alone counts correspondences: a pair with many noisy ones would outweigh a tighter
    // pair with fewer. Divided by the residuals' variance it is an inverse covariance, comparable
    // across pairs; the floor keeps a near-perfect fit from claiming more than the samples' noise.
    double weightSum = 0, weightedSquares = 0;
    for (std::size_t k = 0; k < matches.size(); ++k) {
        weightSum += weights[k];
        weightedSquares += weights[k] * matches[k].residual * matches[k].residual;
    }
    const double floor = settings.minResidualScale * settings.minResidualScale;
    result.residualVariance = std::max(weightSum > 0 ? weightedSquares / weightSum : 0.0, floor);
    result.information /= result.residualVariance;
    result.conditioning = aligner.conditioningOf(pose, matches, weights);
    result.leverage = aligner.leverageOf(pose, matches);
    result.motionSigma = Aligner::motionSigmaOf(matches.size(), result.leverage, result.information);
    result.converged = finestConverged && result.inlierFraction >= settings.minInlierFraction &&
                       result.conditioning >= settings.minConditioning &&
                       result.motionSigma <= settings.maxMotionSigma;
    return result;
}

} // namespace rf
