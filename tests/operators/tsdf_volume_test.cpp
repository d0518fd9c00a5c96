/// @file
/// @brief TsdfVolume: hand-computed samples on a head-on ray, the running weighted average, the
/// DDA's visited cells against a brute-force segment–cube reference, bit-identical seams between
/// volumes with different regions, memory growth, settings and ignored points.
#include "operators/mesh/tsdf_volume.h"

#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <set>
#include <stdexcept>
#include <vector>

namespace {

using namespace rf;

constexpr LatticeBox kEverywhere{{-100000, -100000, -100000}, {100000, 100000, 100000}};

bool sameBits(float a, float b)
{
    return std::memcmp(&a, &b, sizeof a) == 0;
}

// Uniform in [lo, hi) from the raw engine output, so the numbers do not depend on the standard
// library's distributions.
double uniform(std::mt19937& random, double lo, double hi)
{
    return lo + (hi - lo) * (static_cast<double>(random()) / 4294967296.0);
}

// The sdf integrate() computes for sample `c`, with the same double operations.
double sdfAt(const LatticeIndex& c, const std::array<float, 3>& p, const std::array<double, 3>& origin,
             double r)
{
    std::array<double, 3> dir{};
    for (std::size_t axis = 0; axis < 3; ++axis) {
        dir[axis] = static_cast<double>(p[axis]) - origin[axis];
    }
    const double depth = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
    for (double& component : dir) {
        component /= depth;
    }
    return depth - ((static_cast<double>(c[0]) * r - origin[0]) * dir[0] +
                    (static_cast<double>(c[1]) * r - origin[1]) * dir[1] +
                    (static_cast<double>(c[2]) * r - origin[2]) * dir[2]);
}

// Whether the segment [a, b] meets the closed box [lo, hi] (slab test).
bool segmentMeetsBox(const std::array<double, 3>& a, const std::array<double, 3>& b,
                     const std::array<double, 3>& lo, const std::array<double, 3>& hi)
{
    double tMin = 0.0;
    double tMax = 1.0;
    for (std::size_t axis = 0; axis < 3; ++axis) {
        const double d = b[axis] - a[axis];
        if (d == 0.0) {
            if (a[axis] < lo[axis] || a[axis] > hi[axis]) {
                return false;
            }
            continue;
        }
        double t0 = (lo[axis] - a[axis]) / d;
        double t1 = (hi[axis] - a[axis]) / d;
        if (t0 > t1) {
            std::swap(t0, t1);
        }
        tMin = std::max(tMin, t0);
        tMax = std::min(tMax, t1);
    }
    return tMin <= tMax;
}

std::set<LatticeIndex> touchedSet(const TsdfVolume& volume)
{
    std::set<LatticeIndex> touched;
    volume.forEachTouched([&](const LatticeIndex& index) { touched.insert(index); });
    return touched;
}

// Checks that one point touches every sample whose cell the segment crosses with positive
// length (cell shrunk by `slack`), and only samples whose cell it meets at all (cell grown by
// `slack`), among those with sdf >= −truncation.
void checkVisitedCellsAgainstBruteForce(const std::array<float, 3>& p, const std::array<double, 3>& origin,
                                        const TsdfSettings& settings, bool expectCrossings = true)
{
    TsdfVolume volume(settings, kEverywhere);
    volume.integrate(p, origin, 1.0f);
    const std::set<LatticeIndex> touched = touchedSet(volume);

    const double r = settings.resolution;
    std::array<double, 3> dir{};
    for (std::size_t axis = 0; axis < 3; ++axis) {
        dir[axis] = static_cast<double>(p[axis]) - origin[axis];
    }
    const double depth = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
    std::array<double, 3> a{};
    std::array<double, 3> b{};
    std::array<std::int32_t, 3> lo{};
    std::array<std::int32_t, 3> hi{};
    for (std::size_t axis = 0; axis < 3; ++axis) {
        dir[axis] /= depth;
        a[axis] = static_cast<double>(p[axis]) - settings.truncation * dir[axis];
        b[axis] = static_cast<double>(p[axis]) + settings.truncation * dir[axis];
        lo[axis] = static_cast<std::int32_t>(std::floor(std::min(a[axis], b[axis]) / r)) - 2;
        hi[axis] = static_cast<std::int32_t>(std::ceil(std::max(a[axis], b[axis]) / r)) + 2;
    }
    constexpr double slack = 1e-9;
    std::size_t mustCount = 0;
    for (std::int32_t k = lo[2]; k <= hi[2]; ++k) {
        for (std::int32_t j = lo[1]; j <= hi[1]; ++j) {
            for (std::int32_t i = lo[0]; i <= hi[0]; ++i) {
                const LatticeIndex c{i, j, k};
                if (sdfAt(c, p, origin, r) < -settings.truncation) {
                    CHECK(touched.count(c) == 0);
                    continue;
                }
                std::array<double, 3> outerLo{};
                std::array<double, 3> outerHi{};
                std::array<double, 3> innerLo{};
                std::array<double, 3> innerHi{};
                for (std::size_t axis = 0; axis < 3; ++axis) {
                    const double centre = static_cast<double>(c[axis]) * r;
                    outerLo[axis] = centre - 0.5 * r - slack;
                    outerHi[axis] = centre + 0.5 * r + slack;
                    innerLo[axis] = centre - 0.5 * r + slack;
                    innerHi[axis] = centre + 0.5 * r - slack;
                }
                const bool must = segmentMeetsBox(a, b, innerLo, innerHi);
                const bool may = segmentMeetsBox(a, b, outerLo, outerHi);
                mustCount += must ? 1 : 0;
                if (must) {
                    CHECK(touched.count(c) == 1);
                }
                if (!may) {
                    CHECK(touched.count(c) == 0);
                }
            }
        }
    }
    CHECK((mustCount > 0) == expectCrossings);
    CHECK_FALSE(touched.empty());
    for (const LatticeIndex& c : touched) {
        float tsdf = 0.0f;
        float weight = 0.0f;
        REQUIRE(volume.sample(c, tsdf, weight));
        CHECK(std::isfinite(tsdf));
        CHECK(weight == 1.0f);
    }
}

} // namespace

