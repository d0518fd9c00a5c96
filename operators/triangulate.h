/// @file
/// @brief `triangulate`: mesh one (scan, voxel) shard in the image plane, two triangles per quad
/// of neighbouring pixels at most, connecting only points the connectivity function accepts
/// (seed §3.4.2, §4.3.3, table 4.2).
#pragma once

#include "engine/operator.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/voxels/voxel_shard.h"

#include <array>
#include <memory>

namespace rf {

/// The `triangulate` parameters, validated.
/// The `confidence` parameter's choices.
enum class ConfidenceSource {
    ViewingAngle,           ///< "angle": the cosine of the viewing angle
    Intensity,              ///< "intensity": the point's intensity (scans that carry one)
    ViewingAngleIntensity,  ///< "angle_intensity": their product
};

struct TriangulateSettings {
    /// Distance threshold (m, >= 0): an edge this long or shorter connects (seed eq. 4.1).
    double maxEdgeMeters = 0.03;
    /// Scaled distance threshold (>= 0): an edge connects when its length is at most this times
    /// the mean distance of its two ends to the scanner (seed eq. 4.2).
    double maxEdgeRatio = 0.0002;
    /// What a vertex's confidence is (vertexConfidence).
    ConfidenceSource confidence = ConfidenceSource::ViewingAngle;
};

/// The connectivity function (seed §4.3.3): true when |a − b| <= maxEdgeMeters, or
/// |a − b| <= maxEdgeRatio · (|a − s| + |b − s|) / 2 with s the scanner position. Computed in
/// double; the ratio test is written as a product so a point at the scanner needs no division.
bool connects(const std::array<double, 3>& a, const std::array<double, 3>& b,
              const std::array<double, 3>& scanner, const TriangulateSettings& settings);

/// The kernel. Quads are the 2 × 2 pixel blocks p1 = (i, j), p2 = (i + 1, j), p3 = (i, j + 1),
/// p4 = (i + 1, j + 1) whose top row j is an own row of `shard`; row j + 1 of the last own row
/// comes from the shard's halo-below points (halo-above points are not used). Per quad:
/// - all four present: split along the shorter diagonal (p1–p4 or p2–p3; a tie takes p1–p4) into
///   two triangles, each kept only if all three of its edges connect;
/// - exactly one missing: the other three form one triangle, kept if its edges connect;
/// - fewer: nothing.
/// Every triangle is wound counter-clockwise seen from the scanner: with normal
/// n = (b − a) × (c − a), it is flipped when n · (scanner − centroid) < 0 (a triangle seen exactly
/// edge-on keeps the quad's order). Around a full panorama (ScanInfo::wrapsAround) there is one
/// more quad per row, the wrap's: p1 = (width − 1, j), p2 = (0, j), p3 = (width − 1, j + 1),
/// p4 = (0, j + 1), split and kept by the same rules and thresholds, so the scan's mesh has no
/// crack at the wrap (also in a voxel that holds both sides of it); it is the row's last quad.
/// Otherwise columns width − 1 and 0 are not neighbours. Faces come out by quad row, then quad
/// column, then as listed:
/// (p1, p2, p4), (p1, p4, p3) for the p1–p4 split, (p1, p2, p3), (p2, p4, p3) for the p2–p3 split,
/// the three present corners in the cycle p1 → p2 → p4 → p3 otherwise (before the flip); they
/// name vertices by shard-wide rank.
/// @return a piece with info = the shard's VoxelInfo, firstVertex = firstRank(), the own points'
/// coordinates in order, the faces, and per own point (see vertexNormal, vertexConfidence) its
/// normal and confidence; pieces of one shard tiled with a halo of at least one row
/// below concatenate to exactly the mesh of the whole shard triangulated at once.
/// @throw std::invalid_argument if a face rank does not fit in 32 bits.
/// A vertex's normal: the point's packed normal (nx, ny, nz) / 32767, renormalized to unit length
/// in double, then rounded to float; (0, 0, 0) (unknown) stays (0, 0, 0).
std::array<float, 3> vertexNormal(const ShardPoint& p);

/// A vertex's confidence, the usual per-vertex quality of range scanning (PlyMC weighs samples by
/// it), in [0, 1]. ViewingAngle: the cosine of the viewing angle, n · (s − p) / |s − p| with
/// n = vertexNormal(p) (in double) and s the scanner position, clamped to [0, 1]; 0 when the
/// normal is unknown or the point is at the scanner. Intensity: unpackIntensity(p.intensity)
/// (a weak return is a noisy one; a pixel the filter filled has 0). ViewingAngleIntensity: the
/// product, in double, rounded to float once.
float vertexConfidence(const ShardPoint& p, const std::array<double, 3>& scanner,
                       ConfidenceSource source = ConfidenceSource::ViewingAngle);

std::shared_ptr<const MeshPiece> triangulateShard(const VoxelShard& shard,
                                                  const TriangulateSettings& settings);

/// Parallel: process() only reads members set by the constructor.
class Triangulate final : public Operator {
public:
    static OperatorSpec spec();

    /// @throw ParamError naming the parameter and its valid range (the loader checks first).
    explicit Triangulate(const Params& params);

    /// @return `in` unchanged (the stream stays one (scan, voxel) sub-stream).
    /// @throw RuntimeError if the stream has no VoxelInfo header, or if confidence uses the
    /// intensity and the scan carries none.
    StreamInfo open(const StreamInfo& in, Context& ctx) override;

    /// 1: a quad whose top row is the piece's last own row needs the next row.
    int haloRows() const override { return 1; }

    /// The emitted piece at its largest (a quad gives at most as many triangles as it has top
    /// corners, and each pixel is a top corner of two quads: <= 2 faces per own point; a normal
    /// and a confidence per own point) plus the row index.
    std::size_t workingBytes(const Chunk& in) const override;

    /// Emits one MeshPiece per shard piece (also when it has no points, so every piece is
    /// answered); counts "faces".
    void process(const Chunk& in, Emitter& out) override;

    const TriangulateSettings& settings() const { return mSettings; }

private:
    TriangulateSettings mSettings;
};

} // namespace rf
