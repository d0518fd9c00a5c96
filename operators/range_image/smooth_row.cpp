/// @file
/// @brief smoothRow: scalar reference and an AVX path with the same bits.
#include "operators/range_image/smooth_row.h"

#include <cmath>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define RF_SMOOTH_ROW_AVX 1
#endif

namespace rf {

namespace {
constexpr double kCentreWeight = 4.0;
} // namespace

void smoothRowScalar(const SmoothRowInput& in, std::size_t begin, std::size_t count,
                     double threshold, float* outX, float* outY, float* outZ,
                     float* outReturns) {
    const float* x = in.x;
    const float* y = in.y;
    const float* z = in.z;
    const float* r = in.returns;
    const std::ptrdiff_t row = in.rowStride;
    for (std::size_t p = begin; p < count; ++p) {
        const double cx = x[p], cy = y[p], cz = z[p];
        double sx = kCentreWeight * cx, sy = kCentreWeight * cy, sz = kCentreWeight * cz;
        double sw = kCentreWeight;
        // A neighbour that does not count adds with weight 0 rather than being skipped: the
        // vector path cannot skip, and 0 · v adds nothing (for finite v) either way.
        const auto add = [&](std::ptrdiff_t offset, double weight) {
            const std::ptrdiff_t q = static_cast<std::ptrdiff_t>(p) + offset;
            const double nx = x[q], ny = y[q], nz = z[q];
            const bool counts = r[q] != 0.0f && std::abs(nx - cx) <= threshold &&
                                std::abs(ny - cy) <= threshold && std::abs(nz - cz) <= threshold;
            const double w = counts ? weight : 0.0;
            sx += w * nx;
            sy += w * ny;
            sz += w * nz;
            sw += w;
        };
        add(-row - 1, 1.0);
        add(-row, 2.0);
        add(-row + 1, 1.0);
        add(-1, 2.0);
        add(1, 2.0);
        add(row - 1, 1.0);
        add(row, 2.0);
        add(row + 1, 1.0);
        outX[p] = static_cast<float>(sx / sw);
        outY[p] = static_cast<float>(sy / sw);
        outZ[p] = static_cast<float>(sz / sw);
        outReturns[p] = outX[p] != 0.0f || outY[p] != 0.0f || outZ[p] != 0.0f ? 1.0f : 0.0f;
    }
}

#ifdef RF_SMOOTH_ROW_AVX
namespace {

struct AvxSums {
    __m256d x, y, z, w;
};

// One neighbour of four centres. A helper rather than a lambda: a lambda does not inherit the
// target attribute, so it could not use AVX.
__attribute__((target("avx"))) inline void addNeighbourAvx(AvxSums& sums, const SmoothRowInput& in,
                                                           std::ptrdiff_t q, __m256d cx,
                                                           __m256d cy, __m256d cz,
                                                           __m256d threshold, double weight) {
    const __m256d absMask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffffLL));
    const __m256d nx = _mm256_cvtps_pd(_mm_loadu_ps(in.x + q));
    const __m256d ny = _mm256_cvtps_pd(_mm_loadu_ps(in.y + q));
    const __m256d nz = _mm256_cvtps_pd(_mm_loadu_ps(in.z + q));
    const __m256d nr = _mm256_cvtps_pd(_mm_loadu_ps(in.returns + q));
    // Ordered compares: a NaN difference does not count, as `<=` in the scalar loop.
    __m256d counts = _mm256_cmp_pd(nr, _mm256_setzero_pd(), _CMP_NEQ_OQ);
    counts = _mm256_and_pd(
        counts, _mm256_cmp_pd(_mm256_and_pd(_mm256_sub_pd(nx, cx), absMask), threshold, _CMP_LE_OQ));
    counts = _mm256_and_pd(
        counts, _mm256_cmp_pd(_mm256_and_pd(_mm256_sub_pd(ny, cy), absMask), threshold, _CMP_LE_OQ));
    counts = _mm256_and_pd(
        counts, _mm256_cmp_pd(_mm256_and_pd(_mm256_sub_pd(nz, cz), absMask), threshold, _CMP_LE_OQ));
    const __m256d w = _mm256_and_pd(counts, _mm256_set1_pd(weight));
    sums.x = _mm256_add_pd(sums.x, _mm256_mul_pd(w, nx));
    sums.y = _mm256_add_pd(sums.y, _mm256_mul_pd(w, ny));
    sums.z = _mm256_add_pd(sums.z, _mm256_mul_pd(w, nz));
    sums.w = _mm256_add_pd(sums.w, w);
}