TEST_CASE("a point seen head-on along +x sets the clamped sdf on the ray and leaves samples beyond minus truncation untouched")
{
    // r = 0.25 and T = 0.5 keep every number exact in binary. The segment x ∈ [1.4375, 2.4375]
    // crosses the cells of samples 6..10 (x = 1.5 .. 2.5); sdf = 1.9375 − x.
    TsdfVolume volume({0.25, 0.5}, kEverywhere);
    volume.integrate({1.9375f, 0.0f, 0.0f}, {0.0, 0.0, 0.0}, 2.0f);

    const std::array<float, 4> expected{0.4375f, 0.1875f, -0.0625f, -0.3125f};
    for (std::int32_t i = 6; i <= 9; ++i) {
        float tsdf = 99.0f;
        float weight = 99.0f;
        REQUIRE(volume.sample({i, 0, 0}, tsdf, weight));
        CHECK(tsdf == expected[static_cast<std::size_t>(i - 6)]);
        CHECK(weight == 2.0f);
    }
    float tsdf = 99.0f;
    float weight = 99.0f;
    CHECK_FALSE(volume.sample({10, 0, 0}, tsdf, weight));  // sdf −0.5625 < −0.5
    CHECK_FALSE(volume.sample({5, 0, 0}, tsdf, weight));
    CHECK_FALSE(volume.sample({11, 0, 0}, tsdf, weight));
    CHECK_FALSE(volume.sample({8, 1, 0}, tsdf, weight));
    CHECK(tsdf == 99.0f);
    CHECK(volume.touchedSamples() == 4);
    CHECK(touchedSet(volume).size() == 4);
}

TEST_CASE("a sdf beyond plus truncation is clamped to the truncation")
{
    TsdfVolume volume({0.25, 0.5}, kEverywhere);
    volume.integrate({2.0625f, 0.0f, 0.0f}, {0.0, 0.0, 0.0}, 1.0f);  // sample 6: sdf 0.5625
    float tsdf = 0.0f;
    float weight = 0.0f;
    REQUIRE(volume.sample({6, 0, 0}, tsdf, weight));
    CHECK(tsdf == 0.5f);
}

