/// @file
/// @brief PTX point-line parsing, the one-pass file index, and column-cursor band reads.
#include "operators/support/quoted_text.h"
#include "operators/formats/ptx_format.h"

#include "engine/errors.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace rf {

namespace {

constexpr std::size_t kReadBlockBytes = std::size_t{1} << 20;
constexpr int kHeaderLines = 10;
constexpr const char* kPointShape = "expected 4 (x y z intensity) or 7 (x y z intensity r g b)";

bool isFieldSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

bool isBlank(std::string_view line) { return std::all_of(line.begin(), line.end(), isFieldSpace); }

/// The first kStored whitespace-separated fields of a line, and how many there are in all.
struct Fields {
    static constexpr int kStored = 8;
    std::array<std::string_view, kStored> token{};
    int count = 0;
};

Fields splitFields(std::string_view line) {
    Fields fields;
    std::size_t pos = 0;
    for (;;) {
        while (pos < line.size() && isFieldSpace(line[pos])) ++pos;
        if (pos == line.size()) break;
        const std::size_t start = pos;
        while (pos < line.size() && !isFieldSpace(line[pos])) ++pos;
        if (fields.count < Fields::kStored)
            fields.token[static_cast<std::size_t>(fields.count)] = line.substr(start, pos - start);
        ++fields.count;
    }
    return fields;
}

/// from_chars is locale-independent and exact, so the same text always gives the same bits.
std::optional<double> parseNumber(std::string_view text) {
    if (text.size() > 1 && text.front() == '+' && text[1] != '-' && text[1] != '+')
        text.remove_prefix(1);
    double value = 0;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (ec != std::errc() || end != text.data() + text.size()) return std::nullopt;
    return value;
}


std::string formatNumber(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", v);
    std::string s = buf;
    for (const char* pad : {"e-0", "e+0"})
        if (auto at = s.find(pad); at != std::string::npos) s.erase(at + 2, 1);
    return s;
}

/// atLine() takes an int; a line past INT_MAX is located by its byte offset instead.
[[noreturn]] void failAt(const std::string& file, std::int64_t line, std::uint64_t offset,
                         const std::string& message) {
    if (line > 0 && line <= INT_MAX)
        throw InputError::atLine(file, static_cast<int>(line), message);
    throw InputError(file, offset, message);
}

std::string scanPrefix(int scan) { return "scan " + std::to_string(scan) + ": "; }

int openRegularFile(const std::string& file, std::uint64_t& bytes) {
    const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throw InputError(file, 0, std::string("cannot open: ") + std::strerror(errno));
    struct stat st {};
    if (::fstat(fd, &st) != 0) {
        const int err = errno;
        ::close(fd);
        throw InputError(file, 0, std::string("cannot stat: ") + std::strerror(err));
    }
    if (!S_ISREG(st.st_mode)) {
        ::close(fd);
        throw InputError(file, 0, "not a regular file");
    }
    bytes = static_cast<std::uint64_t>(st.st_size);
    return fd;
}

/// Reads up to `size` bytes at `offset`, retrying short reads. @return bytes read (< size only
/// at end of file).
std::size_t preadFully(const std::string& file, int fd, char* data, std::size_t size,
                       std::uint64_t offset) {
    std::size_t done = 0;
    while (done < size) {
        const ssize_t n = ::pread(fd, data + done, size - done, static_cast<off_t>(offset + done));
        if (n < 0 && errno == EINTR) continue;
        if (n < 0)
            throw InputError(file, offset + done,
                             std::string("cannot read: ") + std::strerror(errno));
        if (n == 0) break;
        done += static_cast<std::size_t>(n);
    }
    return done;
}

/// Hands out the lines of a file in order, reading it in large blocks.
class LineReader {
public:
    LineReader(std::string file, int fd, std::uint64_t fileBytes)
        : mFile(std::move(file)), mFd(fd), mFileBytes(fileBytes),
          // A small file needs no full block: room for all of it and one line more.
          mBuffer(static_cast<std::size_t>(std::min<std::uint64_t>(fileBytes, kReadBlockBytes)) +
                  kPtxMaxLineBytes) {}

