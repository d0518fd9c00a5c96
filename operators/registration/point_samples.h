/// @file
/// @brief A scan's registration samples: a bounded set of points with unit normals, in one frame.
///
/// Registration never sees a whole scan: each scan contributes at most a configured number of
/// oriented points (normal-space sampling on its range-image grid), so its memory does not grow
/// with the scan's resolution. Points are float (millimetre-exact to kilometres), the arithmetic
/// that uses them is double.
#pragma once

#include <Eigen/Core>

#include <array>
#include <string>
#include <vector>

namespace rf {

struct PointSamples {
    std::string scan;                    ///< ScanInfo::name
    std::vector<Eigen::Vector3f> points; ///< in the scan's current frame (metres)
    std::vector<Eigen::Vector3f> normals; ///< unit, same size as points, facing the scanner
    std::array<double, 3> scanner{0, 0, 0}; ///< scanner position in the same frame

    std::size_t size() const { return points.size(); }
};

/// Rigid motion as a 4x4 matrix acting on column vectors: p' = M p.
using RigidMotion = Eigen::Matrix4d;

/// Rigid inverse of `m` (rotation transposed).
RigidMotion rigidInverse(const RigidMotion& m);

/// `motion` applied to every point and normal of `samples` (the scanner moves too).
PointSamples transformed(const PointSamples& samples, const RigidMotion& motion);

} // namespace rf
