/// @file
/// @brief A truncated signed distance field on one global fine lattice (seed §2.4, §3.5, §4.4),
/// integrated VDBFusion-style: each observed point and its scanner origin update the samples
/// near the point with the Curless–Levoy running weighted average. Every volume uses the same
/// global lattice, so two volumes covering different regions agree bit for bit on the samples
/// they both store (the seams of the merge).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>

namespace rf {

/// Index of a fine-lattice sample: sample (i, j, k) sits at (i·r, j·r, k·r) in the grid frame,
/// r = resolution.
using LatticeIndex = std::array<std::int32_t, 3>;

/// Closed box of lattice indices: lo ≤ index ≤ hi per axis. The default box is empty.
struct LatticeBox {
    LatticeIndex lo{0, 0, 0}, hi{-1, -1, -1};
    bool contains(const LatticeIndex& index) const;
    /// True if hi < lo on some axis.
    bool isEmpty() const;
};

/// Metres. Valid: resolution > 0, truncation >= resolution, both finite.
struct TsdfSettings {
    double resolution = 0.012;
    double truncation = 0.04;
};

/// Sparse TSDF (OpenVDB float grids for the tsdf and the weight, behind a pimpl). Stores only
/// samples inside `region`. Not thread-safe, not even for const calls (they share a cached
/// accessor): one volume per task.
class TsdfVolume {
public:
    /// @throw std::invalid_argument if `settings` breaks the ranges of TsdfSettings.
    TsdfVolume(const TsdfSettings& settings, const LatticeBox& region);
    ~TsdfVolume();
    TsdfVolume(TsdfVolume&&) noexcept;
    TsdfVolume& operator=(TsdfVolume&&) noexcept;
    TsdfVolume(const TsdfVolume&) = delete;
    TsdfVolume& operator=(const TsdfVolume&) = delete;

    /// One observed point p seen from `origin` with weight w. dir = (p − origin)/|p − origin|,
    /// depth = |p − origin|. Visits, with a 3-D DDA (Amanatides–Woo) in double precision, every
    /// sample whose cell (the cube of side r centred on the sample) the segment
    /// [p − truncation·dir, p + truncation·dir] passes through (a cell the segment meets only on
    /// its boundary may or may not be visited, the same way every time); for each
    /// visited sample c in `region`: sdf = depth − (c·r − origin)·dir (projective: the distance
    /// along the line of sight), or, when `normal` (unit, towards the scanner) is given,
    /// sdf = (c·r − p)·normal (point to plane: no error from where in the cell the line of sight
    /// passes, which grows as tan of the viewing angle); if sdf < −truncation
    /// skip; else, in float and in this order, tsdf = (tsdf·W + min(sdf, truncation)·w)/(W + w),
    /// W = W + w (an untouched sample starts at tsdf = 0, W = 0).
    /// The samples visited and the values computed depend only on (p, origin, w, settings),
    /// never on `region` or on other points except those that touched the same sample earlier.
    /// Ignored: non-finite p or origin, p == origin, and points whose segment reaches beyond
    /// lattice index ±2^30.
    /// @throw std::invalid_argument if w is not finite and > 0.
    void integrate(const std::array<float, 3>& p, const std::array<double, 3>& origin, float weight,
                   const std::array<double, 3>* normal = nullptr);

    /// Bytes both grids hold now (OpenVDB memUsage); walks the tree nodes, not the voxels, so
    /// it is cheap enough to call after every ~10k points.
    std::size_t memoryBytes() const;
    /// Samples touched at least once.
    std::uint64_t touchedSamples() const;
    /// @return false (and leaves the outputs alone) if the sample was never touched.
    bool sample(const LatticeIndex& index, float& tsdf, float& weight) const;
    /// Calls `visit` once per touched sample, in the grid's storage order (deterministic).
    void forEachTouched(const std::function<void(const LatticeIndex&)>& visit) const;

    const TsdfSettings& settings() const;
    const LatticeBox& region() const;

private:
    struct Grids;
    TsdfSettings mSettings;
    LatticeBox mRegion;
    std::unique_ptr<Grids> mGrids;
};

} // namespace rf