TEST_CASE("two points on one sample give the running weighted average computed in float")
{
    const TsdfSettings settings{0.012, 0.04};
    TsdfVolume volume(settings, kEverywhere);
    const std::array<double, 3> origin{0.0013, -0.0021, 0.0007};
    const std::array<float, 3> first{1.2034f, 0.0011f, -0.0023f};
    const std::array<float, 3> second{1.2111f, 0.0032f, 0.0015f};
    const float w1 = 0.7f;
    const float w2 = 1.3f;
    volume.integrate(first, origin, w1);
    volume.integrate(second, origin, w2);

    const LatticeIndex c{100, 0, 0};
    const auto clamped = [&](const std::array<float, 3>& p) {
        return static_cast<float>(std::min(sdfAt(c, p, origin, settings.resolution), settings.truncation));
    };
    const float afterFirst = (0.0f * 0.0f + clamped(first) * w1) / (0.0f + w1);
    const float expectedWeight = w1 + w2;
    const float expected = (afterFirst * w1 + clamped(second) * w2) / expectedWeight;
    float tsdf = 0.0f;
    float weight = 0.0f;
    REQUIRE(volume.sample(c, tsdf, weight));
    CHECK(sameBits(tsdf, expected));
    CHECK(sameBits(weight, expectedWeight));
    CHECK(tsdf != afterFirst);
}

TEST_CASE("axis-parallel rays visit exactly the cells a brute-force segment-cube test finds")
{
    const TsdfSettings settings{0.012, 0.04};
    for (int axis = 0; axis < 3; ++axis) {
        for (double sign : {1.0, -1.0}) {
            std::array<float, 3> p{0.1033f, -0.0517f, 0.2071f};
            std::array<double, 3> origin{static_cast<double>(p[0]), static_cast<double>(p[1]),
                                         static_cast<double>(p[2])};
            origin[static_cast<std::size_t>(axis)] -= sign * 3.0;
            checkVisitedCellsAgainstBruteForce(p, origin, settings);
        }
    }
    // A ray running exactly along a cell face plane (y = 0.5 r) touches cells only along faces.
    checkVisitedCellsAgainstBruteForce({1.0f, 0.125f, 0.3f}, {-2.0, 0.125, 0.3}, {0.25, 0.5}, false);
}

TEST_CASE("diagonal and random rays visit exactly the cells a brute-force segment-cube test finds")
{
    checkVisitedCellsAgainstBruteForce({0.5003f, 0.4998f, 0.5011f}, {0.0, 0.0, 0.0}, {0.012, 0.04});
    checkVisitedCellsAgainstBruteForce({-0.5003f, 0.4998f, -0.5011f}, {0.0, 0.0, 0.0}, {0.012, 0.04});
    // Exactly through lattice corners (x = y = z): ties between axes every step.
    checkVisitedCellsAgainstBruteForce({0.75f, 0.75f, 0.75f}, {0.0, 0.0, 0.0}, {0.25, 0.5});
    std::mt19937 random(12345);
    for (int n = 0; n < 200; ++n) {
        const std::array<float, 3> p{static_cast<float>(uniform(random, -1, 1)),
                                     static_cast<float>(uniform(random, -1, 1)),
                                     static_cast<float>(uniform(random, -1, 1))};
        const std::array<double, 3> origin{uniform(random, -10, 10), uniform(random, -10, 10),
                                           uniform(random, -10, 10)};
        const double truncation = n % 2 == 0 ? 0.04 : 0.1;
        checkVisitedCellsAgainstBruteForce(p, origin, {0.012, truncation});
    }
}

TEST_CASE("two volumes with overlapping regions integrating the same points agree bit for bit on the overlap")
{
    const TsdfSettings settings{0.012, 0.04};
    const LatticeBox regionA{{0, 0, 0}, {40, 40, 40}};
    const LatticeBox regionB{{25, -10, 18}, {70, 30, 60}};
    const LatticeBox overlap{{25, 0, 18}, {40, 30, 40}};
    TsdfVolume a(settings, regionA);
    TsdfVolume b(settings, regionB);
    TsdfVolume everywhere(settings, kEverywhere);
    std::mt19937 random(7);
    for (int n = 0; n < 20000; ++n) {
        // A wavy surface through the overlap, seen from a few scanners.
        const double x = uniform(random, 0.0, 0.8);
        const double y = uniform(random, 0.0, 0.5);
        const std::array<float, 3> p{static_cast<float>(x), static_cast<float>(y),
                                     static_cast<float>(0.35 + 0.05 * std::sin(9.0 * x) * std::cos(7.0 * y))};
        const std::array<double, 3> origin{n % 3 == 0 ? -1.0 : 1.5, n % 2 == 0 ? 2.0 : -1.0, 3.0};
        const float weight = static_cast<float>(uniform(random, 0.5, 1.5));
        a.integrate(p, origin, weight);
        b.integrate(p, origin, weight);
        everywhere.integrate(p, origin, weight);
    }
    std::size_t shared = 0;
    everywhere.forEachTouched([&](const LatticeIndex& c) {
        float tsdf = 0.0f;
        float weight = 0.0f;
        float tsdfA = 0.0f;
        float weightA = 0.0f;
        float tsdfB = 0.0f;
        float weightB = 0.0f;
        REQUIRE(everywhere.sample(c, tsdf, weight));
        CHECK(a.sample(c, tsdfA, weightA) == regionA.contains(c));
        CHECK(b.sample(c, tsdfB, weightB) == regionB.contains(c));
        if (overlap.contains(c)) {
            ++shared;
            CHECK((sameBits(tsdfA, tsdfB) && sameBits(weightA, weightB)));
            CHECK((sameBits(tsdf, tsdfA) && sameBits(weight, weightA)));
        }
    });
    CHECK(shared > 1000);
    std::size_t outside = 0;
    a.forEachTouched([&](const LatticeIndex& c) { outside += regionA.contains(c) ? 0 : 1; });
    b.forEachTouched([&](const LatticeIndex& c) { outside += regionB.contains(c) ? 0 : 1; });
    CHECK(outside == 0);
}

