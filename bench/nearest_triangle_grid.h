/// @file
/// @brief The nearest point of a mesh's surface to any point, exactly: the mesh's triangles in a
/// sparse uniform grid, searched in growing shells of cells until no unvisited cell can hold a
/// nearer triangle (for rangeflow-simplify distance).
#pragma once

#include "operators/formats/ply_format.h"

#include <Eigen/Dense>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace rf {

class NearestTriangleGrid {
public:
    /// Most cells along one axis; a finer grid is coarsened (keys stay below 2^63).
    static constexpr std::int64_t kMaxCellsPerAxis = std::int64_t{1} << 20;
    /// Most grid entries per triangle on average; a grid that would need more is coarsened.
    static constexpr std::uint64_t kMaxEntriesPerFace = 16;

    /// Takes the mesh's faces and the vertices they use. The cell size is twice the mean edge
    /// length (about 3.4 entries per triangle), coarsened as the limits above say.
    /// @throw RuntimeError "SOURCE: ..." for a mesh without faces, or a non-finite vertex of one.
    NearestTriangleGrid(PlyMesh mesh, const std::string& source);

    /// The distance (m) from p to the nearest point of any triangle (point-to-triangle distance
    /// of rf::closestPointOnTriangle, in double). Not thread-safe: a query stamps the triangles
    /// it tests, so a triangle listed in several cells is tested once.
    double distanceTo(const Eigen::Vector3d& p);

    double cellSizeM() const { return mCellSizeM; }
    std::uint64_t occupiedCells() const { return mCellKeys.size(); }
    std::uint64_t entries() const { return mCellTriangles.size(); }
    std::uint64_t triangles() const { return mFaces.size(); }
    /// Bytes held: the mesh, the grid and the stamps (building needed 16 B more per entry).
    std::uint64_t heldBytes() const;

private:
    using Cell = std::array<std::int64_t, 3>;

    std::int64_t cellAlong(std::size_t axis, double coordinate) const;
    std::uint64_t keyOf(std::int64_t x, std::int64_t y, std::int64_t z) const;
    /// Cells [zFirst, zLast] of column (x, y): their triangles against p, nearest kept in best2.
    void scanColumn(std::int64_t x, std::int64_t y, std::int64_t zFirst, std::int64_t zLast,
                    const Eigen::Vector3d& p, double& best2);
    /// The cells whose largest index distance to `centre` is exactly `ring`.
    void scanShell(const Cell& centre, std::int64_t ring, const Eigen::Vector3d& p,
                   double& best2);
    double squaredDistanceToCell(std::int64_t x, std::int64_t y, std::int64_t z,
                                 const Eigen::Vector3d& p) const;

    std::vector<std::array<float, 3>> mVertices;
    std::vector<std::array<std::uint32_t, 3>> mFaces;
    Eigen::Vector3d mOrigin = Eigen::Vector3d::Zero();  ///< the faces' smallest coordinates
    double mCellSizeM = 0;
    Cell mCells{};                             ///< along each axis
    std::vector<std::uint64_t> mCellKeys;      ///< occupied cells, ascending (x-major, z-minor)
    std::vector<std::uint64_t> mCellStart;     ///< one per occupied cell plus one
    std::vector<std::uint32_t> mCellTriangles;
    std::vector<std::uint32_t> mStamp;         ///< by triangle: the last query that tested it
    std::uint32_t mQuery = 0;
};

} // namespace rf
