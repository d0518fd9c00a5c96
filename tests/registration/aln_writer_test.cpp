/// @file
/// @brief formatAln: what it writes reads back through parseAln bit for bit, follows the layout
/// MeshLab's parser expects, and mesh lines that parser (or ours) would misread are refused.
#include "operators/formats/aln_format.h"

#include <catch2/catch.hpp>

#include <cmath>

using namespace rf;

namespace {

AlignmentEntry entry(std::string written, double angle, double tx) {
    AlignmentEntry e;
    e.written = std::move(written);
    const double c = std::cos(angle), s = std::sin(angle);
    e.matrix = {c, -s, 0, tx, s, c, 0, -1.0 / 3.0, 0, 0, 1, 1e-9, 0, 0, 0, 1};
    return e;
}

} // namespace

TEST_CASE("formatAln round-trips through parseAln bit for bit", "[registration]") {
    const std::vector<AlignmentEntry> entries{entry("scan_00.ply", 0.1, 12.5),
                                              entry("dir/scan_01.ply", -2.9, -0.1),
                                              entry("C:\\scans\\scan 02.ply", 1e-7, 0)};
    const std::string text = formatAln(entries);
    const auto back = parseAln(text, "written.aln");
    REQUIRE(back.size() == entries.size());
    for (std::size_t k = 0; k < entries.size(); ++k) {
        CHECK(back[k].written == entries[k].written);
        CHECK(back[k].matrix == entries[k].matrix);
    }
    CHECK(back[0].name == "scan_00");
    CHECK(back[2].name == "scan 02");
}

TEST_CASE("formatAln writes the layout MeshLab's parser reads", "[registration]") {
    // Count line, then per mesh: name, '#', four rows of four numbers; "0" at the end.
    const std::string text = formatAln({entry("a.ply", 0, 1)});
    CHECK(text == "1\na.ply\n#\n1 0 0 1\n0 1 0 -0.33333333333333331\n0 0 1 "
                  "1.0000000000000001e-09\n0 0 0 1\n0\n");
}

TEST_CASE("formatAln refuses mesh lines a reader would misread", "[registration]") {
    CHECK_THROWS_AS(formatAln({}), std::invalid_argument);
    for (const std::string& bad : std::vector<std::string>{"", " lead.ply", "trail.ply ", "two\nlines.ply", "#hash.ply",
                                  "0", "1 2 3", "dir/", std::string(1023, 'x')}) {
        INFO("mesh line '" << bad << "'");
        CHECK_THROWS_AS(formatAln({entry(bad, 0, 0)}), std::invalid_argument);
    }
    CHECK_NOTHROW(formatAln({entry(std::string(1022, 'x'), 0, 0)}));
    CHECK_THROWS_WITH(formatAln({entry("a.ply", 0, 0), entry("b/a.pfm", 0, 0)}),
                      Catch::Contains("cannot be read back"));
    AlignmentEntry nan = entry("n.ply", 0, 0);
    nan.matrix[3] = std::nan("");
    CHECK_THROWS_WITH(formatAln({nan}), Catch::Contains("not finite"));
}
