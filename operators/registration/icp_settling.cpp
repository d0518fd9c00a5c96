/// @file
/// @brief SettlingWindow: the net motion over an ICP scale's last few steps.
#include "operators/registration/icp_settling.h"

#include <Eigen/Geometry>

namespace rf {

bool SettlingWindow::step(const RigidMotion& before, const RigidMotion& now,
                          const Eigen::Vector3d& centre, double rotation, double translation) {
    mBefore.push_front(before);
    if (mBefore.size() > kSteps) mBefore.pop_back();
    const Eigen::Matrix3d nowRotation = now.topLeftCorner<3, 3>();
    const Eigen::Vector3d nowTranslation = now.topRightCorner<3, 1>();
    // The source point that `now` puts at the centre.
    const Eigen::Vector3d source = nowRotation.transpose() * (centre - nowTranslation);
    for (const RigidMotion& then : mBefore) {
        const Eigen::Matrix3d thenRotation = then.topLeftCorner<3, 3>();
        const double angle = Eigen::AngleAxisd(Eigen::Matrix3d(nowRotation * thenRotation.transpose())).angle();
        const double shift =
            (thenRotation * source + then.topRightCorner<3, 1>() - centre).norm();
        if (angle < rotation && shift < translation) return true;
    }
    return false;
}

} // namespace rf