    /// Advances to the next line. @return false at the end of the file.
    bool next() {
        for (;;) {
            const char* begin = mBuffer.data() + mBegin;
            const auto* newline = static_cast<const char*>(std::memchr(begin, '\n', mEnd - mBegin));
            const std::size_t available =
                newline ? static_cast<std::size_t>(newline - begin) + 1 : mEnd - mBegin;
            if (available > kPtxMaxLineBytes) tooLong();
            if (newline || (mReadTo == mFileBytes && mEnd > mBegin)) {
                mLine = std::string_view(begin, newline ? available - 1 : available);
                mLineOffset = mBufferOffset + mBegin;
                mLineBytes = available;
                mBegin += available;
                ++mNumber;
                return true;
            }
            if (mReadTo == mFileBytes) return false;
            refill();
        }
    }

    std::string_view line() const { return mLine; }
    std::int64_t number() const { return mNumber; }
    std::uint64_t offset() const { return mLineOffset; }
    std::uint64_t endOffset() const { return mLineOffset + mLineBytes; }
    std::size_t bytes() const { return mLineBytes; }

private:
    void refill() {
        std::memmove(mBuffer.data(), mBuffer.data() + mBegin, mEnd - mBegin);
        mBufferOffset += mBegin;
        mEnd -= mBegin;
        mBegin = 0;
        const std::size_t want = static_cast<std::size_t>(
            std::min<std::uint64_t>(mBuffer.size() - mEnd, mFileBytes - mReadTo));
        const std::size_t got = preadFully(mFile, mFd, mBuffer.data() + mEnd, want, mReadTo);
        if (got != want) throw InputError(mFile, mReadTo + got, "file shrank while it was indexed");
        mEnd += got;
        mReadTo += got;
    }

    [[noreturn]] void tooLong() const {
        failAt(mFile, mNumber + 1, mBufferOffset + mBegin,
               "line is longer than " + std::to_string(kPtxMaxLineBytes) +
                   " bytes; a PTX line holds at most 10 numbers, so this is not a PTX file");
    }

    std::string mFile;
    int mFd;
    std::uint64_t mFileBytes;
    std::vector<char> mBuffer;
    std::uint64_t mBufferOffset = 0; ///< file offset of mBuffer[0]
    std::uint64_t mReadTo = 0;       ///< file offset just past the buffered bytes
    std::size_t mBegin = 0, mEnd = 0;
    std::string_view mLine;
    std::uint64_t mLineOffset = 0;
    std::size_t mLineBytes = 0;
    std::int64_t mNumber = 0;
};

double normalizedIntensity(double value, const PtxIntensityRange& range) {
    return (value - range.low) / (range.high - range.low);
}

class PtxIndexer {
public:
    PtxIndexer(const std::filesystem::path& path, const PtxIntensityRange* intensityRange)
        : mFile(path.string()), mFd(openRegularFile(mFile, mFileBytes)),
          mLines(mFile, mFd, mFileBytes), mIntensityRange(intensityRange) {}
    ~PtxIndexer() { ::close(mFd); }
    PtxIndexer(const PtxIndexer&) = delete;
    PtxIndexer& operator=(const PtxIndexer&) = delete;

    PtxFileIndex run(const std::filesystem::path& path) {
        PtxFileIndex index;
        index.path = path;
        index.fileBytes = mFileBytes;
        while (nextNonBlank()) {
            const int scan = static_cast<int>(index.scans.size());
            index.scans.push_back(readScan(scan));
        }
        if (index.scans.empty())
            fail(mLines.number() + 1, mFileBytes,
                 std::string(mFileBytes == 0 ? "file is empty" : "file holds only blank lines") +
                     "; expected a PTX scan (a header starting with the column count)");
        return index;
    }

private:
    bool nextNonBlank() {
        while (mLines.next())
            if (!isBlank(mLines.line())) return true;
        return false;
    }

