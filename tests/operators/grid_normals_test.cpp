/// @file
/// @brief gridNormal: a plane's normal from the image grid, oriented to the scanner, with
/// one-sided differences at borders and depth edges, and halo rows used across tile borders.
#include "operators/common/grid_normals.h"

#include <catch2/catch.hpp>

#include <cmath>

using namespace rf;

namespace {

/// A 5 × 4 image of the plane z = 0.5 x + 2 (x = 0.1 i, y = 0.1 j), scanner at (0, 0, 10).
std::vector<float> planeImage() {
    std::vector<float> xyz;
    for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 5; ++i) {
            const float x = 0.1f * static_cast<float>(i), y = 0.1f * static_cast<float>(j);
            xyz.insert(xyz.end(), {x, y, 0.5f * x + 2.0f});
        }
    return xyz;
}

std::shared_ptr<ScanInfo> scanOf(std::array<double, 3> scanner) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = std::string(1, 's');  // not = "s": GCC 12 -Wrestrict false positive
    scan->width = 5;
    scan->height = 4;
    scan->scanner = scanner;
    return scan;
}

} // namespace

TEST_CASE("gridNormal gives a plane's unit normal, turned towards the scanner, at every pixel "
          "including the borders",
          "[operators][normals]") {
    const double expected[3] = {-0.5 / std::sqrt(1.25), 0, 1 / std::sqrt(1.25)};
    for (double sign : {1.0, -1.0}) {
        ImageTile tile(scanOf({0, 0, 10 * sign}), 0, 4, 0, 0, planeImage());
        for (int r = 0; r < 4; ++r)
            for (std::int64_t i = 0; i < 5; ++i) {
                const auto n = gridNormal(tile, r, i, 0.5);
                for (int a = 0; a < 3; ++a) CHECK(n[a] == Approx(sign * expected[a]).margin(1e-6));
            }
    }
}

TEST_CASE("gridNormal ignores neighbours beyond reach and no-return pixels, and gives none "
          "without a usable neighbour on an axis",
          "[operators][normals]") {
    auto xyz = planeImage();
    // Pixel (2, 1) is a depth edge: lift it by 1 m. Pixel (3, 2) has no return.
    xyz[3 * (1 * 5 + 2) + 2] += 1.0f;
    for (int c = 0; c < 3; ++c) xyz[3 * (2 * 5 + 3) + c] = 0.0f;
    ImageTile tile(scanOf({0, 0, 10}), 0, 4, 0, 0, xyz);
    // (2, 2): its upper neighbour is beyond reach and its right one missing, so the differences
    // are one-sided, and still give the plane's normal exactly.
    const auto n = gridNormal(tile, 2, 2, 0.5);
    CHECK(n[0] == Approx(-0.5 / std::sqrt(1.25)).margin(1e-6));
    CHECK(n[2] == Approx(1 / std::sqrt(1.25)).margin(1e-6));
    // The lifted pixel has no neighbour within reach at all.
    CHECK(gridNormal(tile, 1, 2, 0.5) == std::array<double, 3>{0, 0, 0});
    CHECK(gridNormal(tile, 2, 3, 0.5) == std::array<double, 3>{0, 0, 0});  // no return
    CHECK(packNormal({0, 0, 0}) == std::array<std::int16_t, 3>{0, 0, 0});
    CHECK(packNormal({-1, 0.5, 1}) == std::array<std::int16_t, 3>{-32767, 16384, 32767});
}

TEST_CASE("gridNormal of a tile's edge row uses its halo row, as on the whole image",
          "[operators][normals]") {
    auto xyz = planeImage();
    // Bend row 2 so that a normal on row 1 depends on whether row 2 is read.
    for (int i = 0; i < 5; ++i) xyz[3 * (2 * 5 + i) + 2] += 0.05f;
    ImageTile whole(scanOf({0, 0, 10}), 0, 4, 0, 0, xyz);
    // Own row 1 only, with one halo row above and below.
    std::vector<float> band(xyz.begin(), xyz.begin() + 3 * 5 * 3);
    ImageTile tile(scanOf({0, 0, 10}), 1, 1, 1, 1, band);
    ImageTile bare(scanOf({0, 0, 10}), 1, 1, 0, 0,
                   std::vector<float>(xyz.begin() + 15, xyz.begin() + 30));
    for (std::int64_t i = 0; i < 5; ++i) {
        CHECK(gridNormal(tile, 0, i, 0.5) == gridNormal(whole, 1, i, 0.5));
        CHECK(gridNormal(bare, 0, i, 0.5) == std::array<double, 3>{0, 0, 0});
    }
}
