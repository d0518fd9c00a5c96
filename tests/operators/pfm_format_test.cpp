/// @file
/// @brief PFM reader and writer: exact bytes, both byte orders, row flip, NaN handling, and a
/// truncation sweep plus one case per malformed header.
#include "operators/formats/pfm_format.h"

#include "engine/errors.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

namespace {

using namespace rf;
using rf::test::readFileBytes;
using rf::test::TempDir;
using rf::test::writeFileBytes;

/// Float bytes in the requested byte order.
std::string floatBytes(const std::vector<float>& values, bool littleEndian) {
    std::string out;
    for (float v : values) {
        unsigned char b[4];
        std::memcpy(b, &v, 4);
        if (!littleEndian) {
            std::swap(b[0], b[3]);
            std::swap(b[1], b[2]);
        }
        out.append(reinterpret_cast<const char*>(b), 4);
    }
    return out;
}

/// Pixel (i, j) of a test image with distinct, exactly representable values.
std::vector<float> testImage(int width, int height) {
    std::vector<float> xyz;
    for (int j = 0; j < height; ++j)
        for (int i = 0; i < width; ++i)
            for (int c = 0; c < 3; ++c)
                xyz.push_back(static_cast<float>(100 * j + 10 * i + c) * 0.125f - 7.0f);
    return xyz;
}

/// The same image in file row order (bottom row first).
std::vector<float> bottomUp(const std::vector<float>& xyz, int width, int height) {
    std::vector<float> out;
    for (int j = height - 1; j >= 0; --j)
        for (int k = 0; k < 3 * width; ++k)
            out.push_back(xyz[static_cast<std::size_t>(3 * width * j + k)]);
    return out;
}

std::string validPfm(int width, int height) {
    return pfmHeaderText(width, height) +
           floatBytes(bottomUp(testImage(width, height), width, height), true);
}

std::vector<float> readAll(const PfmReader& reader) {
    const auto& h = reader.header();
    std::vector<float> xyz(static_cast<std::size_t>(3 * h.width * h.height));
    reader.readRows(0, static_cast<int>(h.height), xyz.data());
    return xyz;
}

/// Runs the reader on `bytes` and returns the InputError's text ("" if it opened).
std::string openError(const TempDir& dir, const std::string& bytes) {
    const auto path = dir / "bad.pfm";
    writeFileBytes(path, bytes);
    try {
        PfmReader reader(path);
    } catch (const InputError& e) {
        CHECK(e.file() == path.string());
        return e.what();
    }
    return "";
}

} // namespace

TEST_CASE("pfm header text is PF, width and height, then -1.0, each ended by a newline",
          "[operators][pfm]") {
    CHECK(pfmHeaderText(3, 2) == "PF\n3 2\n-1.0\n");
    CHECK(pfmHeaderText(18000, 3200) == "PF\n18000 3200\n-1.0\n");
}

TEST_CASE("pfm writer output is the header then little-endian rows bottom to top, byte for byte",
          "[operators][pfm]") {
    TempDir dir("pfm");
    const auto xyz = testImage(3, 2);
    PfmWriter writer(dir / "a.pfm", 3, 2);
    writer.writeRows(0, 2, xyz.data());
    writer.commit();
    CHECK(readFileBytes(dir / "a.pfm") == validPfm(3, 2));
}

TEST_CASE("pfm writer then reader returns every float bit for bit, in any band split",
          "[operators][pfm]") {
    TempDir dir("pfm");
    const int width = 4, height = 7;
    auto xyz = testImage(width, height);
    xyz[5] = -0.0f;
    xyz[6] = std::numeric_limits<float>::denorm_min();
    xyz[7] = std::numeric_limits<float>::max();
    {
        PfmWriter writer(dir / "r.pfm", width, height);
        const std::size_t rowFloats = 3 * width;
        // Bands out of order: the writer places each at its own offset.
        writer.writeRows(4, 3, xyz.data() + 4 * rowFloats);
        writer.writeRows(0, 1, xyz.data());
        writer.writeRows(1, 3, xyz.data() + rowFloats);
        writer.commit();
    }
    PfmReader reader(dir / "r.pfm");
    CHECK(reader.header().width == width);
    CHECK(reader.header().height == height);
    CHECK(reader.header().littleEndian);
    CHECK(reader.header().dataOffset == pfmHeaderText(width, height).size());
    const auto back = readAll(reader);
    REQUIRE(back.size() == xyz.size());
    CHECK(std::memcmp(back.data(), xyz.data(), xyz.size() * sizeof(float)) == 0);

    for (int first = 0; first < height; ++first)
        for (int rows = 1; first + rows <= height; ++rows) {
            std::vector<float> band(static_cast<std::size_t>(3 * width * rows));
            CHECK(reader.readRows(first, rows, band.data()) == 0);
            CHECK(std::memcmp(band.data(), xyz.data() + 3 * width * first,
                              band.size() * sizeof(float)) == 0);
        }
}

