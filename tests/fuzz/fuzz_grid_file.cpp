/// @file
/// @brief Fuzz target: a grid file (write_grid's JSON) through parseGridFile(), then the
/// checks bin_to_voxel makes and one lookup in the grid it gives.
#include "operators/voxels/grid_file.h"
#include "engine/errors.h"

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    rf::VoxelGrid grid;
    try {
        rf::parseGridFile(text, "grid.json", grid);
    } catch (const rf::ParamError&) {
        return 0;
    }
    if (!(grid.sizeMeters > 0) || !std::isfinite(grid.sizeMeters)) return 0;
    grid.overlapMeters = grid.sizeMeters / 4;
    const float p[3] = {static_cast<float>(grid.origin[0]), static_cast<float>(grid.origin[1]),
                        static_cast<float>(grid.origin[2])};
    rf::VoxelKey keys[8];
    try {
        grid.voxelsContaining(p, keys);
    } catch (const std::invalid_argument&) {
    }
    return 0;
}
