/// @file
/// @brief PLY writing straight into an AtomicFile (a header of fixed length, vertices as they
/// come, faces from memory or a temporary at commit), and a strict reader for what we write.
#include "operators/support/quoted_text.h"
#include "operators/formats/ply_format.h"

#include "engine/atomic_file.h"
#include "engine/errors.h"
#include "engine/operator.h"
#include "engine/spill.h"

#include <algorithm>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string_view>
#include <system_error>

#include <fcntl.h>
#include <unistd.h>

namespace rf {

static_assert(std::endian::native == std::endian::little,
              "PLY data is written and read as host floats and ints under binary_little_endian");
static_assert(sizeof(std::array<float, 3>) == 12, "vertices are written as they lie in memory");

namespace {

constexpr std::uint64_t kFaceRecordBytes = 1 + 3 * sizeof(std::int32_t);

std::string_view formatName(PlyEncoding encoding) {
    return encoding == PlyEncoding::Ascii ? "ascii" : "binary_little_endian";
}


std::vector<std::string_view> splitTokens(std::string_view line) {
    std::vector<std::string_view> tokens;
    std::size_t pos = 0;
    while (pos < line.size()) {
        while (pos < line.size() && (line[pos] == ' ' || line[pos] == '\t')) ++pos;
        const std::size_t start = pos;
        while (pos < line.size() && line[pos] != ' ' && line[pos] != '\t') ++pos;
        if (pos > start) tokens.push_back(line.substr(start, pos - start));
    }
    return tokens;
}

struct Line {
    std::uint64_t offset = 0;
    std::string_view text;  ///< without "\n" and a "\r" before it
};

/// Walks a file's bytes line by line and reports problems at byte offsets.
class LineCursor {
public:
    LineCursor(std::string file, std::string_view bytes) : mFile(std::move(file)), mBytes(bytes) {}

    /// The next "\n"-terminated line; `what` says what was expected if the file ends first.
    Line next(const std::string& what) {
        const std::size_t end = mBytes.find('\n', mPos);
        if (end == std::string_view::npos)
            fail(mBytes.size(), "file ends inside " + what + "; the file is truncated");
        Line line{mPos, mBytes.substr(mPos, end - mPos)};
        if (!line.text.empty() && line.text.back() == '\r') line.text.remove_suffix(1);
        mPos = end + 1;
        return line;
    }

    std::size_t pos() const { return mPos; }
    bool atEnd() const { return mPos == mBytes.size(); }