TEST_CASE("pfm reader reads a hand-made little-endian file with the bottom row stored first",
          "[operators][pfm]") {
    TempDir dir("pfm");
    const std::vector<float> fileOrder = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12}; // 2x2
    writeFileBytes(dir / "le.pfm", "PF\n2 2\n-1\n" + floatBytes(fileOrder, true));
    PfmReader reader(dir / "le.pfm");
    CHECK(reader.header().scale == -1.0);
    CHECK(readAll(reader) == std::vector<float>{7, 8, 9, 10, 11, 12, 1, 2, 3, 4, 5, 6});
}

TEST_CASE("pfm reader byte-swaps a big-endian file (positive scale)", "[operators][pfm]") {
    TempDir dir("pfm");
    const std::vector<float> fileOrder = {1.5f, -2, 3, 4, 5, 6e-3f, 7, 8, 9, 10, 11, -12.25f};
    writeFileBytes(dir / "be.pfm", "PF\n2 2\n1.0\n" + floatBytes(fileOrder, false));
    PfmReader reader(dir / "be.pfm");
    CHECK_FALSE(reader.header().littleEndian);
    CHECK(reader.header().scale == 1.0);
    CHECK(readAll(reader) ==
          std::vector<float>{7, 8, 9, 10, 11, -12.25f, 1.5f, -2, 3, 4, 5, 6e-3f});
}

TEST_CASE("pfm reader accepts any whitespace between header tokens and one byte after the scale",
          "[operators][pfm]") {
    TempDir dir("pfm");
    const std::string header = "PF\r\n\t3  2\n\n  -0.5\t";
    writeFileBytes(dir / "ws.pfm", header + floatBytes(bottomUp(testImage(3, 2), 3, 2), true));
    PfmReader reader(dir / "ws.pfm");
    CHECK(reader.header().dataOffset == header.size());
    CHECK(reader.header().scale == -0.5);
    CHECK(readAll(reader) == testImage(3, 2));
}

TEST_CASE("pfm reader turns NaN and infinite pixels into no-return and counts them",
          "[operators][pfm]") {
    TempDir dir("pfm");
    auto xyz = testImage(3, 2);
    xyz[1] = std::numeric_limits<float>::quiet_NaN();      // pixel 0, one channel
    xyz[9 + 2] = std::numeric_limits<float>::infinity();   // pixel 3
    xyz[15] = -std::numeric_limits<float>::infinity();     // pixel 5
    xyz[16] = std::numeric_limits<float>::signaling_NaN(); // pixel 5 again: counted once
    writeFileBytes(dir / "nan.pfm", pfmHeaderText(3, 2) + floatBytes(bottomUp(xyz, 3, 2), true));
    PfmReader reader(dir / "nan.pfm");
    std::vector<float> back(xyz.size());
    CHECK(reader.readRows(0, 2, back.data()) == 3);
    auto expected = testImage(3, 2);
    for (int pixel : {0, 3, 5})
        expected[3 * pixel] = expected[3 * pixel + 1] = expected[3 * pixel + 2] = 0.0f;
    CHECK(back == expected);
    std::vector<float> secondRow(9);
    CHECK(reader.readRows(1, 1, secondRow.data()) == 2);
}

TEST_CASE("every truncated prefix of a valid pfm is an InputError at the offset where it ends",
          "[operators][pfm][malformed]") {
    TempDir dir("pfm");
    const std::string whole = validPfm(3, 2);
    for (std::size_t length = 0; length < whole.size(); ++length) {
        INFO("prefix length " << length);
        const std::string message = openError(dir, whole.substr(0, length));
        CHECK(
            message.rfind((dir / "bad.pfm").string() + ": offset " + std::to_string(length) + ": ",
                          0) == 0);
        CHECK(message.find("truncated") != std::string::npos);
    }
    CHECK(openError(dir, whole).empty());
}