    std::shared_ptr<const PtxScanIndex> readScan(int scan) {
        auto index = std::make_shared<PtxScanIndex>();
        index->scanInFile = scan;
        index->columns = dimension(scan, "columns", "the column count");
        headerLine(scan, 2, "the row count (points per column)");
        index->rows = dimension(scan, "rows", "the row count (points per column)");
        headerLine(scan, 3, "the scanner position (x y z)");
        numbers(scan, "scanner position", "x y z", index->scannerPosition.data(), 3);
        for (int axis = 0; axis < 3; ++axis) {
            const std::string what = "scanner axis " + std::to_string(axis + 1);
            headerLine(scan, 4 + axis, what + " (x y z)");
            numbers(scan, what, "x y z", index->scannerAxes.data() + 3 * axis, 3);
        }
        std::int64_t matrixLine = 0;
        std::uint64_t matrixOffset = 0;
        for (int row = 0; row < 4; ++row) {
            const std::string what = "matrix row " + std::to_string(row + 1);
            headerLine(scan, 7 + row, what + " (4 numbers)");
            if (row == 0) {
                matrixLine = mLines.number();
                matrixOffset = mLines.offset();
            }
            numbers(scan, what, "", index->fileMatrix.data() + 4 * row, 4);
        }
        checkRigid(scan, index->fileMatrix, matrixLine, matrixOffset);
        readPoints(scan, *index);
        return index;
    }

    /// Moves to header line `lineInHeader` (1-based) of the scan.
    void headerLine(int scan, int lineInHeader, const std::string& expected) {
        if (!mLines.next())
            fail(mLines.number() + 1, mFileBytes,
                 scanPrefix(scan) + "file ends inside the scan header, expected " + expected +
                     " (header line " + std::to_string(lineInHeader) + " of " +
                     std::to_string(kHeaderLines) + "); the file is truncated");
    }

