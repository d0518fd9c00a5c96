/// @file
/// @brief `adjust_frame`: move the registered scans into a frame aligned with the structure
/// (seed §4.3.1, "Adjustment of the Coordinate System"), so that voxels follow its architecture.
///
/// The seed measures three axis direction vectors on a plan of the structure, checks that they
/// form an orthonormal basis, builds the rotation matrix from them, measures an anchor point, and
/// "rotates and translates a point in the original coordinate system into the new". The result
/// "has its origo at an edge of a voxel": the voxel grid of a later partitioning starts at the
/// new origin, so the anchor is a voxel corner. When the anchor is the structure's minimum corner
/// in the new axes (the point a with x·a <= x·p, y·a <= y·p and z·a <= z·p for every point p of
/// the structure), every point of it gets non-negative coordinates, as in the seed ("all
/// points on the Parthenon having positive (x,y,z) values"); a point lying on one of the
/// anchor's faces may land a float rounding error (~1e-7 of its coordinates) below 0, so an
/// anchor a little outside the structure keeps every coordinate strictly positive.
#pragma once

#include "engine/operator.h"
#include "operators/range_image/range_image.h"

#include <array>
#include <memory>

namespace rf {

/// Maps every return p to p' = R (p − anchor), where the rows of R are the new x, y and z axes
/// written in the input frame, via the transform kernel (transformTile()), so precision and the
/// no-return convention are transform's: a return exactly at the anchor becomes (0, 0, 0) and
/// reads as no-return afterwards. Parallel: process() only reads members set by the constructor
/// and open().
class AdjustFrame final : public Operator {
public:
    static OperatorSpec spec();

    /// Checks the basis before any work, so a mismeasured axis fails when the graph loads.
    /// @throw ParamError(name, ...) if `x_axis`, `y_axis`, `z_axis` or `anchor` is not 3 finite
    /// numbers, or `tolerance` is outside 0..1e-3. @throw ParamError naming the axis with the
    /// largest deviation (for a dot product, the later axis of x, y, z) if the axes are not
    /// orthonormal within `tolerance`, with every measured deviation: "axes are not orthonormal:
    /// |x·y| = 0.012, |y·z| = 0, |z·x| = 0, ||x|| - 1 = 0.0003, ||y|| - 1 = 0, ||z|| - 1 = 0
    /// (tolerance 1e-6)". @throw ParamError("z_axis", ...) if the basis is left-handed
    /// (x·(y×z) = −1), giving the z axis that would make it right-handed.
    explicit AdjustFrame(const Params& params);

    /// @return the input stream with the header transformedScan(scan, matrix()): the scanner
    /// position is mapped into the new frame and the matrix composed after the old transform.
    /// @throw RuntimeError if the stream has no ScanInfo header.
    StreamInfo open(const StreamInfo& in, Context& ctx) override;

    /// One output tile the size of the input's own rows (transformTileBytes()).
    std::size_t workingBytes(const Chunk& in) const override;

    void process(const Chunk& in, Emitter& out) override;

    /// The rigid 4×4 applied, adjustFrameMatrix() of the parameters.
    const Matrix4& matrix() const { return mMatrix; }

private:
    Matrix4 mMatrix;
    std::shared_ptr<const ScanInfo> mOutScan; ///< set by open(), shared by every output tile
};

/// The row-major 4×4 of p' = R (p − anchor): rows of R are xAxis, yAxis, zAxis, and the
/// translation column is −R·anchor. Does not check the basis (AdjustFrame's constructor does).
/// Axes are unitless, the anchor in metres.
Matrix4 adjustFrameMatrix(const std::array<double, 3>& xAxis, const std::array<double, 3>& yAxis,
                          const std::array<double, 3>& zAxis, const std::array<double, 3>& anchor);

} // namespace rf
