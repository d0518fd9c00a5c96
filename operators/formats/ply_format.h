/// @file
/// @brief Triangle meshes as PLY files: a streaming writer (vertex and face counts are known only
/// at the end) and a reader for the files it writes.
///
/// What we write, byte for byte (V vertices, F faces; `<format>` is `binary_little_endian 1.0`, or
/// `ascii 1.0` when asked, for debugging; the bracketed lines only when the writer was asked for
/// those vertex properties, see PlyVertexExtras):
///
///     ply
///     format <format>
///     comment rangeflow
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
/// Binary data follows: V vertex records of P float32 each, in the header's property order
/// (x, y, z [, nx, ny, nz] [, confidence]; P = 3, 4, 6 or 7), then F × (uint8 3, 3 × int32), all
/// little-endian, 4 P V + 13 F bytes (12 V + 13 F by default). ASCII data is one line per vertex,
/// its P values separated by single spaces and printed with %.9g (so floats round-trip), e.g.
/// "x y z nx ny nz confidence\n", then one line per face, "3 a b c\n".
#pragma once

#include <array>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace rf {

enum class PlyEncoding { BinaryLittleEndian, Ascii };

/// Most vertices or faces in one file: face indices are PLY `int`, so vertex ranks stop at 2^31-1.
inline constexpr std::uint64_t kPlyMaxElements = 0x7fffffff;

/// Optional vertex properties written after x, y, z (see the file comment).
struct PlyVertexExtras {
    bool normals = false;     ///< float nx, ny, nz
    bool confidence = false;  ///< float confidence
};

/// The exact header text (see the file comment) for `vertices` vertices and `faces` faces.
std::string plyHeaderText(PlyEncoding encoding, std::uint64_t vertices, std::uint64_t faces,
                          PlyVertexExtras extras = {});

/// Writes one PLY file, appending vertices and faces in any interleaving. They go to two
/// temporaries in the output's directory (`.<name>.vertices.rf-tmp.<pid>` and
/// `.<name>.faces.rf-tmp.<pid>`); commit() writes the header and both parts through AtomicFile.
/// The temporaries are removed by commit() and by the destructor, so a writer destroyed without
/// commit() (an exception) leaves nothing behind and no file under the final name. Those a killed
/// process left (another pid) are removed by the first writer of this process in that folder
/// (removeDeadTemporariesOnce), not by every writer, which would list the folder per file.
/// Memory: a fixed copy buffer at commit(), nothing that grows with the mesh. Not thread-safe.
class PlyWriter {
public:
    /// Creates missing parent directories and both temporaries. `extras` says which optional
    /// vertex properties every vertex of the file carries.
    /// @throw RuntimeError naming the path if they cannot be created.
    PlyWriter(std::filesystem::path path, PlyEncoding encoding, PlyVertexExtras extras = {});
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
    /// @throw RuntimeError on an I/O error, an index above kPlyMaxElements - 1 or beyond
    /// kPlyMaxElements faces.
    void addFaces(std::span<const std::array<std::uint32_t, 3>> faces);

    std::uint64_t vertexCount() const { return mVertices; }
    std::uint64_t faceCount() const { return mFaces; }
    const std::filesystem::path& path() const { return mPath; }
    PlyVertexExtras extras() const { return mExtras; }

    /// Publishes the file under its final name and removes the temporaries.
    /// @throw RuntimeError if a face names a vertex that was never added (nothing is published)
    /// or on an I/O error; std::logic_error if called twice.
    void commit();

private:
    struct Part {
        std::filesystem::path path;
        std::FILE* file = nullptr;
    };
    void append(Part& part, const void* data, std::size_t size);
    void closeAndRemove(Part& part) noexcept;

    std::filesystem::path mPath;
    PlyEncoding mEncoding;
    PlyVertexExtras mExtras;
    Part mVertexPart, mFacePart;
    std::uint64_t mVertices = 0, mFaces = 0;
    std::uint64_t mIndexLimit = 0;  ///< 1 + the largest face index so far (0 = no faces)
    bool mCommitted = false;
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
PlyMesh readPly(const std::filesystem::path& path);

} // namespace rf
