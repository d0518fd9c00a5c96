/// @file
/// @brief UnitLedger's sub-stream names for makers' journal records: named from the family's
/// stream by port, and a maker's record that says the same is recognised as already journaled;
/// records from contents summed while writing equal those from reading the outputs back.
#include "engine/unit_ledger.h"

#include "engine/atomic_file.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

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

TEST_CASE("unit ledger: a record from the contents summed while writing is byte for byte the "
          "record that reading the outputs back gives",
          "[engine][ledger]") {
    rf::test::TempDir dir("ledger");
    const auto a = dir / "a.ply", b = dir / "b.ply";
    std::vector<UnitOutput> summed;
    for (const auto& [path, text] : {std::pair{a, std::string(70000, 'a')}, std::pair{b, std::string("b")}}) {
        AtomicFile file(path);
        file.resize(3);
        file.write(text.data(), text.size());
        file.writeAt(0, "hdr", 3);
        summed.push_back(UnitOutput{path, file.commit()});
        REQUIRE(summed.back().content.has_value());
    }
    const std::vector<UnitOutput> readBack{{a, std::nullopt}, {b, std::nullopt}};
    rf::MemoryBudget budget(64u << 20, 1);
    const UnitLedger ledger(dir / "work", dir / "spill", budget);
    const auto recordOf = [&](std::vector<UnitOutput> outputs) {
        Unit unit;
        unit.name = "scan_a";
        unit.key = "k1";
        const FinishedUnit finished =
            ledger.finish(0, "write", unit, std::move(outputs), {}, StreamInfo{}, false, false, {});
        REQUIRE(finished.record.has_value());
        return finished.record->text();
    };
    const std::string fromSums = recordOf(summed);
    CHECK(fromSums == recordOf(readBack));
    const auto parsed = nlohmann::json::parse(fromSums);
    CHECK(parsed["outputs"][0]["size"] == 70003);
    CHECK(parsed["outputs"][0]["crc32c"] == rf::fileContent(a).crc32c);
    CHECK(parsed["outputs"][1]["stamp"] == rf::fileStamp(b));
}

TEST_CASE("unit ledger: a unit without a key drafts no record", "[engine][ledger]") {
    rf::test::TempDir dir("ledger");
    rf::MemoryBudget budget(64u << 20, 1);
    const UnitLedger ledger(dir / "work", dir / "spill", budget);
    Unit unit;
    unit.name = "scan_a";
    const FinishedUnit finished = ledger.finish(0, "write", unit, {}, {}, StreamInfo{}, false, false, {});
    CHECK_FALSE(finished.record.has_value());
}