    std::int64_t dimension(int scan, const char* name, const char* what) {
        const Fields fields = splitFields(mLines.line());
        const std::string range = "1.." + std::to_string(kPtxMaxDimension);
        if (fields.count != 1) {
            std::string hint;
            if (scan > 0 && std::string_view(name) == "columns" &&
                (fields.count == 4 || fields.count == 7))
                hint = " (this looks like a point line: does scan " + std::to_string(scan - 1) +
                       " hold more than its columns x rows points?)";
            failHere(scanPrefix(scan) + "expected 1 number (" + what + "), found " +
                     std::to_string(fields.count) + " field(s)" + hint);
        }
        const std::string_view text = fields.token[0];
        const bool negative = text.front() == '-';
        const std::string_view digits = negative ? text.substr(1) : text;
        if (digits.empty() ||
            !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; }))
            failHere(scanPrefix(scan) + name + " " + quotedForMessage(text) +
                     " is not a whole number; expected " + range);
        std::int64_t value = 0;
        for (char c : digits)
            value = std::min<std::int64_t>(value * 10 + (c - '0'), kPtxMaxDimension + 1);
        if (negative || value < 1 || value > kPtxMaxDimension)
            failHere(scanPrefix(scan) + name + " " + quotedForMessage(text) + " must be " + range +
                     (value > kPtxMaxDimension ? " (larger is taken as a corrupt header)" : ""));
        return value;
    }

    void numbers(int scan, const std::string& what, const char* shape, double* out, int count) {
        const Fields fields = splitFields(mLines.line());
        if (fields.count != count)
            failHere(scanPrefix(scan) + what + ": expected " + std::to_string(count) + " numbers" +
                     (*shape ? std::string(" (") + shape + ")" : std::string()) + ", found " +
                     std::to_string(fields.count) + " field(s)");
        for (int i = 0; i < count; ++i) {
            const std::string_view text = fields.token[static_cast<std::size_t>(i)];
            const std::optional<double> value = parseNumber(text);
            if (!value)
                failHere(scanPrefix(scan) + what + ": " + quotedForMessage(text) + " is not a number");
            if (!std::isfinite(*value))
                failHere(scanPrefix(scan) + what + ": " + quotedForMessage(text) +
                         " is not finite; header numbers must be finite");
            out[i] = *value;
        }
    }

    void checkRigid(int scan, const Matrix4& m, std::int64_t line, std::uint64_t offset) {
        const std::string where = scanPrefix(scan) + "the 4x4 matrix (this line and the next 3) ";
        const std::string tolerance = formatNumber(kPtxRigidTolerance);
        double lastColumn = std::abs(m[15] - 1.0);
        for (int r = 0; r < 3; ++r)
            lastColumn = std::max(lastColumn, std::abs(m[static_cast<std::size_t>(4 * r + 3)]));
        if (lastColumn > kPtxRigidTolerance)
            fail(line, offset,
                 where + "has last column " + formatNumber(m[3]) + " " + formatNumber(m[7]) + " " +
                     formatNumber(m[11]) + " " + formatNumber(m[15]) +
                     "; PTX puts the translation in the last row, so the last column must be "
                     "0 0 0 1 (within " +
                     tolerance + ")");
        const auto r = [&m](int i, int j) { return m[static_cast<std::size_t>(4 * i + j)]; };
        double orthogonality = 0;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) {
                double dot = 0;
                for (int k = 0; k < 3; ++k) dot += r(k, i) * r(k, j);
                orthogonality = std::max(orthogonality, std::abs(dot - (i == j ? 1.0 : 0.0)));
            }
        const double det = r(0, 0) * (r(1, 1) * r(2, 2) - r(1, 2) * r(2, 1)) -
                           r(0, 1) * (r(1, 0) * r(2, 2) - r(1, 2) * r(2, 0)) +
                           r(0, 2) * (r(1, 0) * r(2, 1) - r(1, 1) * r(2, 0));
        const double detError = std::abs(det - 1.0);
        if (orthogonality > kPtxRigidTolerance || detError > kPtxRigidTolerance)
            fail(line, offset,
                 where + "is not rigid: |R^T R - I| = " + formatNumber(orthogonality) +
                     ", |det R - 1| = " + formatNumber(detError) +
                     " (each must be <= " + tolerance + "; R is its upper-left 3x3)");
    }

    void readPoints(int scan, PtxScanIndex& index) {
        const std::int64_t points = index.columns * index.rows;
        index.firstPointLine = mLines.number() + 1;
        index.columnOffsets.reserve(static_cast<std::size_t>(index.columns) + 1);
        PtxPoint point;
        for (std::int64_t n = 0; n < points; ++n) {
            if (!mLines.next())
                fail(mLines.number() + 1, mFileBytes,
                     scanPrefix(scan) + "expected " + std::to_string(points) + " point lines (" +
                         std::to_string(index.columns) + " columns x " +
                         std::to_string(index.rows) + " rows), file ends after " +
                         std::to_string(n) + "; the file is truncated");
            if (n % index.rows == 0) index.columnOffsets.push_back(mLines.offset());
            if (const auto error = parsePtxPoint(mLines.line(), point))
                failHere(scanPrefix(scan) + *error);
            // Checked here too, so a bad intensity fails before any work, at its line. The
            // reader checks again (it is what decides), skipping points it reads as no return.
            const bool isMissing = point.xyz[0] == 0 && point.xyz[1] == 0 && point.xyz[2] == 0;
            const bool isFinite = std::isfinite(point.xyz[0]) && std::isfinite(point.xyz[1]) &&
                                  std::isfinite(point.xyz[2]);
            if (mIntensityRange && !isMissing && isFinite)
                if (const auto problem = ptxIntensityProblem(point.intensity, *mIntensityRange))
                    failHere(scanPrefix(scan) + *problem);
            index.maxPointLineBytes = std::max(index.maxPointLineBytes, mLines.bytes());
        }
        index.columnOffsets.push_back(mLines.endOffset());
    }

    [[noreturn]] void failHere(const std::string& message) const {
        fail(mLines.number(), mLines.offset(), message);
    }
    [[noreturn]] void fail(std::int64_t line, std::uint64_t offset,
                           const std::string& message) const {
        failAt(mFile, line, offset, message);
    }

    std::string mFile;
    std::uint64_t mFileBytes = 0;
    int mFd;
    LineReader mLines;
    const PtxIntensityRange* mIntensityRange;
};

/// Largest float magnitude: a coordinate beyond it would become inf in the tile.
constexpr double kFloatMax = static_cast<double>(std::numeric_limits<float>::max());

