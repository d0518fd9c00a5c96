/// @file
/// @brief The grid file (write_grid's JSON read back by bin_to_voxel's grid_file): what it sets,
/// every malformed case naming the file, and the size limit, from text and from a path.
#include "operators/voxels/grid_file.h"

#include "engine/errors.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <string>

namespace {

using namespace rf;

std::string gridError(const std::string& text) {
    VoxelGrid grid;
    try {
        parseGridFile(text, "grid.json", grid);
    } catch (const ParamError& e) {
        return e.what();
    }
    return "(no error)";
}

} // namespace

TEST_CASE("a grid file sets origin, size and counts and ignores write_grid's notes",
          "[operators][grid_file]") {
    VoxelGrid grid;
    parseGridFile(R"({"origin": [1, -2, 0.5], "size": 4.2, "counts": [8, 5, 17],
                      "extent": {"min": [0, 0, 0]}, "returns": 170})",
                  "grid.json", grid);
    CHECK(grid.origin == std::array<double, 3>{1, -2, 0.5});
    CHECK(grid.sizeMeters == 4.2);
    CHECK(grid.counts == std::array<std::int32_t, 3>{8, 5, 17});
}

TEST_CASE("a malformed grid file is a grid_file error naming the file and the expected shape",
          "[operators][grid_file]") {
    const std::string valid = R"("origin": [0, 0, 0], "size": 1)";
    CHECK_THAT(gridError("{"), Catch::Contains("'grid.json': not JSON") &&
                                   Catch::Contains("expected write_grid's"));
    CHECK_THAT(gridError("[1, 2]"), Catch::Contains("'grid.json': not a JSON object"));
    // Found by fuzz_grid_file (corpus/grid_file/number_overflow.json): nlohmann's out_of_range
    // for a number beyond double's range escaped as an uncaught exception.
    CHECK_THAT(gridError(R"({"origin": [0, 0, 4e9991], "size": 1, "counts": [1, 1, 1]})"),
               Catch::Contains("'grid.json': not JSON (") &&
                   Catch::Contains("number overflow parsing '4e9991'"));
    CHECK_THAT(gridError(R"({"size": 1, "counts": [1, 1, 1]})"),
               Catch::Contains("no 'origin' list of 3 numbers"));
    CHECK_THAT(gridError("{" + valid + R"(, "counts": [1, 1.5, 1]})"),
               Catch::Contains("counts must be whole numbers 1..4096"));
    CHECK_THAT(gridError("{" + valid + R"(, "counts": [4096, 4096, 1]})"),
               Catch::Contains("more than 1048576 voxels"));
    CHECK_THAT(gridError(R"({"origin": [0, 0, 0], "size": "1", "counts": [1, 1, 1]})"),
               Catch::Contains("no 'size' number"));
    CHECK_THAT(gridError(R"({"origin": [0, 0, 0], "size": -4.2, "counts": [1, 1, 1]})"),
               Catch::Contains("'grid.json': 'size' must be above 0"));
    CHECK_THAT(gridError(std::string(kGridFileMaxBytes + 1, ' ')),
               Catch::Contains("'grid.json': 1048577 bytes; a grid file is at most 1048576"));
}

TEST_CASE("readGridFile reads the file as parseGridFile reads its text, and names a missing one",
          "[operators][grid_file]") {
    test::TempDir dir("grid_file");
    const std::string path = (dir / "grid.json").string();
    test::writeFileBytes(path, R"({"origin": [1, 2, 3], "size": 2, "counts": [3, 2, 1]})");
    VoxelGrid grid;
    readGridFile(path, grid);
    CHECK(grid.counts == std::array<std::int32_t, 3>{3, 2, 1});
    CHECK_THROWS_WITH(readGridFile((dir / "absent.json").string(), grid),
                      Catch::Contains("cannot open '" + (dir / "absent.json").string() + "'") &&
                          Catch::Contains("graphs/extent.yaml"));
    test::writeFileBytes(path, std::string(kGridFileMaxBytes + 10, ' '));
    CHECK_THROWS_WITH(readGridFile(path, grid), Catch::Contains("1048577 bytes; a grid file"));
}
