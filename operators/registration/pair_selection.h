/// @file
/// @brief Which of the overlapping pairs to align when scans overlap many others: each scan's
/// strongest few, and the strongest tree that joins them. Scans around one object all overlap
/// (a ring of 120 around the synthetic temple: 3,705 of its 7,140 pairs), so aligning every
/// overlapping pair costs O(n²) ICPs; the strongest few per scan cost O(n) and hold the same
/// loops, since a scan's strongest pairs are its near neighbours.
#pragma once

#include "operators/registration/overlap_graph.h"

#include <cstddef>
#include <vector>

namespace rf {

/// The pairs of `overlapping` (over `scans` scans) among the `maxPartners` largest overlaps of
/// either of their scans (ties by the lower (first, second)), and those of a maximum spanning
/// forest by overlap, so the pairs kept join every scan the overlapping ones join. In the order
/// of `overlapping`. maxPartners 0: every pair. At most scans · maxPartners + scans − 1 pairs.
std::vector<OverlapPair> strongestPairs(std::size_t scans, const std::vector<OverlapPair>& overlapping,
                                        std::size_t maxPartners);

} // namespace rf
