/// @file
/// @brief Byte sizes in and out, parameter value text, and the typed Params getters.
#include "engine/params.h"

#include <catch2/catch.hpp>

#include <stdexcept>

using namespace rf;

namespace {
constexpr std::uint64_t kKiB = 1024, kMiB = kKiB * 1024, kGiB = kMiB * 1024, kTiB = kGiB * 1024;
using Size = std::optional<std::uint64_t>;
} // namespace

TEST_CASE("parseByteSize reads plain bytes and binary multiples in any case", "[engine][params]") {
    CHECK(parseByteSize("4096") == Size(4096));
    CHECK(parseByteSize("0") == Size(0));
    CHECK(parseByteSize("512B") == Size(512));
    CHECK(parseByteSize("512k") == Size(512 * kKiB));
    CHECK(parseByteSize("512K") == Size(512 * kKiB));
    CHECK(parseByteSize("2KB") == Size(2 * kKiB));
    CHECK(parseByteSize("2KiB") == Size(2 * kKiB));
    CHECK(parseByteSize("64M") == Size(64 * kMiB));
    CHECK(parseByteSize("200MiB") == Size(200 * kMiB));
    CHECK(parseByteSize("200mb") == Size(200 * kMiB));
    CHECK(parseByteSize("1GiB") == Size(kGiB));
    CHECK(parseByteSize("1gib") == Size(kGiB));
    CHECK(parseByteSize("3T") == Size(3 * kTiB));
}

TEST_CASE("parseByteSize takes fractions of a unit and spaces around the parts",
          "[engine][params]") {
    CHECK(parseByteSize("1.5G") == Size(3 * kGiB / 2));
    CHECK(parseByteSize("0.5KiB") == Size(512));
    CHECK(parseByteSize(".5k") == Size(512));
    CHECK(parseByteSize("  1 GiB ") == Size(kGiB));
}

TEST_CASE("parseByteSize rejects what is not a size", "[engine][params]") {
    for (const char* text : {"", "   ", "GiB", "-1", "+1", "1.2.3", "1..5k", ".", "1e3",
                             "12 parsecs", "1 2", "1 G B", "1GiBs", "0x10", "10P", "1 GiG"}) {
        INFO("text: '" << text << "'");
        CHECK_FALSE(parseByteSize(text));
    }
}

TEST_CASE("parseByteSize rejects sizes too large for a signed 64-bit count", "[engine][params]") {
    CHECK(parseByteSize("8000000T") == Size(8000000 * kTiB));
    CHECK_FALSE(parseByteSize("9000000T"));
    CHECK_FALSE(parseByteSize("99999999999999999999"));
}

TEST_CASE("formatBytes shows three significant digits in the largest fitting unit",
          "[engine][params]") {
    CHECK(formatBytes(0) == "0 B");
    CHECK(formatBytes(512) == "512 B");
    CHECK(formatBytes(1023) == "1023 B");
    CHECK(formatBytes(kKiB) == "1.00 KiB");
    CHECK(formatBytes(1536) == "1.50 KiB");
    CHECK(formatBytes(12 * kMiB + kMiB / 2) == "12.5 MiB");
    CHECK(formatBytes(200 * kMiB) == "200 MiB");
    CHECK(formatBytes(kGiB) == "1.00 GiB");
    CHECK(formatBytes(2048 * kTiB) == "2048 TiB");
}

TEST_CASE("formatBytes carries into the next unit instead of printing 1024 or 10.0 of one",
          "[engine][params]") {
    CHECK(formatBytes(kMiB - 1) == "1.00 MiB");
    CHECK(formatBytes(10 * kKiB - 1) == "10.0 KiB");
    CHECK(formatBytes(100 * kKiB - 1) == "100 KiB");
}

TEST_CASE("formatBytes output parses back to about the same size", "[engine][params]") {
    for (std::uint64_t bytes :
         {std::uint64_t{1}, kKiB * 4 + 17, 3 * kMiB + 12345, 7 * kGiB + kMiB}) {
        std::string text = formatBytes(bytes);
        INFO(text);
        auto back = parseByteSize(text);
        REQUIRE(back);
        CHECK(static_cast<double>(*back) == Approx(static_cast<double>(bytes)).epsilon(0.005));
    }
}