    [[noreturn]] void fail(std::uint64_t offset, const std::string& message) const {
        throw InputError(mFile, offset, message);
    }

private:
    std::string mFile;
    std::string_view mBytes;
    std::size_t mPos = 0;
};

/// Offset of `token` inside the file, given the line it was split from.
std::uint64_t offsetOf(const Line& line, std::string_view token) {
    return line.offset + static_cast<std::uint64_t>(token.data() - line.text.data());
}

struct PlyHeader {
    PlyEncoding encoding = PlyEncoding::BinaryLittleEndian;
    std::uint64_t vertices = 0, faces = 0;
    std::size_t vertexProperties = 0;      ///< float properties per vertex
    std::array<std::size_t, 3> xyzIndex{};  ///< which of them are x, y, z
    bool hasNormals = false;                ///< nx, ny and nz are all declared
    std::array<std::size_t, 3> normalIndex{};
    bool hasConfidence = false;
    std::size_t confidenceIndex = 0;
    std::uint64_t dataOffset = 0;
};

std::uint64_t parseCount(LineCursor& cursor, const Line& line, std::string_view token,
                         std::string_view element) {
    std::uint64_t value = 0;
    const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (ec != std::errc() || end != token.data() + token.size() || value > kPlyMaxElements)
        cursor.fail(offsetOf(line, token),
                    "count " + quotedForMessage(token, 40) + " of element '" + std::string(element) +
                        "' must be a whole number 0.." + std::to_string(kPlyMaxElements));
    return value;
}

PlyHeader parseHeader(LineCursor& cursor) {
    const Line magic = cursor.next("the magic line 'ply'");
    if (magic.text != "ply")
        cursor.fail(0, "expected the magic line 'ply' (a PLY file), found " + quotedForMessage(magic.text, 40));

    PlyHeader header;
    bool hasFormat = false;
    enum class Element { None, Vertex, Face } element = Element::None;
    std::vector<std::string_view> vertexNames;
    bool hasFaceList = false;
    const std::string propertyHelp =
        "valid: 'property float <name>' in element vertex, 'property list uchar int "
        "vertex_indices' in element face";

    for (;;) {
        const Line line = cursor.next("the PLY header (no 'end_header' line)");
        const auto tokens = splitTokens(line.text);
        const std::string_view keyword = tokens.empty() ? std::string_view() : tokens[0];
        if (keyword == "end_header" && tokens.size() == 1) break;
        if (keyword == "comment" || keyword == "obj_info") continue;
        if (keyword == "format") {
            if (hasFormat || element != Element::None)
                cursor.fail(line.offset, "'format' must come once, before any element");
            if (tokens.size() != 3 || tokens[2] != "1.0" ||
                (tokens[1] != "ascii" && tokens[1] != "binary_little_endian"))
                cursor.fail(line.offset, "unsupported format line " + quotedForMessage(line.text, 40) +
                                             "; valid: 'format ascii 1.0', 'format "
                                             "binary_little_endian 1.0'");
            header.encoding =
                tokens[1] == "ascii" ? PlyEncoding::Ascii : PlyEncoding::BinaryLittleEndian;
            hasFormat = true;
        } else if (keyword == "element") {
            if (!hasFormat) cursor.fail(line.offset, "'element' before the 'format' line");
            if (tokens.size() != 3)
                cursor.fail(line.offset, "expected 'element <name> <count>', found " +
                                             quotedForMessage(line.text, 40));
            if (tokens[1] == "vertex" && element == Element::None) {
                element = Element::Vertex;
                header.vertices = parseCount(cursor, line, tokens[2], tokens[1]);
            } else if (tokens[1] == "face" && element == Element::Vertex) {
                element = Element::Face;
                header.faces = parseCount(cursor, line, tokens[2], tokens[1]);
            } else {
                cursor.fail(line.offset, "unexpected element " + quotedForMessage(tokens[1], 40) +
                                             "; valid: element vertex, then optionally element "
                                             "face, each once");
            }
        } else if (keyword == "property") {
            if (element == Element::Vertex) {
                if (tokens.size() != 3 || (tokens[1] != "float" && tokens[1] != "float32"))
                    cursor.fail(line.offset,
                                "unsupported vertex property " + quotedForMessage(line.text, 40) + "; " +
                                    propertyHelp);
                if (std::find(vertexNames.begin(), vertexNames.end(), tokens[2]) !=
                    vertexNames.end())
                    cursor.fail(offsetOf(line, tokens[2]),
                                "vertex property " + quotedForMessage(tokens[2], 40) + " is declared twice");
                vertexNames.push_back(tokens[2]);
            } else if (element == Element::Face) {
                const bool isFaceList = tokens.size() == 5 && tokens[1] == "list" &&
                                        (tokens[2] == "uchar" || tokens[2] == "uint8") &&
                                        (tokens[3] == "int" || tokens[3] == "int32") &&
                                        tokens[4] == "vertex_indices";
                if (!isFaceList || hasFaceList)
                    cursor.fail(line.offset, "unsupported face property " + quotedForMessage(line.text, 40) +
                                                 "; " + propertyHelp + " (once)");
                hasFaceList = true;
            } else {
                cursor.fail(line.offset, "'property' before any element");
            }
        } else {
            cursor.fail(line.offset, "unknown header line " + quotedForMessage(line.text, 40) +
                                         "; valid: format, comment, obj_info, element, "
                                         "property, end_header");
        }
    }

    const std::uint64_t end = cursor.pos();
    if (!hasFormat) cursor.fail(end, "the header has no 'format' line");
    if (element == Element::None) cursor.fail(end, "the header has no 'element vertex'");
    const char* axes[3] = {"x", "y", "z"};
    for (std::size_t a = 0; a < 3; ++a) {
        const auto it = std::find(vertexNames.begin(), vertexNames.end(), axes[a]);
        if (it == vertexNames.end())
            cursor.fail(end, std::string("element vertex has no float property '") + axes[a] +
                                 "'; valid: float x, y and z");
        header.xyzIndex[a] = static_cast<std::size_t>(it - vertexNames.begin());
    }
    const auto indexOf = [&](std::string_view name) {
        return static_cast<std::size_t>(std::find(vertexNames.begin(), vertexNames.end(), name) -
                                        vertexNames.begin());
    };
    header.normalIndex = {indexOf("nx"), indexOf("ny"), indexOf("nz")};
    header.hasNormals = std::all_of(header.normalIndex.begin(), header.normalIndex.end(),
                                    [&](std::size_t k) { return k < vertexNames.size(); });
    header.confidenceIndex = indexOf("confidence");
    header.hasConfidence = header.confidenceIndex < vertexNames.size();
    if (element == Element::Face && !hasFaceList)
        cursor.fail(end, "element face has no 'property list uchar int vertex_indices'");
    header.vertexProperties = vertexNames.size();
    header.dataOffset = end;
    return header;
}

/// Sizes the mesh's vertex arrays for the properties the header declares.
void resizeVertices(const PlyHeader& header, PlyMesh& mesh) {
    mesh.vertices.resize(header.vertices);
    if (header.hasNormals) mesh.normals.resize(header.vertices);
    if (header.hasConfidence) mesh.confidence.resize(header.vertices);
}

/// Stores vertex v from its property values, `values[k]` being the k-th declared property.
template <class Value> void storeVertex(const PlyHeader& header, std::uint64_t v, Value values,
                                        PlyMesh& mesh) {
    for (std::size_t a = 0; a < 3; ++a) {
        mesh.vertices[v][a] = values(header.xyzIndex[a]);
        if (header.hasNormals) mesh.normals[v][a] = values(header.normalIndex[a]);
    }
    if (header.hasConfidence) mesh.confidence[v] = values(header.confidenceIndex);
}

void checkIndex(LineCursor& cursor, std::uint64_t offset, std::int64_t index, std::uint64_t face,
                std::uint64_t vertices) {
    if (index < 0 || static_cast<std::uint64_t>(index) >= vertices)
        cursor.fail(offset, "face " + std::to_string(face) + " names vertex " +
                                std::to_string(index) + "; valid: 0.." +
                                (vertices == 0 ? std::string("(none, there are no vertices)")
                                               : std::to_string(vertices - 1)));
}

void readBinaryData(LineCursor& cursor, std::string_view bytes, const PlyHeader& header,
                    PlyMesh& mesh) {
    const std::uint64_t vertexBytes = 4 * header.vertexProperties;
    const std::uint64_t expected =
        header.dataOffset + header.vertices * vertexBytes + header.faces * kFaceRecordBytes;
    if (bytes.size() != expected)
        cursor.fail(std::min<std::uint64_t>(bytes.size(), expected),
                    "header promises " + std::to_string(header.vertices) + " vertices and " +
                        std::to_string(header.faces) + " faces = " + std::to_string(expected) +
                        " bytes (" + std::to_string(header.dataOffset) + " of header, " +
                        std::to_string(vertexBytes) + " per vertex, " +
                        std::to_string(kFaceRecordBytes) + " per face), file has " +
                        std::to_string(bytes.size()) +
                        (bytes.size() < expected ? "; the file is truncated"
                                                 : "; trailing data after the last face"));

    resizeVertices(header, mesh);
    std::uint64_t at = header.dataOffset;
    for (std::uint64_t v = 0; v < header.vertices; ++v) {
        storeVertex(header, v, [&](std::size_t k) {
            float value = 0;
            std::memcpy(&value, bytes.data() + at + 4 * k, 4);
            return value;
        }, mesh);
        at += vertexBytes;
    }
    mesh.faces.resize(header.faces);
    for (std::uint64_t f = 0; f < header.faces; ++f) {
        const auto corners = static_cast<unsigned char>(bytes[at]);
        if (corners != 3)
            cursor.fail(at, "face " + std::to_string(f) + " has " + std::to_string(corners) +
                                " vertices; only triangles (3) are read");
        for (std::size_t c = 0; c < 3; ++c) {
            const std::uint64_t indexAt = at + 1 + 4 * c;
            std::int32_t index = 0;
            std::memcpy(&index, bytes.data() + indexAt, 4);
            checkIndex(cursor, indexAt, index, f, header.vertices);
            mesh.faces[f][c] = static_cast<std::uint32_t>(index);
        }
        at += kFaceRecordBytes;
    }
}

template <class T>
T parseNumber(LineCursor& cursor, const Line& line, std::string_view token, const char* what) {
    T value{};
    const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (ec != std::errc() || end != token.data() + token.size())
        cursor.fail(offsetOf(line, token), quotedForMessage(token, 40) + " is not a valid " + what);
    return value;
}

/// The fewest bytes ASCII data for the header's counts can take: a vertex line holds at least
/// one digit and one separator (or its "\n") per property, a face line "3 a b c\n" 8 bytes.
std::uint64_t leastAsciiDataBytes(const PlyHeader& header) {
    return header.vertices * 2 * header.vertexProperties + header.faces * 8;
}

void readAsciiData(LineCursor& cursor, std::string_view bytes, const PlyHeader& header,
                   PlyMesh& mesh) {
    // The arrays are sized from the header's counts, so the counts must first be ones the data
    // can hold: a small file claiming 2^31 vertices must not allocate tens of GB.
    const std::uint64_t available = bytes.size() - header.dataOffset;
    const std::uint64_t least = leastAsciiDataBytes(header);
    if (available < least)
        cursor.fail(bytes.size(),
                    "header promises " + std::to_string(header.vertices) + " vertices and " +
                        std::to_string(header.faces) + " faces, which take at least " +
                        std::to_string(least) + " bytes of ASCII data (" +
                        std::to_string(2 * header.vertexProperties) + " per vertex, 8 per " +
                        "face), but the file has " + std::to_string(available) +
                        " after the header; the file is truncated or its counts are wrong");
    resizeVertices(header, mesh);
    std::vector<float> values(header.vertexProperties);
    for (std::uint64_t v = 0; v < header.vertices; ++v) {
        const Line line = cursor.next("vertex " + std::to_string(v) + " of " +
                                      std::to_string(header.vertices));
        const auto tokens = splitTokens(line.text);
        if (tokens.size() != header.vertexProperties)
            cursor.fail(line.offset, "vertex " + std::to_string(v) + " has " +
                                         std::to_string(tokens.size()) + " values; expected " +
                                         std::to_string(header.vertexProperties) +
                                         " on one line");
        for (std::size_t k = 0; k < tokens.size(); ++k)
            values[k] = parseNumber<float>(cursor, line, tokens[k], "float");
        storeVertex(header, v, [&](std::size_t k) { return values[k]; }, mesh);
    }
    mesh.faces.resize(header.faces);
    for (std::uint64_t f = 0; f < header.faces; ++f) {
        const Line line =
            cursor.next("face " + std::to_string(f) + " of " + std::to_string(header.faces));
        const auto tokens = splitTokens(line.text);
        if (tokens.empty() || tokens[0] != "3" || tokens.size() != 4)
            cursor.fail(line.offset, "face " + std::to_string(f) + " is " + quotedForMessage(line.text, 40) +
                                         "; expected a triangle '3 a b c' on one line");
        for (std::size_t c = 0; c < 3; ++c) {
            const auto index = parseNumber<std::int64_t>(cursor, line, tokens[c + 1], "index");
            checkIndex(cursor, offsetOf(line, tokens[c + 1]), index, f, header.vertices);
            mesh.faces[f][c] = static_cast<std::uint32_t>(index);
        }
    }
    if (!cursor.atEnd()) cursor.fail(cursor.pos(), "trailing data after the last face");
}

} // namespace

std::string plyHeaderText(PlyEncoding encoding, std::uint64_t vertices, std::uint64_t faces,
                          PlyVertexExtras extras) {
    const std::string vertexCount = std::to_string(vertices);
    const std::string faceCount = std::to_string(faces);
    // Both counts fit kPlyMaxElements (10 digits): the padding keeps the length fixed.
    constexpr std::size_t kCountDigits = 2 * 10;
    const std::size_t padding =
        kCountDigits - std::min(kCountDigits, vertexCount.size() + faceCount.size());
    return "ply\nformat " + std::string(formatName(encoding)) + " 1.0\ncomment rangeflow" +
           std::string(padding, ' ') + "\nelement vertex " + vertexCount +
           "\nproperty float x\nproperty float y\nproperty float z\n" +
           (extras.normals ? "property float nx\nproperty float ny\nproperty float nz\n" : "") +
           (extras.confidence ? "property float confidence\n" : "") + "element face " +
           faceCount + "\nproperty list uchar int vertex_indices\nend_header\n";
}

void PlyFaceRecords::serialize(std::vector<std::byte>& out) const {
    const auto* bytes = reinterpret_cast<const std::byte*>(mRecords.data());
    out.insert(out.end(), bytes, bytes + mRecords.size());
}

PayloadPtr PlyFaceRecords::decode(std::span<const std::byte> bytes) {
    return std::make_shared<PlyFaceRecords>(
        std::string(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

PlyWriter::PlyWriter(std::filesystem::path path, PlyEncoding encoding, PlyVertexExtras extras,
                     PlyFaceMemory faceMemory)
    : mPath(std::move(path)), mEncoding(encoding), mExtras(extras), mFaceMemory(faceMemory) {
    if (!mPath.has_filename())
        throw RuntimeError(mPath.string() + ": cannot write a PLY file here: the path names no file");
    // AtomicFile makes the folder and, once per folder and process, sweeps dead temporaries.
    mFile = std::make_unique<AtomicFile>(mPath);
    // Room for the header, written at complete(): left unwritten, so that each byte is written
    // once and the file's CRC is summed as it goes (AtomicFile::content()).
    mFile->resize(plyHeaderText(mEncoding, 0, 0, mExtras).size());
}

PlyWriter::~PlyWriter() { removeFaceTemporary(); }

void PlyWriter::removeFaceTemporary() noexcept {
    if (mFaceTemporaryFd >= 0) {
        ::close(mFaceTemporaryFd);
        mFaceTemporaryFd = -1;
        ::unlink(mFaceTemporary.c_str());
    }
}

void PlyWriter::checkOpen() const {
    if (mCommitted) throw std::logic_error(mPath.string() + ": PLY write after commit");
    if (mFailed)
        throw std::logic_error(mPath.string() + ": PLY write after a failed one; the file is "
                                                "incomplete and is not published");
}

void PlyWriter::appendVertexBytes(const void* data, std::size_t size) {
    if (size == 0) return;
    try {
        mFile->write(data, size);
    } catch (...) {
        mFailed = true;
        throw;
    }
}

void PlyWriter::addVertices(std::span<const std::array<float, 3>> vertices,
                            std::span<const std::array<float, 3>> normals,
                            std::span<const float> confidence) {
    checkOpen();
    const auto checkSize = [&](std::size_t given, bool wanted, const char* what) {
        const std::size_t expected = wanted ? vertices.size() : 0;
        if (given != expected)
            throw std::invalid_argument(mPath.string() + ": " + std::to_string(given) + " " +
                                        what + " for " + std::to_string(vertices.size()) +
                                        " vertices; this file takes " +
                                        std::to_string(expected));
    };
    checkSize(normals.size(), mExtras.normals, "normals");
    checkSize(confidence.size(), mExtras.confidence, "confidence values");
    if (vertices.size() > kPlyMaxElements - mVertices)
        throw RuntimeError(mPath.string() + ": more than " + std::to_string(kPlyMaxElements) +
                           " vertices; a PLY face index (int) cannot name them");
    if (mEncoding == PlyEncoding::BinaryLittleEndian && !mExtras.normals && !mExtras.confidence) {
        appendVertexBytes(vertices.data(), vertices.size_bytes());
        mVertices += vertices.size();
        return;
    }
    // One record per vertex in the header's property order: the parallel arrays interleave.
    std::string batch;
    std::array<float, 7> record{};
    for (std::size_t v = 0; v < vertices.size(); ++v) {
        std::size_t n = 0;
        for (const float value : vertices[v]) record[n++] = value;
        if (mExtras.normals)
            for (const float value : normals[v]) record[n++] = value;
        if (mExtras.confidence) record[n++] = confidence[v];
        if (mEncoding == PlyEncoding::BinaryLittleEndian) {
            batch.append(reinterpret_cast<const char*>(record.data()), n * sizeof(float));
        } else {
            char text[32];
            for (std::size_t k = 0; k < n; ++k) {
                const int length = std::snprintf(text, sizeof text, k + 1 < n ? "%.9g " : "%.9g\n",
                                                 static_cast<double>(record[k]));
                batch.append(text, static_cast<std::size_t>(length));
            }
        }
        if (batch.size() >= kPlyBatchBytes) {
            appendVertexBytes(batch.data(), batch.size());
            batch.clear();
        }
    }
    appendVertexBytes(batch.data(), batch.size());
    mVertices += vertices.size();
}

void PlyWriter::addFaces(std::span<const std::array<std::uint32_t, 3>> faces) {
    checkOpen();
    if (faces.size() > kPlyMaxElements - mFaces)
        throw RuntimeError(mPath.string() + ": more than " + std::to_string(kPlyMaxElements) +
                           " faces in one PLY file");
    std::uint64_t indexLimit = mIndexLimit;
    for (const auto& face : faces)
        for (const std::uint32_t index : face) {
            if (index >= kPlyMaxElements)
                throw RuntimeError(mPath.string() + ": face index " + std::to_string(index) +
                                   " does not fit a PLY int (valid: 0.." +
                                   std::to_string(kPlyMaxElements - 1) + ")");
            indexLimit = std::max<std::uint64_t>(indexLimit, std::uint64_t{index} + 1);
        }
    std::string batch;
    for (const auto& face : faces) {
        if (mEncoding == PlyEncoding::BinaryLittleEndian) {
            char record[kFaceRecordBytes];
            record[0] = 3;
            std::memcpy(record + 1, face.data(), 3 * sizeof(std::uint32_t));
            batch.append(record, sizeof record);
        } else {
            batch += "3 " + std::to_string(face[0]) + " " + std::to_string(face[1]) + " " +
                     std::to_string(face[2]) + "\n";
        }
        if (batch.size() >= kPlyBatchBytes) keepFaces(batch);
    }
    keepFaces(batch);
    mIndexLimit = indexLimit;
    mFaces += faces.size();
}

void PlyWriter::keepFaces(std::string& batch) {
    if (batch.empty()) return;
    // Part of this call's faces may be kept already: the file cannot be completed any more.
    mFailed = true;
    // Once faces go to the temporary, all later ones do: the file takes memory's, then its.
    if (mFaceTemporaryFd < 0 && mFaceBytesInMemory + batch.size() <= mFaceMemory.bytes) {
        if (mFaceMemory.hold) {
            // An exact copy: the payload's accounted bytes are the records', not a batch's room.
            mFaceMemory.hold->push(
                std::make_shared<PlyFaceRecords>(std::string(batch.data(), batch.size())));
        } else {
            mPlainFaces += batch;
        }
        mFaceBytesInMemory += batch.size();
    } else {
        appendToFaceTemporary(batch);
        mFaceBytesInTemporary += batch.size();
    }
    mFailed = false;
    batch.clear();
}

void PlyWriter::appendToFaceTemporary(const std::string& batch) {
    if (mFaceTemporaryFd < 0) {
        const std::filesystem::path dir = mPath.has_parent_path() ? mPath.parent_path() : ".";
        mFaceTemporary = dir / ("." + mPath.filename().string() + ".faces.rf-tmp." +
                                std::to_string(::getpid()));
        mFaceTemporaryFd =
            ::open(mFaceTemporary.c_str(), O_CREAT | O_TRUNC | O_RDWR | O_CLOEXEC, 0644);
        if (mFaceTemporaryFd < 0)
            throw RuntimeError(mPath.string() + ": cannot create the temporary file " +
                               mFaceTemporary.string() + " for faces beyond the " +
                               std::to_string(mFaceMemory.bytes) + " bytes kept in memory: " +
                               std::strerror(errno));
    }
    std::size_t done = 0;
    while (done < batch.size()) {
        const ssize_t n = ::write(mFaceTemporaryFd, batch.data() + done, batch.size() - done);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0)
            throw RuntimeError(mPath.string() + ": cannot write " + std::to_string(batch.size()) +
                               " bytes to the temporary file " + mFaceTemporary.string() + ": " +
                               std::strerror(n < 0 ? errno : ENOSPC) +
                               " (free disk space or write the output to a larger disk)");
        done += static_cast<std::size_t>(n);
    }
    mFaceTemporaryCrc = crc32c(batch.data(), batch.size(), mFaceTemporaryCrc);
}

void PlyWriter::commit() {
    if (mCommitted) throw std::logic_error(mPath.string() + ": PLY commit called twice");
    complete()->commit();
}

std::unique_ptr<AtomicFile> PlyWriter::complete() {
    if (mCommitted) throw std::logic_error(mPath.string() + ": PLY commit called twice");
    if (mFailed)
        throw std::logic_error(mPath.string() + ": PLY commit after a failed write; the file is "
                                                "incomplete and is not published");
    if (mIndexLimit > mVertices)
        throw RuntimeError(mPath.string() + ": a face names vertex " +
                           std::to_string(mIndexLimit - 1) + " but only " +
                           std::to_string(mVertices) + " vertices were written; the file was "
                                                       "not written");
    const std::string header = plyHeaderText(mEncoding, mVertices, mFaces, mExtras);
    mFile->writeAt(0, header.data(), header.size());
    if (mFaceMemory.hold) {
        for (PayloadPtr held = mFaceMemory.hold->pop(); held; held = mFaceMemory.hold->pop()) {
            const auto& records = dynamic_cast<const PlyFaceRecords&>(*held).records();
            mFile->write(records.data(), records.size());
        }
    } else {
        mFile->write(mPlainFaces.data(), mPlainFaces.size());
        std::string().swap(mPlainFaces);
    }
    if (mFaceTemporaryFd >= 0)
        // Copied by the kernel: no pass through user memory.
        mFile->appendFrom(mFaceTemporaryFd, mFaceBytesInTemporary, mFaceTemporary,
                          mFaceTemporaryCrc);
    mCommitted = true;
    removeFaceTemporary();
    return std::move(mFile);
}

PlyMesh readPly(const std::filesystem::path& path) {
    const std::string file = path.string();
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(file, 0, std::string("cannot open: ") + std::strerror(errno));
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad()) throw InputError(file, 0, "cannot read the file");
    return parsePly(bytes, file);
}

PlyMesh parsePly(std::string_view bytes, const std::string& file) {
    LineCursor cursor(file, bytes);
    const PlyHeader header = parseHeader(cursor);
    PlyMesh mesh;
    mesh.encoding = header.encoding;
    if (header.encoding == PlyEncoding::BinaryLittleEndian)
        readBinaryData(cursor, bytes, header, mesh);
    else
        readAsciiData(cursor, bytes, header, mesh);
    return mesh;
}

} // namespace rf
