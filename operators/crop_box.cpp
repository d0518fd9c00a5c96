/// @file
/// @brief `crop_box` (seed §4.7): returns on the wrong side of an axis-aligned box become
/// no-return pixels.
#include "operators/crop_box.h"

#include "engine/errors.h"

#include <cmath>
#include <string>
#include <vector>

namespace rf {

namespace {

constexpr const char* kAxisNames[3] = {"x", "y", "z"};

std::array<double, 3> readCorner(const Params& params, const std::string& name) {
    const std::vector<double>& values = params.getDoubleList(name);
    if (values.size() != 3)
        throw ParamError(name,
                         "expected 3 numbers (x, y, z), got " + std::to_string(values.size()));
    for (double v : values)
        if (!std::isfinite(v)) throw ParamError(name, "every number must be finite");
    return {values[0], values[1], values[2]};
}

} // namespace

OperatorSpec CropBox::spec() {
    return OperatorSpec{
        .op = "crop_box",
        .summary = "keep the returns inside an axis-aligned box, or those outside it; the others "
                   "become no-return pixels",
        .inputs = {{"in", kImageTileKind}},
        .outputs = {{"out", kImageTileKind}},
        .params =
            {
                paramSpec("min", ParamType::DoubleList, std::nullopt, "m",
                          "the box's minimum corner [x, y, z], in the points' frame (after "
                          "adjust_frame: the voxel grid's)"),
                paramSpec("max", ParamType::DoubleList, std::nullopt, "m",
                          "the box's maximum corner [x, y, z], above min on every axis; the box "
                          "is closed (a point on a face is inside)"),
                paramSpec("keep", ParamType::String, std::string("inside"), "",
                          "inside: drop the returns outside the box; outside: drop those inside "
                          "it (the terrain around a structure, seed §4.7)",
                          std::nullopt, std::nullopt, {"inside", "outside"}),
            },
        .concurrency = Concurrency::Parallel,
    };
}

CropBox::CropBox(const Params& params) {
    mSettings.min = readCorner(params, "min");
    mSettings.max = readCorner(params, "max");
    for (std::size_t a = 0; a < 3; ++a)
        if (!(mSettings.min[a] < mSettings.max[a]))
            throw ParamError("max", std::string(kAxisNames[a]) + " = " +
                                        formatParamValue(mSettings.max[a]) +
                                        " must be above min's " + kAxisNames[a] + " = " +
                                        formatParamValue(mSettings.min[a]) +
                                        " (the box would be empty)");
    const std::string& keep = params.getString("keep");
    if (keep != "inside" && keep != "outside")
        throw ParamError("keep", "must be inside or outside, got '" + keep + "'");
    mSettings.keepsInside = keep == "inside";
}

std::size_t CropBox::workingBytes(const Chunk& in) const {
    return cropBoxTileBytes(in.as<ImageTile>());
}

void CropBox::process(const Chunk& in, Emitter& out) {
    const auto& tile = in.as<ImageTile>();
    const CropCounts counts = countCropped(tile, mSettings);
    out.count("kept_points", counts.kept);
    out.count("dropped_points", counts.dropped);
    if (counts.dropped == 0 && tile.haloAbove() == 0 && tile.haloBelow() == 0) {
        out.emit(in.payload);
        return;
    }
    out.emit(cropBoxTile(tile, mSettings));
}

std::size_t cropBoxTileBytes(const ImageTile& tile) {
    // Mirrors ImageTile::bytes() of the halo-free tile cropBoxTile() builds.
    return sizeof(ImageTile) + floatsPerPixel(tile.scan()) * sizeof(float) *
                                   static_cast<std::size_t>(tile.width()) *
                                   static_cast<std::size_t>(tile.rowCount());
}

CropCounts countCropped(const ImageTile& tile, const CropSettings& box) {
    CropCounts counts;
    const std::size_t pixels =
        static_cast<std::size_t>(tile.width()) * static_cast<std::size_t>(tile.rowCount());
    const float* p = tile.row(0);
    for (std::size_t k = 0; k < pixels; ++k, p += 3) {
        if (!isReturn(p)) continue;
        if (box.keeps(p)) ++counts.kept;
        else ++counts.dropped;
    }
    return counts;
}

std::shared_ptr<const ImageTile> cropBoxTile(const ImageTile& tile, const CropSettings& box,
                                             CropCounts* counts) {
    const std::size_t pixels =
        static_cast<std::size_t>(tile.width()) * static_cast<std::size_t>(tile.rowCount());
    const float* src = tile.row(0);
    std::vector<float> xyz(src, src + 3 * pixels);
    std::vector<float> intensity = tile.ownIntensityRows(0, tile.rowCount());
    CropCounts seen;
    for (std::size_t k = 0; k < pixels; ++k) {
        float* p = xyz.data() + 3 * k;
        if (!isReturn(p)) continue;
        if (box.keeps(p)) {
            ++seen.kept;
            continue;
        }
        ++seen.dropped;
        p[0] = p[1] = p[2] = 0.0f;
        if (!intensity.empty()) intensity[k] = 0.0f;  // nothing measured here any more
    }
    if (counts) *counts = seen;
    return std::make_shared<const ImageTile>(tile.scanPtr(), tile.firstRow(), tile.rowCount(), 0,
                                             0, std::move(xyz), std::move(intensity));
}

} // namespace rf
