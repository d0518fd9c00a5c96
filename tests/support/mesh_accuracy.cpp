/// @file
/// @brief Vertex-to-surface distances and triangle-coverage counts for mesh accuracy reports.
#include "tests/support/mesh_accuracy.h"

#include "engine/errors.h"
#include "operators/formats/pfm_format.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

namespace rf {
namespace {

using Eigen::Vector3d;

// 21 bits per axis pack a cell into one 64-bit key.
constexpr std::int64_t kCellBias = std::int64_t{1} << 20;

Vector3d toVector(const std::array<float, 3>& v) { return {v[0], v[1], v[2]}; }

Vector3d closestOnSegment(const Vector3d& p, const Vector3d& a, const Vector3d& b) {
    const Vector3d ab = b - a;
    const double length2 = ab.squaredNorm();
    if (length2 <= 0) return a;
    return a + std::clamp((p - a).dot(ab) / length2, 0.0, 1.0) * ab;
}

bool insideBox(const synth::Box& box, const Vector3d& p) {
    return (box.min.array() <= p.array()).all() && (p.array() <= box.max.array()).all();
}

} // namespace

VertexAccuracyMeter::VertexAccuracyMeter(const synth::Scene& scene,
                                         const Eigen::Vector3d& translation)
    : mScene(scene), mTranslation(translation) {}

void VertexAccuracyMeter::addVertices(std::span<const std::array<float, 3>> vertices) {
    mDistances.reserve(mDistances.size() + vertices.size());
    for (const auto& v : vertices) {
        const double d = std::abs(mScene.distanceToSurface(toVector(v) - mTranslation));
        mDistances.push_back(static_cast<float>(d));
        mSum += d;
        mSumSquares += d * d;
        mMax = std::max(mMax, d);
    }
}

VertexAccuracy VertexAccuracyMeter::result() {
    VertexAccuracy r;
    r.vertices = mDistances.size();
    if (r.vertices == 0) return r;
    const double n = static_cast<double>(r.vertices);
    r.meanM = mSum / n;
    r.rmsM = std::sqrt(mSumSquares / n);
    r.maxM = mMax;
    // Integer nearest rank, so 0.95 · n never rounds the wrong way.
    const std::uint64_t rank = (95 * r.vertices + 99) / 100;
    const auto nth = mDistances.begin() + static_cast<std::ptrdiff_t>(rank - 1);
    std::nth_element(mDistances.begin(), nth, mDistances.end());
    r.p95M = *nth;
    return r;
}

Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
    const Vector3d ab = b - a, ac = c - a, ap = p - a;
    const double d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0 && d2 <= 0) return a;

    const Vector3d bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) return b;

    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + (d1 / (d1 - d3)) * ab;

    const Vector3d cp = p - c;
    const double d5 = ab.dot(cp), d6 = ac.dot(cp);
    if (d6 >= 0 && d5 <= d6) return c;

    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + (d2 / (d2 - d6)) * ac;

    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0)
        return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);

    const double sum = va + vb + vc;
    if (!(sum > 0)) {
        // A degenerate triangle has no interior (the barycentric areas vanish): its nearest
        // point is on an edge.
        Vector3d best = closestOnSegment(p, a, b);
        for (const Vector3d& q : {closestOnSegment(p, b, c), closestOnSegment(p, c, a)})
            if ((q - p).squaredNorm() < (best - p).squaredNorm()) best = q;
        return best;
    }
    return a + ab * (vb / sum) + ac * (vc / sum);
}

TriangleGrid::TriangleGrid(double radiusM, double cellSizeM, const Eigen::Vector3d& translation)
    : mRadiusM(radiusM), mCellSizeM(cellSizeM == 0 ? 2 * radiusM : cellSizeM),
      mTranslation(translation) {
    if (!(radiusM > 0) || !std::isfinite(radiusM))
        throw std::invalid_argument("completeness radius must be a finite number > 0, got " +
                                    std::to_string(radiusM));
    if (!(mCellSizeM >= radiusM) || !std::isfinite(mCellSizeM))
        throw std::invalid_argument("grid cell size must be >= the radius " +
                                    std::to_string(radiusM) + " (or 0 for twice it), got " +
                                    std::to_string(cellSizeM));
}

