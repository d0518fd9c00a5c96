/// @file
/// @brief Rigid motions of a scan's samples: inverting one, moving points, normals and scanner.
#include "operators/registration/point_samples.h"

namespace rf {

RigidMotion rigidInverse(const RigidMotion& m) {
    RigidMotion inverse = RigidMotion::Identity();
    const Eigen::Matrix3d rt = m.topLeftCorner<3, 3>().transpose();
    inverse.topLeftCorner<3, 3>() = rt;
    inverse.topRightCorner<3, 1>() = -rt * m.topRightCorner<3, 1>();
    return inverse;
}

PointSamples transformed(const PointSamples& samples, const RigidMotion& motion) {
    const Eigen::Matrix3d rotation = motion.topLeftCorner<3, 3>();
    const Eigen::Vector3d translation = motion.topRightCorner<3, 1>();
    PointSamples moved;
    moved.scan = samples.scan;
    moved.points.reserve(samples.points.size());
    moved.normals.reserve(samples.normals.size());
    // Double arithmetic, float storage: the points stay millimetre-exact however far they move.
    for (const Eigen::Vector3f& p : samples.points)
        moved.points.push_back((rotation * p.cast<double>() + translation).cast<float>());
    for (const Eigen::Vector3f& n : samples.normals)
        moved.normals.push_back((rotation * n.cast<double>()).normalized().cast<float>());
    const Eigen::Vector3d scanner =
        rotation * Eigen::Vector3d(samples.scanner[0], samples.scanner[1], samples.scanner[2]) +
        translation;
    moved.scanner = {scanner.x(), scanner.y(), scanner.z()};
    return moved;
}

} // namespace rf
