/// @file
/// @brief Normal-space sampling of one scan (Rusinkiewicz & Levoy 2001): a bounded set of
/// oriented points spread evenly over the directions the scan's normals take, so that ICP is
/// constrained along every direction the surfaces allow (a wall's few points count as much as
/// the ground's many), and registration memory does not grow with the scan's resolution.
///
/// Buckets: the unit normal's cube face (its largest component's axis and sign) and a 6 × 6
/// grid on that face (the other two components over the largest one's magnitude, in [-1, 1]):
/// 216 buckets of roughly equal solid angle.
///
/// Selection: every bucket keeps its lowest-ranked points, where a point's rank is a hash of
/// (scan name, pixel index): the same pixel has the same rank whatever the tiling, the threads
/// or the order tiles come in. With `maxPoints` M and counts c_b, every bucket gets
/// min(c_b, q) points for the largest q with Σ min(c_b, q) <= M (water filling); the M − Σ left
/// over go one each to the buckets with more than q points, in the order of their (q+1)-th
/// point's rank. So the result is a function of the scan's points alone.
///
/// Bounded: while tiles come, q can only fall, so a bucket never needs more than the q + 1
/// lowest ranks seen so far; when more than 2M + B candidates are held, each bucket is cut to
/// that, which leaves at most M + B; and a point ranked behind the last one its bucket kept at
/// a cut is not held at all. The candidates live in one vector of capacity
/// candidateCapacity(), allocated by the first point.
#pragma once

#include "operators/range_image/grid_normals.h"
#include "operators/range_image/range_image.h"
#include "operators/registration/point_samples.h"

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace rf {

struct NormalSpaceSamplingSettings {
    std::size_t maxPoints = 50'000;
    double maxRange = 40.0;  ///< m from the scanner: farther returns are too noisy to align
    double normalReach = kDefaultNormalReach;  ///< m: as bin_to_voxel's normal_reach
};

inline constexpr int kNormalGridPerFace = 6;
inline constexpr int kNormalBuckets = 6 * kNormalGridPerFace * kNormalGridPerFace;

/// The bucket of a unit normal, in [0, kNormalBuckets).
int normalBucket(const std::array<double, 3>& normal);

/// The rank of pixel `pixel` (row × width + column) of the scan whose name hashes to
/// `scanHash`: a 64-bit mix, so ranks are spread evenly and independent of the pixel's place.
std::uint64_t sampleRank(std::uint64_t scanHash, std::uint64_t pixel);

/// FNV-1a of the scan's name, the scan's part of every rank.
std::uint64_t scanNameHash(const std::string& name);

class NormalSpaceSampler {
public:
    /// Bytes of one held candidate.
    static constexpr std::size_t kCandidateBytes = 40;

    /// @param scanner the scanner's position in the frame of the tiles' points.
    /// @throw std::invalid_argument if settings.maxPoints is 0.
    NormalSpaceSampler(std::string scan, std::array<double, 3> scanner,
                       const NormalSpaceSamplingSettings& settings);

    /// Offers every return of the tile's own rows within maxRange that has a grid normal
    /// (gridNormal(), from the rows above and below that the tile stores as halo).
    void addTile(const ImageTile& tile);
    /// One such return (forEachOrientedReturn()'s visit), for a caller that feeds several
    /// samplers in one pass.
    void offer(std::uint64_t pixel, const float* point, const std::array<double, 3>& normal);

    /// The selection (see the file comment), in pixel order, in the tiles' frame. Reorders the
    /// candidates in place (no copy); call once, after the last tile.
    PointSamples finish();

    /// Candidates held now (at most candidateCapacity()).
    std::size_t heldCandidates() const { return mCandidates.size(); }
    /// Points offered so far (returns in range with a normal).
    std::uint64_t offered() const { return mOffered; }
    /// The most candidates ever held: 2 · maxPoints + kNormalBuckets.
    static std::size_t candidateCapacity(std::size_t maxPoints) {
        return 2 * maxPoints + static_cast<std::size_t>(kNormalBuckets);
    }
    /// Bytes the sampler holds at most, whatever the scan's size.
    static std::size_t heldBytesBound(std::size_t maxPoints) {
        return candidateCapacity(maxPoints) * kCandidateBytes;
    }
    /// Whether the candidates' storage is allocated yet (the first point allocates all of it).
    bool isAllocated() const { return mCandidates.capacity() > 0; }

private:
    /// Bits of Candidate::bucketPixel below the bucket: pixels of a 1,000,000² image fit.
    static constexpr int kPixelBits = 48;
    struct Candidate {
        std::uint64_t rank;
        std::uint64_t bucketPixel;  ///< bucket << kPixelBits | pixel: sorts by bucket first
        std::array<float, 3> point;
        std::array<float, 3> normal;
    };
    static_assert(sizeof(Candidate) == kCandidateBytes);

    /// The water level q for the counts seen so far (SIZE_MAX when everything fits).
    std::uint64_t level() const;
    /// Sorts the candidates by (bucket, rank, pixel) and keeps the first `keep` of each bucket
    /// (q + 1 for the level q: the q every bucket gets and the one the leftover may take).
    void cutBuckets(std::uint64_t keep);

    std::string mScan;
    std::array<double, 3> mScanner;
    NormalSpaceSamplingSettings mSettings;
    std::uint64_t mScanHash;
    std::vector<Candidate> mCandidates;
    std::array<std::uint64_t, kNormalBuckets> mSeen{};
    /// Per bucket, the last candidate it kept at a cut that left it full: a later point ranked
    /// behind it can never be chosen, so it is not held (most points, once the first cuts are
    /// made: a scan offers 14 million at 18000 columns, where sorting them all cost seconds).
    struct RankKey {
        std::uint64_t rank = ~std::uint64_t{0}, bucketPixel = ~std::uint64_t{0};
    };
    std::array<RankKey, kNormalBuckets> mRankLimits{};
    std::uint64_t mOffered = 0;
};

} // namespace rf
