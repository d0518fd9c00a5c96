/// @file
/// @brief Triangle meshes as PLY files: a streaming writer (vertex and face counts are known only
/// at the end) that writes each byte of the file once, and a reader for the files it writes.
///
/// What we write, byte for byte (V vertices, F faces; `<format>` is `binary_little_endian 1.0`, or
/// `ascii 1.0` when asked, for debugging; the bracketed lines only when the writer was asked for
/// those vertex properties, see PlyVertexExtras):
///
///     ply
///     format <format>
///     comment rangeflow<padding>
///     element vertex V
///     property float x
///     property float y
///     property float z
///     [property float nx]
///     [property float ny]
///     [property float nz]
///     [property float confidence]
///     element face F
///     property list uchar int vertex_indices
///     end_header
///
/// every line ending in a single "\n" (no version or date, so equal meshes give equal bytes).
/// `<padding>` is 20 - (digits of V) - (digits of F) spaces (0..18), so that the header has the
/// same length whatever the counts (both have 1..10 digits, kPlyMaxElements): the writer puts the
/// vertices right after room of that length before it knows the counts, and writes the header
/// there at the end. Trailing spaces in a `comment` line are comment text, which every
/// PLY reader skips. Binary data follows: V vertex records of P float32 each, in the header's
/// property order (x, y, z [, nx, ny, nz] [, confidence]; P = 3, 4, 6 or 7), then F × (uint8 3,
/// 3 × int32), all little-endian, 4 P V + 13 F bytes (12 V + 13 F by default). ASCII data is one
/// line per vertex, its P values separated by single spaces and printed with %.9g (so floats
/// round-trip), e.g. "x y z nx ny nz confidence\n", then one line per face, "3 a b c\n".
#pragma once

