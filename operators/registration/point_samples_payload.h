/// @file
/// @brief PointSamples as a payload (kind "point_samples"): what sample_points sends and register
/// gathers, so one scan's samples can wait in a spillable queue or a checkpoint like any chunk.
/// It also carries the scan's occupancy (overlap_graph.h) from all its returns, not only the
/// samples: normal-space sampling is uneven in space (the ground gets few points), so the
/// samples' cells would understate how much two scans share.
#pragma once

#include "engine/chunk.h"
#include "operators/registration/overlap_graph.h"
#include "operators/registration/point_samples.h"

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

namespace rf {

inline constexpr ChunkKind kPointSamplesKind = "point_samples";

/// What a scan's samples are for. sample_points sends a scan's Source samples (with its
/// occupancy) first, then, when it keeps one, its dense Target (uniform_surface_sampling.h), so
/// register can hold every scan's few source samples at once and load the targets one at a time.
enum class SampleRole : std::uint8_t {
    Source = 0,  ///< normal-space samples and the occupancy: what each pair aligns
    /// The dense target: what other scans' samples are aligned to (no cells); empty when the
    /// scan's Source samples are dense enough to be its target.
    Target = 1,
};

/// One scan's registration samples and occupied cells, immutable once made.
class PointSamplesPayload final : public Payload {
public:
    /// @param cells sorted, unique keys of a grid of `cellSize` metres (> 0).
    explicit PointSamplesPayload(PointSamples samples, CellSet cells = {}, double cellSize = 1.0,
                                 SampleRole role = SampleRole::Source)
        : mSamples(std::move(samples)), mCells(std::move(cells)), mCellSize(cellSize),
          mRole(role) {}

    const PointSamples& samples() const { return mSamples; }
    const CellSet& cells() const { return mCells; }
    double cellSize() const { return mCellSize; }
    SampleRole role() const { return mRole; }

    ChunkKind kind() const override { return kPointSamplesKind; }
    std::size_t bytes() const override {
        return bytesFor(mSamples.scan.size(), mSamples.size()) + mCells.size() * sizeof(std::uint64_t);
    }
    /// 0: the samples stand for the scan's points, they are not more of them (throughput figures
    /// count the points read).
    std::uint64_t points() const override { return 0; }
    /// Wire format: scan name (u32 length + bytes), scanner (3 × f64), u64 count, then count
    /// points (3 × f32 each) and count normals (3 × f32 each); f64 cell size, u64 cell count and
    /// the cell keys (u64 each); u32 role (SampleRole); little-endian.
    void serialize(std::vector<std::byte>& out) const override;
    /// @throw RuntimeError naming the scan and what is wrong: truncated or trailing bytes, a count
    /// the bytes cannot hold, a non-finite scanner, point or normal, a normal that is not of
    /// unit length (within kUnitTolerance), a cell size that is not positive, cell keys out of
    /// order or repeated, a role that is not a SampleRole.
    static std::shared_ptr<const PointSamplesPayload> decode(std::span<const std::byte> bytes);

    /// bytes() of a payload with a name of `nameBytes` and `points` samples.
    static std::size_t bytesFor(std::size_t nameBytes, std::size_t points) {
        return sizeof(PointSamplesPayload) + nameBytes + points * 2 * sizeof(Eigen::Vector3f);
    }

    /// How far |n| may be from 1: the samples' normals are unit doubles rounded to float.
    static constexpr double kUnitTolerance = 1e-4;

private:
    PointSamples mSamples;
    CellSet mCells;
    double mCellSize;
    SampleRole mRole;
};

} // namespace rf
