/// @file
/// @brief When an ICP scale has settled: the net motion over any of its last few steps is below
/// the thresholds, not only the last step's.
///
/// Near the optimum a sample's nearest neighbour can flip between two target samples, and the
/// iterations then cycle through a few poses: on a full-size pair across the temple's corner, a
/// period of 3 whose steps are 6.5e-7 rad and 4 µm. No single step falls below the thresholds
/// (1e-7 rad, 10 µm), yet the motion goes nowhere, and the pair ran out of iterations and was
/// refused although it was 0.5 mm from the truth. A pair that walks along a weak direction moves
/// further with every step, so over no window does it settle.
#pragma once

#include "operators/registration/point_samples.h"

#include <Eigen/Core>

#include <cstddef>
#include <deque>

namespace rf {

class SettlingWindow {
public:
    /// Steps compared: a cycle of up to this many poses is recognized.
    static constexpr std::size_t kSteps = 8;

    /// Records the step from `before` to `now` and says whether, over it or over the steps
    /// before it (up to kSteps in all), the motion turned by less than `rotation` (radians) and
    /// moved the point `now` puts at `centre` by less than `translation` (metres).
    bool step(const RigidMotion& before, const RigidMotion& now, const Eigen::Vector3d& centre,
              double rotation, double translation);

private:
    std::deque<RigidMotion> mBefore;  ///< newest first
};

} // namespace rf
