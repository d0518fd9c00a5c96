/// @file
/// @brief FreeSpacePanorama: the nearest sample per direction bin, and the test against it.
#include "operators/registration/free_space.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

namespace rf {

namespace {
constexpr float kEmpty = std::numeric_limits<float>::infinity();
}

FreeSpacePanorama::FreeSpacePanorama(const PointSamples& scan, const FreeSpaceSettings& settings)
    : mSettings(settings), mScanner(scan.scanner[0], scan.scanner[1], scan.scanner[2]) {
    if (!(settings.binDeg > 0 && settings.binDeg <= 45))
        throw std::invalid_argument("free space binDeg = " + std::to_string(settings.binDeg) +
                                    ": must be in (0, 45]");
    if (!(settings.marginM >= 0) || !(settings.marginFraction >= 0))
        throw std::invalid_argument("free space margins must be >= 0");
    if (settings.neighbourBins < 0 || settings.neighbourBins > 8)
        throw std::invalid_argument("free space neighbourBins = " +
                                    std::to_string(settings.neighbourBins) + ": must be in [0, 8]");
    if (!(settings.minOwnRangeM >= 0) || !std::isfinite(settings.minOwnRangeM))
        throw std::invalid_argument("free space minOwnRangeM = " +
                                    std::to_string(settings.minOwnRangeM) + ": must be >= 0");
    if (!(settings.maxIncidenceDeg > 0 && settings.maxIncidenceDeg <= 90))
        throw std::invalid_argument("free space maxIncidenceDeg = " +
                                    std::to_string(settings.maxIncidenceDeg) + ": must be in (0, 90]");
    mAzimuthBins = static_cast<int>(std::ceil(360.0 / settings.binDeg));
    mElevationBins = static_cast<int>(std::ceil(180.0 / settings.binDeg));
    mNearest.assign(static_cast<std::size_t>(mAzimuthBins) * static_cast<std::size_t>(mElevationBins),
                    kEmpty);
    mMinCosine = std::cos(settings.maxIncidenceDeg * std::numbers::pi / 180);
    for (std::size_t i = 0; i < scan.size(); ++i) {
        const Eigen::Vector3d d = scan.points[i].cast<double>() - mScanner;
        const double range = d.norm();
        if (!(range >= settings.minOwnRangeM) || !(range > 0)) continue;
        if (std::abs(scan.normals[i].cast<double>().dot(d)) < mMinCosine * range) continue;
        float& nearest = mNearest[binOf(d)];
        nearest = std::min(nearest, static_cast<float>(range));
    }
    claimAround(settings.neighbourBins);
}

void FreeSpacePanorama::claimAround(int reach) {
    mAround = mNearest;
    if (reach <= 0) return;
    const auto width = static_cast<std::size_t>(mAzimuthBins);
    for (int e = 0; e < mElevationBins; ++e)
        for (int a = 0; a < mAzimuthBins; ++a) {
            float& out = mAround[static_cast<std::size_t>(e) * width + static_cast<std::size_t>(a)];
            // A bin without samples still claims nothing: what lies around it is no evidence
            // that the scan saw through it.
            if (out == kEmpty) continue;
            for (int ee = std::max(e - reach, 0); ee <= std::min(e + reach, mElevationBins - 1); ++ee)
                for (int da = -reach; da <= reach; ++da)
                    out = std::min(out, mNearest[static_cast<std::size_t>(ee) * width +
                                                 static_cast<std::size_t>((a + da + mAzimuthBins) %
                                                                          mAzimuthBins)]);
        }
}

std::size_t FreeSpacePanorama::binOf(const Eigen::Vector3d& d) const {
    constexpr double kDegrees = 180.0 / std::numbers::pi;
    const double azimuth = std::atan2(d.y(), d.x()) * kDegrees + 180.0;          // [0, 360]
    const double elevation = std::atan2(d.z(), std::hypot(d.x(), d.y())) * kDegrees + 90.0; // [0, 180]
    const int a = std::clamp(static_cast<int>(azimuth / mSettings.binDeg), 0, mAzimuthBins - 1);
    const int e = std::clamp(static_cast<int>(elevation / mSettings.binDeg), 0, mElevationBins - 1);
    return static_cast<std::size_t>(e) * static_cast<std::size_t>(mAzimuthBins) +
           static_cast<std::size_t>(a);
}

FreeSpaceTally FreeSpacePanorama::test(const PointSamples& points, const RigidMotion& motion) const {
    return test(points, motion, mSettings.marginM, mSettings.marginFraction);
}

FreeSpaceTally FreeSpacePanorama::test(const PointSamples& points, const RigidMotion& motion,
                                       double marginM, double marginFraction) const {
    const Eigen::Matrix3d rotation = motion.topLeftCorner<3, 3>();
    const Eigen::Vector3d translation = motion.topRightCorner<3, 1>();
    const Eigen::Vector3d ownScanner(points.scanner[0], points.scanner[1], points.scanner[2]);
    const double minOwnRangeSquared = mSettings.minOwnRangeM * mSettings.minOwnRangeM;
    FreeSpaceTally tally;
    for (std::size_t i = 0; i < points.size(); ++i) {
        const Eigen::Vector3d own = points.points[i].cast<double>();
        if ((own - ownScanner).squaredNorm() < minOwnRangeSquared) continue;
        const Eigen::Vector3d d = rotation * own + translation - mScanner;
        const double range = d.norm();
        if (!(range > 0)) continue;
        // A surface this scan would see at a grazing angle may lie before the bin's nearest
        // frontal sample quite rightly (the ground before a far wall): it is not tested.
        const Eigen::Vector3d normal = rotation * points.normals[i].cast<double>();
        if (std::abs(normal.dot(d)) < mMinCosine * range) continue;
        const std::size_t bin = binOf(d);
        const float nearest = mNearest[bin];
        if (nearest == kEmpty) continue;
        ++tally.tested;
        const float around = mAround[bin];
        if (range < around - std::max(marginM, marginFraction * around)) ++tally.violations;
        else if (std::abs(range - nearest) <= std::max(marginM, marginFraction * nearest))
            ++tally.agreements;
    }
    return tally;
}

std::size_t FreeSpacePanorama::bytes(const FreeSpaceSettings& settings) {
    const auto azimuthBins = static_cast<std::size_t>(std::ceil(360.0 / settings.binDeg));
    const auto elevationBins = static_cast<std::size_t>(std::ceil(180.0 / settings.binDeg));
    return 2 * elevationBins * azimuthBins * sizeof(float);
}

} // namespace rf
