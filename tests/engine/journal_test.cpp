/// @file
/// @brief Journal: records survive reopening; a torn or corrupted tail is cut off, never trusted
/// and never a crash.
#include "engine/journal.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <fstream>
#include <random>

using namespace rf;

namespace {

std::string fileBytes(const std::filesystem::path& p) { return test::readFileBytes(p); }

void writeBytes(const std::filesystem::path& p, const std::string& bytes) {
    std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes;
}

} // namespace

TEST_CASE("journal records come back in order after reopening", "[engine][journal]") {
    test::TempDir dir("rfjournal");
    const auto path = dir / "journal";
    {
        Journal j(path);
        CHECK(j.records().empty());
        j.append("{\"a\": 1}");
        j.append("");
        j.append(std::string(100000, 'x'));
    }
    Journal again(path);
    REQUIRE(again.records().size() == 3);
    CHECK(again.records()[0] == "{\"a\": 1}");
    CHECK(again.records()[1].empty());
    CHECK(again.records()[2] == std::string(100000, 'x'));
    CHECK(again.discardedBytes() == 0);
    CHECK(std::filesystem::file_size(path) == 3 * 12 + 8 + 100000);
}

TEST_CASE("a torn last record is cut off at every possible length, keeping the ones before",
          "[engine][journal]") {
    test::TempDir dir("rfjournaltorn");
    const auto path = dir / "journal";
    {
        Journal j(path);
        j.append("first");
        j.append("second record");
    }
    const std::string whole = fileBytes(path);
    const std::size_t firstEnd = 12 + 5;
    for (std::size_t cut = firstEnd; cut < whole.size(); ++cut) {
        INFO("cut at " << cut);
        writeBytes(path, whole.substr(0, cut));
        {
            Journal j(path);
            REQUIRE(j.records().size() == 1);
            CHECK(j.records()[0] == "first");
            CHECK(j.discardedBytes() == cut - firstEnd);
            j.append("third");  // appends after the valid part, not after the garbage
        }
        Journal reread(path);
        REQUIRE(reread.records().size() == 2);
        CHECK(reread.records()[1] == "third");
    }
}

TEST_CASE("a flipped byte anywhere invalidates its record and the rest, never a crash",
          "[engine][journal]") {
    test::TempDir dir("rfjournalflip");
    const auto path = dir / "journal";
    std::vector<std::string> payloads;
    {
        Journal j(path);
        for (int k = 0; k < 20; ++k) {
            payloads.push_back("{\"unit\": " + std::to_string(k) + ", \"pad\": \"" +
                               std::string(static_cast<std::size_t>(k * 7), 'p') + "\"}");
            j.append(payloads.back());
        }
    }
    const std::string whole = fileBytes(path);
    std::vector<std::size_t> starts;
    for (std::size_t at = 0, k = 0; k < payloads.size(); ++k) {
        starts.push_back(at);
        at += 12 + payloads[k].size();
    }
    std::mt19937 random(12345);
    for (int trial = 0; trial < 300; ++trial) {
        std::string bytes = whole;
        const std::size_t at = random() % bytes.size();
        bytes[at] = static_cast<char>(bytes[at] ^ static_cast<char>(1 + random() % 255));
        writeBytes(path, bytes);
        const std::size_t hit = static_cast<std::size_t>(
            std::upper_bound(starts.begin(), starts.end(), at) - starts.begin() - 1);
        Journal j(path);
        INFO("trial " << trial << " flipped byte " << at << " in record " << hit);
        REQUIRE(j.records().size() == hit);
        for (std::size_t k = 0; k < hit; ++k) CHECK(j.records()[k] == payloads[k]);
        CHECK(j.discardedBytes() == whole.size() - starts[hit]);
    }
}

TEST_CASE("readJournalRecords reads the valid records and changes nothing: a torn tail stays, a "
          "missing journal is not created",
          "[engine][journal]") {
    test::TempDir dir("rfjournalread");
    const auto path = dir / "journal";
    CHECK(readJournalRecords(path).empty());
    CHECK_FALSE(std::filesystem::exists(path));
    {
        Journal j(path);
        j.append("first");
        j.append("second record");
    }
    const std::string whole = fileBytes(path);
    writeBytes(path, whole.substr(0, whole.size() - 3));
    const std::vector<std::string> records = readJournalRecords(path);
    REQUIRE(records.size() == 1);
    CHECK(records[0] == "first");
    CHECK(fileBytes(path) == whole.substr(0, whole.size() - 3));
}
