/// @file
/// @brief aln_format: MeshAlign .aln files and pre-alignment translation files parsed exactly,
/// tolerated line-end variants, and every malformed case reported at its line.
#include "operators/formats/aln_format.h"

#include "engine/errors.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace {

using namespace rf;
using rf::test::TempDir;

// Three meshes as MeshLab writes them ("%lf " rows, one '#' line, the final 0), with a directory,
// a Windows path and a name without extension.
const std::string kThreeMeshes =
    "3\n"
    "scans/north_00.ply\n"
    "#\n"
    "1.000000 0.000000 0.000000 0.000000 \n"
    "0.000000 1.000000 0.000000 0.000000 \n"
    "0.000000 0.000000 1.000000 0.000000 \n"
    "0.000000 0.000000 0.000000 1.000000 \n"
    "C:\\parthenon\\north_01.pfm\n"
    "# W: 1.5\n"
    "0.866025 -0.500000 0.000000 12.250000 \n"
    "0.500000 0.866025 0.000000 -3.125000 \n"
    "0.000000 0.000000 1.000000 0.015625 \n"
    "0.000000 0.000000 0.000000 1.000000 \n"
    "north_02\n"
    "#\n"
    "1 0 0 -7.5e-1\n"
    "0 0 -1 +2\n"
    "0 1 0 1e3\n"
    "0 0 0 1\n"
    "0\n";

// Two well-formed meshes: lines 2-7 and 8-13, the end marker on line 14.
const std::string kMeshA = "a.ply\n#\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
const std::string kMeshB = "b.ply\n#\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";

struct Written {
    TempDir dir{"aln"};
    std::string path;
    explicit Written(const std::string& text, const std::string& name = "scans.aln")
        : path((dir / name).string()) {
        rf::test::writeFileBytes(path, text);
    }
};

// The error readAln() throws for `text`, without the file name that starts it.
std::string alnError(const std::string& text) {
    Written file(text);
    try {
        readAln(file.path);
    } catch (const InputError& e) {
        const std::string what = e.what();
        REQUIRE(what.rfind(file.path, 0) == 0);
        CHECK(e.file() == file.path);
        return what.substr(file.path.size());
    }
    return "no error";
}

std::string translationError(const std::string& text) {
    Written file(text, "north.txt");
    try {
        readTranslations(file.path);
    } catch (const InputError& e) {
        const std::string what = e.what();
        REQUIRE(what.rfind(file.path, 0) == 0);
        return what.substr(file.path.size());
    }
    return "no error";
}

std::string replaceAll(std::string text, const std::string& from, const std::string& to) {
    for (std::size_t at = 0; (at = text.find(from, at)) != std::string::npos; at += to.size())
        text.replace(at, from.size(), to);
    return text;
}

Matrix4 translation(double x, double y, double z) {
    return {1, 0, 0, x, 0, 1, 0, y, 0, 0, 1, z, 0, 0, 0, 1};
}

} // namespace

TEST_CASE("an .aln file with three meshes is parsed exactly, names being the file stems",
          "[operators][aln]") {
    Written file(kThreeMeshes);
    const std::vector<AlignmentEntry> entries = readAln(file.path);
    REQUIRE(entries.size() == 3);

    CHECK(entries[0].name == "north_00");
    CHECK(entries[0].written == "scans/north_00.ply");
    CHECK(entries[0].line == 2);
    CHECK(entries[0].matrixLine == 4);
    CHECK(entries[0].matrix == kIdentity4);

    CHECK(entries[1].name == "north_01");
    CHECK(entries[1].written == "C:\\parthenon\\north_01.pfm");
    CHECK(entries[1].line == 8);
    CHECK(entries[1].matrixLine == 10);
    CHECK(entries[1].matrix == Matrix4{0.866025, -0.5, 0, 12.25, 0.5, 0.866025, 0, -3.125, 0, 0, 1,
                                       0.015625, 0, 0, 0, 1});

    CHECK(entries[2].name == "north_02");
    CHECK(entries[2].written == "north_02");
    CHECK(entries[2].line == 14);
    CHECK(entries[2].matrixLine == 16);
    CHECK(entries[2].matrix == Matrix4{1, 0, 0, -0.75, 0, 0, -1, 2, 0, 1, 0, 1000, 0, 0, 0, 1});
}

TEST_CASE("an .aln file with CRLF line ends and trailing blanks parses as its LF original",
          "[operators][aln]") {
    const std::vector<AlignmentEntry> original = parseAln(kThreeMeshes, "lf.aln");
    const std::string crlf = replaceAll(kThreeMeshes, "\n", " \t\r\n");
    const std::vector<AlignmentEntry> parsed = parseAln(crlf, "crlf.aln");
    REQUIRE(parsed.size() == original.size());
    for (std::size_t k = 0; k < parsed.size(); ++k) {
        CHECK(parsed[k].name == original[k].name);
        CHECK(parsed[k].written == original[k].written);
        CHECK(parsed[k].line == original[k].line);
        CHECK(parsed[k].matrixLine == original[k].matrixLine);
        CHECK(parsed[k].matrix == original[k].matrix);
    }
    // Without a final line end, and with CR only before the last LF.
    CHECK(parseAln("1\r\n" + kMeshA + "0", "x.aln").size() == 1);
}

