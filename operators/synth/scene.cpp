/// @file
/// @brief Ray casting and exact surface distance for the synthetic scene.
#include "operators/synth/scene.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace rf::synth {
namespace {

using Eigen::Vector3d;

constexpr double kInf = std::numeric_limits<double>::infinity();

// A column is 1.6 m across: 2 m cells put it in at most 4 of them.
constexpr double kGridCellM = 2.0;
constexpr int kMaxCellsPerAxis = 512;
constexpr int kMaxCellsPerGridSolid = 9;

// Far below float32 resolution at scene scale, far above double rounding.
constexpr double kProbeM = 1e-7;

struct Footprint {
    double minX, minY, maxX, maxY;
};

Footprint footprintOf(const Box& box) {
    return {box.min.x(), box.min.y(), box.max.x(), box.max.y()};
}

Footprint footprintOf(const Cylinder& c) {
    return {c.centreX - c.radiusM, c.centreY - c.radiusM, c.centreX + c.radiusM,
            c.centreY + c.radiusM};
}

bool contains(const Footprint& outer, const Footprint& inner) {
    return outer.minX <= inner.minX && outer.minY <= inner.minY && inner.maxX <= outer.maxX &&
           inner.maxY <= outer.maxY;
}

double overlap(double aMin, double aMax, double bMin, double bMax) {
    return std::min(aMax, bMax) - std::max(aMin, bMin);
}

bool contains(const Box& box, const Vector3d& p) {
    return (box.min.array() <= p.array()).all() && (p.array() <= box.max.array()).all();
}

bool contains(const Cylinder& c, const Vector3d& p) {
    const double dx = p.x() - c.centreX, dy = p.y() - c.centreY;
    return p.z() >= c.zMin && p.z() <= c.zMax && dx * dx + dy * dy <= c.radiusM * c.radiusM;
}

double distanceFromOutside(const Box& box, const Vector3d& p) {
    return (box.min - p).cwiseMax(p - box.max).cwiseMax(0.0).norm();
}

double distanceFromOutside(const Cylinder& c, const Vector3d& p) {
    const double radial =
        std::max(std::hypot(p.x() - c.centreX, p.y() - c.centreY) - c.radiusM, 0.0);
    const double vertical = std::max({c.zMin - p.z(), p.z() - c.zMax, 0.0});
    return std::hypot(radial, vertical);
}

// Slab method. The entering axis is -1 when the origin is already inside every slab.
bool clipToBox(const Box& box, const Ray& ray, double& tEnter, double& tExit, int& enterAxis) {
    tEnter = -kInf;
    tExit = kInf;
    enterAxis = -1;
    for (int a = 0; a < 3; ++a) {
        const double o = ray.origin[a], d = ray.direction[a];
        if (d == 0) {
            if (o < box.min[a] || o > box.max[a]) return false;
            continue;
        }
        double t0 = (box.min[a] - o) / d, t1 = (box.max[a] - o) / d;
        if (t0 > t1) std::swap(t0, t1);
        if (t0 > tEnter) {
            tEnter = t0;
            enterAxis = a;
        }
        tExit = std::min(tExit, t1);
    }
    return tEnter <= tExit;
}

void offerHit(double t, const Vector3d& normal, Hit& best, bool& found) {
    if (t > best.distanceM) return;
    best.distanceM = t;
    best.normal = normal;
    found = true;
}

void intersectBox(const Box& box, const Ray& ray, Hit& best, bool& found) {
    double tEnter, tExit;
    int axis;
    if (!clipToBox(box, ray, tEnter, tExit, axis) || axis < 0 || tEnter < 0) return;
    Vector3d normal = Vector3d::Zero();
    normal[axis] = ray.direction[axis] > 0 ? -1.0 : 1.0;
    offerHit(tEnter, normal, best, found);
}

void intersectCylinder(const Cylinder& c, const Ray& ray, Hit& best, bool& found) {
    const double ox = ray.origin.x() - c.centreX, oy = ray.origin.y() - c.centreY;
    const double oz = ray.origin.z();
    const Vector3d& d = ray.direction;
    const double a = d.x() * d.x() + d.y() * d.y();
    const double b = ox * d.x() + oy * d.y();
    const double outside = ox * ox + oy * oy - c.radiusM * c.radiusM;
    // Only an approach from outside the side enters it; c/q is the stable form of the near root.
    if (a > 0 && outside >= 0 && b < 0) {
        const double disc = b * b - a * outside;
        if (disc >= 0) {
            const double t = outside / (-b + std::sqrt(disc));
            const double z = oz + t * d.z();
            if (z >= c.zMin && z <= c.zMax) {
                offerHit(t, Vector3d((ox + t * d.x()) / c.radiusM, (oy + t * d.y()) / c.radiusM, 0),
                         best, found);
            }
        }
    }
    if (d.z() != 0) {
        const double zCap = d.z() < 0 ? c.zMax : c.zMin;
        const double t = (zCap - oz) / d.z();
        const double x = ox + t * d.x(), y = oy + t * d.y();
        if (t >= 0 && x * x + y * y <= c.radiusM * c.radiusM)
            offerHit(t, Vector3d(0, 0, d.z() < 0 ? 1.0 : -1.0), best, found);
    }
}

int cellIndex(double v, double gridMin, double cellSizeM, int cells) {
    return std::clamp(static_cast<int>(std::floor((v - gridMin) / cellSizeM)), 0, cells - 1);
}

std::size_t flatCell(int x, int y, int cellsX) {
    return static_cast<std::size_t>(y) * static_cast<std::size_t>(cellsX) +
           static_cast<std::size_t>(x);
}

std::string describe(const Vector3d& v) {
    return "(" + std::to_string(v.x()) + ", " + std::to_string(v.y()) + ", " +
           std::to_string(v.z()) + ")";
}

} // namespace

