/// @file
/// @brief Survey order: scan names with numbers in them, ordered as the numbers count.
#include "operators/registration/survey_order.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <string>
#include <vector>

using namespace rf;

TEST_CASE("survey order counts the numbers in scan names by value", "[registration]") {
    CHECK(isBeforeInSurvey("s2", "s10"));
    CHECK_FALSE(isBeforeInSurvey("s10", "s2"));
    CHECK(isBeforeInSurvey("s99", "s100"));
    CHECK(isBeforeInSurvey("s10", "s11"));
    CHECK(isBeforeInSurvey("scan_007_east", "scan_12_east"));
    CHECK(isBeforeInSurvey("north9", "south1"));  // text first, where it differs
    CHECK(isBeforeInSurvey("s1", "s1a"));         // a prefix first
    CHECK(isBeforeInSurvey("s1", "s01"));         // equal values: fewer zeros first
    CHECK_FALSE(isBeforeInSurvey("s01", "s1"));
    CHECK_FALSE(isBeforeInSurvey("s7", "s7"));
}

TEST_CASE("survey order of 120 scans named s00 to s119 is their numbers, not their text order",
          "[registration]") {
    std::vector<std::string> names;
    for (int k = 0; k < 120; ++k) names.push_back((k < 10 ? "s0" : "s") + std::to_string(k));
    std::sort(names.begin(), names.end());  // as a directory listing has them
    REQUIRE(names[11] == "s100");
    const std::vector<std::size_t> order = surveyOrder(names);
    REQUIRE(order.size() == 120);
    for (std::size_t k = 0; k < order.size(); ++k) {
        const std::string expected = (k < 10 ? "s0" : "s") + std::to_string(k);
        CHECK(names[order[k]] == expected);
    }
}
