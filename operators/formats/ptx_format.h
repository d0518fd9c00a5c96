/// @file
/// @brief Leica PTX (ASCII) scans: a one-pass index of a file's scans and columns, and a reader
/// that turns the column-major point lines into row bands with bounded memory.
///
/// Format. A file holds one or more scans, one after the other. A scan is a 10-line header then
/// its point lines; line numbers below are relative to the scan's first line:
///   1      `columns`                      whole number, 1..kPtxMaxDimension
///   2      `rows` (points per column)     whole number, 1..kPtxMaxDimension
///   3      `x y z`    scanner position in the registered frame
///   4–6    `x y z`    the scanner's axes (informational: parsed and checked, not used)
///   7–10   `a b c d`  4×4 matrix M, row-major as written, in the ROW-vector convention: a point
///                     p (row vector, scanner frame) is registered as p' = (p, 1) · M, so the
///                     translation is the LAST ROW and the last column is 0 0 0 1.
///   11…    columns × rows point lines `x y z intensity` or `x y z intensity r g b`
///          (metres in the scanner frame; intensity any number; r g b whole numbers 0..255).
/// Numbers are separated by spaces or tabs; a line ends in "\n" or "\r\n" (the file's last line
/// may lack it); blank lines are allowed between scans and at the end of the file, nowhere else.
/// Non-finite header numbers are errors; `nan`/`inf` in a point's x, y or z make it a
/// non-finite point (read as no return and counted, as read_pfm does).
///
/// Grid layout (the choice every reader of this file relies on). Points are written column by
/// column: point line n (0-based within the scan) is file column c = n / rows and position
/// k = n % rows within that column. Cyclone writes each column from the BOTTOM of the scan
/// (lowest elevation) up, so with row 0 at the top (range_image.h) point (c, k) lands in image
/// pixel (i, j) = (c, rows − 1 − k): the first point line is the bottom-left pixel, the last
/// point line the top-right one. Columns are not reordered: file column c is image column c.
///
/// Missing returns. A point `0 0 0` (intensity usually 0.5) is a missing return and stays the
/// no-return pixel (0, 0, 0) in place, so the grid keeps its shape (PDAL drops these points and
/// loses the grid). Its intensity, like that of a non-finite point, is read as 0.
///
/// Intensity. Cyclone writes it as a number in [0, 1]; other exporters use other ranges (e.g.
/// -2048..2047). The reader maps a given range [low, high] linearly onto [0, 1] (range_image.h's
/// convention); a value outside the range is an error at its line.
///
/// Messages. Errors read "FILE:LINE: scan K: what is wrong; what is valid" with the 1-based
/// line number in the file (past line INT_MAX, "FILE: offset N: ..." with the byte offset).
/// Scans are numbered from 0 in their order in the file, as in read_ptx's stream names.
#pragma once

