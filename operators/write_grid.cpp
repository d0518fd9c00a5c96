/// @file
/// @brief write_grid: every scan's extent combined, then the grid that covers them.
#include "operators/write_grid.h"

#include "engine/atomic_file.h"
#include "engine/errors.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>

namespace rf {

OperatorSpec WriteGrid::spec() {
    OperatorSpec spec;
    spec.op = "write_grid";
    spec.summary = "first pass of a dynamic voxel grid: every scan's extent (measure_extent's) "
                   "combined, written as a grid file for bin_to_voxel's grid_file";
    spec.inputs = {{"in", kExtentKind}};
    spec.params = {
        paramSpec("file", ParamType::String, std::nullopt, "output file",
              "grid file to write (JSON: origin, size, counts, extent, returns)", std::nullopt),
        paramSpec("counts", ParamType::DoubleList, std::vector<double>{8, 5, 17}, "",
              "most voxels along x, y, z when size is 0 (the seed's divisions per direction)",
              std::nullopt),
        paramSpec("size", ParamType::Double, 0.0, "m",
              "voxel edge; 0 = the largest extent / counts over the axes", 0.0),
        paramSpec("margin", ParamType::Double, 0.01, "m",
              "added to the extent on every side, so no point lies on the grid's outer faces",
              0.0),
    };
    spec.concurrency = Concurrency::Serial;
    spec.gather = Gather::All;
    return spec;
}

WriteGrid::WriteGrid(const Params& params)
    : mFile(params.getString("file")), mSize(params.getDouble("size")),
      mMargin(params.getDouble("margin")) {
    if (mFile.empty()) throw ParamError("file", "must name the grid file to write, e.g. grid.json");
    const auto& counts = params.getDoubleList("counts");
    if (counts.size() != 3)
        throw ParamError("counts", "expected 3 whole numbers (x, y, z), got " +
                                       std::to_string(counts.size()));
    for (std::size_t a = 0; a < 3; ++a) {
        if (!(counts[a] >= 1 && counts[a] <= 4096) || counts[a] != std::floor(counts[a]))
            throw ParamError("counts", "value " + formatParamValue(counts[a]) +
                                           " must be a whole number 1..4096");
        mCounts[a] = counts[a];
    }
}

std::size_t WriteGrid::workingBytes(const Chunk& in) const {
    (void)in;
    return 0;
}

std::size_t WriteGrid::closeWorkingBytes() const { return 4096; }

void WriteGrid::process(const Chunk& in, Emitter& out) {
    (void)out;
    mExtent.combine(in.as<ScanExtent>());
}

void WriteGrid::close(Emitter& out) {
    if (mExtent.returns == 0)
        throw RuntimeError("write_grid: no scan has a return, so there is no extent to grid");
    const auto& lo = mExtent.min;
    const auto& hi = mExtent.max;
    std::array<double, 3> origin{}, extent{};
    for (std::size_t a = 0; a < 3; ++a) {
        origin[a] = lo[a] - mMargin;
        extent[a] = hi[a] - lo[a] + 2 * mMargin;
    }
    double size = mSize;
    if (size == 0)
        for (std::size_t a = 0; a < 3; ++a) size = std::max(size, extent[a] / mCounts[a]);
    if (!(size > 0))
        throw RuntimeError("write_grid: every return lies at one point; give size or margin > 0");
    nlohmann::ordered_json counts = nlohmann::ordered_json::array();
    for (std::size_t a = 0; a < 3; ++a)
        // The slack keeps extent / (extent / n) from rounding up to n + 1.
        counts.push_back(std::max<std::int64_t>(
            1, static_cast<std::int64_t>(std::ceil(extent[a] / size * (1 - 1e-12)))));
    nlohmann::ordered_json doc;
    doc["origin"] = origin;
    doc["size"] = size;
    doc["counts"] = counts;
    doc["extent"] = {{"min", lo}, {"max", hi}};
    doc["returns"] = mExtent.returns;
    writeFileAtomically(mFile, doc.dump(2) + "\n");
    out.recordOutput(mFile);
    out.count("returns", mExtent.returns);
}

} // namespace rf
