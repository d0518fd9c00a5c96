/// @file
/// @brief Ramp images and tiles for operator tests.
#include "tests/support/image_kit.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>

namespace rf::test {

const ImageTile& asTile(const PayloadPtr& payload) {
    return dynamic_cast<const ImageTile&>(*payload);
}

std::vector<float> rampImage(std::int64_t width, std::int64_t height) {
    std::vector<float> xyz;
    for (std::int64_t j = 0; j < height; ++j)
        for (std::int64_t i = 0; i < width; ++i) {
            bool noReturn = (i * 7 + j * 3) % 5 == 0;
            xyz.push_back(noReturn ? 0.0f : static_cast<float>(i) + 0.25f);
            xyz.push_back(noReturn ? 0.0f : static_cast<float>(j) + 0.5f);
            xyz.push_back(noReturn ? 0.0f : static_cast<float>(100 * j + i + 1));
        }
    return xyz;
}

std::vector<float> cylinderPanorama(std::int64_t width, std::int64_t height, double radiusM,
                                    double rowStepM, double noiseM) {
    std::uint32_t state = 2024;
    auto noise = [&] {
        state = state * 1664525u + 1013904223u;
        return (static_cast<double>(state >> 8) / 16777216.0 - 0.5) * 2 * noiseM;
    };
    std::vector<float> xyz;
    xyz.reserve(static_cast<std::size_t>(3 * width * height));
    for (std::int64_t j = 0; j < height; ++j)
        for (std::int64_t i = 0; i < width; ++i) {
            const double azimuth =
                (static_cast<double>(i) + 0.5) / static_cast<double>(width) * 2 * std::numbers::pi;
            const bool step = i >= width / 3 && i <= width / 3 + 2;
            const double r = step ? 1.5 * radiusM : radiusM;
            const double x = r * std::cos(azimuth) + noise(), y = r * std::sin(azimuth) + noise();
            const double z = rowStepM * static_cast<double>(height - 1 - j) + noise();
            const bool noReturn = (5 * i + 3 * j) % 13 == 0;
            xyz.push_back(noReturn ? 0.0f : static_cast<float>(x));
            xyz.push_back(noReturn ? 0.0f : static_cast<float>(y));
            xyz.push_back(noReturn ? 0.0f : static_cast<float>(z));
        }
    return xyz;
}

std::vector<float> rowsOf(const std::vector<float>& image, std::int64_t width, std::int64_t first,
                          std::int64_t count) {
    auto begin = image.begin() + 3 * width * first;
    return {begin, begin + 3 * width * count};
}

std::vector<std::shared_ptr<const ImageTile>> tilesOf(const std::shared_ptr<const ScanInfo>& scan,
                                                      const std::vector<float>& image,
                                                      int tileRows,
                                                      const std::vector<float>& intensity) {
    std::vector<std::shared_ptr<const ImageTile>> tiles;
    for (std::int64_t first = 0; first < scan->height; first += tileRows) {
        int rows = static_cast<int>(std::min<std::int64_t>(tileRows, scan->height - first));
        std::vector<float> levels;
        if (!intensity.empty()) {
            const auto begin = intensity.begin() + first * scan->width;
            levels.assign(begin, begin + rows * scan->width);
        }
        tiles.push_back(std::make_shared<ImageTile>(scan, first, rows, 0, 0,
                                                    rowsOf(image, scan->width, first, rows),
                                                    std::move(levels)));
    }
    return tiles;
}

std::vector<float> intensityOf(const std::vector<float>& image) {
    std::vector<float> levels(image.size() / 3);
    for (std::size_t k = 0; k < levels.size(); ++k)
        levels[k] = isReturn(image.data() + 3 * k)
                        ? static_cast<float>((k * 37) % 101) / 100.0f
                        : 0.0f;
    return levels;
}

} // namespace rf::test