TEST_CASE("memoryBytes grows with the touched samples")
{
    TsdfVolume volume({0.012, 0.04}, kEverywhere);
    const std::size_t empty = volume.memoryBytes();
    volume.integrate({0.1f, 0.1f, 0.1f}, {0.0, 0.0, 5.0}, 1.0f);
    const std::size_t onePoint = volume.memoryBytes();
    CHECK(onePoint > empty);
    for (int n = 0; n < 100; ++n) {
        volume.integrate({0.1f + 0.2f * static_cast<float>(n), 0.1f, 0.1f}, {0.0, 0.0, 5.0}, 1.0f);
    }
    CHECK(volume.touchedSamples() > 100 * 4);
    CHECK(volume.memoryBytes() > onePoint + 50 * 512 * sizeof(float));  // ≥ 50 new leaves per grid
}

TEST_CASE("points at the origin or non-finite are ignored and a non-positive weight is rejected")
{
    TsdfVolume volume({0.012, 0.04}, kEverywhere);
    volume.integrate({1.0f, 2.0f, 3.0f}, {1.0, 2.0, 3.0}, 1.0f);
    volume.integrate({std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f}, {0.0, 0.0, 1.0}, 1.0f);
    volume.integrate({std::numeric_limits<float>::infinity(), 0.0f, 0.0f}, {0.0, 0.0, 1.0}, 1.0f);
    volume.integrate({0.0f, 0.0f, 0.0f}, {0.0, std::numeric_limits<double>::infinity(), 1.0}, 1.0f);
    volume.integrate({3e9f, 0.0f, 0.0f}, {0.0, 0.0, 1.0}, 1.0f);
    CHECK(volume.touchedSamples() == 0);
    CHECK_THROWS_AS(volume.integrate({0.0f, 0.0f, 0.0f}, {0.0, 0.0, 1.0}, 0.0f), std::invalid_argument);
    CHECK_THROWS_AS(volume.integrate({0.0f, 0.0f, 0.0f}, {0.0, 0.0, 1.0}, -1.0f), std::invalid_argument);
}

TEST_CASE("settings outside their ranges are rejected")
{
    const LatticeBox region{{0, 0, 0}, {1, 1, 1}};
    CHECK_THROWS_AS(TsdfVolume({0.0, 0.04}, region), std::invalid_argument);
    CHECK_THROWS_AS(TsdfVolume({-0.01, 0.04}, region), std::invalid_argument);
    CHECK_THROWS_AS(TsdfVolume({0.012, 0.011}, region), std::invalid_argument);
    CHECK_THROWS_AS(TsdfVolume({std::numeric_limits<double>::quiet_NaN(), 0.04}, region),
                    std::invalid_argument);
    CHECK_NOTHROW(TsdfVolume({0.012, 0.012}, region));
}

TEST_CASE("lattice boxes are closed and the default box is empty")
{
    const LatticeBox box{{-1, 0, 2}, {1, 0, 5}};
    CHECK(box.contains({-1, 0, 2}));
    CHECK(box.contains({1, 0, 5}));
    CHECK_FALSE(box.contains({2, 0, 5}));
    CHECK_FALSE(box.contains({0, 1, 3}));
    CHECK_FALSE(box.isEmpty());
    CHECK(LatticeBox{}.isEmpty());
    CHECK_FALSE(LatticeBox{}.contains({0, 0, 0}));
}
