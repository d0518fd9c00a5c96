/// @file
/// @brief PFM header parsing, row-band reads with pread, and atomic row-band writes.
#include "operators/support/quoted_text.h"
#include "operators/formats/pfm_format.h"

#include "engine/errors.h"

#include <algorithm>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string_view>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace rf {

static_assert(std::endian::native == std::endian::little,
              "PfmWriter writes host floats under a little-endian (-1.0) header");

namespace {

constexpr std::uint64_t kPixelBytes = 3 * sizeof(float);
/// A real header is under 40 bytes; more than this is garbage, not a header to keep scanning.
constexpr std::size_t kMaxHeaderBytes = 4096;

bool isSpace(char c) {
    return c == ' ' || c == '\t' || c == '\n' || c == '\v' || c == '\f' || c == '\r';
}


std::string dimensionRange() { return "1.." + std::to_string(kPfmMaxDimension); }

/// Pulls whitespace-separated tokens off the start of the file, throwing InputError at the
/// offset of whatever is wrong.
class HeaderScanner {
public:
    HeaderScanner(std::string file, std::string_view bytes, std::uint64_t fileSize)
        : mFile(std::move(file)), mBytes(bytes), mFileSize(fileSize) {}

    void expectMagic() {
        const std::string_view magic = "PF";
        const std::string_view head = mBytes.substr(0, magic.size());
        if (head == "Pf")
            fail(0, "'Pf' is a greyscale PFM (one channel); range images need the three-channel "
                    "'PF' (x, y, z per pixel)");
        if (head != magic.substr(0, head.size()))
            fail(0, "expected 'PF' (a three-channel PFM), found " + quotedForMessage(head));
        mPos = head.size();
        if (mPos < magic.size()) endOfHeader("the magic 'PF'");
        if (mPos == mBytes.size()) endOfHeader("whitespace after 'PF'");
        if (!isSpace(mBytes[mPos]))
            fail(mPos, "expected whitespace after 'PF', found " + quotedForMessage(mBytes.substr(mPos, 1)));
    }

    std::int64_t dimension(const char* what) {
        const auto [offset, text] = token(what);
        const bool negative = text.front() == '-';
        const std::string_view digits = negative ? text.substr(1) : text;
        if (digits.empty() ||
            !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; }))
            fail(offset, std::string(what) + " " + quotedForMessage(text) + " is not a whole number; " +
                             "expected " + dimensionRange());
        std::int64_t value = 0;
        for (char c : digits)
            value = std::min<std::int64_t>(value * 10 + (c - '0'), kPfmMaxDimension + 1);
        if (negative || value < 1 || value > kPfmMaxDimension)
            fail(offset,
                 std::string(what) + " " + quotedForMessage(text) + " must be " + dimensionRange() +
                     (value > kPfmMaxDimension ? " (larger is taken as a corrupt header)" : ""));
        return value;
    }

    double scale() {
        const auto [offset, text] = token("scale");
        double value = 0;
        const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
        if (ec == std::errc::invalid_argument || end != text.data() + text.size())
            fail(offset, "scale " + quotedForMessage(text) +
                             " is not a number; expected a non-zero number (negative = "
                             "little-endian data, positive = big-endian)");
        if (ec != std::errc() || value == 0 || !std::isfinite(value))
            fail(offset, "scale " + quotedForMessage(text) +
                             " must be a non-zero finite number (negative = little-endian data, "
                             "positive = big-endian)");
        return value;
    }

    /// The format allows exactly one whitespace byte between the scale and the data; token()
    /// already checked there is one.
    std::uint64_t dataOffset() const { return mPos + 1; }