void TriangleGrid::addMesh(const PlyMesh& mesh, const std::string& source) {
    if (mFinished) throw std::logic_error(source + ": TriangleGrid::addMesh after finish()");
    for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
        const auto fail = [&](const std::string& what) {
            throw RuntimeError(source + ": face " + std::to_string(f) + ": " + what);
        };
        std::array<float, 9> tri{};
        Vector3d lo = Vector3d::Constant(std::numeric_limits<double>::infinity());
        Vector3d hi = -lo;
        for (int corner = 0; corner < 3; ++corner) {
            const std::uint32_t vertex = mesh.faces[f][static_cast<std::size_t>(corner)];
            if (vertex >= mesh.vertices.size())
                fail("names vertex " + std::to_string(vertex) + ", the mesh has " +
                     std::to_string(mesh.vertices.size()));
            const auto& v = mesh.vertices[vertex];
            const Vector3d p = toVector(v);
            if (!p.allFinite()) fail("a vertex is not finite");
            std::copy(v.begin(), v.end(), tri.begin() + 3 * corner);
            lo = lo.cwiseMin(p);
            hi = hi.cwiseMax(p);
        }
        std::array<std::int64_t, 3> first{}, last{};
        std::uint64_t cells = 1;
        for (int a = 0; a < 3; ++a) {
            const auto ia = static_cast<std::size_t>(a);
            first[ia] = static_cast<std::int64_t>(std::floor((lo[a] - mRadiusM) / mCellSizeM));
            last[ia] = static_cast<std::int64_t>(std::floor((hi[a] + mRadiusM) / mCellSizeM));
            if (first[ia] < -kCellBias || last[ia] >= kCellBias)
                fail("lies more than 2^20 grid cells (" + std::to_string(mCellSizeM) +
                     " m each) from the origin");
            cells *= static_cast<std::uint64_t>(last[ia] - first[ia] + 1);
        }
        if (cells > kMaxCellsPerTriangle)
            fail("touches " + std::to_string(cells) + " grid cells, more than " +
                 std::to_string(kMaxCellsPerTriangle) + " (is the mesh in metres?)");
        if (mTriangles.size() > std::numeric_limits<std::uint32_t>::max())
            fail("more than 2^32 triangles in the grid");
        const auto index = static_cast<std::uint32_t>(mTriangles.size());
        mTriangles.push_back(tri);
        for (std::int64_t x = first[0]; x <= last[0]; ++x)
            for (std::int64_t y = first[1]; y <= last[1]; ++y)
                for (std::int64_t z = first[2]; z <= last[2]; ++z)
                    mPending.emplace_back(static_cast<std::uint64_t>(x + kCellBias) << 42 |
                                              static_cast<std::uint64_t>(y + kCellBias) << 21 |
                                              static_cast<std::uint64_t>(z + kCellBias),
                                          index);
    }
}

void TriangleGrid::finish() {
    if (mFinished) throw std::logic_error("TriangleGrid::finish called twice");
    std::sort(mPending.begin(), mPending.end());
    mCellTriangles.reserve(mPending.size());
    for (std::size_t i = 0; i < mPending.size(); ++i) {
        if (i == 0 || mPending[i].first != mPending[i - 1].first) {
            mCellKeys.push_back(mPending[i].first);
            mCellStart.push_back(mCellTriangles.size());
        }
        mCellTriangles.push_back(mPending[i].second);
    }
    mCellStart.push_back(mCellTriangles.size());
    mPending = {};
    mFinished = true;
}

