#include "operators/registration/icp_settling.h"

#include <Eigen/Geometry>
#include <catch2/catch.hpp>

#include <vector>

using namespace rf;

namespace {

constexpr double kRotation = 1e-7, kTranslation = 1e-5;  // IcpSettings' defaults
const Eigen::Vector3d kCentre(10, -4, 1);

// A pose turned by `angle` about z through the centre and moved by `shift` along x.
RigidMotion pose(double angle, double shift) {
    Eigen::Affine3d a = Eigen::Translation3d(kCentre + Eigen::Vector3d(shift, 0, 0)) *
                        Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()) *
                        Eigen::Translation3d(-kCentre);
    return a.matrix();
}

} // namespace

TEST_CASE("An ICP scale settles on a step below the thresholds", "[registration]") {
    SettlingWindow window;
    CHECK_FALSE(window.step(pose(0, 0), pose(2e-7, 0), kCentre, kRotation, kTranslation));
    CHECK_FALSE(window.step(pose(2e-7, 0), pose(2e-7, 3e-5), kCentre, kRotation, kTranslation));
    CHECK(window.step(pose(2e-7, 3e-5), pose(2.5e-7, 3.5e-5), kCentre, kRotation, kTranslation));
}

// The full-size corner pair's limit cycle: three poses 6.5e-7 rad and 4 µm apart, visited in turn.
TEST_CASE("An ICP scale whose iterations cycle between a few poses has settled, a walk never has",
          "[registration]") {
    const std::vector<RigidMotion> cycle = {pose(0, 0), pose(6.5e-7, 4e-6), pose(-2e-7, 2e-6)};
    SettlingWindow window;
    CHECK_FALSE(window.step(cycle[0], cycle[1], kCentre, kRotation, kTranslation));
    CHECK_FALSE(window.step(cycle[1], cycle[2], kCentre, kRotation, kTranslation));
    CHECK(window.step(cycle[2], cycle[0], kCentre, kRotation, kTranslation));

    // The same size of step, always the same way: 100 steps, never settled.
    SettlingWindow walking;
    bool settled = false;
    for (int k = 0; k < 100; ++k)
        settled = settled || walking.step(pose(6.5e-7 * k, 4e-6 * k), pose(6.5e-7 * (k + 1), 4e-6 * (k + 1)),
                                          kCentre, kRotation, kTranslation);
    CHECK_FALSE(settled);

    // A cycle longer than the window is not recognized: its poses have left the window.
    SettlingWindow longCycle;
    settled = false;
    const int period = static_cast<int>(SettlingWindow::kSteps) + 2;
    for (int k = 0; k < 3 * period; ++k) {
        const int a = k % period, b = (k + 1) % period;
        settled = settled || longCycle.step(pose(6.5e-7 * a, 0), pose(6.5e-7 * b, 0), kCentre,
                                            kRotation, kTranslation);
    }
    CHECK_FALSE(settled);
}
