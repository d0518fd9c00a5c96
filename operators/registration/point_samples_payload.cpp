/// @file
/// @brief point_samples payload: wire format and the checks on decoding.
#include "operators/registration/point_samples_payload.h"

#include "engine/errors.h"

#include <cmath>
#include <string>

namespace rf {

namespace {

constexpr std::size_t kFloatsPerSample = 6;  // a point and its normal

bool isFinite(const Eigen::Vector3f& v) {
    return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

} // namespace

void PointSamplesPayload::serialize(std::vector<std::byte>& out) const {
    ByteWriter w(out);
    w.str(mSamples.scan);
    for (double v : mSamples.scanner) w.f64(v);
    w.u64(mSamples.size());
    for (const auto& p : mSamples.points) w.raw(p.data(), 3 * sizeof(float));
    for (const auto& n : mSamples.normals) w.raw(n.data(), 3 * sizeof(float));
    w.f64(mCellSize);
    w.u64(mCells.size());
    for (std::uint64_t key : mCells) w.u64(key);
    w.u32(static_cast<std::uint32_t>(mRole));
}

std::shared_ptr<const PointSamplesPayload>
PointSamplesPayload::decode(std::span<const std::byte> bytes) {
    ByteReader r(bytes);
    PointSamples samples;
    samples.scan = r.str();
    const std::string what = "malformed point_samples payload of scan '" + samples.scan + "': ";
    for (double& v : samples.scanner) v = r.f64();
    for (double v : samples.scanner)
        if (!std::isfinite(v)) throw RuntimeError(what + "the scanner position is not finite");
    const std::uint64_t count = r.u64();
    // Checked before allocating, so a corrupt count cannot ask for terabytes.
    if (count > r.remaining() / (kFloatsPerSample * sizeof(float)))
        throw RuntimeError(what + "says " + std::to_string(count) + " samples but only " +
                           std::to_string(r.remaining()) + " bytes follow (" +
                           std::to_string(kFloatsPerSample * sizeof(float)) + " per sample)");
    samples.points.resize(count);
    samples.normals.resize(count);
    for (auto& p : samples.points) r.raw(p.data(), 3 * sizeof(float));
    for (auto& n : samples.normals) r.raw(n.data(), 3 * sizeof(float));
    const double cellSize = r.f64();
    if (!(cellSize > 0) || !std::isfinite(cellSize))
        throw RuntimeError(what + "cell size " + std::to_string(cellSize) + " is not positive");
    const std::uint64_t cellCount = r.u64();
    if (cellCount > r.remaining() / sizeof(std::uint64_t))
        throw RuntimeError(what + "says " + std::to_string(cellCount) + " cells but only " +
                           std::to_string(r.remaining()) + " bytes follow (8 per cell)");
    CellSet cells(cellCount);
    for (std::uint64_t& key : cells) key = r.u64();
    for (std::size_t k = 1; k < cells.size(); ++k)
        if (!(cells[k - 1] < cells[k]))
            throw RuntimeError(what + "cell " + std::to_string(k) +
                               " is not after the one before (cells are sorted and unique)");
    const std::uint32_t role = r.u32();
    if (role > static_cast<std::uint32_t>(SampleRole::Target))
        throw RuntimeError(what + "role " + std::to_string(role) +
                           " is neither 0 (source samples) nor 1 (dense target)");
    if (r.remaining() != 0)
        throw RuntimeError(what + std::to_string(r.remaining()) + " trailing bytes");
    for (std::size_t k = 0; k < count; ++k) {
        if (!isFinite(samples.points[k]) || !isFinite(samples.normals[k]))
            throw RuntimeError(what + "sample " + std::to_string(k) +
                               " has a coordinate that is not finite");
        const double length = samples.normals[k].cast<double>().norm();
        if (std::abs(length - 1.0) > kUnitTolerance)
            throw RuntimeError(what + "sample " + std::to_string(k) + " has a normal of length " +
                               std::to_string(length) + ", not 1");
    }
    return std::make_shared<const PointSamplesPayload>(std::move(samples), std::move(cells),
                                                       cellSize, static_cast<SampleRole>(role));
}

} // namespace rf
