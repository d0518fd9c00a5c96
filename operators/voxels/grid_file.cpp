/// @file
/// @brief Reading write_grid's grid file, from a path or from its text.
#include "operators/voxels/grid_file.h"

#include "engine/errors.h"

#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <fstream>
#include <iterator>

namespace rf {

void parseGridFile(std::string_view text, const std::string& path, VoxelGrid& grid) {
    auto fail = [&](const std::string& what) {
        throw ParamError("grid_file", "'" + path + "': " + what +
                                          "; expected write_grid's {\"origin\": [x, y, z], "
                                          "\"size\": s, \"counts\": [nx, ny, nz], ...}");
    };
    if (text.size() > kGridFileMaxBytes)
        fail(std::to_string(text.size()) + " bytes; a grid file is at most " +
             std::to_string(kGridFileMaxBytes) + " (is this the right file?)");
    nlohmann::json doc;
    try {
        doc = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& e) {
        // Also out_of_range: a number beyond double's range ("1e999") is no grid either.
        fail(std::string("not JSON (") + e.what() + ")");
    }
    if (!doc.is_object()) fail("not a JSON object");
    const auto triple = [&](const char* key) {
        if (!doc.contains(key) || !doc[key].is_array() || doc[key].size() != 3)
            fail(std::string("no '") + key + "' list of 3 numbers");
        std::array<double, 3> v{};
        for (std::size_t a = 0; a < 3; ++a) {
            if (!doc[key][a].is_number()) fail(std::string("'") + key + "' holds a non-number");
            v[a] = doc[key][a].get<double>();
        }
        return v;
    };
    grid.origin = triple("origin");
    const auto counts = triple("counts");
    for (std::size_t a = 0; a < 3; ++a) {
        if (!(counts[a] >= 1 && counts[a] <= kGridMaxCount) || counts[a] != std::floor(counts[a]))
            fail("counts must be whole numbers 1.." + std::to_string(kGridMaxCount));
        grid.counts[a] = static_cast<std::int32_t>(counts[a]);
    }
    if (counts[0] * counts[1] * counts[2] > double(kGridMaxVoxels))
        fail("more than " + std::to_string(kGridMaxVoxels) + " voxels");
    if (!doc.contains("size") || !doc["size"].is_number()) fail("no 'size' number");
    grid.sizeMeters = doc["size"].get<double>();
    // Checked here too, so the message names the file rather than bin_to_voxel's `size`.
    if (!(grid.sizeMeters > 0)) fail("'size' must be above 0 (metres per voxel edge)");
}

void readGridFile(const std::string& path, VoxelGrid& grid) {
    std::ifstream in(path, std::ios::binary);
    if (!in)
        throw ParamError("grid_file", "cannot open '" + path + "'; run the first pass " +
                                          "(measure_extent then write_grid, e.g. "
                                          "graphs/extent.yaml) to make it");
    std::string text;
    // One byte past the limit is enough to refuse the file without reading it all.
    text.resize(kGridFileMaxBytes + 1);
    in.read(text.data(), static_cast<std::streamsize>(text.size()));
    text.resize(static_cast<std::size_t>(in.gcount()));
    parseGridFile(text, path, grid);
}

} // namespace rf
