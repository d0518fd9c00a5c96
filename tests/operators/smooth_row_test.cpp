/// @file
/// @brief smoothRow's vector path against the scalar reference: the same bits on rows with
/// noise, depth edges, holes, values at the threshold, and non-finite coordinates.
#include "operators/range_image/smooth_row.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

namespace {

using namespace rf;

// Three rows of `width` pixels plus one padding pixel on each side, as the filter lays them out.
struct ThreeRows {
    std::size_t width, stride;
    std::vector<float> x, y, z, returns;

    explicit ThreeRows(std::size_t w)
        : width(w), stride(w + 2), x(3 * stride), y(3 * stride), z(3 * stride),
          returns(3 * stride) {}

    SmoothRowInput middle() const {
        const std::size_t first = stride + 1;
        return {x.data() + first, y.data() + first, z.data() + first, returns.data() + first,
                static_cast<std::ptrdiff_t>(stride)};
    }
};

ThreeRows noisyRows(std::size_t width, std::uint32_t seed) {
    ThreeRows rows(width);
    std::uint32_t state = seed;
    auto uniform = [&state] {
        state = state * 1664525u + 1013904223u;
        return static_cast<float>(state >> 8) / 16777216.0f;
    };
    for (std::size_t k = 0; k < rows.x.size(); ++k) {
        const float step = uniform() < 0.1f ? 0.3f : 0.0f;  // depth edges
        const float noise = (uniform() - 0.5f) * 0.06f;    // around the 0.05 m threshold
        rows.x[k] = 3.0f + noise;
        rows.y[k] = -1.0f + (uniform() - 0.5f) * 0.06f;
        rows.z[k] = 5.0f + step + (uniform() - 0.5f) * 0.06f;
        rows.returns[k] = uniform() < 0.15f ? 0.0f : 1.0f;
    }
    return rows;
}

std::vector<float> outputOf(const ThreeRows& rows, bool vector, double threshold) {
    std::vector<float> out(4 * rows.width, -7.0f);
    float* ox = out.data();
    float* oy = ox + rows.width;
    float* oz = oy + rows.width;
    float* returns = oz + rows.width;
    if (vector)
        smoothRow(rows.middle(), rows.width, threshold, ox, oy, oz, returns);
    else
        smoothRowScalar(rows.middle(), 0, rows.width, threshold, ox, oy, oz, returns);
    return out;
}

bool sameBits(const std::vector<float>& a, const std::vector<float>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

} // namespace

TEST_CASE("smoothRow gives the scalar reference's bits on noisy rows with edges and holes, at "
          "every width",
          "[operators][filter]") {
    for (std::size_t width : {1u, 3u, 4u, 5u, 7u, 8u, 9u, 61u, 1000u}) {
        const ThreeRows rows = noisyRows(width, static_cast<std::uint32_t>(width) * 7919u + 1u);
        for (double threshold : {0.01, 0.05, 0.3}) {
            const std::vector<float> scalar = outputOf(rows, false, threshold);
            CHECK(sameBits(outputOf(rows, true, threshold), scalar));
        }
    }
}

TEST_CASE("smoothRow averages only the neighbours within the threshold, as the kernel says",
          "[operators][filter]") {
    ThreeRows rows(8);
    for (std::size_t k = 0; k < rows.x.size(); ++k) {
        rows.x[k] = 1.0f;
        rows.y[k] = 2.0f;
        rows.z[k] = 4.0f;
        rows.returns[k] = 1.0f;
    }
    // Pixel 5 of the middle row: its left neighbour lies 0.04 m off in z (counts, weight 2), its
    // upper neighbour 0.06 m off (does not).
    const std::size_t centre = rows.stride + 1 + 5;
    rows.z[centre - 1] = 4.04f;
    rows.z[centre - rows.stride] = 4.06f;
    for (bool vector : {false, true}) {
        const std::vector<float> out = outputOf(rows, vector, 0.05);
        // Weights: centre 4, eight neighbours 12, less the upper one (2): 14.
        const double expected = (12.0 * 4.0 + 2.0 * static_cast<double>(4.04f)) / 14.0;
        CHECK(out[2 * 8 + 5] == static_cast<float>(expected));
        CHECK(out[5] == 1.0f);
    }
}

TEST_CASE("smoothRow gives the scalar bits for infinite and NaN neighbours too",
          "[operators][filter]") {
    ThreeRows rows = noisyRows(16, 99);
    rows.x[rows.stride + 4] = std::numeric_limits<float>::infinity();
    rows.z[rows.stride + 9] = std::numeric_limits<float>::quiet_NaN();
    rows.y[2] = -std::numeric_limits<float>::infinity();
    const std::vector<float> scalar = outputOf(rows, false, 0.05);
    const std::vector<float> vector = outputOf(rows, true, 0.05);
    CHECK(sameBits(vector, scalar));
}

TEST_CASE("smoothRow marks a result of exactly (0, 0, 0) as no return, and any other as a return",
          "[operators][filter]") {
    ThreeRows rows(9);
    for (std::size_t k = 0; k < rows.x.size(); ++k) rows.returns[k] = 1.0f;
    // Pixel 6 of the middle row and its neighbourhood lie 1 cm off the origin in y.
    for (std::ptrdiff_t dj : {-1, 0, 1})
        for (std::ptrdiff_t di : {-1, 0, 1})
            rows.y[static_cast<std::size_t>(static_cast<std::ptrdiff_t>(rows.stride + 1 + 6) +
                                            dj * static_cast<std::ptrdiff_t>(rows.stride) + di)] = 0.01f;
    rows.x[rows.stride + 1 + 2] = -0.0f;
    for (bool vector : {false, true}) {
        const std::vector<float> out = outputOf(rows, vector, 0.05);
        const float* returns = out.data() + 3 * rows.width;
        CHECK(returns[6] == 1.0f);
        CHECK(out[rows.width + 6] != 0.0f);
        CHECK(returns[2] == 0.0f);
        CHECK(returns[0] == 0.0f);
    }
}