std::uint64_t TriangleGrid::cellKeyOf(const Eigen::Vector3d& meshPoint) const {
    std::uint64_t key = 0;
    for (int a = 0; a < 3; ++a) {
        const double cell = std::floor(meshPoint[a] / mCellSizeM);
        // Outside the keyed range no triangle can be near (addMesh refuses those).
        if (!(cell >= static_cast<double>(-kCellBias) && cell < static_cast<double>(kCellBias)))
            return ~std::uint64_t{0};
        key = key << 21 | static_cast<std::uint64_t>(static_cast<std::int64_t>(cell) + kCellBias);
    }
    return key;
}

bool TriangleGrid::covers(const Eigen::Vector3d& worldPoint) const {
    if (!mFinished) throw std::logic_error("TriangleGrid::covers before finish()");
    const Vector3d q = worldPoint + mTranslation;
    const std::uint64_t key = cellKeyOf(q);
    const auto it = std::lower_bound(mCellKeys.begin(), mCellKeys.end(), key);
    if (it == mCellKeys.end() || *it != key) return false;
    const auto cell = static_cast<std::size_t>(it - mCellKeys.begin());
    const double radius2 = mRadiusM * mRadiusM;
    for (std::uint64_t i = mCellStart[cell]; i < mCellStart[cell + 1]; ++i) {
        const auto& t = mTriangles[mCellTriangles[i]];
        const Vector3d a(t[0], t[1], t[2]), b(t[3], t[4], t[5]), c(t[6], t[7], t[8]);
        if ((closestPointOnTriangle(q, a, b, c) - q).squaredNorm() <= radius2) return true;
    }
    return false;
}

std::uint64_t TriangleGrid::heldBytes() const {
    return mTriangles.capacity() * sizeof(mTriangles[0]) +
           mPending.capacity() * sizeof(mPending[0]) +
           mCellKeys.capacity() * sizeof(std::uint64_t) +
           mCellStart.capacity() * sizeof(std::uint64_t) +
           mCellTriangles.capacity() * sizeof(std::uint32_t);
}

CompletenessMeter::CompletenessMeter(const TriangleGrid& grid, ReferenceFilter filter)
    : mGrid(grid), mFilter(std::move(filter)) {
    if (mFilter.stride == 0) throw std::invalid_argument("reference stride must be >= 1, got 0");
}

void CompletenessMeter::addPoint(const Eigen::Vector3d& worldPoint) {
    if (mFilter.box && !insideBox(*mFilter.box, worldPoint)) return;
    const bool kept = mAccepted % mFilter.stride == 0;
    ++mAccepted;
    if (!kept) return;
    ++mReference;
    if (mGrid.covers(worldPoint)) ++mCovered;
}

void CompletenessMeter::addReferenceScan(const std::filesystem::path& pfm, int bandRows) {
    if (bandRows < 1) throw std::invalid_argument("bandRows must be >= 1");
    const PfmReader reader(pfm);
    const std::int64_t width = reader.header().width, height = reader.header().height;
    std::vector<float> band(3 * static_cast<std::size_t>(width) *
                            static_cast<std::size_t>(bandRows));
    for (std::int64_t row = 0; row < height; row += bandRows) {
        const int rows = static_cast<int>(std::min<std::int64_t>(bandRows, height - row));
        reader.readRows(row, rows, band.data());
        const std::size_t pixels = static_cast<std::size_t>(width) * static_cast<std::size_t>(rows);
        for (std::size_t i = 0; i < pixels; ++i) {
            const Vector3d p(band[3 * i], band[3 * i + 1], band[3 * i + 2]);
            if (!p.allFinite() || (p.x() == 0 && p.y() == 0 && p.z() == 0)) continue;
            addPoint(p);
        }
    }
}

Completeness CompletenessMeter::result() const {
    Completeness c;
    c.referencePoints = mReference;
    c.covered = mCovered;
    c.fraction = mReference == 0 ? 0.0
                                 : static_cast<double>(mCovered) / static_cast<double>(mReference);
    c.radiusM = mGrid.radiusM();
    return c;
}

} // namespace rf
