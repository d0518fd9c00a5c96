/// @file
/// @brief strongestPairs: each scan's strongest overlaps, the tree that keeps the scans joined,
/// and the bound on how many pairs that leaves.
#include "operators/registration/pair_selection.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdlib>
#include <random>
#include <set>
#include <utility>
#include <vector>

using namespace rf;

namespace {

using Pairs = std::vector<std::pair<std::size_t, std::size_t>>;

Pairs pairsOf(const std::vector<OverlapPair>& pairs) {
    Pairs out;
    for (const OverlapPair& p : pairs) out.emplace_back(p.first, p.second);
    return out;
}

// n scans around a ring, every pair overlapping, less the farther apart they are around it (as
// a ring of scanners around one building, which all see it).
std::vector<OverlapPair> ring(std::size_t n) {
    std::vector<OverlapPair> pairs;
    for (std::size_t i = 0; i < n; ++i)
        for (std::size_t j = i + 1; j < n; ++j) {
            const std::size_t apart = std::min(j - i, n - (j - i));
            pairs.push_back({i, j, 1.0 - double(apart) / double(n)});
        }
    return pairs;
}

} // namespace

TEST_CASE("strongest pairs of a ring of 120 are each scan's nearest around it, 3 each side",
          "[registration]") {
    const std::vector<OverlapPair> all = ring(120);
    REQUIRE(all.size() == 7140);
    const std::vector<OverlapPair> kept = strongestPairs(120, all, 6);
    CHECK(kept.size() == 360);  // 120 scans × 3 on each side
    for (const OverlapPair& p : kept) {
        INFO(p.first << "-" << p.second);
        CHECK(std::min(p.second - p.first, 120 - (p.second - p.first)) <= 3);
    }
    // In the input's order: (target, source) ascending.
    CHECK(std::is_sorted(kept.begin(), kept.end(), [](const OverlapPair& a, const OverlapPair& b) {
        return std::make_pair(a.first, a.second) < std::make_pair(b.first, b.second);
    }));
    CHECK(strongestPairs(120, all, 0).size() == 7140);
    CHECK(strongestPairs(120, all, 200).size() == 7140);
}

TEST_CASE("strongest pairs keep the weak pair that alone joins two groups of scans",
          "[registration]") {
    // Two groups of 5 scans that overlap strongly within, and one weak pair across: with one
    // partner each the weak pair is nobody's strongest, but without it the scans split.
    std::vector<OverlapPair> pairs;
    for (std::size_t g = 0; g < 2; ++g)
        for (std::size_t i = 0; i < 5; ++i)
            for (std::size_t j = i + 1; j < 5; ++j) pairs.push_back({5 * g + i, 5 * g + j, 0.9});
    pairs.push_back({4, 5, 0.31});
    std::sort(pairs.begin(), pairs.end(), [](const OverlapPair& a, const OverlapPair& b) {
        return std::make_pair(a.first, a.second) < std::make_pair(b.first, b.second);
    });
    const std::vector<OverlapPair> kept = strongestPairs(10, pairs, 1);
    CHECK(connectedGroups(10, pairsOf(kept)).size() == 1);
    const Pairs chosen = pairsOf(kept);
    CHECK(std::count(chosen.begin(), chosen.end(), std::make_pair(std::size_t{4}, std::size_t{5})) == 1);
    // Equal overlaps are taken in input order: scan 0's strongest is (0, 1), and so on.
    CHECK(chosen.front() == std::make_pair(std::size_t{0}, std::size_t{1}));
}

TEST_CASE("strongest pairs hold every scan's strongest, join what the overlaps join, and stay "
          "within scans times partners plus a tree",
          "[registration]") {
    std::mt19937 random(7);
    std::uniform_real_distribution<double> overlap(0.3, 1.0);
    const std::size_t n = 60;
    std::vector<OverlapPair> pairs;
    for (std::size_t i = 0; i < n; ++i)
        for (std::size_t j = i + 1; j < n; ++j)
            if (random() % 3 == 0) pairs.push_back({i, j, overlap(random)});
    REQUIRE(connectedGroups(n, pairsOf(pairs)).size() == 1);
    for (const std::size_t partners : {std::size_t{1}, std::size_t{2}, std::size_t{4}}) {
        INFO("partners " << partners);
        const std::vector<OverlapPair> kept = strongestPairs(n, pairs, partners);
        CHECK(kept.size() <= n * partners + n - 1);
        CHECK(kept.size() < pairs.size());
        CHECK(connectedGroups(n, pairsOf(kept)).size() == 1);
        const Pairs chosen = pairsOf(kept);
        const std::set<std::pair<std::size_t, std::size_t>> chosenSet(chosen.begin(), chosen.end());
        for (std::size_t scan = 0; scan < n; ++scan) {
            std::vector<OverlapPair> own;
            for (const OverlapPair& p : pairs)
                if (p.first == scan || p.second == scan) own.push_back(p);
            std::stable_sort(own.begin(), own.end(), [](const OverlapPair& a, const OverlapPair& b) {
                return a.overlap > b.overlap;
            });
            for (std::size_t k = 0; k < std::min(partners, own.size()); ++k)
                CHECK(chosenSet.count({own[k].first, own[k].second}) == 1);
        }
    }
}

TEST_CASE("strongest pairs refuse a pair whose scans are out of range or out of order",
          "[registration]") {
    CHECK_THROWS_WITH(strongestPairs(3, {{0, 3, 0.5}}, 2), Catch::Contains("indices below 3"));
    CHECK_THROWS_WITH(strongestPairs(3, {{2, 1, 0.5}}, 2), Catch::Contains("the first the lower"));
}
