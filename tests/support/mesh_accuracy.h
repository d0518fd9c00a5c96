/// @file
/// @brief How close merged meshes are to the synthetic scene's true surface: distances from mesh
/// vertices to the surface (accuracy) and the share of true-surface samples that lie near a mesh
/// triangle (completeness). Used by tests and by bench/mesh_accuracy_main.cpp.
///
/// Frames: meshes may be in a shifted frame, mesh = world + translation (adjust_frame with
/// identity axes maps p to p − anchor, so translation = −anchor). Reference points (noiseless
/// scans written by `rangeflow synth --noise 0,0`) and the box filter are in the world frame.
/// Units are metres throughout.
#pragma once

#include "operators/formats/ply_format.h"
#include "operators/synth/scene.h"

#include <Eigen/Dense>

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <vector>

namespace rf {

/// Distances |scene.distanceToSurface(v)| over every vertex v of the meshes measured.
/// All zero when no vertex was measured.
struct VertexAccuracy {
    std::uint64_t vertices = 0;
    double meanM = 0, rmsM = 0;
    double p95M = 0;  ///< nearest rank: the ceil(0.95 · n)-th smallest distance, exact
    double maxM = 0;
};

/// Reference points within radiusM of some mesh triangle (point-to-triangle distance, inclusive).
/// fraction = covered / referencePoints, 0 when there are no reference points.
struct Completeness {
    std::uint64_t referencePoints = 0, covered = 0;
    double fraction = 0;
    double radiusM = 0;
};

/// Accumulates vertex distances mesh by mesh, so meshes can be read and freed one at a time.
/// Memory: one float per vertex measured (4 bytes; 400 MB at 100 M vertices), needed for the
/// exact 95th percentile. Sums are accumulated in double in vertex order, so results are
/// deterministic for a given order of meshes.
class VertexAccuracyMeter {
public:
    /// @param translation mesh = world + translation (metres).
    VertexAccuracyMeter(const synth::Scene& scene, const Eigen::Vector3d& translation);

    /// Measures every vertex (mesh frame), referenced by a face or not.
    void addVertices(std::span<const std::array<float, 3>> vertices);

    /// The statistics over every vertex added so far. O(n): it reorders the stored distances
    /// (nth_element). p95M is a stored float distance, so it is exact to float precision.
    VertexAccuracy result();

    std::uint64_t heldBytes() const { return mDistances.capacity() * sizeof(float); }

private:
    const synth::Scene& mScene;
    Eigen::Vector3d mTranslation;
    std::vector<float> mDistances;
    double mSum = 0, mSumSquares = 0, mMax = 0;
};

/// The point of triangle abc nearest to p (Ericson, Real-Time Collision Detection §5.1.5), for
/// any triangle including degenerate ones (then a point of its edges or vertices).
Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c);

/// The triangles of every mesh added, in a uniform grid keyed by cell, for "is any triangle
/// within radius of p?" queries. Each triangle is listed in every cell its bounding box grown by
/// the radius touches, so a query looks in one cell only. Triangles are kept in the mesh frame as
/// read (float); queries take world points and add the translation.
/// Memory: the whole triangle set must be in memory: 36 bytes per triangle plus 16 bytes per
/// (cell, triangle) entry while adding (a small triangle touches about (1 + e/cell + 2r/cell)^3
/// cells for an edge length e), compacted to 4 bytes per entry plus 16 per cell by finish().
class TriangleGrid {
public:
    /// Most cells one triangle may touch; a larger one is taken as a mistake (wrong units).
    static constexpr std::uint64_t kMaxCellsPerTriangle = 1'000'000;

    /// @param radiusM query radius, > 0. @param cellSizeM grid spacing, >= radiusM; 0 picks
    /// 2 · radiusM. @param translation mesh = world + translation.
    /// @throw std::invalid_argument for a radius <= 0 or a cell size in (0, radius).
    TriangleGrid(double radiusM, double cellSizeM, const Eigen::Vector3d& translation);

    /// Adds the faces of `mesh`; `source` names it in errors.
    /// @throw RuntimeError "SOURCE: face N: ..." for an index beyond the vertices, a non-finite
    /// vertex, more than 2^32 triangles in all, a triangle touching
    /// more than kMaxCellsPerTriangle cells, or one beyond ±2^20 cells from the origin.
    /// @throw std::logic_error after finish().
    void addMesh(const PlyMesh& mesh, const std::string& source);

    /// Builds the lookup structure; call once, after the last addMesh(), before any query.
    void finish();

    /// True if some triangle lies within radiusM of the world point p (inclusive).
    /// @throw std::logic_error before finish().
    bool covers(const Eigen::Vector3d& worldPoint) const;

    std::uint64_t triangles() const { return mTriangles.size(); }
    double radiusM() const { return mRadiusM; }
    std::uint64_t heldBytes() const;

private:
    std::uint64_t cellKeyOf(const Eigen::Vector3d& meshPoint) const;

    double mRadiusM, mCellSizeM;
    Eigen::Vector3d mTranslation;
    std::vector<std::array<float, 9>> mTriangles;
    std::vector<std::pair<std::uint64_t, std::uint32_t>> mPending;  ///< (cell key, triangle)
    std::vector<std::uint64_t> mCellKeys;     ///< sorted, after finish()
    std::vector<std::uint64_t> mCellStart;    ///< one per cell plus one, into mCellTriangles
    std::vector<std::uint32_t> mCellTriangles;
    bool mFinished = false;
};

/// Which reference points count: those inside `box` (world frame, closed; no box = all), and of
/// those, every stride-th in the order offered (the 1st, the (stride+1)-th, ...).
struct ReferenceFilter {
    std::optional<synth::Box> box;
    std::uint64_t stride = 1;  ///< >= 1
};

/// Counts reference points covered by a finished TriangleGrid.
class CompletenessMeter {
public:
    /// @throw std::invalid_argument for stride 0.
    CompletenessMeter(const TriangleGrid& grid, ReferenceFilter filter);

    /// Offers one world point; the filter decides whether it counts.
    void addPoint(const Eigen::Vector3d& worldPoint);

    /// Offers every return of a range image (PFM), streamed in bands of `bandRows` rows, in
    /// image order (top row first, left to right). Pixels with no return, (0,0,0) or non-finite,
    /// are skipped before the filter. Memory: 12 · width · bandRows bytes.
    /// @throw InputError from PfmReader for a bad file.
    void addReferenceScan(const std::filesystem::path& pfm, int bandRows = 64);

    Completeness result() const;

private:
    const TriangleGrid& mGrid;
    ReferenceFilter mFilter;
    std::uint64_t mAccepted = 0;  ///< points inside the box, before the stride
    std::uint64_t mReference = 0, mCovered = 0;
};

} // namespace rf
