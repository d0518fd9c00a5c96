/// @file
/// @brief Fuzz target: a PTX file through indexPtxFile() and PtxBandReader, as read_ptx
/// discovers its scans and reads each in row bands (with the matrix applied, and intensities).
#include "operators/formats/ptx_format.h"
#include "engine/errors.h"
#include "tests/fuzz/memory_file.h"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const rf::fuzz::MemoryFile file(data, size);
    const rf::PtxIntensityRange range{0, 1};
    try {
        const rf::PtxFileIndex index = rf::indexPtxFile(file.path(), &range);
        for (const auto& scan : index.scans) {
            rf::PtxBandReader reader(index, scan, /*applyTransform=*/true);
            constexpr int kBandRows = 2;
            const auto pixels = static_cast<std::size_t>(scan->columns) * kBandRows;
            std::vector<float> xyz(3 * pixels), intensity(pixels);
            for (std::int64_t row = 0; row < scan->rows; row += kBandRows) {
                const int rows = static_cast<int>(std::min<std::int64_t>(kBandRows, scan->rows - row));
                reader.readRows(row, rows, xyz.data(), intensity.data(), range);
            }
        }
    } catch (const rf::InputError&) {
    }
    return 0;
}