Scene::Scene(std::vector<Box> boxes, std::vector<Cylinder> cylinders)
    : mBoxes(std::move(boxes)), mCylinders(std::move(cylinders)) {
    validateLayout();
    bool first = true;
    auto extend = [&](const Vector3d& lo, const Vector3d& hi) {
        mBounds.min = first ? lo : Vector3d(mBounds.min.cwiseMin(lo));
        mBounds.max = first ? hi : Vector3d(mBounds.max.cwiseMax(hi));
        first = false;
    };
    for (const Box& b : mBoxes) extend(b.min, b.max);
    for (const Cylinder& c : mCylinders) {
        const Footprint f = footprintOf(c);
        extend(Vector3d(f.minX, f.minY, c.zMin), Vector3d(f.maxX, f.maxY, c.zMax));
    }
    buildGrid();
}

void Scene::validateLayout() const {
    for (std::size_t i = 0; i < mBoxes.size(); ++i) {
        const Box& b = mBoxes[i];
        if (!b.min.allFinite() || !b.max.allFinite() || !(b.min.array() < b.max.array()).all() ||
            b.min.z() < 0) {
            throw std::invalid_argument("box " + std::to_string(i) + ": min " + describe(b.min) +
                                        " max " + describe(b.max) +
                                        " must be finite with min < max and min z >= 0");
        }
    }
    for (std::size_t i = 0; i < mCylinders.size(); ++i) {
        const Cylinder& c = mCylinders[i];
        if (!std::isfinite(c.centreX) || !std::isfinite(c.centreY) || !std::isfinite(c.radiusM) ||
            !std::isfinite(c.zMax) || !(c.radiusM > 0) || !(c.zMin >= 0) || !(c.zMin < c.zMax)) {
            throw std::invalid_argument("cylinder " + std::to_string(i) +
                                        ": needs a finite radius > 0 and 0 <= zMin < zMax");
        }
    }
    auto fail = [](const std::string& a, const std::string& b, const char* problem) {
        throw std::invalid_argument(a + " and " + b + " " + problem +
                                    " (solids may touch only across a horizontal plane, one "
                                    "contact face within the other)");
    };
    auto boxName = [](std::size_t i) { return "box " + std::to_string(i); };
    auto cylName = [](std::size_t i) { return "cylinder " + std::to_string(i); };
    for (std::size_t i = 0; i < mBoxes.size(); ++i) {
        for (std::size_t j = i + 1; j < mBoxes.size(); ++j) {
            const Box &a = mBoxes[i], &b = mBoxes[j];
            const double ox = overlap(a.min.x(), a.max.x(), b.min.x(), b.max.x());
            const double oy = overlap(a.min.y(), a.max.y(), b.min.y(), b.max.y());
            const double oz = overlap(a.min.z(), a.max.z(), b.min.z(), b.max.z());
            if (ox > 0 && oy > 0 && oz > 0) fail(boxName(i), boxName(j), "share interior points");
            const bool touch = ox >= 0 && oy >= 0 && oz >= 0;
            const bool nested = contains(footprintOf(a), footprintOf(b)) ||
                                contains(footprintOf(b), footprintOf(a));
            if (touch && !(oz == 0 && nested)) fail(boxName(i), boxName(j), "touch");
        }
        for (std::size_t j = 0; j < mCylinders.size(); ++j) {
            const Box& a = mBoxes[i];
            const Cylinder& c = mCylinders[j];
            const double oz = overlap(a.min.z(), a.max.z(), c.zMin, c.zMax);
            const double nx = std::clamp(c.centreX, a.min.x(), a.max.x());
            const double ny = std::clamp(c.centreY, a.min.y(), a.max.y());
            const double gap = std::hypot(c.centreX - nx, c.centreY - ny);
            if (oz > 0 && gap < c.radiusM) fail(boxName(i), cylName(j), "share interior points");
            const double farX =
                std::max(std::abs(c.centreX - a.min.x()), std::abs(c.centreX - a.max.x()));
            const double farY =
                std::max(std::abs(c.centreY - a.min.y()), std::abs(c.centreY - a.max.y()));
            const bool nested =
                contains(footprintOf(a), footprintOf(c)) || std::hypot(farX, farY) <= c.radiusM;
            if (oz >= 0 && gap <= c.radiusM && !(oz == 0 && nested))
                fail(boxName(i), cylName(j), "touch");
        }
    }
    for (std::size_t i = 0; i < mCylinders.size(); ++i) {
        for (std::size_t j = i + 1; j < mCylinders.size(); ++j) {
            const Cylinder &a = mCylinders[i], &b = mCylinders[j];
            const double oz = overlap(a.zMin, a.zMax, b.zMin, b.zMax);
            const double apart = std::hypot(a.centreX - b.centreX, a.centreY - b.centreY);
            if (oz > 0 && apart < a.radiusM + b.radiusM)
                fail(cylName(i), cylName(j), "share interior points");
            const bool nested =
                apart + std::min(a.radiusM, b.radiusM) <= std::max(a.radiusM, b.radiusM);
            if (oz >= 0 && apart <= a.radiusM + b.radiusM && !(oz == 0 && nested))
                fail(cylName(i), cylName(j), "touch");
        }
    }
}

