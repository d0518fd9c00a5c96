/// @file
/// @brief Registration samples of rendered scans of the synthetic temple, for registration's
/// tests and bench: the synth scanner's image, its grid normals, the returns that have one on a
/// regular subgrid of pixels.
/// A stand-in for the real sampler, with the same conventions (world frame, unit normals facing
/// the scanner).
#pragma once

#include "operators/registration/point_samples.h"

#include <Eigen/Core>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace rf::test {

struct RenderedScan {
    std::string name = "scan";
    std::string site = "temple";            ///< synth's --site: temple or ruins
    Eigen::Vector3d scanner{-20, -12, 1.7}; ///< world frame, in free space
    int width = 1800, height = 320;
    std::uint64_t seed = 1;                 ///< the synth scanner's noise seed
    double noiseScale = 1; ///< times the synth scanner's range noise (0: exact ranges)
    int stride = 3; ///< keep rows and columns that are multiples; width a multiple of it
    double normalReach = 0.5; ///< gridNormal's reach (m) on the subsampled image
    /// filter passes before subsampling, as register.yaml's (0: the scanner's raw returns)
    int filterPasses = 5;
    /// the points from the unfiltered image, their normals from the filtered one
    bool rawPoints = false;
};

/// The site seen from `scan.scanner`, world frame. Deterministic.
/// @throw std::invalid_argument for a site synth does not know.
PointSamples renderedSamples(const RenderedScan& scan);

/// Yaw about z (degrees), then the translation.
RigidMotion levelMotion(double yawDeg, const Eigen::Vector3d& translation);

/// A rotation of `angleDeg` about `axis` (any length), then the translation.
RigidMotion rigidMotion(const Eigen::Vector3d& axis, double angleDeg,
                        const Eigen::Vector3d& translation);

/// RMS over the samples' points within `radiusM` of their scanner of |a·p − b·p| (m).
double motionDifferenceRms(const PointSamples& samples, const RigidMotion& a,
                           const RigidMotion& b, double radiusM = 40);

/// The angle (degrees) of the rotation a⁻¹ b.
double rotationDifferenceDeg(const RigidMotion& a, const RigidMotion& b);

/// The samples' points within `radiusM` of their scanner, in order.
PointSamples withinRange(const PointSamples& samples, double radiusM = 40);

/// Normal-space sampling's selection in core: the normal buckets filled equally up to at most
/// `maxPoints` in all, each bucket's members taken by sampleRank of their index (what
/// sample_points does with pixel indices).
PointSamples normalSpaceSubset(const PointSamples& samples, std::size_t maxPoints);

/// The samples' indices by normal bucket (normalBucket()), each bucket's in the sampleRank order
/// of its indices: the order normal-space sampling takes a bucket's members in.
using RankedBuckets = std::map<int, std::vector<std::size_t>>;
RankedBuckets rankedNormalBuckets(const PointSamples& samples);

/// Each bucket's first quota(its size) members, bucket by bucket.
PointSamples takeFromBuckets(const PointSamples& samples, const RankedBuckets& buckets,
                             const std::function<std::size_t(std::size_t)>& quota);

} // namespace rf::test
