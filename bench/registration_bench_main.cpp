/// @file
/// @brief rangeflow-registration-bench: seconds per pair of ICP and of the level search on
/// rendered temple scans, at about 17 k and 45 k samples per scan (bench/RESULTS.md).
#include "operators/registration/icp.h"
#include "operators/registration/level_alignment.h"
#include "tests/registration/rendered_samples.h"

#include <Eigen/LU>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <vector>

namespace {

// CPU seconds of this process (user + sys) and wall seconds of `work`, median of `runs`.
template <class Work> std::pair<double, double> timed(int runs, Work&& work) {
    std::vector<double> cpu, wall;
    for (int r = 0; r < runs; ++r) {
        const std::clock_t c0 = std::clock();
        const auto w0 = std::chrono::steady_clock::now();
        work();
        cpu.push_back(static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
        wall.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count());
    }
    std::sort(cpu.begin(), cpu.end());
    std::sort(wall.begin(), wall.end());
    return {cpu[cpu.size() / 2], wall[wall.size() / 2]};
}

} // namespace

int main() {
    using namespace rf;
    struct Size {
        int width, height, stride;
    };
    for (const Size size : {Size{1800, 320, 4}, Size{3600, 640, 5}}) {
        test::RenderedScan a;
        a.width = size.width;
        a.height = size.height;
        a.stride = size.stride;
        test::RenderedScan b = a;
        b.scanner = {-16, -15, 1.7};
        b.seed = 2;
        const PointSamples target = test::renderedSamples(a);
        const RigidMotion displacement = test::levelMotion(123.4, {-3.5, 4.0, 0.7});
        const PointSamples source = transformed(test::renderedSamples(b), displacement);
        const PointIndex index(target);
        std::vector<LevelCandidate> candidates;
        const auto level = timed(5, [&] {
            candidates = levelAlignmentCandidates(target, source, LevelAlignmentSettings{});
        });
        IcpResult result;
        const auto icp = timed(5, [&] {
            result = alignPointToPlane(index, source, candidates.front().motion, IcpSettings{});
        });
        const auto build = timed(5, [&] { const PointIndex again(target); });
        std::printf("%dx%d/%d: %zu target, %zu source samples\n", size.width, size.height,
                    size.stride, target.size(), source.size());
        std::printf("  level search: %.3f s wall, %.3f s CPU (%zu candidates)\n", level.second,
                    level.first, candidates.size());
        std::printf("  ICP from the best candidate: %.3f s wall, %.3f s CPU, %d iterations, "
                    "converged %d, error %.3f mm\n",
                    icp.second, icp.first, result.iterations, result.converged ? 1 : 0,
                    1000 * test::motionDifferenceRms(source, result.motion, displacement.inverse()));
        for (const LevelCandidate& c : candidates) {
            const IcpResult r = alignPointToPlane(index, source, c.motion, IcpSettings{});
            std::printf("  candidate score %.1f: converged %d, inliers %.3f, conditioning %.4f, "
                        "rms %.4f, error %.1f mm\n",
                        c.score, r.converged ? 1 : 0, r.inlierFraction, r.conditioning,
                        r.rmsAfter,
                        1000 * test::motionDifferenceRms(source, r.motion, displacement.inverse()));
        }
        std::printf("  k-d tree build: %.4f s wall, %.4f s CPU\n", build.second, build.first);
    }
    return 0;
}