void Scene::buildGrid() {
    if (mBoxes.empty() && mCylinders.empty()) return;
    const double extentX = mBounds.max.x() - mBounds.min.x();
    const double extentY = mBounds.max.y() - mBounds.min.y();
    mCellSizeM = std::max(kGridCellM, std::max(extentX, extentY) / kMaxCellsPerAxis);
    mGridMinX = mBounds.min.x();
    mGridMinY = mBounds.min.y();
    mCellsX = std::max(1, static_cast<int>(std::ceil(extentX / mCellSizeM)));
    mCellsY = std::max(1, static_cast<int>(std::ceil(extentY / mCellSizeM)));

    std::vector<std::pair<SolidCode, Footprint>> solids;
    for (std::size_t i = 0; i < mBoxes.size(); ++i)
        solids.emplace_back(static_cast<SolidCode>(2 * i), footprintOf(mBoxes[i]));
    for (std::size_t i = 0; i < mCylinders.size(); ++i)
        solids.emplace_back(static_cast<SolidCode>(2 * i + 1), footprintOf(mCylinders[i]));

    // Two passes over the solids: count per cell, then fill the compressed rows.
    const auto cellCount = static_cast<std::size_t>(mCellsX) * static_cast<std::size_t>(mCellsY);
    mCellStart.assign(cellCount + 1, 0);
    std::vector<std::uint32_t> fill;
    for (int pass = 0; pass < 2; ++pass) {
        for (const auto& [code, f] : solids) {
            const int x0 = cellIndex(f.minX, mGridMinX, mCellSizeM, mCellsX);
            const int x1 = cellIndex(f.maxX, mGridMinX, mCellSizeM, mCellsX);
            const int y0 = cellIndex(f.minY, mGridMinY, mCellSizeM, mCellsY);
            const int y1 = cellIndex(f.maxY, mGridMinY, mCellSizeM, mCellsY);
            if ((x1 - x0 + 1) * (y1 - y0 + 1) > kMaxCellsPerGridSolid) {
                if (pass == 0) mLargeSolids.push_back(code);
                continue;
            }
            for (int y = y0; y <= y1; ++y) {
                for (int x = x0; x <= x1; ++x) {
                    const std::size_t cell = flatCell(x, y, mCellsX);
                    if (pass == 0)
                        ++mCellStart[cell + 1];
                    else
                        mCellSolids[fill[cell]++] = code;
                }
            }
        }
        if (pass == 0) {
            for (std::size_t c = 0; c < cellCount; ++c) mCellStart[c + 1] += mCellStart[c];
            mCellSolids.resize(mCellStart[cellCount]);
            fill.assign(mCellStart.begin(), mCellStart.end() - 1);
        }
    }
}

