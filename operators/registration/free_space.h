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
/// only what lies before its nearest surface). A bin without such samples claims nothing. A
/// point violates free space when it lies before the nearest range of its bin and the bins
/// around it (neighbourBins), and agrees with it when it lies at its own bin's range.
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
    /// A bin with samples claims the nearest range of the bins with samples within this many
    /// of it in azimuth and elevation, [0, 8]. Samples are sparse (50,000 over some 36,000 bins
    /// at 1°): a bin's nearest sample may lie on the wall behind a column that fills most of
    /// it, and another scan's samples on that column would read as violations. At the truth,
    /// 0 let a right pose of the seed's size violate 0.039; 1 leaves it at 0.001
    /// (bench/RESULTS.md, issue 13, session 15).
    int neighbourBins = 1;
    /// Samples nearer than this to their own scanner (m, >= 0) claim nothing and are not
    /// tested. There the grid's neighbours are millimetres apart, so their normals are the
    /// range noise's: a right pose of the seed's size put 5.6 % of a scan's samples in the other's
    /// free space, 94 % of them on the ground within 5 m of their own scanner, with normals
    /// tilted 35–45° (bench/RESULTS.md, issue 13, session 15).
    double minOwnRangeM = 5.0;
};

/// The counts of one scan's points tested against another's free space.
struct FreeSpaceTally {
    std::size_t tested = 0;     ///< points that fall in a bin with samples
    /// of those, nearer than the range around their bin (neighbourBins) by more than the margin
    std::size_t violations = 0;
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
    /// The same with other margins (>= 0): a looser test for poses known only roughly.
    FreeSpaceTally test(const PointSamples& points, const RigidMotion& motion, double marginM,
                        double marginFraction) const;

    /// Bytes one panorama holds with `settings` (518,400 at 1°), whatever the scan's size.
    static std::size_t bytes(const FreeSpaceSettings& settings);

private:
    std::size_t binOf(const Eigen::Vector3d& direction) const;
    /// mAround from mNearest: the nearest range of the bins with samples within `reach`.
    void claimAround(int reach);

    FreeSpaceSettings mSettings;
    Eigen::Vector3d mScanner;
    double mMinCosine = 0.5;
    int mAzimuthBins = 0, mElevationBins = 0;
    std::vector<float> mNearest; ///< per bin, its own nearest sample; +inf: none
    std::vector<float> mAround;  ///< per bin with samples, the nearest within neighbourBins
};

} // namespace rf
