/// @file
/// @brief UniformSurfaceSampler: one lowest pixel per cell, bounded, the same result however the
/// points come and whenever the spacing grew.
#include "operators/registration/uniform_surface_sampling.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <tuple>
#include <vector>

using namespace rf;

namespace {

struct Offered {
    std::uint64_t pixel;
    std::array<float, 3> point;
};

// A 20 m × 20 m ground around the scanner, 2 cm apart, pixels numbered along rows.
std::vector<Offered> ground() {
    std::vector<Offered> points;
    std::uint64_t pixel = 0;
    for (int i = 0; i < 1000; ++i)
        for (int j = 0; j < 1000; ++j)
            points.push_back({pixel++, {-10.0f + 0.02f * static_cast<float>(j) + 0.003f,
                                        -10.0f + 0.02f * static_cast<float>(i) + 0.007f, -1.5f}});
    return points;
}

PointSamples sampleInTiles(const std::vector<Offered>& points, std::size_t tile,
                           const UniformSurfaceSamplingSettings& settings, double* spacing) {
    UniformSurfaceSampler sampler("g", {0, 0, 0}, settings);
    for (std::size_t k = 0; k < points.size(); ++k) {
        sampler.offer(points[k].pixel, points[k].point.data(), {0, 0, 1});
        if ((k + 1) % tile == 0) {
            sampler.flush();
            CHECK(sampler.heldCells() <= settings.maxPoints);
            CHECK(sampler.pendingCells() <
                  std::max(sampler.heldCells(), UniformSurfaceSampler::kLeastMerge));
        }
    }
    if (spacing) *spacing = sampler.spacing();
    return sampler.finish();
}

// The reference: per cell at `spacing` the lowest pixel, straight from the definition.
std::vector<Eigen::Vector3f> lowestPerCell(const std::vector<Offered>& points, double spacing) {
    std::map<std::tuple<long, long, long>, Offered> cells;
    for (const Offered& o : points) {
        const auto cell = std::make_tuple(static_cast<long>(std::floor(o.point[0] / spacing)),
                                          static_cast<long>(std::floor(o.point[1] / spacing)),
                                          static_cast<long>(std::floor(o.point[2] / spacing)));
        auto [at, isNew] = cells.emplace(cell, o);
        if (!isNew && o.pixel < at->second.pixel) at->second = o;
    }
    std::vector<Offered> kept;
    for (const auto& [cell, o] : cells) kept.push_back(o);
    std::sort(kept.begin(), kept.end(),
              [](const Offered& a, const Offered& b) { return a.pixel < b.pixel; });
    std::vector<Eigen::Vector3f> result;
    for (const Offered& o : kept) result.emplace_back(o.point[0], o.point[1], o.point[2]);
    return result;
}

} // namespace

TEST_CASE("uniform surface sampling keeps the lowest pixel of each cell, within its bound",
          "[registration]") {
    const std::vector<Offered> points = ground();
    SECTION("everything fits at the spacing asked") {
        double spacing = 0;
        const PointSamples kept = sampleInTiles(points, 7919, {0.05, 200'000}, &spacing);
        CHECK(spacing == 0.05);
        CHECK(kept.size() == 400 * 400);
        CHECK(kept.points == lowestPerCell(points, 0.05));
        CHECK(kept.normals.front() == Eigen::Vector3f(0, 0, 1));
    }
    SECTION("too many cells: the spacing doubles until they fit, as if started there") {
        double spacing = 0;
        const PointSamples kept = sampleInTiles(points, 7919, {0.05, 30'000}, &spacing);
        // 400² cells at 5 cm, 200² at 10 cm, 100² at 20 cm: the first within 30,000.
        CHECK(spacing == 0.2);
        CHECK(kept.size() == 100 * 100);
        CHECK(kept.points == lowestPerCell(points, 0.2));
    }
    SECTION("the same selection whatever the tiles and their order") {
        std::vector<Offered> reversed(points.rbegin(), points.rend());
        const PointSamples a = sampleInTiles(points, 1000, {0.05, 30'000}, nullptr);
        const PointSamples b = sampleInTiles(reversed, 123'457, {0.05, 30'000}, nullptr);
        CHECK(a.points == b.points);
    }
}

TEST_CASE("uniform surface sampling refuses a zero bound or spacing", "[registration]") {
    CHECK_THROWS_AS(UniformSurfaceSampler("g", {0, 0, 0}, {0.05, 0}), std::invalid_argument);
    CHECK_THROWS_AS(UniformSurfaceSampler("g", {0, 0, 0}, {0.0, 10}), std::invalid_argument);
    CHECK_THROWS_AS(UniformSurfaceSampler("g", {0, 0, 0}, {NAN, 10}), std::invalid_argument);
}