Scene Scene::makeDefault() {
    std::vector<Box> boxes;
    std::vector<Cylinder> cylinders;
    for (int step = 0; step < 3; ++step) {
        const double halfX = 18.0 - 0.5 * step, halfY = 9.0 - 0.5 * step;
        boxes.push_back(
            {Vector3d(-halfX, -halfY, 0.5 * step), Vector3d(halfX, halfY, 0.5 * (step + 1))});
    }
    constexpr double kStylobateZ = 1.5, kColumnTopZ = 9.5, kColumnRadiusM = 0.8;
    auto column = [&](double x, double y) {
        cylinders.push_back({x, y, kColumnRadiusM, kStylobateZ, kColumnTopZ});
    };
    for (int k = 0; k < 8; ++k) {
        column(-16.0, -7.0 + 2.0 * k);
        column(16.0, -7.0 + 2.0 * k);
    }
    for (int k = 1; k < 16; ++k) {
        column(-16.0 + 2.0 * k, -7.0);
        column(-16.0 + 2.0 * k, 7.0);
    }
    boxes.push_back({Vector3d(-11, -4.6, kStylobateZ), Vector3d(11, -4.0, 7.5)});
    boxes.push_back({Vector3d(-11, 4.0, kStylobateZ), Vector3d(11, 4.6, 7.5)});
    boxes.push_back({Vector3d(-13, -15, 0), Vector3d(-11, -13.5, 1.2)});
    return Scene(std::move(boxes), std::move(cylinders));
}

void Scene::intersectSolid(SolidCode code, const Ray& ray, Hit& best, bool& found) const {
    if (code % 2 == 0)
        intersectBox(mBoxes[code / 2], ray, best, found);
    else
        intersectCylinder(mCylinders[code / 2], ray, best, found);
}

// Amanatides & Woo traversal in xy; a cell's solids are all tested before moving on, and the walk
// stops once the best hit lies before the next cell (solids spanning cells may be tested twice).
void Scene::intersectGrid(const Ray& ray, Hit& best, bool& found) const {
    double tEnter, tExit;
    int axis;
    if (!clipToBox(mBounds, ray, tEnter, tExit, axis)) return;
    tEnter = std::max(tEnter, 0.0);
    if (tEnter > std::min(tExit, best.distanceM)) return;
    const Vector3d& o = ray.origin;
    const Vector3d& d = ray.direction;
    int ix = cellIndex(o.x() + tEnter * d.x(), mGridMinX, mCellSizeM, mCellsX);
    int iy = cellIndex(o.y() + tEnter * d.y(), mGridMinY, mCellSizeM, mCellsY);
    const int stepX = d.x() > 0 ? 1 : -1, stepY = d.y() > 0 ? 1 : -1;
    const double deltaX = d.x() != 0 ? mCellSizeM / std::abs(d.x()) : kInf;
    const double deltaY = d.y() != 0 ? mCellSizeM / std::abs(d.y()) : kInf;
    double nextX =
        d.x() != 0 ? (mGridMinX + (ix + (d.x() > 0)) * mCellSizeM - o.x()) / d.x() : kInf;
    double nextY =
        d.y() != 0 ? (mGridMinY + (iy + (d.y() > 0)) * mCellSizeM - o.y()) / d.y() : kInf;
    while (true) {
        const std::size_t cell = flatCell(ix, iy, mCellsX);
        for (std::uint32_t k = mCellStart[cell]; k < mCellStart[cell + 1]; ++k)
            intersectSolid(mCellSolids[k], ray, best, found);
        if (std::min(nextX, nextY) >= std::min(tExit, best.distanceM)) return;
        if (nextX < nextY) {
            ix += stepX;
            nextX += deltaX;
            if (ix < 0 || ix >= mCellsX) return;
        } else {
            iy += stepY;
            nextY += deltaY;
            if (iy < 0 || iy >= mCellsY) return;
        }
    }
}

std::optional<Hit> Scene::intersect(const Ray& ray, double maxRangeM) const {
    Hit best;
    best.distanceM = maxRangeM;
    bool found = false;
    if (ray.direction.z() < 0 && ray.origin.z() >= 0)
        offerHit(-ray.origin.z() / ray.direction.z(), Vector3d(0, 0, 1), best, found);
    if (mCellsX > 0) {
        for (SolidCode code : mLargeSolids) intersectSolid(code, ray, best, found);
        intersectGrid(ray, best, found);
    }
    if (!found) return std::nullopt;
    best.point = ray.origin + best.distanceM * ray.direction;
    return best;
}

