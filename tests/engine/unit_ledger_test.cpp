/// @file
/// @brief UnitLedger's sub-stream names for makers' journal records: named from the family's
/// stream by port, and a maker's record that says the same is recognised as already journaled.
#include "engine/unit_ledger.h"

#include <catch2/catch.hpp>

using namespace rf;

TEST_CASE("unit ledger: a maker's sub-streams are named from the family's stream, by port",
          "[engine][ledger]") {
    Unit unit;
    unit.name = "scan_a";
    UnitLedger::noteSubstream(unit, 0, "scan_a/voxel_1");
    UnitLedger::noteSubstream(unit, 2, "scan_a/voxel_1/outside");
    CHECK(unit.areSubstreamsNamed);
    CHECK(unit.substreams ==
          std::vector<std::vector<std::string>>{{"voxel_1"}, {}, {"voxel_1/outside"}});
}

TEST_CASE("unit ledger: a sub-stream not named from the family's stream leaves the record without "
          "names",
          "[engine][ledger]") {
    Unit unit;
    unit.name = "scan_a";
    UnitLedger::noteSubstream(unit, 0, "scan_b/voxel_1");
    CHECK_FALSE(unit.areSubstreamsNamed);
}

TEST_CASE("unit ledger: a maker's record is known when the journal's names the same node and "
          "sub-streams",
          "[engine][ledger]") {
    const UnitRecord known = nlohmann::json::parse(
        R"({"node":"bin","unit":"scan_a","key":"k","outputs":[],"substreams":[["v1","v2"]]})");
    CHECK(UnitLedger::isSameMakerRecord(
        known, R"({"node":"bin","unit":"scan_a","key":"k","outputs":[],"substreams":[["v1","v2"]]})"));
    CHECK_FALSE(UnitLedger::isSameMakerRecord(
        known, R"({"node":"bin","unit":"scan_a","key":"k","outputs":[],"substreams":[["v1"]]})"));
    CHECK_FALSE(UnitLedger::isSameMakerRecord(
        known, R"({"node":"cut","unit":"scan_a","key":"k","outputs":[],"substreams":[["v1","v2"]]})"));
    CHECK_FALSE(UnitLedger::isSameMakerRecord(known, "not json"));
}
