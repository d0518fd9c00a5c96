/// @file
/// @brief Streaming PFM (portable float map) access for range images, row band by row band.
///
/// Format: ASCII header `PF\n<width> <height>\n<scale>\n` (any whitespace between tokens, as
/// written by common tools), then width*height*3 float32, rows stored BOTTOM to TOP; a negative
/// scale means little-endian data, positive big-endian. `Pf` (grey, one float per pixel) is
/// recognised and rejected: range images need three channels. We always write `-1.0`.
/// Rows in this API are image rows with row 0 at the TOP (see range_image.h); the flip to file
/// order happens here and nowhere else.
#pragma once

#include "engine/atomic_file.h"

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

namespace rf {

/// Largest accepted width or height; a header beyond it is taken as corrupt, not allocated.
inline constexpr std::int64_t kPfmMaxDimension = 1'000'000;

struct PfmHeader {
    std::int64_t width = 0, height = 0;
    bool littleEndian = true;
    double scale = -1.0;
    std::uint64_t dataOffset = 0;  ///< byte offset of the first float
};

/// Reads row bands of a PFM file with pread: memory is only what the caller asks for.
/// Thread-compatible: one reader per thread, or external ordering.
class PfmReader {
public:
    /// Opens and checks the header and that the file holds all the data it promises.
    /// @throw InputError "FILE: offset N: ..." for a bad magic (and a grey `Pf`), bad or absurd
    /// dimensions (1..kPfmMaxDimension), a bad scale, or a file shorter than its header says.
    explicit PfmReader(const std::filesystem::path& path);
    ~PfmReader();
    PfmReader(const PfmReader&) = delete;
    PfmReader& operator=(const PfmReader&) = delete;

    const PfmHeader& header() const { return mHeader; }
    const std::filesystem::path& path() const { return mPath; }

    /// Reads image rows [firstRow, firstRow + rows) into `xyz` (3*width*rows floats, top row
    /// first, host byte order). NaN/inf coordinates become (0,0,0) (no return); their pixel count
    /// is returned. @throw InputError on a short read (file changed since open).
    std::uint64_t readRows(std::int64_t firstRow, int rows, float* xyz) const;

private:
    std::filesystem::path mPath;
    PfmHeader mHeader;
    int mFd = -1;
};

/// Writes a PFM file atomically, rows in any order (each row band lands at its file offset).
class PfmWriter {
public:
    /// @throw RuntimeError naming the path if it cannot be created.
    PfmWriter(const std::filesystem::path& path, std::int64_t width, std::int64_t height);
    /// Rows [firstRow, firstRow + rows), top row first, 3*width*rows floats.
    void writeRows(std::int64_t firstRow, int rows, const float* xyz);
    /// Publishes the file under its final name (call after every row is written).
    void commit();

private:
    AtomicFile mFile;
    std::int64_t mWidth, mHeight;
    std::uint64_t mDataOffset;
};

/// The header text we write for a width × height little-endian file.
std::string pfmHeaderText(std::int64_t width, std::int64_t height);

} // namespace rf
