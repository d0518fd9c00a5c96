/// @file
/// @brief A vertex that a merged big voxel shares with a neighbour: it lies on a lattice edge in
/// a boundary plane of the voxel's owned cells, so the neighbour computes the very same vertex
/// (bit-identical position) from the very same samples. The key names the lattice edge globally,
/// so welding the union of voxel meshes is a lookup, not a geometric search.
#pragma once

#include <cstdint>

namespace rf {

struct SeamVertex {
    std::uint32_t vertex = 0;  ///< index into the vertices of the piece that carries it
    std::uint64_t key = 0;     ///< the lattice edge, the same in every voxel (see iso_surface.h)
    bool operator==(const SeamVertex&) const = default;
};

} // namespace rf
