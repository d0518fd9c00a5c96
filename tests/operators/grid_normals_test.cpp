/// @file
/// @brief gridNormal: a plane's normal from the image grid, oriented to the scanner, with
/// one-sided differences at borders and depth edges, and halo rows used across tile borders.
#include "operators/range_image/grid_normals.h"

#include "tests/support/image_kit.h"

#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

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

/// gridNormal() and packNormal() as first written (one function call per neighbour, library
/// fmin, fmax and lround): the optimized ones must give the same bits.
namespace original {

using Vec = std::array<double, 3>;

Vec at(const float* p) { return {p[0], p[1], p[2]}; }
Vec minus(const Vec& a, const Vec& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot(const Vec& a, const Vec& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

bool neighbour(const ImageTile& tile, int s, std::int64_t i, const Vec& centre, double reach,
               Vec& out) {
    if (tile.scan().wrapsAround()) i = (i + tile.width()) % tile.width();
    if (s < 0 || s >= tile.storedRows() || i < 0 || i >= tile.width()) return false;
    const float* p = tile.storedRow(s) + 3 * i;
    if (!isReturn(p)) return false;
    out = at(p);
    const Vec d = minus(out, centre);
    return dot(d, d) <= reach * reach;
}

bool difference(bool hasBefore, const Vec& before, bool hasAfter, const Vec& after,
                const Vec& centre, Vec& out) {
    if (hasBefore && hasAfter) out = minus(after, before);
    else if (hasAfter) out = minus(after, centre);
    else if (hasBefore) out = minus(centre, before);
    else return false;
    return true;
}

std::array<double, 3> gridNormal(const ImageTile& tile, int r, std::int64_t i, double reach) {
    const int s = tile.haloAbove() + r;
    const float* p = tile.storedRow(s) + 3 * i;
    if (!isReturn(p)) return {0, 0, 0};
    const Vec centre = at(p);
    Vec left{}, right{}, up{}, down{}, du{}, dv{};
    const bool hasLeft = neighbour(tile, s, i - 1, centre, reach, left);
    const bool hasRight = neighbour(tile, s, i + 1, centre, reach, right);
    const bool hasUp = neighbour(tile, s - 1, i, centre, reach, up);
    const bool hasDown = neighbour(tile, s + 1, i, centre, reach, down);
    if (!difference(hasLeft, left, hasRight, right, centre, du) ||
        !difference(hasUp, up, hasDown, down, centre, dv))
        return {0, 0, 0};
    Vec n{du[1] * dv[2] - du[2] * dv[1], du[2] * dv[0] - du[0] * dv[2],
          du[0] * dv[1] - du[1] * dv[0]};
    const double length = std::sqrt(dot(n, n));
    if (!(length > 0) || !std::isfinite(length)) return {0, 0, 0};
    const double sign = dot(n, minus(tile.scan().scanner, centre)) < 0 ? -1.0 : 1.0;
    for (double& c : n) c *= sign / length;
    return n;
}

std::array<std::int16_t, 3> packNormal(const std::array<double, 3>& n) {
    std::array<std::int16_t, 3> packed{};
    for (std::size_t a = 0; a < 3; ++a)
        packed[a] = static_cast<std::int16_t>(
            std::lround(std::fmax(-1.0, std::fmin(1.0, n[a])) * 32767.0));
    return packed;
}

} // namespace original

template <class T>
bool isSameBits(const T& a, const T& b) {
    return std::memcmp(&a, &b, sizeof(T)) == 0;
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

TEST_CASE("gridNormal and packNormal give the first implementation's bits on random images",
          "[operators][normals]") {
    std::mt19937 rng(20240611);
    std::uniform_real_distribution<double> step(-0.003, 0.003);
    std::uniform_real_distribution<double> anywhere(-50, 50);
    const int width = 31, height = 12;
    auto scan = std::make_shared<ScanInfo>();
    scan->name = std::string(1, 'r');
    scan->width = width;
    scan->height = height;
    scan->scanner = {0.5, -2, 1.7};
    for (int image = 0; image < 20; ++image) {
        // Every other image a full panorama, whose columns 0 and width - 1 are neighbours.
        scan->horizontalFovDeg = image % 2 == 0 ? 0.0 : 360.0;
        // A rough surface with depth jumps, isolated points and holes; some points on the
        // scanner's side, some beyond it, a few exactly repeated (zero differences).
        std::vector<float> xyz;
        for (int j = 0; j < height; ++j)
            for (int i = 0; i < width; ++i) {
                if (rng() % 7 == 0) {
                    xyz.insert(xyz.end(), {0.0f, 0.0f, 0.0f});
                    continue;
                }
                if (rng() % 11 == 0) {
                    for (int a = 0; a < 3; ++a) xyz.push_back(static_cast<float>(anywhere(rng)));
                    continue;
                }
                const double x = 0.01 * i + step(rng), y = 0.01 * j + step(rng);
                const double z = (rng() % 13 == 0 ? 1.0 : 0.0) + 0.3 * x - 0.2 * y + step(rng);
                xyz.insert(xyz.end(), {static_cast<float>(x), static_cast<float>(y),
                                       static_cast<float>(rng() % 17 == 0 ? 0.0 : z)});
            }
        const double reach = std::array<double, 3>{0.015, 0.03, 0.1}[image % 3];
        // The whole image, and a band of own rows 3..7 with one halo row each side.
        const ImageTile whole(scan, 0, height, 0, 0, xyz);
        const ImageTile band(scan, 3, 5, 1, 1,
                             std::vector<float>(xyz.begin() + 3 * width * 2,
                                                xyz.begin() + 3 * width * 9));
        std::size_t nonZero = 0;
        for (const ImageTile* tile : {&whole, &band})
            for (int r = 0; r < tile->rowCount(); ++r)
                for (std::int64_t i = 0; i < width; ++i) {
                    const auto n = gridNormal(*tile, r, i, reach);
                    REQUIRE(isSameBits(n, original::gridNormal(*tile, r, i, reach)));
                    REQUIRE(isSameBits(packNormal(n), original::packNormal(n)));
                    nonZero += n != std::array<double, 3>{0, 0, 0} ? 1 : 0;
                }
        CHECK(nonZero > 100);
    }
    // Rounding: halves go away from zero; beyond [-1, 1], infinities and NaN are clamped.
    const double inf = std::numeric_limits<double>::infinity();
    const double nan = std::numeric_limits<double>::quiet_NaN();
    std::vector<double> values = {0.0, -0.0, 1.0, -1.0, 1.5, -1.5, inf, -inf, nan, 1e-300,
                                  -1e-300, 0.5 / 32767, -0.5 / 32767, 1.0000000000000002,
                                  std::nextafter(0.5, 0.0) / 32767, 0.49999999999999994};
    for (std::int32_t k = -32767; k <= 32767; k += 7) {
        const double half = (k + 0.5) / 32767.0;
        values.insert(values.end(), {half, std::nextafter(half, 0.0), std::nextafter(half, 2.0),
                                     k / 32767.0});
    }
    std::uniform_real_distribution<double> unit(-1.2, 1.2);
    for (int k = 0; k < 20000; ++k) values.push_back(unit(rng));
    for (std::size_t k = 0; k + 2 < values.size(); ++k) {
        const std::array<double, 3> n{values[k], values[k + 1], values[k + 2]};
        INFO(n[0] << ", " << n[1] << ", " << n[2]);
        REQUIRE(isSameBits(packNormal(n), original::packNormal(n)));
    }
}

TEST_CASE("gridNormal around a full panorama takes column 0 and the last column as neighbours, "
          "so each normal is the same wherever the wrap falls",
          "[operators][normals][wrap]") {
    const int width = 40, height = 6;
    const std::vector<float> xyz = rf::test::cylinderPanorama(width, height, 2.0, 0.3, 0.002);
    auto panorama = std::make_shared<ScanInfo>();
    panorama->name = std::string(1, 'p');
    panorama->width = width;
    panorama->height = height;
    panorama->horizontalFovDeg = 360;
    auto bordered = std::make_shared<ScanInfo>(*panorama);
    bordered->horizontalFovDeg = 0;
    const int shift = 7;
    std::vector<float> rotated(xyz.size());
    for (int j = 0; j < height; ++j)
        for (int i = 0; i < width; ++i)
            std::copy_n(&xyz[3 * static_cast<std::size_t>(j * width + i)], 3,
                        &rotated[3 * static_cast<std::size_t>(j * width + (i + shift) % width)]);
    const ImageTile wrapped(panorama, 0, height, 0, 0, xyz);
    const ImageTile rotatedTile(panorama, 0, height, 0, 0, rotated);
    const ImageTile plain(bordered, 0, height, 0, 0, xyz);
    int edgeNormalsThatDiffer = 0;
    for (int r = 0; r < height; ++r)
        for (std::int64_t i = 0; i < width; ++i) {
            const auto n = gridNormal(wrapped, r, i, 0.5);
            REQUIRE(isSameBits(n, gridNormal(rotatedTile, r, (i + shift) % width, 0.5)));
            const auto without = gridNormal(plain, r, i, 0.5);
            if (i > 0 && i + 1 < width) CHECK(isSameBits(n, without));
            else edgeNormalsThatDiffer += isSameBits(n, without) ? 0 : 1;
        }
    // Every edge pixel with a return and a vertical neighbour: one-sided without the wrap.
    CHECK(edgeNormalsThatDiffer >= 8);
}
