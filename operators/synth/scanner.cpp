/// @file
/// @brief Renders range-image rows of a Scene with range-dependent noise and dropouts.
#include "operators/synth/scanner.h"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace rf::synth {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

// SplitMix64's finaliser (Steele, Lea & Flood 2014): a bijection with full avalanche, so
// nearby counters give unrelated outputs.
std::uint64_t mix(std::uint64_t z) {
    z += 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

// [0, 1) with 53 random bits.
double unitInterval(std::uint64_t bits) { return static_cast<double>(bits >> 11) * 0x1.0p-53; }

struct PixelDraws {
    double gaussian; // standard normal
    double uniform;  // [0, 1), for dropout
};

PixelDraws drawPixel(std::uint64_t seed, std::int64_t row, std::int64_t column) {
    const std::uint64_t key =
        mix(mix(mix(seed) ^ static_cast<std::uint64_t>(row)) ^ static_cast<std::uint64_t>(column));
    // Box–Muller needs u1 in (0, 1] so that log(u1) is finite.
    const double u1 = 1.0 - unitInterval(mix(key));
    const double u2 = unitInterval(mix(key + 1));
    return {std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2),
            unitInterval(mix(key + 2))};
}

void require(bool ok, const std::string& message) {
    if (!ok) throw std::invalid_argument("scanner setup: " + message);
}

} // namespace

void checkScannerSetup(const ScannerSetup& s) {
    require(s.position.allFinite(), "position must be finite");
    require(s.width >= 1, "width must be >= 1, got " + std::to_string(s.width));
    require(s.height >= 1, "height must be >= 1, got " + std::to_string(s.height));
    require(s.horizontalFovDeg > 0 && s.horizontalFovDeg <= 360,
            "horizontalFovDeg must be in (0, 360], got " + std::to_string(s.horizontalFovDeg));
    require(s.verticalFovDeg > 0 && s.verticalFovDeg <= 180,
            "verticalFovDeg must be in (0, 180], got " + std::to_string(s.verticalFovDeg));
    require(s.maxRangeM > 0 && std::isfinite(s.maxRangeM),
            "maxRangeM must be finite and > 0, got " + std::to_string(s.maxRangeM));
    require(s.minNoiseM >= 0 && s.maxNoiseM >= s.minNoiseM && std::isfinite(s.maxNoiseM),
            "noise must satisfy 0 <= minNoiseM <= maxNoiseM (finite), got " +
                std::to_string(s.minNoiseM) + ", " + std::to_string(s.maxNoiseM));
    require(s.dropoutFraction >= 0 && s.dropoutFraction <= 1,
            "dropoutFraction must be in [0, 1], got " + std::to_string(s.dropoutFraction));
}

Eigen::Vector3d pixelDirection(const ScannerSetup& s, std::int64_t row, std::int64_t column) {
    const double azimuth =
        (static_cast<double>(column) + 0.5) / s.width * s.horizontalFovDeg * kDegToRad;
    const double elevation =
        (s.verticalFovDeg / 2 - (static_cast<double>(row) + 0.5) / s.height * s.verticalFovDeg) *
        kDegToRad;
    const double horizontal = std::cos(elevation);
    return {horizontal * std::cos(azimuth), horizontal * std::sin(azimuth), std::sin(elevation)};
}

double noiseSigmaM(const ScannerSetup& s, double rangeM) {
    return s.minNoiseM + (s.maxNoiseM - s.minNoiseM) * (rangeM / s.maxRangeM);
}

std::int64_t scanRow(const Scene& scene, const ScannerSetup& s, std::int64_t row, float* xyz) {
    checkScannerSetup(s);
    if (row < 0 || row >= s.height) {
        throw std::invalid_argument("scanRow: row " + std::to_string(row) + " is outside [0, " +
                                    std::to_string(s.height) + ")");
    }
    std::int64_t returns = 0;
    for (std::int64_t column = 0; column < s.width; ++column) {
        float* out = xyz + 3 * column;
        const Ray ray{s.position, pixelDirection(s, row, column)};
        const std::optional<Hit> hit = scene.intersect(ray, s.maxRangeM);
        const PixelDraws draws = drawPixel(s.seed, row, column);
        if (!hit || draws.uniform < s.dropoutFraction) {
            out[0] = out[1] = out[2] = 0.0f;
            continue;
        }
        // The noise is along the ray, as a time-of-flight range error would be.
        const double rangeM = hit->distanceM + noiseSigmaM(s, hit->distanceM) * draws.gaussian;
        const Eigen::Vector3d p = s.position + rangeM * ray.direction;
        out[0] = static_cast<float>(p.x());
        out[1] = static_cast<float>(p.y());
        out[2] = static_cast<float>(p.z());
        ++returns;
    }
    return returns;
}

} // namespace rf::synth
