/// @file
/// @brief measure_extent: min/max and count over one scan's returns, as one ScanExtent.
#include "operators/measure_extent.h"

#include "engine/errors.h"
#include "operators/range_image/range_image.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace rf {

void ScanExtent::combine(const ScanExtent& other) {
    for (std::size_t a = 0; a < 3; ++a) {
        min[a] = std::min(min[a], other.min[a]);
        max[a] = std::max(max[a], other.max[a]);
    }
    returns += other.returns;
}

void ScanExtent::serialize(std::vector<std::byte>& out) const {
    ByteWriter w(out);
    w.str(scan);
    for (double v : min) w.f64(v);
    for (double v : max) w.f64(v);
    w.u64(returns);
}

std::shared_ptr<const ScanExtent> ScanExtent::decode(std::span<const std::byte> bytes) {
    ByteReader r(bytes);
    auto extent = std::make_shared<ScanExtent>();
    extent->scan = r.str();
    for (double& v : extent->min) v = r.f64();
    for (double& v : extent->max) v = r.f64();
    extent->returns = r.u64();
    if (r.remaining() != 0)
        throw RuntimeError("malformed extent payload: " + std::to_string(r.remaining()) +
                           " trailing bytes");
    // write_grid trusts the bounds it combines, so bytes that cannot be an extent stop here.
    for (std::size_t a = 0; a < 3; ++a) {
        const double lo = extent->min[a], hi = extent->max[a];
        const bool ok = extent->returns > 0
                            ? std::isfinite(lo) && std::isfinite(hi) && lo <= hi
                            : lo == kInf && hi == -kInf;
        if (!ok)
            throw RuntimeError("malformed extent payload for scan '" + extent->scan + "': axis " +
                               std::to_string(a) + " has min " + std::to_string(lo) + ", max " +
                               std::to_string(hi) + " with " +
                               std::to_string(extent->returns) + " returns");
    }
    return extent;
}

OperatorSpec MeasureExtent::spec() {
    OperatorSpec spec;
    spec.op = "measure_extent";
    spec.summary = "first pass of a dynamic voxel grid, per scan: the extent of its returns, "
                   "for write_grid to turn into a grid file";
    spec.inputs = {{"in", kImageTileKind}};
    spec.outputs = {{"out", kExtentKind}};
    spec.concurrency = Concurrency::Serial;
    return spec;
}

MeasureExtent::MeasureExtent(const Params& params) { (void)params; }

StreamInfo MeasureExtent::open(const StreamInfo& in, Context& ctx) {
    (void)ctx;
    mExtent.scan = in.name;
    return in;
}

std::size_t MeasureExtent::workingBytes(const Chunk& in) const {
    (void)in;
    return 0;
}

void MeasureExtent::process(const Chunk& in, Emitter& out) {
    (void)out;
    const auto& tile = in.as<ImageTile>();
    const auto width = static_cast<std::size_t>(tile.width());
    for (int r = 0; r < tile.rowCount(); ++r) {
        const float* row = tile.row(r);
        for (std::size_t i = 0; i < width; ++i) {
            const float* p = row + 3 * i;
            if (!isReturn(p)) continue;
            ++mExtent.returns;
            for (std::size_t a = 0; a < 3; ++a) {
                mExtent.min[a] = std::min(mExtent.min[a], static_cast<double>(p[a]));
                mExtent.max[a] = std::max(mExtent.max[a], static_cast<double>(p[a]));
            }
        }
    }
}

void MeasureExtent::close(Emitter& out) {
    out.count("returns", mExtent.returns);
    out.emit(std::make_shared<const ScanExtent>(mExtent));
}

} // namespace rf
