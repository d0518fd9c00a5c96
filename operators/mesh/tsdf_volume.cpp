#include "operators/mesh/tsdf_volume.h"

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>

namespace rf {

bool LatticeBox::contains(const LatticeIndex& index) const
{
    for (int axis = 0; axis < 3; ++axis) {
        if (index[axis] < lo[axis] || index[axis] > hi[axis]) {
            return false;
        }
    }
    return true;
}

bool LatticeBox::isEmpty() const
{
    return hi[0] < lo[0] || hi[1] < lo[1] || hi[2] < lo[2];
}

struct TsdfVolume::Grids {
    openvdb::FloatGrid::Ptr tsdf = openvdb::FloatGrid::create(0.0f);
    openvdb::FloatGrid::Ptr weight = openvdb::FloatGrid::create(0.0f);
    // Accessors cache the last visited leaf; integrate() walks neighbouring cells, so nearly
    // every lookup hits the cache. They are used by const queries too, hence one volume per task.
    openvdb::FloatGrid::Accessor tsdfAccess = tsdf->getAccessor();
    openvdb::FloatGrid::Accessor weightAccess = weight->getAccessor();
    std::uint64_t touched = 0;
};

namespace {

void initializeOpenVdbOnce()
{
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

void validate(const TsdfSettings& settings)
{
    if (!std::isfinite(settings.resolution) || !(settings.resolution > 0.0)) {
        throw std::invalid_argument("tsdf: resolution " + std::to_string(settings.resolution) +
                                    " m is invalid: valid is a finite value > 0");
    }
    if (!std::isfinite(settings.truncation) || !(settings.truncation >= settings.resolution)) {
        throw std::invalid_argument("tsdf: truncation " + std::to_string(settings.truncation) +
                                    " m is invalid: valid is a finite value >= resolution (" +
                                    std::to_string(settings.resolution) + " m)");
    }
}

// Beyond this the int32 lattice (and the double cell arithmetic) would lose exactness.
constexpr double kLatticeLimit = 1073741824.0;  // 2^30

} // namespace

TsdfVolume::TsdfVolume(const TsdfSettings& settings, const LatticeBox& region)
    : mSettings(settings), mRegion(region)
{
    validate(settings);
    initializeOpenVdbOnce();
    mGrids = std::make_unique<Grids>();
}

TsdfVolume::~TsdfVolume() = default;
TsdfVolume::TsdfVolume(TsdfVolume&&) noexcept = default;
TsdfVolume& TsdfVolume::operator=(TsdfVolume&&) noexcept = default;

void TsdfVolume::integrate(const std::array<float, 3>& p, const std::array<double, 3>& origin,
                           float weight, const std::array<double, 3>* normal)
{
    if (!std::isfinite(weight) || !(weight > 0.0f)) {
        throw std::invalid_argument("tsdf: point weight " + std::to_string(weight) +
                                    " is invalid: valid is a finite value > 0");
    }
    std::array<double, 3> point{};
    std::array<double, 3> dir{};
    for (int axis = 0; axis < 3; ++axis) {
        point[axis] = static_cast<double>(p[axis]);
        if (!std::isfinite(point[axis]) || !std::isfinite(origin[axis])) {
            return;
        }
        dir[axis] = point[axis] - origin[axis];
    }
    const double depth = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
    if (!(depth > 0.0) || !std::isfinite(depth)) {
        return;
    }
    for (double& component : dir) {
        component /= depth;
    }

    const double r = mSettings.resolution;
    const double truncation = mSettings.truncation;
    // Lattice units shifted by one half: cell c (centred on sample c) is [c, c + 1) here, so
    // the cell holding a position is a floor, and the segment is u(t) = start + t·dir with
    // t ∈ [0, length] (dir is a unit vector in lattice units too).
    const double length = 2.0 * truncation / r;
    std::array<double, 3> start{};
    std::array<std::int64_t, 3> cell{};
    std::array<int, 3> step{};
    std::array<double, 3> tNext{};
    for (int axis = 0; axis < 3; ++axis) {
        start[axis] = (point[axis] - truncation * dir[axis]) / r + 0.5;
        const double end = start[axis] + length * dir[axis];
        if (!(std::fabs(start[axis]) < kLatticeLimit) || !(std::fabs(end) < kLatticeLimit)) {
            return;
        }
        cell[axis] = static_cast<std::int64_t>(std::floor(start[axis]));
        step[axis] = dir[axis] > 0.0 ? 1 : (dir[axis] < 0.0 ? -1 : 0);
    }
    // The crossing parameter of the next boundary is recomputed from `start` at each step rather
    // than accumulated, so every crossing carries one rounding, not a growing sum of them.
    const auto crossing = [&](int axis) {
        if (step[axis] == 0) {
            return std::numeric_limits<double>::infinity();
        }
        const std::int64_t boundary = step[axis] > 0 ? cell[axis] + 1 : cell[axis];
        return (static_cast<double>(boundary) - start[axis]) / dir[axis];
    };
    for (int axis = 0; axis < 3; ++axis) {
        tNext[axis] = crossing(axis);
    }

    Grids& grids = *mGrids;
    const double truncationFloor = -truncation;
    while (true) {
        const LatticeIndex index{static_cast<std::int32_t>(cell[0]), static_cast<std::int32_t>(cell[1]),
                                 static_cast<std::int32_t>(cell[2])};
        if (mRegion.contains(index)) {
            const double sdf =
                normal ? (static_cast<double>(index[0]) * r - point[0]) * (*normal)[0] +
                             (static_cast<double>(index[1]) * r - point[1]) * (*normal)[1] +
                             (static_cast<double>(index[2]) * r - point[2]) * (*normal)[2]
                       : depth - ((static_cast<double>(index[0]) * r - origin[0]) * dir[0] +
                                  (static_cast<double>(index[1]) * r - origin[1]) * dir[1] +
                                  (static_cast<double>(index[2]) * r - origin[2]) * dir[2]);
            if (sdf >= truncationFloor) {
                const openvdb::Coord coord(index[0], index[1], index[2]);
                float oldWeight = 0.0f;
                float oldTsdf = 0.0f;
                if (grids.weightAccess.probeValue(coord, oldWeight)) {
                    oldTsdf = grids.tsdfAccess.getValue(coord);
                } else {
                    oldWeight = 0.0f;
                    ++grids.touched;
                }
                const float clamped = static_cast<float>(std::min(sdf, truncation));
                const float newWeight = oldWeight + weight;
                const float newTsdf = (oldTsdf * oldWeight + clamped * weight) / newWeight;
                grids.tsdfAccess.setValue(coord, newTsdf);
                grids.weightAccess.setValue(coord, newWeight);
            }
        }
        int axis = 0;
        if (tNext[1] < tNext[axis]) {
            axis = 1;
        }
        if (tNext[2] < tNext[axis]) {
            axis = 2;
        }
        if (!(tNext[axis] <= length)) {
            break;
        }
        cell[axis] += step[axis];
        tNext[axis] = crossing(axis);
    }
}

std::size_t TsdfVolume::memoryBytes() const
{
    return static_cast<std::size_t>(mGrids->tsdf->memUsage() + mGrids->weight->memUsage());
}

std::uint64_t TsdfVolume::touchedSamples() const
{
    return mGrids->touched;
}

bool TsdfVolume::sample(const LatticeIndex& index, float& tsdf, float& weight) const
{
    const openvdb::Coord coord(index[0], index[1], index[2]);
    float storedWeight = 0.0f;
    if (!mGrids->weightAccess.probeValue(coord, storedWeight)) {
        return false;
    }
    weight = storedWeight;
    tsdf = mGrids->tsdfAccess.getValue(coord);
    return true;
}

void TsdfVolume::forEachTouched(const std::function<void(const LatticeIndex&)>& visit) const
{
    for (auto it = mGrids->weight->cbeginValueOn(); it; ++it) {
        const openvdb::Coord coord = it.getCoord();
        visit(LatticeIndex{coord.x(), coord.y(), coord.z()});
    }
}

const TsdfSettings& TsdfVolume::settings() const
{
    return mSettings;
}

const LatticeBox& TsdfVolume::region() const
{
    return mRegion;
}

} // namespace rf
