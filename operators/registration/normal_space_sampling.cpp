/// @file
/// @brief Normal-space sampling: cube-face buckets, hashed ranks, water filling with a bounded
/// candidate set.
#include "operators/registration/normal_space_sampling.h"

#include "operators/registration/oriented_returns.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace rf {

namespace {

constexpr std::uint64_t kAllFit = std::numeric_limits<std::uint64_t>::max();

std::uint64_t splitMix64(std::uint64_t x) {
    x += 0x9e3779b97f4a7c15ull;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
    return x ^ (x >> 31);
}

int gridCell(double ratio) {
    const auto cell = static_cast<int>(std::floor((ratio + 1.0) * 0.5 * kNormalGridPerFace));
    return std::clamp(cell, 0, kNormalGridPerFace - 1);
}

} // namespace

int normalBucket(const std::array<double, 3>& n) {
    std::size_t axis = 0;
    for (std::size_t a = 1; a < 3; ++a)
        if (std::abs(n[a]) > std::abs(n[axis])) axis = a;
    const double major = std::abs(n[axis]);
    const std::size_t u = (axis + 1) % 3, v = (axis + 2) % 3;
    const int face = static_cast<int>(2 * axis) + (n[axis] < 0 ? 1 : 0);
    const double su = major > 0 ? n[u] / major : 0, sv = major > 0 ? n[v] / major : 0;
    return (face * kNormalGridPerFace + gridCell(su)) * kNormalGridPerFace + gridCell(sv);
}

std::uint64_t scanNameHash(const std::string& name) {
    std::uint64_t h = 0xcbf29ce484222325ull;
    for (unsigned char c : name) {
        h ^= c;
        h *= 0x100000001b3ull;
    }
    return h;
}

std::uint64_t sampleRank(std::uint64_t scanHash, std::uint64_t pixel) {
    return splitMix64(scanHash ^ splitMix64(pixel));
}

NormalSpaceSampler::NormalSpaceSampler(std::string scan, std::array<double, 3> scanner,
                                       const NormalSpaceSamplingSettings& settings)
    : mScan(std::move(scan)), mScanner(scanner), mSettings(settings),
      mScanHash(scanNameHash(mScan)) {
    if (settings.maxPoints == 0)
        throw std::invalid_argument("NormalSpaceSampler: maxPoints must be at least 1");
}

void NormalSpaceSampler::addTile(const ImageTile& tile) {
    forEachOrientedReturn(tile, mScanner, mSettings.maxRange, mSettings.normalReach,
                          [this](std::uint64_t pixel, const float* p,
                                 const std::array<double, 3>& n) { offer(pixel, p, n); });
}

void NormalSpaceSampler::offer(std::uint64_t pixel, const float* p,
                               const std::array<double, 3>& n) {
    const std::size_t capacity = candidateCapacity(mSettings.maxPoints);
    const std::array<float, 3> normal{static_cast<float>(n[0]), static_cast<float>(n[1]),
                                      static_cast<float>(n[2])};
    const auto bucket = static_cast<std::size_t>(normalBucket(n));
    ++mSeen[bucket];
    ++mOffered;
    const std::uint64_t rank = sampleRank(mScanHash, pixel);
    const std::uint64_t bucketPixel = static_cast<std::uint64_t>(bucket) << kPixelBits | pixel;
    // Behind the last one its bucket kept at the last cut: as many lower ranks are held already,
    // and the bucket will never need more, so the point could never be chosen.
    const RankKey& limit = mRankLimits[bucket];
    if (rank > limit.rank || (rank == limit.rank && bucketPixel > limit.bucketPixel)) return;
    if (mCandidates.size() == capacity) {
        const std::uint64_t q = level();  // not kAllFit: more are held than maxPoints
        cutBuckets(q == kAllFit ? kAllFit : q + 1);
    }
    if (!isAllocated()) mCandidates.reserve(capacity);
    mCandidates.push_back({rank, bucketPixel, {p[0], p[1], p[2]}, normal});
}

