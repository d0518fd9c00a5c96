/// @file
/// @brief isBeforeInSurvey: a natural order over scan names.
#include "operators/registration/survey_order.h"

#include <algorithm>
#include <numeric>

namespace rf {

namespace {

bool isDigit(char c) { return c >= '0' && c <= '9'; }

} // namespace

bool isBeforeInSurvey(const std::string& a, const std::string& b) {
    std::size_t i = 0, j = 0;
    // Among runs of equal value, the shorter (fewer leading zeros) first: only a tie-break.
    int zerosOrder = 0;
    while (i < a.size() && j < b.size()) {
        if (isDigit(a[i]) && isDigit(b[j])) {
            const std::size_t startA = i, startB = j;
            while (i < a.size() && isDigit(a[i])) ++i;
            while (j < b.size() && isDigit(b[j])) ++j;
            std::size_t valueA = startA, valueB = startB;
            while (valueA + 1 < i && a[valueA] == '0') ++valueA;
            while (valueB + 1 < j && b[valueB] == '0') ++valueB;
            const std::size_t lengthA = i - valueA, lengthB = j - valueB;
            if (lengthA != lengthB) return lengthA < lengthB;
            const int cmp = a.compare(valueA, lengthA, b, valueB, lengthB);
            if (cmp != 0) return cmp < 0;
            if (zerosOrder == 0 && i - startA != j - startB) zerosOrder = (i - startA) < (j - startB) ? -1 : 1;
            continue;
        }
        if (a[i] != b[j]) return static_cast<unsigned char>(a[i]) < static_cast<unsigned char>(b[j]);
        ++i, ++j;
    }
    if ((i < a.size()) != (j < b.size())) return j < b.size();  // a prefix of the other first
    if (zerosOrder != 0) return zerosOrder < 0;
    return a < b;
}

std::vector<std::size_t> surveyOrder(const std::vector<std::string>& names) {
    std::vector<std::size_t> order(names.size());
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::stable_sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) {
        return isBeforeInSurvey(names[x], names[y]);
    });
    return order;
}

} // namespace rf