TEST_CASE("each malformed pfm header is reported with its offset and what is valid",
          "[operators][pfm][malformed]") {
    TempDir dir("pfm");
    const std::string data3x2 = floatBytes(bottomUp(testImage(3, 2), 3, 2), true);
    struct Case {
        const char* what;
        std::string bytes;
        const char* expected; // after "<file>: "
    };
    const std::vector<Case> cases = {
        {"not a PFM", "P6\n3 2\n255\n" + data3x2,
         "offset 0: expected 'PF' (a three-channel PFM), found 'P6'"},
        {"greyscale", "Pf\n3 2\n-1.0\n" + data3x2,
         "offset 0: 'Pf' is a greyscale PFM (one channel); range images need"},
        {"no space after magic", "PFF3 2\n-1.0\n" + data3x2,
         "offset 2: expected whitespace after 'PF', found 'F'"},
        {"width not a number", "PF\nabc 2\n-1.0\n" + data3x2,
         "offset 3: width 'abc' is not a whole number; expected 1..1000000"},
        {"width fractional", "PF\n3.5 2\n-1.0\n" + data3x2,
         "offset 3: width '3.5' is not a whole number"},
        {"width zero", "PF\n0 2\n-1.0\n" + data3x2, "offset 3: width '0' must be 1..1000000"},
        {"width negative", "PF\n-3 2\n-1.0\n" + data3x2, "offset 3: width '-3' must be 1..1000000"},
        {"height absurd", "PF\n3 1000001\n-1.0\n" + data3x2,
         "offset 5: height '1000001' must be 1..1000000 (larger is taken as a corrupt header)"},
        {"height huge", "PF\n3 " + std::string(30, '9') + "\n-1.0\n" + data3x2,
         "offset 5: height '999999999999999999999999...' must be 1..1000000"},
        {"scale zero", "PF\n3 2\n0\n" + data3x2,
         "offset 7: scale '0' must be a non-zero finite number"},
        {"scale nan", "PF\n3 2\nnan\n" + data3x2,
         "offset 7: scale 'nan' must be a non-zero finite number"},
        {"scale inf", "PF\n3 2\n-inf\n" + data3x2,
         "offset 7: scale '-inf' must be a non-zero finite number"},
        {"scale overflow", "PF\n3 2\n1e999\n" + data3x2,
         "offset 7: scale '1e999' must be a non-zero finite number"},
        {"scale not a number", "PF\n3 2\n-1.0x\n" + data3x2,
         "offset 7: scale '-1.0x' is not a number"},
        {"short data", "PF\n3 3\n-1.0\n" + data3x2,
         "offset 84: file ends after 72 of the 108 data bytes its header promises (3x3 pixels of 3 "
         "float32, expected file size 120); the file is truncated"},
        {"crlf after scale", "PF\n3 2\n-1.0\r\n" + data3x2,
         "offset 84: trailing data: 1 byte(s) after the 3x2 pixels of 3 float32 (a PFM header ends "
         "with exactly one whitespace byte after the scale"},
        {"header too long", "PF\n" + std::string(5000, ' ') + "3 2\n-1.0\n" + data3x2,
         "offset 4096: header is longer than 4096 bytes (still expecting the width)"},
        {"binary junk", std::string("\x00\x01", 2) + data3x2,
         "offset 0: expected 'PF' (a three-channel PFM), found '\\x00\\x01'"},
    };
    for (const Case& c : cases) {
        const std::string message = openError(dir, c.bytes);
        INFO(c.what << ": " << message);
        CHECK(message.rfind((dir / "bad.pfm").string() + ": " + c.expected, 0) == 0);
    }
}

TEST_CASE("pfm reader names a missing file", "[operators][pfm][malformed]") {
    TempDir dir("pfm");
    const auto path = dir / "missing.pfm";
    REQUIRE_THROWS_AS(PfmReader(path), InputError);
    try {
        PfmReader reader(path);
    } catch (const InputError& e) {
        CHECK(std::string(e.what()) ==
              path.string() + ": offset 0: cannot open: No such file or directory");
    }
}

TEST_CASE("pfm writer rejects sizes outside 1..kPfmMaxDimension and leaves no file",
          "[operators][pfm]") {
    TempDir dir("pfm");
    CHECK_THROWS_AS(PfmWriter(dir / "w.pfm", 0, 2), std::invalid_argument);
    CHECK_THROWS_AS(PfmWriter(dir / "w.pfm", 2, kPfmMaxDimension + 1), std::invalid_argument);
    CHECK(std::filesystem::is_empty(dir.path()));
}

TEST_CASE("pfm writer that is never committed leaves nothing under the final name",
          "[operators][pfm]") {
    TempDir dir("pfm");
    {
        PfmWriter writer(dir / "w.pfm", 3, 2);
        const auto xyz = testImage(3, 2);
        writer.writeRows(0, 2, xyz.data());
    }
    CHECK(std::filesystem::is_empty(dir.path()));
}
