/// @file
/// @brief ScanInfo and ImageTile: construction checks, serialization, halo assembly.
#include "operators/range_image/range_image.h"

#include "engine/errors.h"

#include <algorithm>
#include <climits>
#include <limits>
#include <stdexcept>

namespace rf {

namespace {

constexpr std::uint32_t kIntensityFlag = 1;
constexpr std::uint32_t kFovFlag = 2;

void writeScan(ByteWriter& w, const ScanInfo& scan) {
    w.str(scan.name);
    w.u64(static_cast<std::uint64_t>(scan.width));
    w.u64(static_cast<std::uint64_t>(scan.height));
    for (double v : scan.scanner) w.f64(v);
    for (double v : scan.transform) w.f64(v);
    const bool hasFov = scan.horizontalFovDeg != 0;
    w.u32((scan.hasIntensity ? kIntensityFlag : 0u) | (hasFov ? kFovFlag : 0u));
    if (hasFov) w.f64(scan.horizontalFovDeg);
}

std::int64_t readNonNegative(ByteReader& r, const char* what) {
    std::uint64_t v = r.u64();
    if (v > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
        throw RuntimeError(std::string("malformed scan_info payload: negative ") + what);
    return static_cast<std::int64_t>(v);
}

std::shared_ptr<ScanInfo> readScan(ByteReader& r) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = r.str();
    scan->width = readNonNegative(r, "width");
    scan->height = readNonNegative(r, "height");
    for (double& v : scan->scanner) v = r.f64();
    for (double& v : scan->transform) v = r.f64();
    const std::uint32_t flags = r.u32();
    if ((flags & ~(kIntensityFlag | kFovFlag)) != 0)
        throw RuntimeError("malformed scan_info payload: flags " + std::to_string(flags) +
                           " has bits other than 1 (intensity) and 2 (field of view)");
    scan->hasIntensity = (flags & kIntensityFlag) != 0;
    if ((flags & kFovFlag) != 0) {
        scan->horizontalFovDeg = r.f64();
        if (!(scan->horizontalFovDeg > 0 && scan->horizontalFovDeg <= 360))
            throw RuntimeError("malformed scan_info payload: horizontal field of view " +
                               std::to_string(scan->horizontalFovDeg) +
                               " degrees is outside (0, 360]");
    }
    return scan;
}

int readCount(ByteReader& r, const char* what) {
    std::uint32_t v = r.u32();
    if (v > static_cast<std::uint32_t>(INT_MAX))
        throw RuntimeError(std::string("malformed image_tile payload: ") + what + " " +
                           std::to_string(v) + " exceeds " + std::to_string(INT_MAX));
    return static_cast<int>(v);
}

const ImageTile& asNeighbour(const Payload* p, std::int64_t width) {
    const auto* tile = dynamic_cast<const ImageTile*>(p);
    if (!tile) throw std::logic_error("withHalo: a neighbour band is not an image_tile");
    if (tile->width() != width)
        throw std::logic_error("withHalo: a neighbour band has width " +
                               std::to_string(tile->width()) + ", this one " +
                               std::to_string(width));
    return *tile;
}

} // namespace

void ScanInfo::serialize(std::vector<std::byte>& out) const {
    ByteWriter w(out);
    writeScan(w, *this);
}

std::shared_ptr<const ScanInfo> ScanInfo::decode(std::span<const std::byte> bytes) {
    ByteReader r(bytes);
    auto scan = readScan(r);
    if (r.remaining() != 0)
        throw RuntimeError("malformed scan_info payload: " + std::to_string(r.remaining()) +
                           " trailing bytes");
    return scan;
}

ImageTile::ImageTile(std::shared_ptr<const ScanInfo> scan, std::int64_t firstRow, int rows,
                     int haloAbove, int haloBelow, std::vector<float> xyz,
                     std::vector<float> intensity)
    : mScan(std::move(scan)), mFirstRow(firstRow), mRows(rows), mHaloAbove(haloAbove),
      mHaloBelow(haloBelow), mXyz(std::move(xyz)), mIntensity(std::move(intensity)) {
    if (!mScan) throw std::invalid_argument("ImageTile: no ScanInfo");
    if (rows < 0 || haloAbove < 0 || haloBelow < 0)
        throw std::invalid_argument("ImageTile: negative row count");
    if (firstRow - haloAbove < 0 || firstRow + rows + haloBelow > mScan->height)
        throw std::invalid_argument(
            "ImageTile: stored rows [" + std::to_string(firstRow - haloAbove) + ", " +
            std::to_string(firstRow + rows + haloBelow) + ") lie outside the scan's rows [0, " +
            std::to_string(mScan->height) + ")");
    const std::size_t expected =
        3 * static_cast<std::size_t>(mScan->width) * static_cast<std::size_t>(storedRows());
    if (mXyz.size() != expected)
        throw std::invalid_argument(
            "ImageTile: xyz holds " + std::to_string(mXyz.size()) +
            " floats, 3 * width * storedRows = " + std::to_string(expected));
    const std::size_t expectedIntensity = mScan->hasIntensity ? expected / 3 : 0;
    if (mIntensity.size() != expectedIntensity)
        throw std::invalid_argument(
            "ImageTile: intensity holds " + std::to_string(mIntensity.size()) + " floats, " +
            (mScan->hasIntensity ? "width * storedRows = " : "and the scan carries none: ") +
            std::to_string(expectedIntensity));
}

std::vector<float> ImageTile::ownIntensityRows(int first, int count) const {
    if (mIntensity.empty()) return {};
    const float* begin = intensityRow(first);
    return std::vector<float>(begin, begin + static_cast<std::size_t>(width()) *
                                                 static_cast<std::size_t>(count));
}

void ImageTile::serialize(std::vector<std::byte>& out) const {
    ByteWriter w(out);
    writeScan(w, *mScan);
    w.u64(static_cast<std::uint64_t>(mFirstRow));
    w.u32(static_cast<std::uint32_t>(mRows));
    w.u32(static_cast<std::uint32_t>(mHaloAbove));
    w.u32(static_cast<std::uint32_t>(mHaloBelow));
    w.raw(mXyz.data(), mXyz.size() * sizeof(float));
    w.raw(mIntensity.data(), mIntensity.size() * sizeof(float));
}

PayloadPtr ImageTile::decode(std::span<const std::byte> bytes) {
    ByteReader r(bytes);
    std::shared_ptr<const ScanInfo> scan = readScan(r);
    const auto firstRow = static_cast<std::int64_t>(r.u64());
    const int rows = readCount(r, "rows");
    const int haloAbove = readCount(r, "haloAbove");
    const int haloBelow = readCount(r, "haloBelow");
    // Sizes come from untrusted bytes: divide rather than multiply, so nothing overflows and
    // nothing is allocated before the size is known to match.
    const std::uint64_t stored = static_cast<std::uint64_t>(rows) +
                                 static_cast<std::uint64_t>(haloAbove) +
                                 static_cast<std::uint64_t>(haloBelow);
    const auto width = static_cast<std::uint64_t>(scan->width);
    const std::uint64_t remaining = r.remaining();
    const std::uint64_t pixelBytes = (scan->hasIntensity ? 4 : 3) * sizeof(float);
    const bool sizeMatches = width == 0 || stored == 0
                                 ? remaining == 0
                                 : width <= remaining / pixelBytes &&
                                       remaining % (pixelBytes * width) == 0 &&
                                       remaining / (pixelBytes * width) == stored;
    if (!sizeMatches)
        throw RuntimeError("malformed image_tile payload: " + std::to_string(remaining) +
                           " pixel bytes for " + std::to_string(stored) + " rows of width " +
                           std::to_string(scan->width));
    const std::size_t pixels = static_cast<std::size_t>(remaining / pixelBytes);
    std::vector<float> xyz(3 * pixels);
    r.raw(xyz.data(), xyz.size() * sizeof(float));
    std::vector<float> intensity(scan->hasIntensity ? pixels : 0);
    r.raw(intensity.data(), intensity.size() * sizeof(float));
    try {
        return std::make_shared<ImageTile>(std::move(scan), firstRow, rows, haloAbove, haloBelow,
                                           std::move(xyz), std::move(intensity));
    } catch (const std::invalid_argument& e) {
        throw RuntimeError(std::string("malformed image_tile payload: ") + e.what());
    }
}

PayloadPtr ImageTile::withHalo(const std::vector<const Payload*>& above,
                               const std::vector<const Payload*>& below, int halo) const {
    if (halo < 0) throw std::invalid_argument("withHalo: negative halo");
    const std::int64_t w = width();
    const std::int64_t ownEnd = mFirstRow + mRows;
    const int newAbove = static_cast<int>(std::min<std::int64_t>(halo, mFirstRow));
    const int newBelow = static_cast<int>(std::min<std::int64_t>(halo, gridRows() - ownEnd));
    const std::size_t rowFloats = 3 * static_cast<std::size_t>(w);

    const bool hasIntensity = mScan->hasIntensity;
    const std::size_t storedRows = static_cast<std::size_t>(newAbove + mRows + newBelow);
    std::vector<float> xyz, intensity;
    xyz.reserve(rowFloats * storedRows);
    if (hasIntensity) intensity.reserve(static_cast<std::size_t>(w) * storedRows);
    // Looked up by global row rather than by position in the lists, so a list that holds more
    // bands (or longer ones) than needed is fine, and a gap is caught instead of copied over.
    auto appendNeighbourRow = [&](const std::vector<const Payload*>& bands, std::int64_t gridRow) {
        for (const Payload* p : bands) {
            const ImageTile& band = asNeighbour(p, w);
            if (gridRow >= band.firstRow() && gridRow < band.firstRow() + band.rowCount()) {
                const int r = static_cast<int>(gridRow - band.firstRow());
                const float* src = band.row(r);
                xyz.insert(xyz.end(), src, src + rowFloats);
                if (hasIntensity) {
                    const float* level = band.intensityRow(r);
                    if (!level)
                        throw std::logic_error("withHalo: a neighbour band carries no intensity");
                    intensity.insert(intensity.end(), level, level + w);
                }
                return;
            }
        }
        throw std::logic_error("withHalo: no neighbour band holds row " + std::to_string(gridRow));
    };
    for (std::int64_t gridRow = mFirstRow - newAbove; gridRow < mFirstRow; ++gridRow)
        appendNeighbourRow(above, gridRow);
    xyz.insert(xyz.end(), row(0), row(0) + rowFloats * static_cast<std::size_t>(mRows));
    if (hasIntensity)
        intensity.insert(intensity.end(), intensityRow(0),
                         intensityRow(0) + static_cast<std::size_t>(w) * static_cast<std::size_t>(mRows));
    for (std::int64_t gridRow = ownEnd; gridRow < ownEnd + newBelow; ++gridRow)
        appendNeighbourRow(below, gridRow);

    return std::make_shared<ImageTile>(mScan, mFirstRow, mRows, newAbove, newBelow, std::move(xyz),
                                       std::move(intensity));
}

const ScanInfo& scanInfoOf(const StreamInfo& stream) {
    const auto* scan = dynamic_cast<const ScanInfo*>(stream.header.get());
    if (!scan)
        throw RuntimeError("stream '" + stream.name + "' carries " +
                           (stream.header ? "a '" + std::string(stream.header->kind()) + "' header"
                                          : std::string("no header")) +
                           ", but this operator needs a scan (scan_info) header");
    return *scan;
}

} // namespace rf
