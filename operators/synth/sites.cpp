/// @file
/// @brief The built-in sites: the temple and its ruin.
#include "operators/synth/sites.h"

#include <algorithm>
#include <array>
#include <utility>

namespace rf::synth {

using Eigen::Vector3d;

namespace {

constexpr double kStylobateZ = 1.5;

struct ColumnChange {
    double x, y;
    double topZ; // 0: the column is gone
};

// Chosen by hand to be irregular: a gap in the north colonnade as on the real north side, single
// losses elsewhere, and broken shafts on every side.
constexpr std::array<ColumnChange, 16> kColumnChanges{{
    {-10, 7, 0},     {-8, 7, 0},     {2, 7, 0},      {4, 7, 0},      {6, 7, 0},
    {10, -7, 0},     {16, -1, 0},    {-16, -5, 0},   {-16, -3, 6.0}, {-16, 5, 4.2},
    {16, 3, 3.1},    {-6, -7, 7.0},  {12, 7, 5.5},   {-14, 7, 2.6},  {14, -7, 8.3},
    {0, -7, 4.9},
}};

struct Footprint {
    double minX, minY, maxX, maxY, height;
};

// Rubble, besides the temple's own block.
constexpr std::array<Footprint, 8> kGroundBlocks{{
    {-5.5, 10.2, -4.0, 11.0, 0.8},
    {7.0, 10.5, 9.5, 11.3, 0.6},
    {19.0, -4.5, 20.2, -3.3, 1.0},
    {19.5, 5.0, 20.3, 7.5, 0.5},
    {3.0, -11.8, 4.2, -10.6, 1.4},
    {-20.8, 1.5, -19.6, 2.7, 0.9},
    {11.0, -10.8, 13.5, -9.8, 0.7},
    {-9, -11.5, -8.2, -10.7, 0.5},
}};

void addGroundBlock(std::vector<Box>& boxes, const Footprint& f) {
    boxes.push_back({Vector3d(f.minX, f.minY, 0), Vector3d(f.maxX, f.maxY, f.height)});
}

} // namespace

std::string_view siteNames() { return "temple, ruins"; }

bool isSite(std::string_view name) { return name == "temple" || name == "ruins"; }

std::optional<Scene> makeSite(std::string_view name) {
    if (!isSite(name)) return std::nullopt;
    return name == "temple" ? Scene::makeDefault() : makeRuins();
}

Scene makeRuins() {
    const Scene temple = Scene::makeDefault();
    // The temple's steps and its block (below the stylobate); the cella walls are replaced.
    std::vector<Box> boxes;
    for (const Box& b : temple.boxes())
        if (b.min.z() < kStylobateZ) boxes.push_back(b);
    std::vector<Cylinder> cylinders;
    for (Cylinder c : temple.cylinders()) {
        const auto change = std::find_if(kColumnChanges.begin(), kColumnChanges.end(),
                                         [&](const ColumnChange& k) {
                                             return k.x == c.centreX && k.y == c.centreY;
                                         });
        if (change != kColumnChanges.end()) c.zMax = change->topZ;
        if (c.zMax > 0) cylinders.push_back(c);
    }
    // The cella's walls in pieces (gaps between them: solids touch only across horizontal faces).
    boxes.push_back({Vector3d(-11, -4.6, kStylobateZ), Vector3d(-3, -4.0, 7.5)});
    boxes.push_back({Vector3d(-1, -4.6, kStylobateZ), Vector3d(6, -4.0, 5.0)});
    boxes.push_back({Vector3d(8, -4.6, kStylobateZ), Vector3d(11, -4.0, 3.0)});
    boxes.push_back({Vector3d(-11, 4.0, kStylobateZ), Vector3d(2, 4.6, 6.0)});
    boxes.push_back({Vector3d(5, 4.0, kStylobateZ), Vector3d(11, 4.6, 7.5)});
    boxes.push_back({Vector3d(-11.6, -3.0, kStylobateZ), Vector3d(-11.0, 1.0, 4.0)});
    for (const Footprint& f : kGroundBlocks) addGroundBlock(boxes, f);
    addGroundBlock(boxes, {-31, 17, -25, 21, 5.0}); // the neighbouring building
    return Scene(std::move(boxes), std::move(cylinders));
}

} // namespace rf::synth