#include "engine/chunk.h"

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace rf {

class AtomicFile;
class HoldBuffer;

enum class PlyEncoding { BinaryLittleEndian, Ascii };

/// Most vertices or faces in one file: face indices are PLY `int`, so vertex ranks stop at 2^31-1.
inline constexpr std::uint64_t kPlyMaxElements = 0x7fffffff;

/// Optional vertex properties written after x, y, z (see the file comment).
struct PlyVertexExtras {
    bool normals = false;     ///< float nx, ny, nz
    bool confidence = false;  ///< float confidence
};

/// The exact header text (see the file comment) for `vertices` vertices and `faces` faces, both
/// at most kPlyMaxElements. Its length depends on the encoding and the extras only.
std::string plyHeaderText(PlyEncoding encoding, std::uint64_t vertices, std::uint64_t faces,
                          PlyVertexExtras extras = {});

/// Most bytes a PlyWriter gathers in memory before one write, and the largest PlyFaceRecords it
/// makes (plus one record): what one addVertices() or addFaces() call allocates, whatever the mesh.
inline constexpr std::size_t kPlyBatchBytes = 64 * 1024;
/// Longer than any one record, binary or ASCII ("3 a b c\n" with 10-digit indices, or 7 %.9g
/// values): kPlyBatchBytes + this bounds a batch.
inline constexpr std::size_t kPlyRecordBytesBound = 256;

inline constexpr ChunkKind kPlyFaceRecordsKind = "ply_face_records";

/// Encoded face records (binary or ASCII, as the file takes them) that a PlyWriter keeps in an
/// engine HoldBuffer until commit(): accounted against the memory budget, spilled by the engine
/// when memory is short. Serialized as the records' bytes, unchanged.
class PlyFaceRecords final : public Payload {
public:
    explicit PlyFaceRecords(std::string records) : mRecords(std::move(records)) {}
    ChunkKind kind() const override { return kPlyFaceRecordsKind; }
    std::size_t bytes() const override { return mRecords.capacity(); }
    void serialize(std::vector<std::byte>& out) const override;
    static PayloadPtr decode(std::span<const std::byte> bytes);
    const std::string& records() const { return mRecords; }

private:
    std::string mRecords;
};

/// Where a PlyWriter keeps a file's face records until commit(), which writes them after the last
/// vertex (only then is it known where that is). The first `bytes` of them stay in memory: in
/// `hold`, accounted, or without one in the writer's own plain memory; from the first record that
/// does not fit, the rest go to a temporary beside the file, which commit() copies in. The
/// default keeps nothing in memory: every face goes to the temporary.
struct PlyFaceMemory {
    std::size_t bytes = 0;
    /// The writer's alone, and outliving it; it pushes PlyFaceRecords and pops them at commit().
    HoldBuffer* hold = nullptr;
};

/// Writes one PLY file, appending vertices and faces in any interleaving, each byte once where
/// it can. The file is an AtomicFile (`.<name>.rf-tmp.<pid>` until commit()): the constructor
/// leaves room for a header of the final length (see the file comment) and vertices go right
/// after it as they come; faces wait as PlyFaceMemory says, those beyond its bytes in
/// `.<name>.faces.rf-tmp.<pid>` (made on the first such face). commit() writes the header into
/// its room, appends the faces and publishes the file. A writer destroyed without commit()
/// (an exception) removes both temporaries: nothing under the final name, nothing left behind.
/// Temporaries a killed process left (another pid) are removed by the first writer of this
/// process in that folder (removeDeadTemporariesOnce), not by every writer, which would list the
/// folder per file. Memory between calls: the faces PlyFaceMemory keeps, nothing else that grows
/// with the mesh; per call, a batch of at most kPlyBatchBytes + kPlyRecordBytesBound. Not
/// thread-safe.
class PlyWriter {
public:
    /// Creates missing parent directories and the file's temporary, with the header's room.
    /// `extras` says which optional vertex properties every vertex of the file carries.
    /// @throw RuntimeError naming the path if it cannot be created or written.
    PlyWriter(std::filesystem::path path, PlyEncoding encoding, PlyVertexExtras extras = {},
              PlyFaceMemory faceMemory = {});
    ~PlyWriter();
    PlyWriter(const PlyWriter&) = delete;
    PlyWriter& operator=(const PlyWriter&) = delete;

    /// Appends vertices; they get the next indices (vertexCount() before the call, and up).
    /// `normals` and `confidence` are parallel to `vertices`: one per vertex when the writer's
    /// extras ask for them, empty otherwise.
    /// @throw RuntimeError on an I/O error or beyond kPlyMaxElements vertices;
    /// std::invalid_argument if `normals` or `confidence` has the wrong size (nothing is added).
    void addVertices(std::span<const std::array<float, 3>> vertices,
                     std::span<const std::array<float, 3>> normals = {},
                     std::span<const float> confidence = {});
    /// Appends faces (counter-clockwise vertex indices). An index may name a vertex that is
    /// added later; commit() checks that every index names a vertex.
    /// @throw RuntimeError on an I/O error (the faces temporary cannot be made or written), an
    /// index above kPlyMaxElements - 1 or beyond kPlyMaxElements faces (nothing is added).
    void addFaces(std::span<const std::array<std::uint32_t, 3>> faces);

    std::uint64_t vertexCount() const { return mVertices; }
    std::uint64_t faceCount() const { return mFaces; }
    const std::filesystem::path& path() const { return mPath; }
    PlyVertexExtras extras() const { return mExtras; }
    /// Face bytes kept in memory (at most PlyFaceMemory::bytes), and those in the temporary.
    std::uint64_t faceBytesInMemory() const { return mFaceBytesInMemory; }
    std::uint64_t faceBytesInTemporary() const { return mFaceBytesInTemporary; }

    /// Writes the header, appends the faces, publishes the file under its final name and removes
    /// the faces temporary.
    /// @throw RuntimeError if a face names a vertex that was never added (nothing is published)
    /// or on an I/O error; std::logic_error if called twice or after an add that failed on I/O
    /// (some of its data may be in the file, so it is never published).
    void commit();
    /// commit() but for publishing: hands over the file, complete and not committed, its
    /// content summed as it was written (AtomicFile::content()), for the caller to commit or to
    /// give the engine (Emitter::commitOutput). @throw as commit().
    std::unique_ptr<AtomicFile> complete();

private:
    void checkOpen() const;
    void appendVertexBytes(const void* data, std::size_t size);
    /// Keeps one batch of face records where PlyFaceMemory says; takes its bytes.
    void keepFaces(std::string& batch);
    void appendToFaceTemporary(const std::string& batch);
    void removeFaceTemporary() noexcept;

    std::filesystem::path mPath;
    PlyEncoding mEncoding;
    PlyVertexExtras mExtras;
    PlyFaceMemory mFaceMemory;
    std::unique_ptr<AtomicFile> mFile;
    std::string mPlainFaces;  ///< the faces kept in memory when there is no hold
    std::filesystem::path mFaceTemporary;
    int mFaceTemporaryFd = -1;
    std::uint32_t mFaceTemporaryCrc = 0;  ///< CRC-32C of its bytes, so they are never read back
    std::uint64_t mFaceBytesInMemory = 0, mFaceBytesInTemporary = 0;
    std::uint64_t mVertices = 0, mFaces = 0;
    std::uint64_t mIndexLimit = 0;  ///< 1 + the largest face index so far (0 = no faces)
    bool mCommitted = false;
    bool mFailed = false;  ///< a write failed part-way: never published
};

/// A mesh read back from a PLY file.
struct PlyMesh {
    PlyEncoding encoding = PlyEncoding::BinaryLittleEndian;
    std::vector<std::array<float, 3>> vertices;
    std::vector<std::array<std::uint32_t, 3>> faces;
    /// One per vertex when the file has float nx, ny and nz, else empty.
    std::vector<std::array<float, 3>> normals;
    /// One per vertex when the file has float confidence, else empty.
    std::vector<float> confidence;
};

/// Reads a PLY file like the ones PlyWriter writes, whole, into memory (for checks and tests; the
/// mesh must fit in memory). Accepted: `format ascii 1.0` or `format binary_little_endian 1.0`;
/// `comment` and `obj_info` lines; an `element vertex` whose properties are all `float`/`float32`
/// and include x, y and z (nx, ny, nz, when all three are present, and confidence are returned too;
/// others are skipped); an optional `element face` after it with the one
/// property `list uchar int vertex_indices` (`uint8`, `int32` also accepted) and triangles only.
/// Header lines may end in "\r\n". ASCII data must be one element per "\n"-terminated line.
/// @throw InputError "FILE: offset N: ..." for anything else: a missing or unknown header line,
/// other elements or property types, big-endian data, a binary file whose size is not what its
/// header promises ("header promises V vertices and F faces = X bytes, file has Y"), a bad
/// number, a face that is not a triangle, an index outside 0..V-1, or trailing data.
/// Memory: the file's bytes plus the mesh; the arrays are sized only from counts the data can
/// hold (binary: its exact size; ASCII: at least 2 bytes per vertex property and 8 per face), so
/// a short file with huge counts is an error, not a huge allocation.
PlyMesh readPly(const std::filesystem::path& path);

/// readPly() of a file's bytes already in memory; `file` names it in messages.
PlyMesh parsePly(std::string_view bytes, const std::string& file);

} // namespace rf
