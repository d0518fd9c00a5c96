/// @file
/// @brief `merge`: the seed's volumetric integration (§2.4, §3.5, §4.4) per big voxel, on one
/// global fine lattice, with seams and redundancy removal by construction (§3.6.1's zipper step
/// is not needed).
///
/// Input: the points of every scan that fall in one big voxel (with bin_to_voxel's overlap),
/// gathered by the engine into one stream per voxel, scan after scan in name order. Output: the
/// voxel's mesh as mesh pieces, on a stream whose VoxelInfo names no scan (write_ply then writes
/// voxel_<x>_<y>_<z>.ply) and lists the scans merged.
///
/// Method (VDBFusion-style, which suits panoramic scans: each point is integrated along its own
/// line of sight from the scanner, no camera model):
/// - Every point p seen from its scanner o updates the truncated signed distance of the lattice
///   samples its line of sight passes within ±truncation of p (TsdfVolume), a running weighted
///   average. The distance is point to plane along p's normal (bin_to_voxel computes it on the
///   whole image grid, so it is the same in every voxel), or projective along the line of sight
///   (`distance: projective`, VDBFusion's choice; measured 4× noisier on the synthetic ground,
///   because where the line of sight crosses a sample's cell adds up to resolution × tan(angle)).
///   Weight: min(1, (reference_range / range)²) (`range`, the default), that times
///   cos(angle between normal and line of sight) (`angle_range`, Curless–Levoy's), or 1
///   (`uniform`). Measured on four synthetic scans at 2 cm (bench/RESULTS.md): the angle factor
///   made the mesh slightly worse (mean error 0.85 vs 0.76 mm), since with point-to-plane
///   distances grazing points are no longer the noisy ones. Points without a normal (no usable
///   image neighbours: depth edges, isolated returns) are left out and counted.
/// - The voxel owns the fine cubes whose min corner lies in its half-open own box; it extracts
///   only those (marching tetrahedra, IsoSurfaceExtractor), from samples of weight ≥ min_weight.
/// - Excluded box (optional): the cubes that meet it are not extracted, so the mesh leaves the box
///   empty and ends on its faces: the terrain around a structure that its own merge covers.
/// - Exact seams: a sample's value depends only on the points near it and their order (scan name,
///   then image order), and the overlap holds every point that can reach a sample the voxel's
///   cubes read; so both neighbours compute the same bits at shared samples and the same vertex
///   on a shared lattice edge. open() checks the overlap is wide enough.
///
/// Memory: process() only holds the input (an accounted, spillable hold buffer); close() merges
/// with closeWorkingBytes() = block memory reserved. When the voxel's TSDF would outgrow it, the
/// voxel is merged in z-slabs of cubes, each reading the held input in place (a spilled shard is
/// read again per slab, never written again); sample values do not depend on the slab, and
/// extraction runs in z order, so the bytes are the same for any split.
#pragma once

#include "engine/operator.h"
#include "operators/mesh/tsdf_volume.h"
#include "operators/voxels/voxel_shard.h"

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace rf {

/// The `merge` parameters, validated.
struct MergeSettings {
    double resolution = 0.012;      ///< fine lattice spacing (m); seed: 1.2 cm
    double truncation = 0.04;       ///< TSDF band half-width (m), >= resolution
    double minWeight = 1.0;         ///< samples with less total weight are not surface
    bool rangeWeighting = true;     ///< `weighting` has a range factor
    bool angleWeighting = false;    ///< `weighting` has a viewing-angle factor
    bool pointToPlane = true;       ///< `distance: point_to_plane` (else projective)
    double referenceRange = 10.0;   ///< m: range below which a point has weight 1
    std::uint64_t blockMemory = 256ull << 20;  ///< most bytes one slab's TSDF may hold
    std::vector<std::string> onlyVoxels;       ///< voxel names; empty with mergesAll
    /// `exclude_min`/`exclude_max`: a box (m) in which no surface is made, e.g. a structure's
    /// grid box that another merge covers; empty (min == max == 0) when not given.
    Box3 excluded;
    bool hasExcluded = false;
};

/// The cubes (min corner indices) of the lattice of spacing `resolution` that meet the open box
/// (min, max): those merge does not extract when `box` is excluded. A face within a billionth
/// of its steps of a lattice plane counts as on it, so a face on a lattice plane (a multiple
/// of resolution, up to rounding) keeps the cubes beside it and the mesh ends exactly there;
/// a face between planes ends it on the next plane outside the box.
LatticeBox cubesMeetingBox(const Box3& box, double resolution);

/// Overlap bin_to_voxel must give so that seams are exact: every point whose line of sight can
/// reach a sample read by the voxel's own cubes (one lattice step beyond the own box) must be
/// in the voxel's input: truncation + resolution · (1 + √3/2), plus a micrometre for rounding.
double mergeOverlapNeeded(const MergeSettings& settings);

class Merge final : public Operator {
public:
    static OperatorSpec spec();
    /// @throw ParamError naming the parameter and its valid range.
    explicit Merge(const Params& params);
    ~Merge() override;

    /// @throw RuntimeError if the stream is not a gathered voxel stream of bin_to_voxel shards,
    /// or if its overlap is narrower than mergeOverlapNeeded (naming both figures).
    StreamInfo open(const StreamInfo& in, Context& ctx) override;
    std::size_t workingBytes(const Chunk& in) const override;
    std::size_t closeWorkingBytes() const override;
    void process(const Chunk& in, Emitter& out) override;
    void close(Emitter& out) override;

    const MergeSettings& settings() const { return mSettings; }

private:
    struct State;
    MergeSettings mSettings;
    bool mMergesAll = false;
    std::unique_ptr<State> mState;
};

} // namespace rf