private:
    struct Token {
        std::uint64_t offset;
        std::string_view text;
    };

    Token token(const char* what) {
        while (mPos < mBytes.size() && isSpace(mBytes[mPos])) ++mPos;
        if (mPos == mBytes.size()) endOfHeader(std::string("the ") + what);
        const std::size_t start = mPos;
        while (mPos < mBytes.size() && !isSpace(mBytes[mPos])) ++mPos;
        // Every header token is followed by whitespace, so ending here means a cut-off file.
        if (mPos == mBytes.size())
            endOfHeader("whitespace after the " + std::string(what) + " " +
                        quotedForMessage(mBytes.substr(start)));
        return {start, mBytes.substr(start, mPos - start)};
    }

    [[noreturn]] void endOfHeader(const std::string& expected) const {
        if (mBytes.size() < mFileSize)
            fail(mBytes.size(), "header is longer than " + std::to_string(kMaxHeaderBytes) +
                                    " bytes (still expecting " + expected + "); not a PFM file");
        fail(mBytes.size(),
             "file ends inside the PFM header, expected " + expected + "; the file is truncated");
    }

    [[noreturn]] void fail(std::uint64_t offset, const std::string& message) const {
        throw InputError(mFile, offset, message);
    }

    std::string mFile;
    std::string_view mBytes;
    std::uint64_t mFileSize;
    std::size_t mPos = 0;
};

/// Reads up to `size` bytes at `offset`, retrying short reads. @return bytes read (< size only
/// at end of file). @throw InputError on an I/O error.
std::size_t preadFully(const std::filesystem::path& path, int fd, void* data, std::size_t size,
                       std::uint64_t offset) {
    auto* p = static_cast<char*>(data);
    std::size_t done = 0;
    while (done < size) {
        const ssize_t n = ::pread(fd, p + done, size - done, static_cast<off_t>(offset + done));
        if (n < 0 && errno == EINTR) continue;
        if (n < 0)
            throw InputError(path.string(), offset + done,
                             std::string("cannot read: ") + std::strerror(errno));
        if (n == 0) break;
        done += static_cast<std::size_t>(n);
    }
    return done;
}

void swapBytes(float* values, std::size_t count) {
    for (std::size_t i = 0; i < count; ++i) {
        std::uint32_t bits;
        std::memcpy(&bits, &values[i], sizeof bits);
        bits = __builtin_bswap32(bits);
        std::memcpy(&values[i], &bits, sizeof bits);
    }
}

void checkRowRange(std::int64_t firstRow, int rows, std::int64_t height) {
    if (rows < 0 || firstRow < 0 || firstRow + rows > height)
        throw std::invalid_argument("PFM rows [" + std::to_string(firstRow) + ", " +
                                    std::to_string(firstRow + rows) + ") outside [0, " +
                                    std::to_string(height) + ")");
}

} // namespace

PfmReader::PfmReader(const std::filesystem::path& path) : mPath(path) {
    const std::string file = path.string();
    mFd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
    if (mFd < 0) throw InputError(file, 0, std::string("cannot open: ") + std::strerror(errno));
    try {
        struct stat st {};
        if (::fstat(mFd, &st) != 0)
            throw InputError(file, 0, std::string("cannot stat: ") + std::strerror(errno));
        if (!S_ISREG(st.st_mode)) throw InputError(file, 0, "not a regular file");
        const auto fileSize = static_cast<std::uint64_t>(st.st_size);

        std::string head(std::min<std::uint64_t>(fileSize, kMaxHeaderBytes), '\0');
        if (preadFully(path, mFd, head.data(), head.size(), 0) != head.size())
            throw InputError(file, 0, "file shrank while its header was read");
        HeaderScanner scanner(file, head, fileSize);
        scanner.expectMagic();
        mHeader.width = scanner.dimension("width");
        mHeader.height = scanner.dimension("height");
        mHeader.scale = scanner.scale();
        mHeader.littleEndian = mHeader.scale < 0;
        mHeader.dataOffset = scanner.dataOffset();

        const std::uint64_t dataBytes = static_cast<std::uint64_t>(mHeader.width) *
                                        static_cast<std::uint64_t>(mHeader.height) * kPixelBytes;
        const std::uint64_t expectedSize = mHeader.dataOffset + dataBytes;
        const std::string geometry = std::to_string(mHeader.width) + "x" +
                                     std::to_string(mHeader.height) + " pixels of 3 float32";
        if (fileSize < expectedSize)
            throw InputError(file, fileSize,
                             "file ends after " + std::to_string(fileSize - mHeader.dataOffset) +
                                 " of the " + std::to_string(dataBytes) +
                                 " data bytes its header promises (" + geometry +
                                 ", expected file size " + std::to_string(expectedSize) +
                                 "); the file is truncated");
        // Trailing bytes usually mean the data starts later than we think (e.g. "\r\n" after
        // the scale), so every pixel would be shifted: refuse rather than read garbage.
        if (fileSize > expectedSize)
            throw InputError(file, expectedSize,
                             "trailing data: " + std::to_string(fileSize - expectedSize) +
                                 " byte(s) after the " + geometry +
                                 " (a PFM header ends with exactly one whitespace byte after the "
                                 "scale; a \"\\r\\n\" line end shifts the data)");
    } catch (...) {
        ::close(mFd);
        throw;
    }
}

