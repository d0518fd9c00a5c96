/// @file
/// @brief NearestTriangleGrid: build by sorting (cell, triangle) pairs, queries by shells.
#include "bench/nearest_triangle_grid.h"

#include "engine/errors.h"
#include "tests/support/mesh_accuracy.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace rf {

namespace {

Eigen::Vector3d toVector(const std::array<float, 3>& v) { return {v[0], v[1], v[2]}; }

} // namespace

NearestTriangleGrid::NearestTriangleGrid(PlyMesh mesh, const std::string& source)
    : mVertices(std::move(mesh.vertices)), mFaces(std::move(mesh.faces)) {
    if (mFaces.empty())
        throw RuntimeError(source + ": has no faces, so no surface to measure the distance to");
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector3d hi = -lo;
    double edgeSum = 0;
    for (std::size_t f = 0; f < mFaces.size(); ++f) {
        for (std::size_t c = 0; c < 3; ++c) {
            const Eigen::Vector3d v = toVector(mVertices[mFaces[f][c]]);
            if (!v.allFinite())
                throw RuntimeError(source + ": face " + std::to_string(f) +
                                   " has a non-finite vertex");
            lo = lo.cwiseMin(v);
            hi = hi.cwiseMax(v);
            edgeSum += (v - toVector(mVertices[mFaces[f][(c + 1) % 3]])).norm();
        }
    }
    mOrigin = lo;
    const double extent = (hi - lo).maxCoeff();
    const double faceCount = static_cast<double>(mFaces.size());
    double cell = 2 * edgeSum / (3 * faceCount);
    if (!(cell > 0)) cell = extent > 0 ? extent / 64 : 1.0;
    cell = std::max(cell, extent / static_cast<double>(kMaxCellsPerAxis - 1));

    // Each triangle is listed in every cell its bounding box touches, so a triangle lies wholly
    // within the cells that list it: what the shells' stopping bound relies on.
    const auto boxCells = [&](std::size_t f, Cell& first, Cell& last) {
        for (std::size_t axis = 0; axis < 3; ++axis) {
            float a = mVertices[mFaces[f][0]][axis], b = a;
            for (std::size_t c = 1; c < 3; ++c) {
                a = std::min(a, mVertices[mFaces[f][c]][axis]);
                b = std::max(b, mVertices[mFaces[f][c]][axis]);
            }
            first[axis] = cellAlong(axis, a);
            last[axis] = cellAlong(axis, b);
        }
    };
    std::uint64_t entryCount = 0;
    while (true) {
        mCellSizeM = cell;
        for (std::size_t axis = 0; axis < 3; ++axis)
            mCells[axis] = std::min<std::int64_t>(
                kMaxCellsPerAxis,
                static_cast<std::int64_t>(std::floor((hi[axis] - lo[axis]) / cell)) + 1);
        entryCount = 0;
        Cell first{}, last{};
        for (std::size_t f = 0; f < mFaces.size(); ++f) {
            boxCells(f, first, last);
            entryCount += static_cast<std::uint64_t>((last[0] - first[0] + 1) *
                                                     (last[1] - first[1] + 1) *
                                                     (last[2] - first[2] + 1));
        }
        if (entryCount <= kMaxEntriesPerFace * mFaces.size()) break;
        cell *= 2;
    }

    std::vector<std::pair<std::uint64_t, std::uint32_t>> pairs;  // (cell key, triangle)
    pairs.reserve(entryCount);
    Cell first{}, last{};
    for (std::size_t f = 0; f < mFaces.size(); ++f) {
        boxCells(f, first, last);
        for (std::int64_t x = first[0]; x <= last[0]; ++x)
            for (std::int64_t y = first[1]; y <= last[1]; ++y)
                for (std::int64_t z = first[2]; z <= last[2]; ++z)
                    pairs.emplace_back(keyOf(x, y, z), static_cast<std::uint32_t>(f));
    }
    std::sort(pairs.begin(), pairs.end());
    mCellTriangles.reserve(pairs.size());
    for (std::size_t k = 0; k < pairs.size(); ++k) {
        if (k == 0 || pairs[k].first != pairs[k - 1].first) {
            mCellKeys.push_back(pairs[k].first);
            mCellStart.push_back(k);
        }
        mCellTriangles.push_back(pairs[k].second);
    }
    mCellStart.push_back(pairs.size());
    mStamp.assign(mFaces.size(), 0);
}

std::int64_t NearestTriangleGrid::cellAlong(std::size_t axis, double coordinate) const {
    const double index = std::floor((coordinate - mOrigin[axis]) / mCellSizeM);
    if (!(index > 0)) return 0;  // also NaN
    return std::min(static_cast<std::int64_t>(std::min(index, 9e18)), mCells[axis] - 1);
}

std::uint64_t NearestTriangleGrid::keyOf(std::int64_t x, std::int64_t y, std::int64_t z) const {
    return static_cast<std::uint64_t>((x * mCells[1] + y) * mCells[2] + z);
}

