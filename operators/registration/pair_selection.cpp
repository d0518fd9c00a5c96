/// @file
/// @brief strongestPairs: per-scan ranks by overlap, and Kruskal's tree by the same order.
#include "operators/registration/pair_selection.h"

#include <algorithm>
#include <numeric>
#include <stdexcept>
#include <string>

namespace rf {

std::vector<OverlapPair> strongestPairs(std::size_t scans, const std::vector<OverlapPair>& overlapping,
                                        std::size_t maxPartners) {
    if (maxPartners == 0) return overlapping;
    for (const OverlapPair& p : overlapping)
        if (p.first >= p.second || p.second >= scans)
            throw std::invalid_argument("overlapping pair (" + std::to_string(p.first) + ", " +
                                        std::to_string(p.second) + "): its scans must be two "
                                        "indices below " + std::to_string(scans) +
                                        ", the first the lower");
    // Strongest first; equal overlaps in the input's order, so the choice does not depend on
    // the sort's implementation.
    std::vector<std::size_t> order(overlapping.size());
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
        return overlapping[a].overlap > overlapping[b].overlap;
    });
    std::vector<bool> chosen(overlapping.size(), false);
    std::vector<std::size_t> partners(scans, 0);
    JoinedScans tree(scans);
    for (const std::size_t k : order) {
        const OverlapPair& p = overlapping[k];
        // Ranked within each scan before either count moves: a pair is among the strongest of
        // a scan when fewer than maxPartners stronger ones of that scan came before it.
        const bool strongForEither = partners[p.first] < maxPartners || partners[p.second] < maxPartners;
        ++partners[p.first];
        ++partners[p.second];
        const bool joinsTrees = tree.join(p.first, p.second);
        chosen[k] = strongForEither || joinsTrees;
    }
    std::vector<OverlapPair> kept;
    for (std::size_t k = 0; k < overlapping.size(); ++k)
        if (chosen[k]) kept.push_back(overlapping[k]);
    return kept;
}

} // namespace rf
