/// @file
/// @brief A scene with known geometry for synthetic scans: a small temple on its site (seed §3.1
/// describes the real one), queryable by rays and by exact distance to its surface.
///
/// Units are metres, z is up. The scene is the union of closed solids: the ground, a half-space
/// z <= 0 without edges, plus axis-aligned boxes and vertical capped cylinders standing on it or on
/// each other. Its visible surface is the boundary of that union: a face that rests on another
/// solid (a column's bottom cap on the top step, a step's underside) is not surface, and neither is
/// the part of a face covered by a solid resting on it.
#pragma once

#include <Eigen/Dense>

#include <cstdint>
#include <optional>
#include <vector>

namespace rf::synth {

/// A half-line origin + t·direction, t >= 0. `direction` must have unit length, so t is metres.
struct Ray {
    Eigen::Vector3d origin;
    Eigen::Vector3d direction;
};

/// Where a ray first meets the surface.
struct Hit {
    double distanceM = 0;   ///< along the ray, in [0, maxRange]
    Eigen::Vector3d point;  ///< origin + distanceM · direction
    Eigen::Vector3d normal; ///< unit outward normal of the face hit
};

/// Closed axis-aligned box [min, max] (min < max in every coordinate).
struct Box {
    Eigen::Vector3d min;
    Eigen::Vector3d max;
};

/// Closed vertical cylinder with flat caps: centre (x, y), radius > 0, zMin < zMax.
struct Cylinder {
    double centreX = 0, centreY = 0;
    double radiusM = 1;
    double zMin = 0, zMax = 1;
};

/// An immutable scene; every query is const and safe to call from many threads at once.
class Scene {
public:
    /// Builds a scene of the ground plus the given solids.
    /// Layout rules, which make distanceToSurface exact: every solid lies in z >= 0; no two solids
    /// share interior points; two solids touch only across a horizontal plane, where the contact
    /// face of one lies entirely within the contact face of the other (a column on a step, a step
    /// on a larger step or on the ground).
    /// @throw std::invalid_argument naming the solid(s) that break a rule (box i, cylinder j).
    Scene(std::vector<Box> boxes, std::vector<Cylinder> cylinders);

    /// The built-in temple, footprint centred on the origin (so the world origin, which marks
    /// "no return" in range images, is buried under the platform and never a surface point):
    /// - a stepped platform of 3 boxes, 0.5 m high each: 36 × 18 m, 35 × 17 m, 34 × 16 m;
    /// - 46 columns (radius 0.8 m, 8 m high, on the top step at z = 1.5), a 2 m pitch:
    ///   8 across each end at x = ±16, 17 along each side at y = ±7 (the corners shared);
    /// - the cella: two walls x ∈ [-11, 11], y ∈ ±[4.0, 4.6], z ∈ [1.5, 7.5];
    /// - a free-standing block on the ground, x ∈ [-13, -11], y ∈ [-15, -13.5], z ∈ [0, 1.2].
    /// bounds() = [-18, 18] × [-15, 9] × [0, 9.5].
    static Scene makeDefault();

    /// The nearest surface point along the ray within maxRangeM (inclusive).
    /// The origin must lie outside every solid: from inside a solid, that solid's own faces are
    /// not reported (rays report entries into solids only).
    std::optional<Hit> intersect(const Ray& ray, double maxRangeM) const;

    /// Unsigned distance from p to the visible surface (the boundary of the union of solids),
    /// for p anywhere: outside the solids it is the distance to the nearest solid, inside it is
    /// the distance to the nearest point of free space. Exact for points outside; for points
    /// inside, exact up to 1e-7 m (free space is probed 1e-7 m beyond each candidate point).
    double distanceToSurface(const Eigen::Vector3d& p) const;

    /// True if p lies in a closed solid (the ground z <= 0 included).
    bool isInsideSolid(const Eigen::Vector3d& p) const;

    /// Bounding box of the solids above the ground (the ground itself is unbounded); all zero for
    /// a scene that is ground only.
    const Box& bounds() const { return mBounds; }
    const std::vector<Box>& boxes() const { return mBoxes; }
    const std::vector<Cylinder>& cylinders() const { return mCylinders; }

private:
    /// A solid in the ray grid: index*2 for a box, index*2+1 for a cylinder.
    using SolidCode = std::uint32_t;

    void validateLayout() const;
    void buildGrid();
    void intersectSolid(SolidCode code, const Ray& ray, Hit& best, bool& found) const;
    void intersectGrid(const Ray& ray, Hit& best, bool& found) const;
    double distanceToFreeSpace(const Eigen::Vector3d& p) const;

    std::vector<Box> mBoxes;
    std::vector<Cylinder> mCylinders;
    Box mBounds{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};

    // Uniform grid over the bounds' xy: small solids are listed in the cells their footprint
    // overlaps (compressed rows: mCellStart has one entry per cell plus one); solids that would
    // cover many cells are tested for every ray instead.
    double mCellSizeM = 1;
    double mGridMinX = 0, mGridMinY = 0;
    int mCellsX = 0, mCellsY = 0;
    std::vector<std::uint32_t> mCellStart;
    std::vector<SolidCode> mCellSolids;
    std::vector<SolidCode> mLargeSolids;
};

} // namespace rf::synth