__attribute__((target("avx"))) void smoothRowAvx(const SmoothRowInput& in, std::size_t count,
                                                 double t, float* outX, float* outY, float* outZ,
                                                 float* outReturns) {
    const __m256d threshold = _mm256_set1_pd(t);
    const __m256d centreWeight = _mm256_set1_pd(kCentreWeight);
    const std::ptrdiff_t row = in.rowStride;
    std::size_t p = 0;
    for (; p + 4 <= count; p += 4) {
        const __m256d cx = _mm256_cvtps_pd(_mm_loadu_ps(in.x + p));
        const __m256d cy = _mm256_cvtps_pd(_mm_loadu_ps(in.y + p));
        const __m256d cz = _mm256_cvtps_pd(_mm_loadu_ps(in.z + p));
        AvxSums sums{_mm256_mul_pd(centreWeight, cx), _mm256_mul_pd(centreWeight, cy),
                     _mm256_mul_pd(centreWeight, cz), centreWeight};
        const auto q = static_cast<std::ptrdiff_t>(p);
        addNeighbourAvx(sums, in, q - row - 1, cx, cy, cz, threshold, 1.0);
        addNeighbourAvx(sums, in, q - row, cx, cy, cz, threshold, 2.0);
        addNeighbourAvx(sums, in, q - row + 1, cx, cy, cz, threshold, 1.0);
        addNeighbourAvx(sums, in, q - 1, cx, cy, cz, threshold, 2.0);
        addNeighbourAvx(sums, in, q + 1, cx, cy, cz, threshold, 2.0);
        addNeighbourAvx(sums, in, q + row - 1, cx, cy, cz, threshold, 1.0);
        addNeighbourAvx(sums, in, q + row, cx, cy, cz, threshold, 2.0);
        addNeighbourAvx(sums, in, q + row + 1, cx, cy, cz, threshold, 1.0);
        const __m128 ox = _mm256_cvtpd_ps(_mm256_div_pd(sums.x, sums.w));
        const __m128 oy = _mm256_cvtpd_ps(_mm256_div_pd(sums.y, sums.w));
        const __m128 oz = _mm256_cvtpd_ps(_mm256_div_pd(sums.z, sums.w));
        _mm_storeu_ps(outX + p, ox);
        _mm_storeu_ps(outY + p, oy);
        _mm_storeu_ps(outZ + p, oz);
        // A return unless all three are zero (-0 included, as `!= 0.0f` in the scalar loop).
        const __m128 zero = _mm_setzero_ps();
        const __m128 isZero = _mm_and_ps(_mm_and_ps(_mm_cmpeq_ps(ox, zero), _mm_cmpeq_ps(oy, zero)),
                                         _mm_cmpeq_ps(oz, zero));
        _mm_storeu_ps(outReturns + p, _mm_andnot_ps(isZero, _mm_set1_ps(1.0f)));
    }
    smoothRowScalar(in, p, count, t, outX, outY, outZ, outReturns);
}

} // namespace
#endif

void smoothRow(const SmoothRowInput& in, std::size_t count, double threshold, float* outX,
               float* outY, float* outZ, float* outReturns) {
#ifdef RF_SMOOTH_ROW_AVX
    static const bool hasAvx = __builtin_cpu_supports("avx");
    if (hasAvx) {
        smoothRowAvx(in, count, threshold, outX, outY, outZ, outReturns);
        return;
    }
#endif
    smoothRowScalar(in, 0, count, threshold, outX, outY, outZ, outReturns);
}

} // namespace rf
