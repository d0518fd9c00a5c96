/// @file
/// @brief `measure_extent`: the first pass of the seed's dynamic voxel grid (§4.3.2, first
/// variant): the extent of every return of every scan, written as a grid file that
/// bin_to_voxel's `grid_file` reads in the second pass. For when the extent of the geometry is
/// not known beforehand; the seed's final model used the static grid instead.
///
/// Input: image tiles of all scans, gathered into one stream (it runs after everything upstream).
/// Output: `file`, JSON, written atomically:
///
///     {"origin": [x, y, z], "size": s, "counts": [nx, ny, nz],
///      "extent": {"min": [..], "max": [..]}, "returns": N}
///
/// The grid's voxels are cubes (bin_to_voxel's), so: with `size` given, counts = ceil(extent /
/// size) per axis; else size = the largest extent / counts over the axes and the counts shrink
/// to what that size needs. The origin is the extent's minimum minus `margin`, and the extent is
/// grown by `margin` on every side, so no point lies on the grid's outer faces.
#pragma once

#include "engine/operator.h"

#include <array>
#include <limits>
#include <string>

namespace rf {

class MeasureExtent final : public Operator {
public:
    static OperatorSpec spec();
    /// @throw ParamError for an empty file name, counts that are not 3 whole numbers >= 1.
    explicit MeasureExtent(const Params& params);
    std::size_t workingBytes(const Chunk& in) const override;
    void process(const Chunk& in, Emitter& out) override;
    /// @throw RuntimeError if no scan had a return, or the file cannot be written.
    void close(Emitter& out) override;

private:
    std::string mFile;
    std::array<double, 3> mCounts{};
    double mSize = 0;
    double mMargin = 0;
    std::array<double, 3> mMin{std::numeric_limits<double>::infinity(),
                               std::numeric_limits<double>::infinity(),
                               std::numeric_limits<double>::infinity()};
    std::array<double, 3> mMax{-std::numeric_limits<double>::infinity(),
                               -std::numeric_limits<double>::infinity(),
                               -std::numeric_limits<double>::infinity()};
    std::uint64_t mReturns = 0;
};

} // namespace rf