bool Scene::isInsideSolid(const Vector3d& p) const {
    if (p.z() <= 0) return true;
    if (mCellsX == 0 || !contains(mBounds, p)) return false;
    auto inside = [&](SolidCode code) {
        return code % 2 == 0 ? contains(mBoxes[code / 2], p) : contains(mCylinders[code / 2], p);
    };
    if (std::any_of(mLargeSolids.begin(), mLargeSolids.end(), inside)) return true;
    const std::size_t cell =
        flatCell(cellIndex(p.x(), mGridMinX, mCellSizeM, mCellsX),
                 cellIndex(p.y(), mGridMinY, mCellSizeM, mCellsY), mCellsX);
    return std::any_of(mCellSolids.begin() + mCellStart[cell],
                       mCellSolids.begin() + mCellStart[cell + 1], inside);
}

double Scene::distanceToSurface(const Vector3d& p) const {
    if (!isInsideSolid(p)) {
        // The nearest point of a union of solids seen from outside is on its boundary.
        double best = p.z();
        for (const Box& b : mBoxes) best = std::min(best, distanceFromOutside(b, p));
        for (const Cylinder& c : mCylinders) best = std::min(best, distanceFromOutside(c, p));
        return best;
    }
    return distanceToFreeSpace(p);
}

// The nearest free-space point q* of an inside point is, by the layout rules, the foot of p on a
// face, or the nearest point of an edge or cap rim of some solid (contact outlines are the edges
// of the smaller solid). So q* is among those candidates; a candidate counts if free space lies
// just beyond it, away from p.
double Scene::distanceToFreeSpace(const Vector3d& p) const {
    // p on the surface: the exterior near any surface point of this geometry contains one of
    // these 26 directions.
    for (int dz = -1; dz <= 1; ++dz) {
        for (int dy = -1; dy <= 1; ++dy) {
            for (int dx = -1; dx <= 1; ++dx) {
                if (dx == 0 && dy == 0 && dz == 0) continue;
                const Vector3d probe = p + kProbeM * Vector3d(dx, dy, dz).normalized();
                if (!isInsideSolid(probe)) return 0.0;
            }
        }
    }
    double best = kInf;
    auto offer = [&](const Vector3d& q) {
        const Vector3d toQ = q - p;
        const double dist = toQ.norm();
        if (dist == 0 || dist >= best) return;
        if (!isInsideSolid(q + (kProbeM / dist) * toQ)) best = dist;
    };
    auto offerBox = [&](const Box& b) {
        for (int a = 0; a < 3; ++a) {
            const int u = (a + 1) % 3, v = (a + 2) % 3;
            const bool overFace =
                p[u] >= b.min[u] && p[u] <= b.max[u] && p[v] >= b.min[v] && p[v] <= b.max[v];
            for (const double side : {b.min[a], b.max[a]}) {
                if (overFace) {
                    Vector3d q = p;
                    q[a] = side;
                    offer(q);
                }
            }
            for (const double su : {b.min[u], b.max[u]}) {
                for (const double sv : {b.min[v], b.max[v]}) {
                    Vector3d q;
                    q[a] = std::clamp(p[a], b.min[a], b.max[a]);
                    q[u] = su;
                    q[v] = sv;
                    offer(q);
                }
            }
        }
    };
    auto offerCylinder = [&](const Cylinder& c) {
        const double rx = p.x() - c.centreX, ry = p.y() - c.centreY;
        const double r = std::hypot(rx, ry);
        const double ux = r > 0 ? rx / r : 1.0, uy = r > 0 ? ry / r : 0.0;
        const double rimX = c.centreX + c.radiusM * ux, rimY = c.centreY + c.radiusM * uy;
        if (p.z() >= c.zMin && p.z() <= c.zMax) offer(Vector3d(rimX, rimY, p.z()));
        for (const double z : {c.zMin, c.zMax}) {
            if (r <= c.radiusM) offer(Vector3d(p.x(), p.y(), z));
            offer(Vector3d(rimX, rimY, z));
        }
    };
    offer(Vector3d(p.x(), p.y(), 0));
    // Solids containing p first, so the bound `best` prunes the rest.
    for (int pass = 0; pass < 2; ++pass) {
        auto wanted = [&](double outsideM) {
            return pass == 0 ? outsideM == 0 : outsideM > 0 && outsideM < best;
        };
        for (const Box& b : mBoxes)
            if (wanted(distanceFromOutside(b, p))) offerBox(b);
        for (const Cylinder& c : mCylinders)
            if (wanted(distanceFromOutside(c, p))) offerCylinder(c);
    }
    return best;
}

} // namespace rf::synth