std::uint64_t NormalSpaceSampler::level() const {
    const std::uint64_t budget = mSettings.maxPoints;
    std::uint64_t total = 0;
    for (std::uint64_t c : mSeen) total += c;
    if (total <= budget) return kAllFit;
    // Σ min(c_b, q) grows with q; the largest q within the budget, by bisection.
    std::uint64_t lo = 0, hi = budget;  // Σ min(c_b, 0) = 0 fits; q = budget cannot (total > it)
    while (hi - lo > 1) {
        const std::uint64_t mid = lo + (hi - lo) / 2;
        std::uint64_t sum = 0;
        for (std::uint64_t c : mSeen) sum += std::min(c, mid);
        (sum <= budget ? lo : hi) = mid;
    }
    return lo;
}

void NormalSpaceSampler::cutBuckets(std::uint64_t keep) {
    std::sort(mCandidates.begin(), mCandidates.end(), [](const Candidate& a, const Candidate& b) {
        const std::uint64_t ba = a.bucketPixel >> kPixelBits, bb = b.bucketPixel >> kPixelBits;
        if (ba != bb) return ba < bb;
        if (a.rank != b.rank) return a.rank < b.rank;
        return a.bucketPixel < b.bucketPixel;
    });
    std::size_t out = 0;
    std::uint64_t kept = 0, bucket = ~std::uint64_t{0};
    for (const Candidate& c : mCandidates) {
        const std::uint64_t b = c.bucketPixel >> kPixelBits;
        if (b != bucket) bucket = b, kept = 0;
        if (kept++ < keep) {
            mCandidates[out++] = c;
            if (kept == keep) mRankLimits[b] = {c.rank, c.bucketPixel};
        }
    }
    mCandidates.resize(out);
}

PointSamples NormalSpaceSampler::finish() {
    PointSamples samples;
    samples.scan = mScan;
    samples.scanner = mScanner;
    const std::uint64_t q = level();
    // q + 1 per bucket: the q every bucket gets and the one some get from what is left over.
    cutBuckets(q == kAllFit ? kAllFit : q + 1);

    std::vector<const Candidate*> chosen;
    chosen.reserve(std::min<std::size_t>(mCandidates.size(), mSettings.maxPoints));
    // Per bucket with more than q points, its (q+1)-th: the order the leftover goes in.
    std::vector<const Candidate*> extras;
    std::uint64_t kept = 0, bucket = ~std::uint64_t{0};
    for (const Candidate& c : mCandidates) {
        const std::uint64_t b = c.bucketPixel >> kPixelBits;
        if (b != bucket) bucket = b, kept = 0;
        (kept++ < q ? chosen : extras).push_back(&c);
    }
    const std::size_t leftover = mSettings.maxPoints - std::min(chosen.size(), mSettings.maxPoints);
    std::sort(extras.begin(), extras.end(), [](const Candidate* a, const Candidate* b) {
        return a->rank != b->rank ? a->rank < b->rank : a->bucketPixel < b->bucketPixel;
    });
    for (std::size_t k = 0; k < extras.size() && k < leftover; ++k) chosen.push_back(extras[k]);

    const std::uint64_t pixelMask = (std::uint64_t{1} << kPixelBits) - 1;
    std::sort(chosen.begin(), chosen.end(), [pixelMask](const Candidate* a, const Candidate* b) {
        return (a->bucketPixel & pixelMask) < (b->bucketPixel & pixelMask);
    });
    samples.points.reserve(chosen.size());
    samples.normals.reserve(chosen.size());
    for (const Candidate* c : chosen) {
        samples.points.emplace_back(c->point[0], c->point[1], c->point[2]);
        samples.normals.emplace_back(c->normal[0], c->normal[1], c->normal[2]);
    }
    return samples;
}

} // namespace rf