TEST_CASE("blank lines in an .aln file are skipped but still counted for line numbers",
          "[operators][aln]") {
    const std::string spaced = "\n3\n\n" + replaceAll(kThreeMeshes.substr(2), "#\n", "#\n\n");
    const std::vector<AlignmentEntry> entries = parseAln(spaced, "spaced.aln");
    REQUIRE(entries.size() == 3);
    CHECK(entries[0].line == 4);
    CHECK(entries[0].matrixLine == 7);
    CHECK(entries[2].line == 17);
    CHECK(entries[2].matrix == parseAln(kThreeMeshes, "x.aln")[2].matrix);
    CHECK(alnError("\n\n1\n" + kMeshA + "\n\n") ==
          ":12: expected the end marker '0' after mesh 1 "
          "of 1 (the count on line 3), got end of file");
}

TEST_CASE("a malformed .aln file is rejected with the line of the problem", "[operators][aln]") {
    const std::vector<std::pair<std::string, std::string>> cases = {
        {"2\na.ply\n#\n1 0 0 0\na b c\n0 0 1 0\n0 0 0 1\n" + kMeshB + "0\n",
         ":5: mesh 'a.ply': matrix row 2: expected 4 numbers, got 'a b c'"},
        {"2\na.ply\n#\n1 0 0 0\n0 1 0 0\n0 0 1\n0 0 0 1\n" + kMeshB + "0\n",
         ":6: mesh 'a.ply': matrix row 3: expected 4 numbers, got 3: '0 0 1'"},
        {"1\na.ply\n#\n1 0 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n0\n",
         ":4: mesh 'a.ply': matrix row 1: expected 4 numbers, got 5: '1 0 0 0 0'"},
        {"1\na.ply\n#\n1 nan 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n0\n",
         ":4: mesh 'a.ply': matrix row 1: 'nan' is not a finite number"},
        {"1\na.ply\n#\n1 0 0 1e999\n0 1 0 0\n0 0 1 0\n0 0 0 1\n0\n",
         ":4: mesh 'a.ply': matrix row 1: '1e999' is out of the range of a double"},
        {"1\na.ply\n#\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 inf\n0\n",
         ":7: mesh 'a.ply': matrix row 4: 'inf' is not a finite number"},
        {"2\na.ply\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n" + kMeshB + "0\n",
         ":3: mesh 'a.ply': expected a line starting with '#' after the file name, got '1 0 0 0'"},
        {"1\na.ply\n",
         ":3: mesh 'a.ply': expected a line starting with '#' after the file name, got end of "
         "file"},
        {"3\n" + kMeshA + kMeshB + "0\n",
         ":14: found the end marker '0' after 2 meshes, but the count on line 1 says 3"},
        {"3\n" + kMeshA + kMeshB, ":14: expected the file name of mesh 3 of 3, got end of file"},
        {"2\n" + kMeshA + kMeshB,
         ":14: expected the end marker '0' after mesh 2 of 2 (the count on line 1), got end of "
         "file"},
        {"1\n" + kMeshA + kMeshB + "0\n",
         ":8: expected the end marker '0' after mesh 1 of 1 (the count on line 1), got 'b.ply' "
         "(is the count too small?)"},
        {"2\n" + kMeshA + "dir/a.pfm\n#\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n0\n",
         ":8: mesh 'dir/a.pfm' has the name 'a' of mesh 'a.ply' on line 2; a scan may appear only "
         "once"},
        {"2\na.ply\n#\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n0 0 0 1\n" + kMeshB + "0\n",
         ":8: expected the file name of mesh 2 of 2, got a row of numbers '0 0 0 1' (does mesh "
         "'a.ply' have more than 4 matrix rows?)"},
        {"2\n" + kMeshA + "#\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n0\n",
         ":8: expected the file name of mesh 2 of 2, got the '#' line '#'"},
        {"1\nscans/\n#\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n0\n",
         ":2: mesh line 'scans/' has no file name (it ends in a directory separator)"},
        {"1\na.ply\n#\n1 0 0 0\n0 1 0 0\n",
         ":6: mesh 'a.ply': expected matrix row 3 of 4, got end of file"},
        {"1\n" + kMeshA + "0\nextra\n",
         ":9: unexpected text after the end marker '0' on line 8: 'extra'"},
        {"two\n" + kMeshA + "0\n", ":1: expected the mesh count (a whole number >= 1), got 'two'"},
        {"0\n", ":1: expected the mesh count (a whole number >= 1), got '0'"},
        {"-1\n", ":1: expected the mesh count (a whole number >= 1), got '-1'"},
        {"2.5\n", ":1: expected the mesh count (a whole number >= 1), got '2.5'"},
        {"", ":1: expected the mesh count (a whole number >= 1), got end of file"},
        {"\n \r\n", ":3: expected the mesh count (a whole number >= 1), got end of file"},
        {std::string(100, 'x') + "\n", ":1: expected the mesh count (a whole number >= 1), got '" +
                                           std::string(57, 'x') + "...'"},
    };
    for (const auto& [text, expected] : cases) {
        INFO("file:\n" << text);
        CHECK(alnError(text) == expected);
    }
}