double NearestTriangleGrid::squaredDistanceToCell(std::int64_t x, std::int64_t y, std::int64_t z,
                                                  const Eigen::Vector3d& p) const {
    const std::int64_t index[3] = {x, y, z};
    double d2 = 0;
    for (std::size_t axis = 0; axis < 3; ++axis) {
        // The last cell along an axis also holds what rounding put just past the bounds.
        const double low = mOrigin[axis] + static_cast<double>(index[axis]) * mCellSizeM;
        const double high = index[axis] + 1 == mCells[axis]
                                ? std::numeric_limits<double>::infinity()
                                : low + mCellSizeM;
        const double gap = p[axis] < low ? low - p[axis] : p[axis] > high ? p[axis] - high : 0;
        d2 += gap * gap;
    }
    return d2;
}

void NearestTriangleGrid::scanColumn(std::int64_t x, std::int64_t y, std::int64_t zFirst,
                                     std::int64_t zLast, const Eigen::Vector3d& p,
                                     double& best2) {
    const std::uint64_t lastKey = keyOf(x, y, zLast);
    auto cell = std::lower_bound(mCellKeys.begin(), mCellKeys.end(), keyOf(x, y, zFirst));
    for (; cell != mCellKeys.end() && *cell <= lastKey; ++cell) {
        const std::int64_t z =
            zFirst + static_cast<std::int64_t>(*cell - keyOf(x, y, zFirst));
        if (squaredDistanceToCell(x, y, z, p) >= best2) continue;
        const auto c = static_cast<std::size_t>(cell - mCellKeys.begin());
        for (std::uint64_t k = mCellStart[c]; k < mCellStart[c + 1]; ++k) {
            const std::uint32_t f = mCellTriangles[k];
            if (mStamp[f] == mQuery) continue;
            mStamp[f] = mQuery;
            const auto& face = mFaces[f];
            const Eigen::Vector3d nearest =
                closestPointOnTriangle(p, toVector(mVertices[face[0]]),
                                       toVector(mVertices[face[1]]), toVector(mVertices[face[2]]));
            best2 = std::min(best2, (nearest - p).squaredNorm());
        }
    }
}

void NearestTriangleGrid::scanShell(const Cell& centre, std::int64_t ring,
                                    const Eigen::Vector3d& p, double& best2) {
    const auto firstOf = [&](std::size_t axis) {
        return std::max<std::int64_t>(0, centre[axis] - ring);
    };
    const auto lastOf = [&](std::size_t axis) {
        return std::min<std::int64_t>(mCells[axis] - 1, centre[axis] + ring);
    };
    for (std::int64_t x = firstOf(0); x <= lastOf(0); ++x)
        for (std::int64_t y = firstOf(1); y <= lastOf(1); ++y) {
            const bool isRim = x == centre[0] - ring || x == centre[0] + ring ||
                               y == centre[1] - ring || y == centre[1] + ring;
            if (isRim) {
                scanColumn(x, y, firstOf(2), lastOf(2), p, best2);
                continue;
            }
            // Inside the rim only the shell's two caps are new.
            if (centre[2] - ring >= 0)
                scanColumn(x, y, centre[2] - ring, centre[2] - ring, p, best2);
            if (centre[2] + ring < mCells[2])
                scanColumn(x, y, centre[2] + ring, centre[2] + ring, p, best2);
        }
}

double NearestTriangleGrid::distanceTo(const Eigen::Vector3d& p) {
    if (++mQuery == 0) {  // the stamps wrapped: start them afresh
        std::fill(mStamp.begin(), mStamp.end(), 0);
        mQuery = 1;
    }
    Cell centre{};
    for (std::size_t axis = 0; axis < 3; ++axis) centre[axis] = cellAlong(axis, p[axis]);
    double best2 = std::numeric_limits<double>::infinity();
    for (std::int64_t ring = 0;; ++ring) {
        scanShell(centre, ring, p, best2);
        // Every cell not visited yet lies beyond one of the faces of the visited block, so no
        // triangle nearer than the nearest such face is left.
        double bound = std::numeric_limits<double>::infinity();
        bool isAnyLeft = false;
        for (std::size_t axis = 0; axis < 3; ++axis) {
            if (centre[axis] - ring > 0) {
                isAnyLeft = true;
                bound = std::min(bound, p[axis] - (mOrigin[axis] +
                                                   static_cast<double>(centre[axis] - ring) *
                                                       mCellSizeM));
            }
            if (centre[axis] + ring + 1 < mCells[axis]) {
                isAnyLeft = true;
                bound = std::min(bound, mOrigin[axis] +
                                            static_cast<double>(centre[axis] + ring + 1) *
                                                mCellSizeM -
                                            p[axis]);
            }
        }
        if (!isAnyLeft) break;
        bound = std::max(bound, 0.0);
        if (best2 <= bound * bound) break;
    }
    return std::sqrt(best2);
}

std::uint64_t NearestTriangleGrid::heldBytes() const {
    return mVertices.capacity() * sizeof(mVertices[0]) + mFaces.capacity() * sizeof(mFaces[0]) +
           mCellKeys.capacity() * sizeof(std::uint64_t) +
           mCellStart.capacity() * sizeof(std::uint64_t) +
           mCellTriangles.capacity() * sizeof(std::uint32_t) +
           mStamp.capacity() * sizeof(std::uint32_t);
}

} // namespace rf
