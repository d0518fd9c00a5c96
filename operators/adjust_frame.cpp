/// @file
/// @brief `adjust_frame` (seed §4.3.1): rotate and translate into a structure-aligned frame whose
/// origin is a voxel corner, reusing the transform kernel.
#include "operators/adjust_frame.h"

#include "engine/errors.h"
#include "operators/transform.h"

#include <cmath>
#include <string>
#include <vector>

namespace rf {

namespace {

using Vec = std::array<double, 3>;

constexpr double kMaxTolerance = 1e-3;

double dot(const Vec& a, const Vec& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

Vec cross(const Vec& a, const Vec& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

Vec readVector(const Params& params, const std::string& name) {
    const std::vector<double>& values = params.getDoubleList(name);
    if (values.size() != 3)
        throw ParamError(name,
                         "expected 3 numbers (x, y, z), got " + std::to_string(values.size()));
    for (double v : values)
        if (!std::isfinite(v)) throw ParamError(name, "every number must be finite");
    return {values[0], values[1], values[2]};
}

ParamSpec vectorParam(std::string_view name, Vec defaultValue, std::string_view unit,
                      std::string_view doc) {
    ParamSpec p;
    p.name = name;
    p.type = ParamType::DoubleList;
    p.defaultValue = std::vector<double>(defaultValue.begin(), defaultValue.end());
    p.unit = unit;
    p.doc = doc;
    return p;
}

struct Deviation {
    std::string label;
    double value;     // as printed (a signed length error for norms)
    const char* axis; // the parameter blamed when this is the largest
};

// Seed §4.3.1: "the cross products calculated to prove that the basis is perfectly orthonormal".
void checkBasis(const Vec& x, const Vec& y, const Vec& z, double tolerance) {
    const Deviation deviations[] = {
        {"|x·y|", std::abs(dot(x, y)), "y_axis"},
        {"|y·z|", std::abs(dot(y, z)), "z_axis"},
        {"|z·x|", std::abs(dot(z, x)), "z_axis"},
        {"||x|| - 1", std::sqrt(dot(x, x)) - 1, "x_axis"},
        {"||y|| - 1", std::sqrt(dot(y, y)) - 1, "y_axis"},
        {"||z|| - 1", std::sqrt(dot(z, z)) - 1, "z_axis"},
    };
    const Deviation* worst = &deviations[0];
    std::string measured;
    for (const Deviation& d : deviations) {
        if (std::abs(d.value) > std::abs(worst->value)) worst = &d;
        measured += (measured.empty() ? "" : ", ") + d.label + " = " + formatDeviation(d.value);
    }
    if (std::abs(worst->value) > tolerance)
        throw ParamError(worst->axis, "axes are not orthonormal: " + measured + " (tolerance " +
                                          formatDeviation(tolerance) + ")");

    // Orthonormal within tolerance, so x·(y×z) is ±1 within a few tolerances.
    if (dot(x, cross(y, z)) < 0) {
        const Vec right = cross(x, y);
        throw ParamError(
            "z_axis",
            "axes form a left-handed basis: x·(y×z) = " + formatDeviation(dot(x, cross(y, z))) +
                " (must be +1: z_axis would be x×y = [" + formatParamValue(right[0] + 0.0) + ", " +
                formatParamValue(right[1] + 0.0) + ", " + formatParamValue(right[2] + 0.0) + "])");
    }
}

} // namespace

OperatorSpec AdjustFrame::spec() {
    ParamSpec tolerance;
    tolerance.name = "tolerance";
    tolerance.type = ParamType::Double;
    tolerance.defaultValue = 1e-6;
    tolerance.doc = "most |a·b| between two axes and most | ||a|| - 1 | accepted";
    tolerance.min = 0;
    tolerance.max = kMaxTolerance;
    const ParamSpec xAxis = vectorParam(
        "x_axis", {1, 0, 0}, "", "new x axis as a unit vector in the input frame (row 1 of R)");
    const ParamSpec yAxis = vectorParam(
        "y_axis", {0, 1, 0}, "", "new y axis as a unit vector in the input frame (row 2 of R)");
    const ParamSpec zAxis = vectorParam(
        "z_axis", {0, 0, 1}, "",
        "new z axis as a unit vector in the input frame (row 3 of R); x, y, z right-handed");
    const ParamSpec anchor = vectorParam(
        "anchor", {0, 0, 0}, "m",
        "input-frame point that becomes the new origin, a voxel corner (the structure's min "
        "corner in the new axes makes all of it >= 0)");
    return OperatorSpec{
        .op = "adjust_frame",
        .summary = "rotate and translate into a structure-aligned frame: p' = R (p - anchor)",
        .inputs = {{"in", kImageTileKind}},
        .outputs = {{"out", kImageTileKind}},
        .params = {xAxis, yAxis, zAxis, anchor, tolerance},
        .concurrency = Concurrency::Parallel,
    };
}

AdjustFrame::AdjustFrame(const Params& params) {
    const Vec x = readVector(params, "x_axis");
    const Vec y = readVector(params, "y_axis");
    const Vec z = readVector(params, "z_axis");
    const Vec anchor = readVector(params, "anchor");
    const double tolerance = params.getDouble("tolerance");
    if (!(tolerance >= 0 && tolerance <= kMaxTolerance))
        throw ParamError("tolerance", "value " + formatDeviation(tolerance) + " must be 0.." +
                                          formatDeviation(kMaxTolerance));
    checkBasis(x, y, z, tolerance);
    mMatrix = adjustFrameMatrix(x, y, z, anchor);
}

StreamInfo AdjustFrame::open(const StreamInfo& in, Context& ctx) {
    (void)ctx;
    mOutScan = transformedScan(scanInfoOf(in), mMatrix);
    StreamInfo out = in;
    out.header = mOutScan;
    return out;
}

std::size_t AdjustFrame::workingBytes(const Chunk& in) const {
    return transformTileBytes(in.as<ImageTile>());
}

void AdjustFrame::process(const Chunk& in, Emitter& out) {
    out.emit(transformTile(in.as<ImageTile>(), mMatrix, mOutScan));
}

Matrix4 adjustFrameMatrix(const std::array<double, 3>& xAxis, const std::array<double, 3>& yAxis,
                          const std::array<double, 3>& zAxis, const std::array<double, 3>& anchor) {
    const Vec* rows[] = {&xAxis, &yAxis, &zAxis};
    Matrix4 m = kIdentity4;
    for (std::size_t r = 0; r < 3; ++r) {
        const Vec& axis = *rows[r];
        m[4 * r + 0] = axis[0];
        m[4 * r + 1] = axis[1];
        m[4 * r + 2] = axis[2];
        m[4 * r + 3] = -dot(axis, anchor);
    }
    return m;
}

} // namespace rf