bool fitsFloat(const std::array<double, 3>& p) {
    return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]) &&
           std::abs(p[0]) <= kFloatMax && std::abs(p[1]) <= kFloatMax &&
           std::abs(p[2]) <= kFloatMax;
}

/// Writes p (mapped by `transform` if set) as a float pixel. A missing 0 0 0 point is never
/// transformed, so it stays no return. @return 1 if the point was non-finite (and so was stored
/// as no return), else 0.
int storePoint(std::array<double, 3> p, const std::optional<Matrix4>& transform, float* out) {
    const bool isMissing = p[0] == 0 && p[1] == 0 && p[2] == 0;
    if (!isMissing && transform) {
        const Matrix4& t = *transform;
        std::array<double, 3> q{};
        for (std::size_t i = 0; i < 3; ++i)
            q[i] = t[4 * i] * p[0] + t[4 * i + 1] * p[1] + t[4 * i + 2] * p[2] + t[4 * i + 3];
        p = q;
    }
    if (isMissing || !fitsFloat(p)) {
        out[0] = out[1] = out[2] = 0.0f;
        return isMissing ? 0 : 1;
    }
    for (std::size_t i = 0; i < 3; ++i) out[i] = static_cast<float>(p[i]);
    return 0;
}

} // namespace

std::optional<std::string> parsePtxPoint(std::string_view line, PtxPoint& point) {
    const Fields fields = splitFields(line);
    if (fields.count != 4 && fields.count != 7)
        return "point line has " + std::to_string(fields.count) + " field(s); " + kPointShape;
    static constexpr const char* kNames[] = {"x", "y", "z", "intensity", "r", "g", "b"};
    std::array<double, 7> values{};
    for (std::size_t i = 0; i < static_cast<std::size_t>(fields.count); ++i) {
        const std::optional<double> value = parseNumber(fields.token[i]);
        if (!value)
            return std::string(kNames[i]) + " " + quotedForMessage(fields.token[i]) + " is not a number";
        values[i] = *value;
    }
    point.xyz = {values[0], values[1], values[2]};
    point.intensity = values[3];
    point.hasColor = fields.count == 7;
    point.rgb = {0, 0, 0};
    if (point.hasColor)
        for (std::size_t i = 0; i < 3; ++i) {
            const double v = values[4 + i];
            if (!(v >= 0 && v <= 255 && v == std::floor(v)))
                return std::string(kNames[4 + i]) + " " + quotedForMessage(fields.token[4 + i]) +
                       " must be a whole number 0..255";
            point.rgb[i] = static_cast<int>(v);
        }
    return std::nullopt;
}

Matrix4 ptxToColumnVectorMatrix(const Matrix4& fileMatrix) {
    Matrix4 t{};
    for (std::size_t r = 0; r < 4; ++r)
        for (std::size_t c = 0; c < 4; ++c) t[4 * r + c] = fileMatrix[4 * c + r];
    return t;
}

PtxFileIndex indexPtxFile(const std::filesystem::path& path,
                          const PtxIntensityRange* intensityRange) {
    PtxIndexer indexer(path, intensityRange);
    return indexer.run(path);
}

std::optional<std::string> ptxIntensityProblem(double value, const PtxIntensityRange& range) {
    const double level = normalizedIntensity(value, range);
    if (level >= 0 && level <= 1) return std::nullopt;
    return "intensity " + formatParamValue(value) +
           (std::isfinite(value) ? " lies outside" : " is not a finite number within") +
           " read_ptx's intensity_range [" + formatParamValue(range.low) + ", " +
           formatParamValue(range.high) + "]; set intensity_range to the range this file uses "
           "(e.g. [-2048, 2047] for some older exports), or intensity: false to read no intensity";
}

PtxBandReader::PtxBandReader(const PtxFileIndex& file, std::shared_ptr<const PtxScanIndex> scan,
                             bool applyTransform)
    : mFile(file.path.string()), mScan(std::move(scan)) {
    if (!mScan) throw std::invalid_argument("PtxBandReader: no scan index");
    std::uint64_t bytes = 0;
    mFd = openRegularFile(mFile, bytes);
    if (bytes != file.fileBytes) {
        ::close(mFd);
        throw InputError(mFile, 0,
                         "is now " + std::to_string(bytes) + " bytes but was " +
                             std::to_string(file.fileBytes) +
                             " when the run started; the file changed during the run");
    }
    if (applyTransform) mTransform = ptxToColumnVectorMatrix(mScan->fileMatrix);
    mCursors.assign(mScan->columnOffsets.begin() + 1, mScan->columnOffsets.end());
}