TEST_CASE("formatParamValue writes each type the way a graph would spell it", "[engine][params]") {
    CHECK(formatParamValue(std::int64_t{2}) == "2");
    CHECK(formatParamValue(std::int64_t{-7}) == "-7");
    CHECK(formatParamValue(0.03) == "0.03");
    CHECK(formatParamValue(1.0) == "1");
    CHECK(formatParamValue(1e20) == "1e+20");
    CHECK(formatParamValue(true) == "true");
    CHECK(formatParamValue(false) == "false");
    CHECK(formatParamValue(std::string("x")) == "\"x\"");
    CHECK(formatParamValue(std::vector<double>{1, 2.5}) == "[1, 2.5]");
    CHECK(formatParamValue(std::vector<double>{}) == "[]");
    CHECK(formatParamValue(std::vector<std::string>{"a", "b"}) == "[\"a\", \"b\"]");
    CHECK(formatParamValue(std::vector<std::string>{}) == "[]");
}

TEST_CASE("formatParamValue prints the shortest text that reads back as the same double",
          "[engine][params]") {
    for (double v : {0.1, 1.0 / 3.0, 2.0 / 3.0 * 1e-9, 123456789.123, -0.5}) {
        std::string text = formatParamValue(v);
        INFO(text);
        CHECK(std::stod(text) == v);
    }
    CHECK(formatParamValue(1.0 / 3.0) == "0.3333333333333333");
}

TEST_CASE("paramTypeName names every type for messages", "[engine][params]") {
    CHECK(paramTypeName(ParamType::Int) == "integer");
    CHECK(paramTypeName(ParamType::Double) == "number");
    CHECK(paramTypeName(ParamType::Bool) == "boolean");
    CHECK(paramTypeName(ParamType::String) == "string");
    CHECK(paramTypeName(ParamType::DoubleList) == "list of numbers");
    CHECK(paramTypeName(ParamType::StringList) == "list of strings");
    CHECK(paramTypeName(ParamType::Size) == "byte size");
}

TEST_CASE("Params getters return each stored value by its type", "[engine][params]") {
    Params p;
    p.set("step", std::int64_t{3});
    p.set("scale", 0.25);
    p.set("exact", true);
    p.set("path", std::string("out.pfm"));
    p.set("matrix", std::vector<double>{1, 0});
    p.set("names", std::vector<std::string>{"a"});
    p.set("budget", std::int64_t{64 << 20});
    CHECK(p.has("step"));
    CHECK_FALSE(p.has("stpe"));
    CHECK(p.getInt("step") == 3);
    CHECK(p.getDouble("scale") == 0.25);
    CHECK(p.getDouble("step") == 3.0); // an Int value is a fine number
    CHECK(p.getBool("exact"));
    CHECK(p.getString("path") == "out.pfm");
    CHECK(p.getDoubleList("matrix") == std::vector<double>{1, 0});
    CHECK(p.getStringList("names") == std::vector<std::string>{"a"});
    CHECK(p.getSize("budget") == std::uint64_t{64} << 20);
    CHECK(p.values().size() == 7);
}

TEST_CASE("Params set replaces an earlier value of the same name", "[engine][params]") {
    Params p;
    p.set("step", std::int64_t{1});
    p.set("step", std::int64_t{5});
    CHECK(p.getInt("step") == 5);
    CHECK(p.values().size() == 1);
}

TEST_CASE("Params getters throw logic_error for an unknown name or another type",
          "[engine][params]") {
    Params p;
    p.set("step", std::int64_t{3});
    p.set("path", std::string("x"));
    CHECK_THROWS_AS(p.getInt("nope"), std::logic_error);
    CHECK_THROWS_WITH(p.getInt("nope"), "no parameter 'nope'");
    CHECK_THROWS_AS(p.getString("step"), std::logic_error);
    CHECK_THROWS_AS(p.getDouble("path"), std::logic_error);
    CHECK_THROWS_AS(p.getInt("path"), std::logic_error);
    CHECK_THROWS_AS(p.getBool("step"), std::logic_error);
    CHECK_THROWS_AS(p.getDoubleList("step"), std::logic_error);
    CHECK_THROWS_AS(p.getStringList("path"), std::logic_error);
    CHECK_THROWS_AS(p.getSize("path"), std::logic_error);
}
