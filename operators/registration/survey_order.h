/// @file
/// @brief The order a survey took its scans in, from their names: digit runs compare as numbers,
/// so scan2 comes before scan10 and s100 after s99, as a person numbering scans means it (in
/// plain text order s100 sorts between s10 and s11).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace rf {

/// Whether `a` comes before `b` when runs of digits compare by their value (then by their
/// length, so "s1" before "s01") and the rest by bytes.
bool isBeforeInSurvey(const std::string& a, const std::string& b);

/// The indices of `names`, in survey order.
std::vector<std::size_t> surveyOrder(const std::vector<std::string>& names);

} // namespace rf