PtxBandReader::~PtxBandReader() {
    if (mFd >= 0) ::close(mFd);
}

std::uint64_t PtxBandReader::readRows(std::int64_t firstRow, int rows, float* xyz,
                                      float* intensity, PtxIntensityRange range) {
    const PtxScanIndex& scan = *mScan;
    if (firstRow != mNextRow || rows < 0 || firstRow + rows > scan.rows)
        throw std::logic_error(
            "PtxBandReader: rows [" + std::to_string(firstRow) + ", " +
            std::to_string(firstRow + rows) + ") requested, expected the band from row " +
            std::to_string(mNextRow) + " within [0, " + std::to_string(scan.rows) + ")");
    const auto width = static_cast<std::size_t>(scan.columns);
    // Every line of the band is at most maxPointLineBytes, so this window ending at the cursor
    // always holds the whole band of a column and the line end before it (which tells where the
    // band's first line starts).
    const std::uint64_t window = static_cast<std::uint64_t>(rows) * scan.maxPointLineBytes + 1;
    const auto changed = [&](std::int64_t c, std::int64_t k, const std::string& what) {
        failAt(mFile, scan.pointLine(c, k), mCursors[static_cast<std::size_t>(c)],
               scanPrefix(scan.scanInFile) + what + "; the file changed since it was indexed");
    };
    std::uint64_t nonFinite = 0;
    PtxPoint point;
    for (std::size_t c = 0; c < width; ++c) {
        const std::uint64_t columnStart = scan.columnOffsets[c];
        const std::uint64_t end = mCursors[c];
        const std::uint64_t start = end - columnStart > window ? end - window : columnStart;
        mText.resize(static_cast<std::size_t>(end - start));
        if (preadFully(mFile, mFd, mText.data(), mText.size(), start) != mText.size())
            changed(static_cast<std::int64_t>(c), 0, "file ends early");
        const std::string_view text(mText.data(), mText.size());
        std::size_t pos = text.size();
        // Walking back from the cursor: the first line found is the band's top row.
        for (int r = 0; r < rows; ++r) {
            const std::int64_t k = scan.rows - 1 - (firstRow + r);
            std::size_t lineEnd = pos;
            if (lineEnd > 0 && text[lineEnd - 1] == '\n') --lineEnd;
            const std::size_t newline =
                lineEnd == 0 ? std::string_view::npos : text.rfind('\n', lineEnd - 1);
            if (newline == std::string_view::npos && start != columnStart)
                changed(static_cast<std::int64_t>(c), k,
                        "a point line is longer than when indexed");
            const std::size_t lineStart = newline == std::string_view::npos ? 0 : newline + 1;
            if ((start == columnStart && lineStart == 0) != (k == 0))
                changed(static_cast<std::int64_t>(c), k, "the column's lines moved");
            if (const auto error =
                    parsePtxPoint(text.substr(lineStart, lineEnd - lineStart), point))
                changed(static_cast<std::int64_t>(c), k, *error);
            pos = lineStart;

            const std::size_t pixel = static_cast<std::size_t>(r) * width + c;
            nonFinite += static_cast<std::uint64_t>(storePoint(point.xyz, mTransform, xyz + 3 * pixel));
            if (!intensity) continue;
            intensity[pixel] = 0.0f;
            if (!isReturn(xyz + 3 * pixel)) continue;
            if (const auto problem = ptxIntensityProblem(point.intensity, range))
                failAt(mFile, scan.pointLine(static_cast<std::int64_t>(c), k), start + lineStart,
                       scanPrefix(scan.scanInFile) + *problem);
            intensity[pixel] = static_cast<float>(normalizedIntensity(point.intensity, range));
        }
        mCursors[c] = start + pos;
    }
    mNextRow += rows;
    return nonFinite;
}

} // namespace rf
