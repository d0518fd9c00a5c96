/// @file
/// @brief `crop_box`: keep the returns inside an axis-aligned box, or those outside it (seed
/// §4.7, "an inverse function keeping only the data not belonging to the Parthenon structure").
#pragma once

#include "engine/operator.h"
#include "operators/range_image/range_image.h"

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>

namespace rf {

/// The box and which side of it stays: the `crop_box` parameters, validated.
struct CropSettings {
    std::array<double, 3> min{0, 0, 0};  ///< m, in the frame of the points (after adjust_frame)
    std::array<double, 3> max{0, 0, 0};  ///< m; min < max on every axis
    bool keepsInside = true;             ///< `keep: inside` (else `keep: outside`)

    /// The closed box: min <= p <= max on every axis, compared in double.
    bool contains(const float p[3]) const {
        for (std::size_t a = 0; a < 3; ++a)
            if (!(p[a] >= min[a] && p[a] <= max[a])) return false;
        return true;
    }
    bool keeps(const float p[3]) const { return contains(p) == keepsInside; }
};

/// The return pixels of a tile's own rows, by fate: kept + dropped = every return.
struct CropCounts {
    std::uint64_t kept = 0;
    std::uint64_t dropped = 0;
};

/// Turns every return on the wrong side of the box into a no-return pixel, (0, 0, 0) with
/// intensity 0, as read_pfm gives a missing return, so every operator below treats it as one
/// (it is neither binned nor meshed, and is no image neighbour when normals are taken). The
/// image keeps its size and every kept pixel its bits. Counters "kept_points" and
/// "dropped_points" (returns only). Parallel: process() only reads what the constructor set.
class CropBox final : public Operator {
public:
    static OperatorSpec spec();

    /// @throw ParamError("min" or "max", ...) if either is not 3 finite numbers;
    /// ParamError("max", ...) naming the axis if max is not above min on some axis.
    explicit CropBox(const Params& params);

    /// The input tile's own rows as one tile (cropBoxTileBytes()): an upper bound, as a tile
    /// that loses nothing costs nothing.
    std::size_t workingBytes(const Chunk& in) const override;

    /// Emits the cropped tile; a tile without halo rows that loses no return is passed on
    /// unchanged (the same payload), which costs no copy.
    void process(const Chunk& in, Emitter& out) override;

    const CropSettings& settings() const { return mSettings; }

private:
    CropSettings mSettings;
};

/// bytes() of the tile cropBoxTile() makes from `tile` when it makes one.
std::size_t cropBoxTileBytes(const ImageTile& tile);

/// The kernel: `tile`'s own rows (halo rows are ignored) with every return that `box` does not
/// keep set to (0, 0, 0) and its intensity to 0, as a tile without halo of the same scan.
/// @param counts if not null, receives the own rows' counts.
std::shared_ptr<const ImageTile> cropBoxTile(const ImageTile& tile, const CropSettings& box,
                                             CropCounts* counts = nullptr);

/// The same counts without building a tile: what cropBoxTile() would drop.
CropCounts countCropped(const ImageTile& tile, const CropSettings& box);

} // namespace rf