PfmReader::~PfmReader() {
    if (mFd >= 0) ::close(mFd);
}

std::uint64_t PfmReader::readRows(std::int64_t firstRow, int rows, float* xyz) const {
    checkRowRange(firstRow, rows, mHeader.height);
    const std::size_t rowFloats = 3 * static_cast<std::size_t>(mHeader.width);
    const std::size_t rowBytes = rowFloats * sizeof(float);
    const std::size_t bandBytes = rowBytes * static_cast<std::size_t>(rows);
    // Image rows [first, first+rows) are file rows [height-first-rows, height-first): one
    // contiguous read, then the rows are reversed in place.
    const std::uint64_t offset =
        mHeader.dataOffset +
        static_cast<std::uint64_t>(mHeader.height - firstRow - rows) * rowBytes;
    const std::size_t got = preadFully(mPath, mFd, xyz, bandBytes, offset);
    if (got != bandBytes)
        throw InputError(mPath.string(), offset + got,
                         "file ends early (" + std::to_string(got) + " of " +
                             std::to_string(bandBytes) +
                             " bytes of rows read); it changed after it was opened");
    for (int top = 0, bottom = rows - 1; top < bottom; ++top, --bottom)
        std::swap_ranges(xyz + rowFloats * static_cast<std::size_t>(top),
                         xyz + rowFloats * static_cast<std::size_t>(top + 1),
                         xyz + rowFloats * static_cast<std::size_t>(bottom));

    const std::size_t floats = rowFloats * static_cast<std::size_t>(rows);
    if (mHeader.littleEndian != (std::endian::native == std::endian::little))
        swapBytes(xyz, floats);

    std::uint64_t nonFinite = 0;
    for (float* p = xyz; p != xyz + floats; p += 3) {
        if (std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2])) continue;
        p[0] = p[1] = p[2] = 0.0f;
        ++nonFinite;
    }
    return nonFinite;
}

std::string pfmHeaderText(std::int64_t width, std::int64_t height) {
    return "PF\n" + std::to_string(width) + " " + std::to_string(height) + "\n-1.0\n";
}

PfmWriter::PfmWriter(const std::filesystem::path& path, std::int64_t width, std::int64_t height)
    : mFile(path), mWidth(width), mHeight(height) {
    if (width < 1 || width > kPfmMaxDimension || height < 1 || height > kPfmMaxDimension)
        throw std::invalid_argument("PfmWriter: " + std::to_string(width) + "x" +
                                    std::to_string(height) + " is outside 1.." +
                                    std::to_string(kPfmMaxDimension) + " per side");
    const std::string header = pfmHeaderText(width, height);
    mDataOffset = header.size();
    mFile.write(header.data(), header.size());
    mFile.resize(mDataOffset + static_cast<std::uint64_t>(width) *
                                   static_cast<std::uint64_t>(height) * kPixelBytes);
}

void PfmWriter::writeRows(std::int64_t firstRow, int rows, const float* xyz) {
    checkRowRange(firstRow, rows, mHeight);
    const std::size_t rowFloats = 3 * static_cast<std::size_t>(mWidth);
    const std::uint64_t rowBytes = rowFloats * sizeof(float);
    // Row by row, so a band needs no flipped copy.
    for (int r = 0; r < rows; ++r) {
        const auto fileRow = static_cast<std::uint64_t>(mHeight - 1 - (firstRow + r));
        mFile.writeAt(mDataOffset + fileRow * rowBytes,
                      xyz + rowFloats * static_cast<std::size_t>(r), rowBytes);
    }
}

void PfmWriter::commit() { mFile.commit(); }

} // namespace rf
