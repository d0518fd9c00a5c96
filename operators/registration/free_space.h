/// @file
/// @brief Free space a scan saw: for each direction from its scanner, how far its rays went
/// before they met a surface. A registration that puts another scan's surface where this scan
/// saw through is wrong, however well the surfaces that do meet agree.
///
/// Inlier fractions cannot tell such poses apart: on a site with repeated structure (colonnades,
/// a rectangular platform) a pair turned by 90° or shifted by a column's pitch matches the ground
/// and part of the structure as well as the truth does, or better, since it puts both scanners'
/// dense near ground together. What a wrong pose cannot hide is the rest of the source: its
/// walls and columns land in the open, where the target's rays passed on to the ground behind.
///
/// The panorama is built from the registration samples, not the range image, so that it stays
/// bounded: bins of binDeg × binDeg in azimuth and elevation, each holding the nearest range of
/// the samples in it that face the scanner (the nearest, so a bin that straddles an edge claims
/// only what lies before its nearest surface). A bin without such samples claims nothing.
#pragma once

#include "operators/registration/point_samples.h"

#include <vector>

namespace rf {

struct FreeSpaceSettings {
    double binDeg = 1.0;         ///< panorama bins, degrees, (0, 45]
    double marginM = 0.3;        ///< a point this much nearer than a bin's range still fits
    double marginFraction = 0.03; ///< ... or this fraction of the range, whichever is larger
    /// Samples seen more obliquely than this (the angle between normal and ray, degrees) claim
    /// nothing: within a bin the range of a grazing surface (far ground) varies by metres, and
    /// its nearest sample need not be its nearest point.
    double maxIncidenceDeg = 60;
};

/// The counts of one scan's points tested against another's free space.
struct FreeSpaceTally {
    std::size_t tested = 0;     ///< points that fall in a bin with samples
    std::size_t violations = 0; ///< of those, nearer than the bin's range by more than the margin
    std::size_t agreements = 0; ///< of those, within the margin of the bin's range: on what it saw
    double fraction() const {
        return tested == 0 ? 0.0 : static_cast<double>(violations) / static_cast<double>(tested);
    }
    double agreementFraction() const {
        return tested == 0 ? 0.0 : static_cast<double>(agreements) / static_cast<double>(tested);
    }
};

class FreeSpacePanorama {
public:
    /// @throw std::invalid_argument for settings out of range.
    FreeSpacePanorama(const PointSamples& scan, const FreeSpaceSettings& settings = {});

    /// `points` moved by `motion` into this scan's frame, against what it saw; only those this
    /// scan would see within maxIncidenceDeg are tested.
    FreeSpaceTally test(const PointSamples& points, const RigidMotion& motion) const;

    /// Bytes one panorama holds with `settings` (259,200 at 1°), whatever the scan's size.
    static std::size_t bytes(const FreeSpaceSettings& settings);

private:
    std::size_t binOf(const Eigen::Vector3d& direction) const;

    FreeSpaceSettings mSettings;
    Eigen::Vector3d mScanner;
    double mMinCosine = 0.5;
    int mAzimuthBins = 0, mElevationBins = 0;
    std::vector<float> mNearest; ///< per bin; +inf: no sample
};

} // namespace rf
