/// @file
/// @brief `subsample`: keep every step-th pixel in i and j (seed §3.2, "ignoring every other pixel
/// in both the i and j dimension", i.e. step 2).
#pragma once

#include "engine/operator.h"
#include "operators/range_image/range_image.h"

#include <cstdint>
#include <memory>

namespace rf {

/// Keeps pixel (i, j) when i % step == 0 and j % step == 0, with i and j GLOBAL indices, so the
/// result does not depend on how the image is tiled. The output scan is ceil(width / step) ×
/// ceil(height / step); output pixel (i', j') is input pixel (i' * step, j' * step).
///
/// A full panorama (ScanInfo::wrapsAround) stays one when step divides its width: the kept last
/// column is then step columns short of a whole turn, like any two kept neighbours. When step
/// does not divide the width (an odd width by 2), the columns across the wrap would be
/// width mod step apart, so the output states no field of view and does not wrap (its left and
/// right edges become borders, the mesh opens at the wrap); the tile holding the first row
/// counts it in "panoramas_unwrapped", once per such scan. Any other field of view is kept.
/// Parallel: process() only reads members set by open().
class Subsample final : public Operator {
public:
    static OperatorSpec spec();

    /// @throw ParamError if `step` is outside 1..1000 (the loader checks this first).
    explicit Subsample(const Params& params);

    /// @return the input stream with a new ScanInfo header of the subsampled size (name, scanner
    /// and transform unchanged; the field of view as the class comment says) and expectedPoints updated; expectedChunks becomes 0 (unknown),
    /// since how many tiles hold a kept row depends on the tiling.
    /// @throw RuntimeError if the stream has no ScanInfo header.
    StreamInfo open(const StreamInfo& in, Context& ctx) override;

    /// Exactly the bytes() of the tile process() will emit for `in` (0 when it emits none).
    std::size_t workingBytes(const Chunk& in) const override;

    /// Emits one tile with the kept rows of `in`, or nothing when `in` holds no kept row; counts
    /// "panoramas_unwrapped" as the class comment says.
    void process(const Chunk& in, Emitter& out) override;

private:
    int mStep;                                ///< 1..1000
    bool mDropsWrap = false;                  ///< set by open(): the input wraps, the output not
    std::shared_ptr<const ScanInfo> mOutScan; ///< set by open(), shared by every output tile
};

/// Global rows of a band [firstRow, firstRow + rows) that subsampling by `step` keeps: the first
/// is output row `firstOutRow`, and there are `count` of them (0 = none).
struct KeptRows {
    std::int64_t firstOutRow = 0;
    int count = 0;
};
/// @param firstRow >= 0, @param rows >= 0, @param step >= 1.
KeptRows keptRows(std::int64_t firstRow, int rows, int step);

/// ceil(size / step) for size >= 0 and step >= 1: the subsampled width or height.
std::int64_t subsampledSize(std::int64_t size, int step);

/// The kernel: the kept pixels of `tile`'s own rows (halo rows are ignored) as a tile without
/// halo that points to `outScan`, whose first row is ceil(tile.firstRow() / step).
/// @return null when none of the tile's own rows is kept.
/// @throw std::invalid_argument if step < 1 or outScan is null or its width is not
/// subsampledSize(tile.width(), step).
std::shared_ptr<const ImageTile> subsampleTile(const ImageTile& tile, int step,
                                               std::shared_ptr<const ScanInfo> outScan);

} // namespace rf
