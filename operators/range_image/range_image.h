/// @file
/// @brief Range-image domain types: a scan's metadata and a tile (row band) of its pixels.
///
/// Conventions (every operator relies on them):
/// - A range image is width × height pixels; pixel (i, j) has column i in [0, width) and row j in
///   [0, height); row 0 is the TOP row of the image (PFM stores rows bottom to top; the PFM reader
///   and writer flip, nobody else does).
/// - A pixel is three float32 x, y, z in metres; (0, 0, 0) means "no return". NaN and ±inf never
///   enter a tile: the reader turns them into no-return pixels and counts them.
/// - A scan may also carry one intensity per pixel (ScanInfo::hasIntensity; PTX does, PFM does
///   not): the strength of the return, a float normalized to [0, 1], 0 for a no-return pixel. It
///   belongs to the measurement: operators that move points keep it, and a pixel the filter
///   fills gets 0 (nothing was measured there).
/// - A scan that is a full panorama (ScanInfo::wrapsAround(): its columns spread evenly over a
///   whole turn, as the seed's scanner takes them) has columns width − 1 and 0 as neighbours,
///   one column apart like any other two: the filter, the grid normals and triangulate treat
///   them so. Any other scan's left and right edges are borders.
#pragma once

#include "engine/chunk.h"
#include "engine/operator.h"

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace rf {

inline constexpr ChunkKind kScanInfoKind = "scan_info";
inline constexpr ChunkKind kImageTileKind = "image_tile";

/// Row-major 4×4 matrix, acting on column vectors (p' = M p), as in MeshAlign .aln files.
using Matrix4 = std::array<double, 16>;
inline constexpr Matrix4 kIdentity4 = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

/// Per-scan metadata, carried as the stream header and by every tile.
struct ScanInfo final : Payload {
    std::string name;                       ///< scan name (file stem), used to match .aln entries
    std::int64_t width = 0, height = 0;     ///< pixels
    std::array<double, 3> scanner{0, 0, 0}; ///< scanner position in the current frame (m)
    Matrix4 transform = kIdentity4;         ///< applied so far: current = transform · original
    bool hasIntensity = false;              ///< its tiles carry an intensity plane
    /// The horizontal field of view (degrees, (0, 360]) the columns cover, from the sidecar's
    /// `horizontal_fov_deg`; 0 when nobody said.
    double horizontalFovDeg = 0;

    /// A full panorama: horizontalFovDeg is 360 and there are at least 3 columns (with fewer,
    /// the columns across the wrap would be the ones already next to each other).
    bool wrapsAround() const { return horizontalFovDeg == 360.0 && width >= 3; }

    ChunkKind kind() const override { return kScanInfoKind; }
    std::size_t bytes() const override { return sizeof(ScanInfo) + name.size(); }
    /// Wire format: name, width, height, scanner, transform, then u32 flags (bit 0: intensity;
    /// bit 1: a horizontal field of view follows, as f64). A scan that states no field of view
    /// has the bytes it had before the field existed, so older spills and checkpoints still
    /// decode, and a build without the field refuses the new bytes by their flags.
    void serialize(std::vector<std::byte>& out) const override;
    static std::shared_ptr<const ScanInfo> decode(std::span<const std::byte> bytes);
};

/// A band of consecutive image rows, optionally with halo rows above and below (context for
/// neighbourhood operators; not part of this tile's output).
class ImageTile final : public Payload, public RowBand {
public:
    /// @param firstRow global row of the first own row; @param rows own rows;
    /// @param haloAbove/haloBelow extra rows stored before/after them.
    /// xyz holds 3 * width * (haloAbove + rows + haloBelow) floats, row-major, top row first;
    /// intensity one float per stored pixel, in the same order, exactly when
    /// scan->hasIntensity (empty otherwise).
    /// @throw std::invalid_argument if a size or the intensity's presence does not match.
    ImageTile(std::shared_ptr<const ScanInfo> scan, std::int64_t firstRow, int rows, int haloAbove,
              int haloBelow, std::vector<float> xyz, std::vector<float> intensity = {});

    const ScanInfo& scan() const { return *mScan; }
    const std::shared_ptr<const ScanInfo>& scanPtr() const { return mScan; }
    std::int64_t width() const { return mScan->width; }
    int haloAbove() const { return mHaloAbove; }
    int haloBelow() const { return mHaloBelow; }
    /// All stored rows, halos included.
    int storedRows() const { return mHaloAbove + mRows + mHaloBelow; }
    /// Pointer to stored row r (0 = first stored row, i.e. the first halo row if any).
    const float* storedRow(int r) const { return mXyz.data() + 3 * static_cast<std::size_t>(width()) * r; }
    /// Pointer to own row r (0 = firstRow()).
    const float* row(int r) const { return storedRow(mHaloAbove + r); }
    const std::vector<float>& xyz() const { return mXyz; }
    /// Intensity of stored row r / own row r, or null when the scan carries none.
    const float* storedIntensityRow(int r) const {
        return mIntensity.empty() ? nullptr
                                  : mIntensity.data() + static_cast<std::size_t>(width()) * r;
    }
    const float* intensityRow(int r) const { return storedIntensityRow(mHaloAbove + r); }
    const std::vector<float>& intensity() const { return mIntensity; }
    /// Own rows [first, first + count) of the intensity plane (empty when there is none).
    std::vector<float> ownIntensityRows(int first, int count) const;

    // RowBand
    std::int64_t firstRow() const override { return mFirstRow; }
    int rowCount() const override { return mRows; }
    std::int64_t gridRows() const override { return mScan->height; }
    PayloadPtr withHalo(const std::vector<const Payload*>& above,
                        const std::vector<const Payload*>& below, int halo) const override;

    // Payload
    ChunkKind kind() const override { return kImageTileKind; }
    std::size_t bytes() const override {
        return sizeof(ImageTile) + (mXyz.size() + mIntensity.size()) * sizeof(float);
    }
    /// Pixels in own rows (returns or not): the unit of throughput figures.
    std::uint64_t points() const override {
        return static_cast<std::uint64_t>(mRows) * static_cast<std::uint64_t>(width());
    }
    void serialize(std::vector<std::byte>& out) const override;
    static PayloadPtr decode(std::span<const std::byte> bytes);

private:
    std::shared_ptr<const ScanInfo> mScan;
    std::int64_t mFirstRow;
    int mRows, mHaloAbove, mHaloBelow;
    std::vector<float> mXyz;
    std::vector<float> mIntensity;
};

/// Floats a tile of this scan stores per pixel: x, y, z and, if it has one, intensity.
inline std::size_t floatsPerPixel(const ScanInfo& scan) { return scan.hasIntensity ? 4 : 3; }

/// True when a pixel is a return (not 0,0,0).
inline bool isReturn(const float* p) { return p[0] != 0.0f || p[1] != 0.0f || p[2] != 0.0f; }

/// The scan header a stream carries. @throw RuntimeError if the stream has no ScanInfo header.
const ScanInfo& scanInfoOf(const StreamInfo& stream);

} // namespace rf
