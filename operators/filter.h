/// @file
/// @brief `filter`: the seed's edge-preserving Gaussian blur (§3.2, equation 3.1), applied
/// `passes` times, streamed over row bands with `passes` halo rows (§4.1's out-of-core split);
/// around a full panorama, across its wrap too.
#pragma once

#include "engine/operator.h"
#include "operators/range_image/range_image.h"

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace rf {

/// What one filter run does; the `filter` parameters, validated.
struct FilterSettings {
    /// A neighbour whose x, y or z differs from the centre's by more than this (m) gets weight 0;
    /// exactly this much still counts. > 0 and finite.
    double thresholdMeters = 0.05;
    int passes = 5;             ///< 1..50; each pass reads the previous pass's whole result
    bool fillHoles = true;      ///< whether a no-return pixel may become a return
    int fillMinNeighbours = 3;  ///< 1..8: return neighbours a hole needs to be filled
};

/// One pass, pixel by pixel; every pass reads only the previous pass's result:
/// - A return centre c becomes Σ w·p / Σ w over its 3×3 neighbourhood with the kernel
///   [1 2 1; 2 4 2; 1 2 1]. The centre always has weight 4. A neighbour has weight 0 when it is a
///   no-return pixel, lies outside the image, or differs from c by more than the threshold on
///   any axis. Around a full panorama (ScanInfo::wrapsAround) column 0's left neighbours are in
///   column width − 1 and column width − 1's right neighbours in column 0, in every pass; else
///   the left and right edges are borders like the top and bottom (tiles are bands of whole
///   rows, so the wrap never crosses a tile). Sums and differences are taken in double, the result rounded to
///   float once per pass.
/// - A no-return centre stays (0, 0, 0) unless fillHoles is set, at least fillMinNeighbours of
///   its 8 in-image neighbours are returns, and each of those returns lies within the threshold
///   of their weighted mean m on every axis (so a hole on a depth edge is not bridged); then it
///   becomes m. This is the seed's "small holes being filled" (§3.2), made explicit.
/// A result that rounds to exactly (0, 0, 0) reads as no-return from then on (the pixel
/// convention leaves no other choice); it needs returns averaging to the origin, which a scanner
/// standing there does not measure.
///
/// Streaming: a pass needs one more row of context, so the operator asks for `passes` halo rows
/// and the own rows of every tile come out bit-identical to filtering the whole image in core.
/// Parallel: process() only reads members set by the constructor.
class Filter final : public Operator {
public:
    static OperatorSpec spec();

    /// @throw ParamError naming the parameter and its valid range (the loader checks first).
    explicit Filter(const Params& params);

    /// @return `in` unchanged: filtering moves points but changes no scan metadata.
    /// @throw RuntimeError if the stream has no ScanInfo header.
    StreamInfo open(const StreamInfo& in, Context& ctx) override;

    /// `passes`: pass k needs the rows pass k−1 computed one row further out.
    int haloRows() const override { return mSettings.passes; }

    /// The emitted tile plus filterTile()'s scratch, for the stored rows the tile has once the
    /// engine adds its halo (whether or not `in` already carries it).
    std::size_t workingBytes(const Chunk& in) const override;

    /// Emits one tile: the own rows of `in`, filtered, without halo, same ScanInfo. Counts
    /// "holes_filled" (own pixels that were no-return and are now returns).
    /// @throw std::logic_error if `in` has fewer halo rows than min(passes, rows up to the
    /// border) on either side, which would make its edge rows differ from the in-core result.
    void process(const Chunk& in, Emitter& out) override;

    const FilterSettings& settings() const { return mSettings; }

private:
    FilterSettings mSettings;
};

/// The in-core kernel on a whole image or band: `rows` rows of `width` pixels, row-major, 3 floats
/// each; rows above the first and below the last are treated as outside the image, and columns
/// wrap around when `wrapsAround` (a full panorama).
/// @return the filtered pixels, same layout.
/// @throw std::invalid_argument if xyz.size() != 3 · width · rows, width or rows < 0, or the
/// settings are outside their ranges.
std::vector<float> filterImage(const std::vector<float>& xyz, int width, int rows,
                               const FilterSettings& settings, bool wrapsAround = false);

/// The streaming kernel: runs the passes over all stored rows of `withHalo` (halo included; rows
/// beyond them are treated as outside; columns wrap when its scan wrapsAround()), and returns its own rows as a tile without halo that
/// shares its ScanInfo. Those rows equal filterImage() of the stored rows, and therefore of the
/// whole image when the tile has min(passes, available) halo rows on each side, as the engine
/// supplies. Rows no own row depends on are skipped, so halo rows cost less each pass.
/// @throw std::invalid_argument as filterImage().
std::shared_ptr<const ImageTile> filterTile(const ImageTile& withHalo,
                                            const FilterSettings& settings);

/// Bytes of scratch filterTile() allocates for a tile of `storedRows` rows (halo included) of
/// `width` pixels: two copies with a one-pixel border, each x, y, z and return planes of floats.
std::size_t filterScratchBytes(std::int64_t width, std::int64_t storedRows);

} // namespace rf