TEST_CASE("a missing .aln file is reported with its path", "[operators][aln]") {
    TempDir dir("aln");
    const std::string path = (dir / "nope.aln").string();
    CHECK_THROWS_WITH(readAln(path), path + ": offset 0: cannot open: No such file or directory");
    CHECK_THROWS_WITH(readAln(dir.path()), dir.path().string() + ": offset 0: not a regular file");
}

TEST_CASE("a file too large to be an alignment file is refused before it is read",
          "[operators][aln]") {
    TempDir dir("aln");
    const std::string path = (dir / "scan.pfm").string();
    rf::test::writeFileBytes(path, "PF\n");
    std::filesystem::resize_file(path, (64u << 20) + 1);
    CHECK_THROWS_WITH(readAln(path), path +
                                         ": offset 0: is 67108865 bytes, too large for an "
                                         "alignment file (text, at most 64 MiB); is it the "
                                         "right file?");
    CHECK_THROWS_WITH(readTranslations(path), Catch::Contains("too large for an alignment file"));
}

TEST_CASE("an .aln mesh name is its file stem, whichever separator the path uses",
          "[operators][aln]") {
    CHECK(alnMeshName("a/b\\scan_012.ply") == "scan_012");
    CHECK(alnMeshName("scan.v2.pfm") == "scan.v2");
    CHECK(alnMeshName("scan") == "scan");
    CHECK(alnMeshName(".hidden") == ".hidden");
    CHECK(alnMeshName("dir/.hidden.ply") == ".hidden");
    CHECK(alnMeshName("dir/") == "");
}

TEST_CASE("a translation file is parsed into pure translations, skipping comments and blanks",
          "[operators][aln]") {
    Written file(
        "# sequence north: translations (m) relative to north_00\r\n"
        "north_00 0 0 0\r\n"
        "\r\n"
        "north_01\t4.25 -0.5 +0\r\n"
        "  north_02   8.5  -1.25  2e-2  \r\n"
        "   # a comment may be indented\n",
        "north.txt");
    const std::vector<AlignmentEntry> entries = readTranslations(file.path);
    REQUIRE(entries.size() == 3);
    CHECK(entries[0].name == "north_00");
    CHECK(entries[0].written == "north_00");
    CHECK(entries[0].line == 2);
    CHECK(entries[0].matrixLine == 2);
    CHECK(entries[0].matrix == kIdentity4);
    CHECK(entries[1].name == "north_01");
    CHECK(entries[1].line == 4);
    CHECK(entries[1].matrix == translation(4.25, -0.5, 0));
    CHECK(entries[2].name == "north_02");
    CHECK(entries[2].line == 5);
    CHECK(entries[2].matrix == translation(8.5, -1.25, 0.02));
}

TEST_CASE("a malformed translation file is rejected with the line of the problem",
          "[operators][aln]") {
    const std::string shape = "'<scan name> <tx> <ty> <tz>'";
    const std::vector<std::pair<std::string, std::string>> cases = {
        {"# header\na 1 2\n", ":2: expected " + shape + ", got 2 values after the name 'a'"},
        {"a\n", ":1: expected " + shape + ", got 0 values after the name 'a'"},
        {"a 1 0 0 0 1 0 0 0 1 4 5 6\n",
         ":1: expected " + shape +
             ", got 12 values after the name 'a'; only a translation is accepted: the scanner "
             "does not rotate within a pre-aligned sequence (seed §3.3.3), so a rotation belongs "
             "in an .aln file"},
        {"a 1 2 3 # first\n",
         ":1: expected " + shape +
             ", got 5 values after the name 'a' (a '#' comment must be a line of its own)"},
        {"a 1 x 3\n", ":1: scan 'a': ty must be a number, got 'x'"},
        {"a 1 2 inf\n", ":1: scan 'a': tz 'inf' is not a finite number"},
        {"a 1e-999 2 3\n", ":1: scan 'a': tx '1e-999' is out of the range of a double"},
        {"a 1,5 2 3\n", ":1: scan 'a': tx must be a number, got '1,5'"},
        {"a 1 2 3\nb 0 0 0\r\na 0 0 0\n", ":3: scan 'a' is listed twice (first on line 1)"},
        {"# nothing yet\n\n", ":3: no translations: expected lines " + shape},
        {"", ":1: no translations: expected lines " + shape},
    };
    for (const auto& [text, expected] : cases) {
        INFO("file:\n" << text);
        CHECK(translationError(text) == expected);
    }
}
