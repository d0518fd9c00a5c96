/// @file
/// @brief Fuzz target: a PFM file (header and body) through PfmReader, as read_pfm opens it and
/// reads it in row bands.
#include "operators/formats/pfm_format.h"
#include "engine/errors.h"
#include "tests/fuzz/memory_file.h"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const rf::fuzz::MemoryFile file(data, size);
    try {
        const rf::PfmReader reader(file.path());
        const rf::PfmHeader& header = reader.header();
        // Bands of 3 rows (the last shorter), as read_pfm's tiles: the reader's size check means
        // a header that gets here is backed by the input's bytes.
        constexpr int kBandRows = 3;
        std::vector<float> band(3 * static_cast<std::size_t>(header.width) * kBandRows);
        for (std::int64_t row = 0; row < header.height; row += kBandRows) {
            const int rows = static_cast<int>(std::min<std::int64_t>(kBandRows, header.height - row));
            reader.readRows(row, rows, band.data());
        }
    } catch (const rf::InputError&) {
    }
    return 0;
}
