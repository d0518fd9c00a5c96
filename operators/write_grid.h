/// @file
/// @brief `write_grid`: the second half of the first pass of the seed's dynamic voxel grid
/// (§4.3.2, first variant): every scan's extent (measure_extent's), combined, written as the grid
/// file that bin_to_voxel's `grid_file` reads in the second pass.
///
/// Input: measure_extent's ScanExtent of every scan, gathered into one stream (it runs after
/// everything upstream, but what waits for it is one tiny chunk per scan). Output: `file`, JSON,
/// written atomically:
///
///     {"origin": [x, y, z], "size": s, "counts": [nx, ny, nz],
///      "extent": {"min": [..], "max": [..]}, "returns": N}
///
/// The grid's voxels are cubes (bin_to_voxel's), so: with `size` given, counts = ceil(extent /
/// size) per axis; else size = the largest extent / counts over the axes and the counts shrink
/// to what that size needs. The origin is the extent's minimum minus `margin`, and the extent is
/// grown by `margin` on every side, so no point lies on the grid's outer faces. Min and max do
/// not depend on the order the scans come in, and the count is an integer sum, so the file's
/// bytes are the same whatever the order and the thread count.
#pragma once

#include "engine/operator.h"
#include "operators/measure_extent.h"

#include <array>
#include <string>

namespace rf {

class WriteGrid final : public Operator {
public:
    static OperatorSpec spec();
    /// @throw ParamError for an empty file name, counts that are not 3 whole numbers 1..4096.
    explicit WriteGrid(const Params& params);
    /// 0: process() only widens the running extent.
    std::size_t workingBytes(const Chunk& in) const override;
    /// The JSON document close() builds (a few hundred bytes).
    std::size_t closeWorkingBytes() const override;
    void process(const Chunk& in, Emitter& out) override;
    /// @throw RuntimeError if no scan had a return, every return lies at one point with size and
    /// margin 0, or the file cannot be written.
    void close(Emitter& out) override;

private:
    std::string mFile;
    std::array<double, 3> mCounts{};
    double mSize = 0;
    double mMargin = 0;
    ScanExtent mExtent;  ///< every scan's so far
};

} // namespace rf