#include "operators/range_image/range_image.h"

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace rf {

/// Largest accepted `columns` or `rows`; beyond it the header is taken as corrupt.
inline constexpr std::int64_t kPtxMaxDimension = 1'000'000;
/// Longest accepted line, terminator included; a longer one is not PTX (and bounds buffers).
inline constexpr std::size_t kPtxMaxLineBytes = 4096;
/// Most the header matrix may deviate from a rigid motion: max |(RᵀR − I)ᵢⱼ|, |det R − 1| and
/// each entry of the last column against 0 0 0 1. Looser than transform's 1e-6 because Cyclone
/// prints matrices with 6 decimals, which alone puts RᵀR − I near 1e-6.
inline constexpr double kPtxRigidTolerance = 1e-4;

/// One parsed point line.
struct PtxPoint {
    std::array<double, 3> xyz{0, 0, 0}; ///< metres, scanner frame; may be non-finite
    double intensity = 0;               ///< as written; PtxBandReader normalizes it
    bool hasColor = false;
    std::array<int, 3> rgb{0, 0, 0}; ///< 0..255 when hasColor
};

/// The intensity values a file uses, mapped onto [0, 1] when read.
struct PtxIntensityRange {
    double low = 0, high = 1;  ///< low < high, both finite
};

/// Parses one point line (without its terminator; a trailing '\r' is ignored).
/// @return nullopt on success, else what is wrong and what is valid, without location
/// (e.g. "point line has 5 numbers; expected 4 (x y z intensity) or 7 (x y z intensity r g b)").
std::optional<std::string> parsePtxPoint(std::string_view line, PtxPoint& point);

/// Where one scan sits in its file, found by indexPtxFile(). Immutable once built.
struct PtxScanIndex {
    int scanInFile = 0;                             ///< 0-based order in the file
    std::int64_t columns = 0, rows = 0;             ///< image width and height
    std::array<double, 3> scannerPosition{0, 0, 0}; ///< header line 3 (registered frame)
    std::array<double, 9> scannerAxes{};            ///< header lines 4–6, row by row as written
    Matrix4 fileMatrix = kIdentity4; ///< header lines 7–10 exactly as written (p' = p · M)
    std::int64_t firstPointLine = 0; ///< 1-based file line of the first point
    /// Byte offset of each column's first point line, plus one entry for the end of the point
    /// block (just past the last point line's terminator): columns + 1 entries, increasing.
    std::vector<std::uint64_t> columnOffsets;
    std::size_t maxPointLineBytes = 0; ///< longest point line, terminator included

    /// The 1-based file line of point k (0..rows-1) of file column c.
    std::int64_t pointLine(std::int64_t c, std::int64_t k) const {
        return firstPointLine + c * rows + k;
    }
};

/// Every scan of one file, in file order.
struct PtxFileIndex {
    std::filesystem::path path;
    std::uint64_t fileBytes = 0; ///< size when indexed, to notice a file that changed
    std::vector<std::shared_ptr<const PtxScanIndex>> scans;
};

/// M (row-vector convention, as written in PTX) → the row-major column-vector matrix of
/// range_image.h (p' = T p): the transpose.
Matrix4 ptxToColumnVectorMatrix(const Matrix4& fileMatrix);

/// Reads the whole file once, sequentially (1 MiB buffered preads), checking every line, and
/// records each scan's header and column offsets. Memory: the buffer plus 8 bytes per column.
/// @throw InputError at the exact line for: a header line with the wrong count of numbers or a
/// non-numeric or non-finite one; columns or rows outside 1..kPtxMaxDimension or not whole; a
/// matrix that is not rigid within kPtxRigidTolerance (naming the measured deviation); a point
/// line that parsePtxPoint() rejects; a line longer than kPtxMaxLineBytes; a file that ends
/// inside a header or before columns × rows point lines (at the first missing line); a file
/// with no scan. InputError at offset 0 if the file cannot be opened or is not a regular file.
/// With `intensityRange`, also a return (not 0 0 0, finite x y z) whose intensity
/// ptxIntensityProblem() rejects.
PtxFileIndex indexPtxFile(const std::filesystem::path& path,
                          const PtxIntensityRange* intensityRange = nullptr);

/// Why `value` cannot be read with `range` (outside it, or not a finite number, with what to
/// set), or nullopt when it maps into [0, 1].
std::optional<std::string> ptxIntensityProblem(double value, const PtxIntensityRange& range);

/// Reads one scan as consecutive row bands, top band first, with one byte cursor per column.
/// Because each column is stored bottom first, the top rows are at the END of each column's
/// lines: every band reads, for each column, the lines just before that column's cursor (one
/// pread each) and moves the cursor back, so each line is read once and memory is the cursors
/// plus one column's band of text. Thread-compatible: one reader per stream.
class PtxBandReader {
public:
    /// Opens `file.path` again for this scan. With `applyTransform`, points are mapped to the
    /// registered frame by the scan's matrix (in double, then rounded to float).
    /// @throw InputError at offset 0 if the file cannot be opened or its size differs from
    /// `file.fileBytes` (it changed since it was indexed).
    PtxBandReader(const PtxFileIndex& file, std::shared_ptr<const PtxScanIndex> scan,
                  bool applyTransform);
    ~PtxBandReader();
    PtxBandReader(const PtxBandReader&) = delete;
    PtxBandReader& operator=(const PtxBandReader&) = delete;

    /// Image rows [firstRow, firstRow + rows) into `xyz` (3 * columns * rows floats, top row
    /// first) and, if not null, their intensities into `intensity` (columns * rows floats, same
    /// order), mapped from `range` onto [0, 1], 0 for a pixel without a return. Bands must follow
    /// each other from row 0: firstRow == nextRow().
    /// Missing (0,0,0) points stay (0,0,0) and are never transformed; points with a non-finite
    /// x, y or z (or one that becomes non-finite in float) are written as (0,0,0) and counted.
    /// @return the count of non-finite points. @throw std::logic_error for a band out of order
    /// or range; InputError at the line if the text is no longer what was indexed, or if a
    /// return's intensity lies outside `range` (or is not a number).
    std::uint64_t readRows(std::int64_t firstRow, int rows, float* xyz, float* intensity = nullptr,
                           PtxIntensityRange range = {});

    std::int64_t nextRow() const { return mNextRow; }

private:
    std::string mFile;
    std::shared_ptr<const PtxScanIndex> mScan;
    std::optional<Matrix4> mTransform;   ///< column-vector convention; empty = scanner frame
    std::vector<std::uint64_t> mCursors; ///< per column: end of its still unread lines
    std::vector<char> mText;             ///< one column's band of lines
    std::int64_t mNextRow = 0;
    int mFd = -1;
};

} // namespace rf
