/// @file
/// @brief Ramp images and tiles for operator tests.
#include "tests/support/image_kit.h"

#include <algorithm>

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

std::vector<float> rowsOf(const std::vector<float>& image, std::int64_t width, std::int64_t first,
                          std::int64_t count) {
    auto begin = image.begin() + 3 * width * first;
    return {begin, begin + 3 * width * count};
}

std::vector<std::shared_ptr<const ImageTile>> tilesOf(const std::shared_ptr<const ScanInfo>& scan,
                                                      const std::vector<float>& image,
                                                      int tileRows) {
    std::vector<std::shared_ptr<const ImageTile>> tiles;
    for (std::int64_t first = 0; first < scan->height; first += tileRows) {
        int rows = static_cast<int>(std::min<std::int64_t>(tileRows, scan->height - first));
        tiles.push_back(std::make_shared<ImageTile>(scan, first, rows, 0, 0,
                                                    rowsOf(image, scan->width, first, rows)));
    }
    return tiles;
}

} // namespace rf::test
