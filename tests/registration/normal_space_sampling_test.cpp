/// @file
/// @brief Normal-space sampling: buckets, the bound on what it holds, the same samples for any
/// tiling, water filling against a reference that keeps every candidate, max_range.
#include "operators/registration/normal_space_sampling.h"
#include "operators/synth/scanner.h"
#include "operators/synth/scene.h"
#include "tests/support/image_kit.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <set>

using namespace rf;

namespace {

struct Scan {
    std::shared_ptr<ScanInfo> info = std::make_shared<ScanInfo>();
    std::vector<float> xyz;
};

// A small synthetic scan of the temple: walls, steps, columns, ground, in many directions.
Scan templeScan(int width, int height, Eigen::Vector3d position) {
    const synth::Scene scene = synth::Scene::makeDefault();
    synth::ScannerSetup setup;
    setup.width = width, setup.height = height, setup.position = position;
    Scan scan;
    scan.info->name = "temple";
    scan.info->width = width, scan.info->height = height;
    scan.info->scanner = {position.x(), position.y(), position.z()};
    scan.info->horizontalFovDeg = 360;
    scan.xyz.resize(3 * static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
    for (int r = 0; r < height; ++r)
        synth::scanRow(scene, setup, r, scan.xyz.data() + 3 * static_cast<std::size_t>(width) * static_cast<std::size_t>(r));
    return scan;
}

// The tiles as the engine hands them to an operator with haloRows() == 1.
std::vector<PayloadPtr> haloTiles(const Scan& scan, int tileRows) {
    const auto tiles = test::tilesOf(scan.info, scan.xyz, tileRows);
    std::vector<PayloadPtr> out;
    for (std::size_t k = 0; k < tiles.size(); ++k) {
        std::vector<const Payload*> above, below;
        if (k > 0) above.push_back(tiles[k - 1].get());
        if (k + 1 < tiles.size()) below.push_back(tiles[k + 1].get());
        out.push_back(tiles[k]->withHalo(above, below, 1));
    }
    return out;
}

PointSamples sample(const Scan& scan, int tileRows, const NormalSpaceSamplingSettings& settings,
                    std::size_t* mostHeld = nullptr, std::uint64_t* offered = nullptr) {
    NormalSpaceSampler sampler(scan.info->name, scan.info->scanner, settings);
    std::size_t most = 0;
    for (const PayloadPtr& tile : haloTiles(scan, tileRows)) {
        sampler.addTile(dynamic_cast<const ImageTile&>(*tile));
        most = std::max(most, sampler.heldCandidates());
    }
    if (mostHeld) *mostHeld = most;
    if (offered) *offered = sampler.offered();
    return sampler.finish();
}

struct Candidate {
    std::uint64_t rank, pixel;
    int bucket;
};

// Every candidate of the scan, as the sampler should see them (the whole image as one tile).
std::vector<Candidate> allCandidates(const Scan& scan, const NormalSpaceSamplingSettings& s) {
    const ImageTile tile(scan.info, 0, static_cast<int>(scan.info->height), 0, 0, scan.xyz);
    std::vector<Candidate> all;
    const std::uint64_t hash = scanNameHash(scan.info->name);
    for (int r = 0; r < tile.rowCount(); ++r)
        for (std::int64_t i = 0; i < tile.width(); ++i) {
            const float* p = tile.row(r) + 3 * i;
            if (!isReturn(p)) continue;
            const Eigen::Vector3d d(p[0] - scan.info->scanner[0], p[1] - scan.info->scanner[1],
                                    p[2] - scan.info->scanner[2]);
            if (d.norm() > s.maxRange) continue;
            const auto n = gridNormal(tile, r, i, s.normalReach);
            if (n[0] == 0 && n[1] == 0 && n[2] == 0) continue;
            const auto pixel = static_cast<std::uint64_t>(r * tile.width() + i);
            all.push_back({sampleRank(hash, pixel), pixel, normalBucket(n)});
        }
    return all;
}

// Water filling with every candidate in memory: the sampler's definition, written plainly.
std::set<std::uint64_t> referenceSelection(std::vector<Candidate> all, std::size_t maxPoints) {
    std::map<int, std::vector<Candidate>> buckets;
    for (const Candidate& c : all) buckets[c.bucket].push_back(c);
    for (auto& [b, list] : buckets)
        std::sort(list.begin(), list.end(), [](const Candidate& x, const Candidate& y) {
            return x.rank != y.rank ? x.rank < y.rank : x.pixel < y.pixel;
        });
    std::set<std::uint64_t> chosen;
    if (all.size() <= maxPoints) {
        for (const Candidate& c : all) chosen.insert(c.pixel);
        return chosen;
    }
    std::size_t q = 0;
    while (true) {
        std::size_t sum = 0;
        for (auto& [b, list] : buckets) sum += std::min(list.size(), q + 1);
        if (sum > maxPoints) break;
        ++q;
    }
    std::vector<Candidate> extras;
    for (auto& [b, list] : buckets) {
        for (std::size_t k = 0; k < std::min(list.size(), q); ++k) chosen.insert(list[k].pixel);
        if (list.size() > q) extras.push_back(list[q]);
    }
    std::sort(extras.begin(), extras.end(), [](const Candidate& x, const Candidate& y) {
        return x.rank != y.rank ? x.rank < y.rank : x.pixel < y.pixel;
    });
    for (std::size_t k = 0; chosen.size() < maxPoints && k < extras.size(); ++k)
        chosen.insert(extras[k].pixel);
    return chosen;
}

std::set<std::uint64_t> pixelsOf(const PointSamples& samples, const Scan& scan) {
    // Points are unique per pixel in a scan of distinct returns: find each one's pixel.
    std::map<std::array<float, 3>, std::uint64_t> pixelOf;
    for (std::size_t k = 0; k < scan.xyz.size() / 3; ++k)
        pixelOf[{scan.xyz[3 * k], scan.xyz[3 * k + 1], scan.xyz[3 * k + 2]}] = k;
    std::set<std::uint64_t> pixels;
    for (const auto& p : samples.points) pixels.insert(pixelOf.at({p.x(), p.y(), p.z()}));
    return pixels;
}

} // namespace

TEST_CASE("normalBucket covers 216 buckets and keeps the six axes apart", "[registration]") {
    std::set<int> axes;
    for (int a = 0; a < 3; ++a)
        for (double sign : {1.0, -1.0}) {
            std::array<double, 3> n{0, 0, 0};
            n[static_cast<std::size_t>(a)] = sign;
            axes.insert(normalBucket(n));
        }
    CHECK(axes.size() == 6);
    std::mt19937_64 random(7);
    std::normal_distribution<double> gauss;
    std::set<int> seen;
    for (int k = 0; k < 200000; ++k) {
        std::array<double, 3> n{gauss(random), gauss(random), gauss(random)};
        const double length = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (double& c : n) c /= length;
        const int b = normalBucket(n);
        REQUIRE(b >= 0);
        REQUIRE(b < kNormalBuckets);
        seen.insert(b);
    }
    CHECK(seen.size() == static_cast<std::size_t>(kNormalBuckets));
}

TEST_CASE("normal-space sampling holds at most its bound and gives the reference selection for any tiling",
          "[registration]") {
    const Scan scan = templeScan(720, 128, {-20, -12, 1.7});
    // Budgets that cut often, with many buckets beyond the level or few.
    const std::size_t maxPoints = GENERATE(37, 300, 2000);
    NormalSpaceSamplingSettings settings;
    settings.maxPoints = maxPoints;
    const auto all = allCandidates(scan, settings);
    REQUIRE(all.size() > 10 * settings.maxPoints);  // the bound matters
    const std::set<std::uint64_t> expected = referenceSelection(all, settings.maxPoints);
    REQUIRE(expected.size() == settings.maxPoints);

    for (int tileRows : {1, 7, 128}) {
        INFO("max points " << maxPoints);
        std::size_t mostHeld = 0;
        std::uint64_t offered = 0;
        const PointSamples samples = sample(scan, tileRows, settings, &mostHeld, &offered);
        INFO("tile rows " << tileRows);
        CHECK(offered == all.size());
        CHECK(mostHeld <= NormalSpaceSampler::candidateCapacity(settings.maxPoints));
        CHECK(samples.size() == settings.maxPoints);
        CHECK(pixelsOf(samples, scan) == expected);
        for (std::size_t k = 0; k < samples.size(); ++k)
            CHECK(std::abs(samples.normals[k].norm() - 1.0f) < 1e-5f);
    }
}

TEST_CASE("normal-space sampling spreads the samples evenly over the buckets", "[registration]") {
    const Scan scan = templeScan(720, 128, {-20, -12, 1.7});
    NormalSpaceSamplingSettings settings;
    settings.maxPoints = 2000;
    const PointSamples samples = sample(scan, 16, settings);
    std::map<int, std::size_t> perBucket, available;
    for (const Candidate& c : allCandidates(scan, settings)) ++available[c.bucket];
    for (const auto& n : samples.normals)
        ++perBucket[normalBucket({double(n.x()), double(n.y()), double(n.z())})];
    // A bucket with fewer points than the level gives all it has; the others differ by one.
    std::size_t most = 0, leastCut = SIZE_MAX;
    for (const auto& [b, count] : available) {
        const std::size_t got = perBucket.count(b) ? perBucket[b] : 0;
        most = std::max(most, got);
        if (got < count) leastCut = std::min(leastCut, got);
    }
    REQUIRE(leastCut != SIZE_MAX);
    CHECK(most - leastCut <= 1);
    for (const auto& [b, count] : available) {
        const std::size_t got = perBucket.count(b) ? perBucket[b] : 0;
        if (count <= leastCut) CHECK(got == count);
    }
}

TEST_CASE("normal-space sampling keeps only returns within max_range", "[registration]") {
    const Scan scan = templeScan(360, 64, {-20, -12, 1.7});
    NormalSpaceSamplingSettings settings;
    settings.maxPoints = 1'000'000;  // everything fits: the range alone decides
    settings.maxRange = 12;
    const PointSamples samples = sample(scan, 5, settings);
    REQUIRE(samples.size() > 100);
    CHECK(samples.size() == allCandidates(scan, settings).size());
    const Eigen::Vector3f scanner(-20, -12, 1.7f);
    for (const auto& p : samples.points) CHECK((p - scanner).norm() <= 12.0f + 1e-4f);
    for (std::size_t k = 0; k < samples.size(); ++k)  // normals face the scanner
        CHECK(samples.normals[k].dot(scanner - samples.points[k]) > 0);
}

TEST_CASE("normal-space sampling refuses max_points 0", "[registration]") {
    NormalSpaceSamplingSettings settings;
    settings.maxPoints = 0;
    CHECK_THROWS_AS(NormalSpaceSampler("s", {0, 0, 0}, settings), std::invalid_argument);
}
