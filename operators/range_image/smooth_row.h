/// @file
/// @brief The filter's inner loop: one row of the thresholded 3×3 Gaussian (seed §3.2, eq. 3.1)
/// over planes of x, y, z and a return mask, with a vector path that gives the scalar path's
/// bits. filter.h states the arithmetic; this file only makes it fast.
#pragma once

#include <cstddef>

namespace rf {

/// One row's planes: `x`, `y`, `z` and `returns` (1 for a return, 0 for none) point at the row's
/// first pixel, and the rows above and below lie `rowStride` floats away (one pixel of padding
/// on each side, so every pixel has 8 neighbours to read).
struct SmoothRowInput {
    const float* x;
    const float* y;
    const float* z;
    const float* returns;
    std::ptrdiff_t rowStride;
};

/// Pixels [0, count) of the row treated as returns: each becomes Σ w·p / Σ w with the centre's
/// weight 4 and each neighbour's 1 or 2 ([1 2 1; 2 4 2; 1 2 1]), 0 for a no-return neighbour or
/// one differing from the centre by more than `threshold` on an axis; sums in double in the
/// kernel's order, rounded to float once; `outReturns` gets 1 where the result is not
/// (0, 0, 0), else 0. No-return centres get values the caller replaces.
/// Uses AVX where the processor has it: the same IEEE operations in the same order, no fused
/// multiply-add, so the output is bit-identical to smoothRowScalar's on every machine.
void smoothRow(const SmoothRowInput& in, std::size_t count, double threshold, float* outX,
               float* outY, float* outZ, float* outReturns);

/// The same, one pixel at a time, from pixel `begin`: the reference the vector path must equal.
void smoothRowScalar(const SmoothRowInput& in, std::size_t begin, std::size_t count,
                     double threshold, float* outX, float* outY, float* outZ,
                     float* outReturns);

} // namespace rf
