/// @file
/// @brief The grid file: write_grid's JSON (`{"origin": [x, y, z], "size": s, "counts": [nx, ny,
/// nz], ...}`, graphs/extent.yaml) read back as the grid bin_to_voxel bins into.
#pragma once

#include "operators/voxels/voxel_grid.h"

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace rf {

/// Most voxels along one axis of a grid, and in all.
inline constexpr std::int32_t kGridMaxCount = 4096;
inline constexpr std::int64_t kGridMaxVoxels = std::int64_t{1} << 20;
/// Largest grid file read: write_grid's are under 1 KiB.
inline constexpr std::size_t kGridFileMaxBytes = 1 << 20;

/// Sets `grid`'s origin, size and counts from a grid file's text (other keys are write_grid's
/// notes and are ignored); `path` names it in messages. The caller checks the size against its
/// other parameters (bin_to_voxel: more than twice the overlap).
/// @throw ParamError("grid_file", "'PATH': what is wrong; expected ...") for text that is not
/// JSON (also a number beyond double's range), a missing or non-numeric origin, size or counts,
/// a size not above 0, counts that are not whole numbers 1..kGridMaxCount or more than
/// kGridMaxVoxels voxels, or text over kGridFileMaxBytes.
void parseGridFile(std::string_view text, const std::string& path, VoxelGrid& grid);

/// parseGridFile() of the file at `path`. @throw ParamError("grid_file", ...) as it, and when
/// the file cannot be read (saying which pass makes it).
void readGridFile(const std::string& path, VoxelGrid& grid);

} // namespace rf
