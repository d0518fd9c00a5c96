/// @file
/// @brief Rendering the temple row by row into one tile, grid normals, a regular subgrid sampler.
#include "tests/registration/rendered_samples.h"

#include "operators/filter.h"
#include "operators/registration/normal_space_sampling.h"
#include "operators/range_image/grid_normals.h"
#include "operators/range_image/range_image.h"
#include "operators/synth/scanner.h"
#include "operators/synth/scene.h"
#include "operators/synth/sites.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <vector>

namespace rf::test {

PointSamples renderedSamples(const RenderedScan& scan) {
    const std::optional<synth::Scene> site = synth::makeSite(scan.site);
    if (!site) throw std::invalid_argument("renderedSamples: no site '" + scan.site + "'");
    const synth::Scene& scene = *site;
    synth::ScannerSetup setup;
    setup.position = scan.scanner;
    setup.width = scan.width;
    setup.height = scan.height;
    setup.seed = scan.seed;
    setup.minNoiseM *= scan.noiseScale;
    setup.maxNoiseM *= scan.noiseScale;
    const auto rowFloats = 3 * static_cast<std::size_t>(scan.width);
    std::vector<float> xyz(rowFloats * static_cast<std::size_t>(scan.height));
    for (int row = 0; row < scan.height; ++row)
        synth::scanRow(scene, setup, row, xyz.data() + rowFloats * static_cast<std::size_t>(row));

    std::vector<float> raw;
    if (scan.filterPasses > 0) {
        FilterSettings filter;
        filter.passes = scan.filterPasses;
        raw = xyz;
        xyz = filterImage(xyz, scan.width, scan.height, filter, true);
    }
    const int width = scan.width / scan.stride;
    const int height = (scan.height + scan.stride - 1) / scan.stride;
    std::vector<float> kept;
    kept.reserve(3 * static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
    for (int row = 0; row < scan.height; row += scan.stride)
        for (int column = 0; column < width * scan.stride; column += scan.stride)
            for (std::size_t c = 0; c < 3; ++c)
                kept.push_back(xyz[rowFloats * static_cast<std::size_t>(row) +
                                   3 * static_cast<std::size_t>(column) + c]);

    auto info = std::make_shared<ScanInfo>();
    info->name = scan.name;
    info->width = width;
    info->height = height;
    info->scanner = {scan.scanner.x(), scan.scanner.y(), scan.scanner.z()};
    info->horizontalFovDeg = 360;
    const ImageTile tile(info, 0, height, 0, 0, std::move(kept));

    PointSamples samples;
    samples.scan = scan.name;
    samples.scanner = info->scanner;
    for (int row = 0; row < height; ++row) {
        const RowNormals normals(tile, row, scan.normalReach);
        const float* pixels = tile.row(row);
        for (std::int64_t i = 0; i < width; ++i) {
            const std::array<double, 3> n = normals.at(i);
            if (n[0] == 0 && n[1] == 0 && n[2] == 0) continue;
            const float* p = pixels + 3 * i;
            if (scan.rawPoints && !raw.empty()) {
                p = raw.data() + rowFloats * static_cast<std::size_t>(row * scan.stride) +
                    3 * static_cast<std::size_t>(i * scan.stride);
                if (p[0] == 0 && p[1] == 0 && p[2] == 0) continue;
            }
            samples.points.emplace_back(p[0], p[1], p[2]);
            samples.normals.emplace_back(static_cast<float>(n[0]), static_cast<float>(n[1]),
                                         static_cast<float>(n[2]));
        }
    }
    return samples;
}

RigidMotion levelMotion(double yawDeg, const Eigen::Vector3d& translation) {
    return rigidMotion(Eigen::Vector3d::UnitZ(), yawDeg, translation);
}

RigidMotion rigidMotion(const Eigen::Vector3d& axis, double angleDeg,
                        const Eigen::Vector3d& translation) {
    RigidMotion motion = RigidMotion::Identity();
    motion.topLeftCorner<3, 3>() =
        Eigen::AngleAxisd(angleDeg * std::numbers::pi / 180.0, axis.normalized())
            .toRotationMatrix();
    motion.topRightCorner<3, 1>() = translation;
    return motion;
}

double motionDifferenceRms(const PointSamples& samples, const RigidMotion& a,
                           const RigidMotion& b, double radiusM) {
    const Eigen::Vector3d scanner(samples.scanner[0], samples.scanner[1], samples.scanner[2]);
    double sum = 0;
    std::size_t count = 0;
    for (const Eigen::Vector3f& point : samples.points) {
        const Eigen::Vector3d p = point.cast<double>();
        if ((p - scanner).norm() > radiusM) continue;
        const Eigen::Vector4d h(p.x(), p.y(), p.z(), 1.0);
        sum += ((a * h) - (b * h)).head<3>().squaredNorm();
        ++count;
    }
    return count == 0 ? 0.0 : std::sqrt(sum / static_cast<double>(count));
}

double rotationDifferenceDeg(const RigidMotion& a, const RigidMotion& b) {
    const Eigen::Matrix3d difference =
        a.topLeftCorner<3, 3>().transpose() * b.topLeftCorner<3, 3>();
    return Eigen::AngleAxisd(difference).angle() * 180.0 / std::numbers::pi;
}

PointSamples withinRange(const PointSamples& samples, double radiusM) {
    PointSamples kept;
    kept.scan = samples.scan;
    kept.scanner = samples.scanner;
    const Eigen::Vector3d scanner(samples.scanner[0], samples.scanner[1], samples.scanner[2]);
    for (std::size_t i = 0; i < samples.size(); ++i)
        if ((samples.points[i].cast<double>() - scanner).norm() <= radiusM) {
            kept.points.push_back(samples.points[i]);
            kept.normals.push_back(samples.normals[i]);
        }
    return kept;
}

RankedBuckets rankedNormalBuckets(const PointSamples& samples) {
    const std::uint64_t hash = scanNameHash(samples.scan);
    RankedBuckets buckets;
    for (std::size_t i = 0; i < samples.size(); ++i) {
        const Eigen::Vector3f& n = samples.normals[i];
        buckets[normalBucket({n.x(), n.y(), n.z()})].push_back(i);
    }
    for (auto& [bucket, members] : buckets)
        std::sort(members.begin(), members.end(), [&](std::size_t a, std::size_t b) {
            return sampleRank(hash, a) < sampleRank(hash, b);
        });
    return buckets;
}

PointSamples takeFromBuckets(const PointSamples& samples, const RankedBuckets& buckets,
                             const std::function<std::size_t(std::size_t)>& quota) {
    PointSamples kept;
    kept.scan = samples.scan;
    kept.scanner = samples.scanner;
    for (const auto& [bucket, members] : buckets)
        for (std::size_t k = 0; k < std::min(members.size(), quota(members.size())); ++k) {
            kept.points.push_back(samples.points[members[k]]);
            kept.normals.push_back(samples.normals[members[k]]);
        }
    return kept;
}

PointSamples normalSpaceSubset(const PointSamples& samples, std::size_t maxPoints) {
    const RankedBuckets buckets = rankedNormalBuckets(samples);
    const auto total = [&](std::size_t quota) {
        std::size_t t = 0;
        for (const auto& [bucket, members] : buckets) t += std::min(members.size(), quota);
        return t;
    };
    std::size_t low = 0, high = samples.size();
    while (low < high) {
        const std::size_t mid = (low + high + 1) / 2;
        if (total(mid) <= maxPoints) low = mid;
        else high = mid - 1;
    }
    return takeFromBuckets(samples, buckets, [low](std::size_t) { return low; });
}

} // namespace rf::test
