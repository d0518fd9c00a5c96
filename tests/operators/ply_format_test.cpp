/// @file
/// @brief PLY writer and reader: exact bytes (binary and ASCII, with and without normals and
/// confidence), a header of one length for any counts, round trips, appends in pieces, faces
/// kept in memory, in a hold buffer or in a temporary giving the same bytes,
/// nothing left behind on failure, header/size mismatches, malformed headers and a truncation
/// sweep, all naming file and offset.
#include "operators/formats/ply_format.h"

#include "engine/errors.h"
#include "tests/support/operator_kit.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

namespace {

using namespace rf;
using rf::test::readFileBytes;
using rf::test::TempDir;
using rf::test::writeFileBytes;

using Vertices = std::vector<std::array<float, 3>>;
using Faces = std::vector<std::array<std::uint32_t, 3>>;

const Vertices kTriangleVertices = {{-2.0f, 0.0f, 0.0f}, {1.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.5f}};
const Faces kTriangleFaces = {{0, 1, 2}};

const std::string kTriangleHeader = "ply\n"
                                    "format binary_little_endian 1.0\n"
                                    // 20 - 1 - 1 spaces: the header's length is that of
                                    // 10-digit counts
                                    "comment rangeflow                  \n"
                                    "element vertex 3\n"
                                    "property float x\n"
                                    "property float y\n"
                                    "property float z\n"
                                    "element face 1\n"
                                    "property list uchar int vertex_indices\n"
                                    "end_header\n";

std::string bytesOf(std::initializer_list<int> values) {
    std::string out;
    for (const int v : values) out += static_cast<char>(v);
    return out;
}

/// The triangle file, built by hand from the documented layout.
std::string expectedTriangleFile() {
    return kTriangleHeader +
           bytesOf({0x00, 0x00, 0x00, 0xc0, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // -2 0 0
                    0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // 1 0 0
                    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x00, 0x3f,  // 0 1 .5
                    0x03, 0x00, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x02, 0x00, 0x00, 0x00});
}

void writeMesh(const std::filesystem::path& path, PlyEncoding encoding, const Vertices& vertices,
               const Faces& faces) {
    PlyWriter writer(path, encoding);
    writer.addVertices(vertices);
    writer.addFaces(faces);
    writer.commit();
}

std::vector<std::string> filesIn(const std::filesystem::path& dir) {
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(dir))
        names.push_back(entry.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
}

std::string inputErrorOf(const std::filesystem::path& path) {
    try {
        readPly(path);
    } catch (const InputError& e) {
        return e.what();
    }
    return "(no error)";
}

} // namespace

TEST_CASE("ply writer writes the documented header then little-endian vertices and faces, byte "
          "for byte",
          "[operators][ply]") {
    TempDir dir("ply");
    writeMesh(dir / "triangle.ply", PlyEncoding::BinaryLittleEndian, kTriangleVertices,
              kTriangleFaces);
    CHECK(readFileBytes(dir / "triangle.ply") == expectedTriangleFile());
    CHECK(plyHeaderText(PlyEncoding::BinaryLittleEndian, 3, 1) == kTriangleHeader);
    CHECK(filesIn(dir.path()) == std::vector<std::string>{"triangle.ply"});
}

TEST_CASE("ascii ply writer prints the same header and one %.9g line per element",
          "[operators][ply]") {
    TempDir dir("ply");
    writeMesh(dir / "triangle.ply", PlyEncoding::Ascii, {{0.1f, -2.0f, 1e-7f}, {1, 0, 0}, {0, 1, 0}},
              kTriangleFaces);
    std::string header = kTriangleHeader;
    header.replace(header.find("binary_little_endian"), 20, "ascii");
    CHECK(readFileBytes(dir / "triangle.ply") ==
          header + "0.100000001 -2 1.00000001e-07\n1 0 0\n0 1 0\n3 0 1 2\n");
}

TEST_CASE("binary and ascii ply files round-trip through the reader exactly", "[operators][ply]") {
    const PlyEncoding encoding = GENERATE(PlyEncoding::BinaryLittleEndian, PlyEncoding::Ascii);
    TempDir dir("ply");
    const Vertices vertices = {{0.1f, -0.2f, 3.4e38f},    {1e-38f, 1.17549435e-38f, -0.0f},
                               {123456.789f, 7.0f, -1.5f}, {0.3f, 0.7f, 2.0f / 3.0f},
                               {-1e-7f, 9.99999e8f, 4.0f}};
    const Faces faces = {{0, 1, 2}, {2, 3, 4}, {4, 1, 0}};
    writeMesh(dir / "mesh.ply", encoding, vertices, faces);

    const PlyMesh mesh = readPly(dir / "mesh.ply");
    CHECK(mesh.encoding == encoding);
    CHECK(mesh.vertices == vertices);
    CHECK(mesh.faces == faces);
}

TEST_CASE("a mesh added in several calls, faces ahead of their vertices, gives the same bytes as "
          "one call",
          "[operators][ply]") {
    const PlyEncoding encoding = GENERATE(PlyEncoding::BinaryLittleEndian, PlyEncoding::Ascii);
    TempDir dir("ply");
    writeMesh(dir / "whole.ply", encoding, kTriangleVertices, kTriangleFaces);

    PlyWriter writer(dir / "pieces.ply", encoding);
    writer.addVertices(Vertices{kTriangleVertices[0]});
    writer.addFaces(kTriangleFaces);  // names vertices 1 and 2 before they exist
    writer.addVertices(Vertices{kTriangleVertices[1], kTriangleVertices[2]});
    writer.addFaces(Faces{});
    CHECK(writer.vertexCount() == 3);
    CHECK(writer.faceCount() == 1);
    writer.commit();
    CHECK(readFileBytes(dir / "pieces.ply") == readFileBytes(dir / "whole.ply"));
}

TEST_CASE("an empty mesh is a header-only file the reader accepts", "[operators][ply]") {
    TempDir dir("ply");
    writeMesh(dir / "empty.ply", PlyEncoding::BinaryLittleEndian, {}, {});
    CHECK(readFileBytes(dir / "empty.ply") ==
          plyHeaderText(PlyEncoding::BinaryLittleEndian, 0, 0));
    const PlyMesh mesh = readPly(dir / "empty.ply");
    CHECK(mesh.vertices.empty());
    CHECK(mesh.faces.empty());
}

TEST_CASE("a face naming a vertex that was never written publishes nothing and leaves no "
          "temporaries",
          "[operators][ply]") {
    TempDir dir("ply");
    {
        PlyWriter writer(dir / "bad.ply", PlyEncoding::BinaryLittleEndian);
        writer.addVertices(kTriangleVertices);
        writer.addFaces(Faces{{1, 2, 3}});
        CHECK(filesIn(dir.path()).size() == 2);  // the two temporaries
        REQUIRE_THROWS_WITH(writer.commit(),
                            Catch::Contains("bad.ply: a face names vertex 3 but only 3 vertices "
                                            "were written; the file was not written"));
    }
    CHECK(filesIn(dir.path()).empty());
}

TEST_CASE("a ply writer destroyed without commit leaves no file at all", "[operators][ply]") {
    TempDir dir("ply");
    {
        PlyWriter writer(dir / "sub" / "gone.ply", PlyEncoding::Ascii);
        writer.addVertices(kTriangleVertices);
        writer.addFaces(kTriangleFaces);
    }
    CHECK(filesIn(dir / "sub").empty());
}

TEST_CASE("a binary ply whose size disagrees with its header names file, offset and both sizes",
          "[operators][ply]") {
    TempDir dir("ply");
    const auto path = dir / "sized.ply";
    const std::string good = expectedTriangleFile();  // 205 header + 36 + 13 bytes
    REQUIRE(good.size() == 254);

    writeFileBytes(path, good.substr(0, good.size() - 1));
    CHECK(inputErrorOf(path) ==
          path.string() +
              ": offset 253: header promises 3 vertices and 1 faces = 254 bytes (205 of header, "
              "12 per vertex, 13 per face), file has 253; the file is truncated");

    writeFileBytes(path, good + "x");
    CHECK(inputErrorOf(path) ==
          path.string() +
              ": offset 254: header promises 3 vertices and 1 faces = 254 bytes (205 of header, "
              "12 per vertex, 13 per face), file has 255; trailing data after the last face");
}

TEST_CASE("every prefix of a small ply file is rejected with its file name and an offset",
          "[operators][ply]") {
    const PlyEncoding encoding = GENERATE(PlyEncoding::BinaryLittleEndian, PlyEncoding::Ascii);
    TempDir dir("ply");
    writeMesh(dir / "whole.ply", encoding, kTriangleVertices, kTriangleFaces);
    const std::string whole = readFileBytes(dir / "whole.ply");
    REQUIRE(readPly(dir / "whole.ply").faces == kTriangleFaces);

    const auto path = dir / "prefix.ply";
    for (std::size_t length = 0; length < whole.size(); ++length) {
        INFO("prefix of " << length << " of " << whole.size() << " bytes");
        writeFileBytes(path, whole.substr(0, length));
        const std::string message = inputErrorOf(path);
        const std::string prefix = path.string() + ": offset ";
        REQUIRE_THAT(message, Catch::StartsWith(prefix));
        CHECK(std::stoull(message.substr(prefix.size())) <= length);
    }
}

TEST_CASE("malformed ply files are rejected with file, offset and what is valid",
          "[operators][ply]") {
    struct Case {
        const char* what;
        std::string bytes;
        std::string expected;  ///< what() after "<file>: "
    };
    const std::string vertexXyz =
        "element vertex 1\nproperty float x\nproperty float y\nproperty float z\n";
    const std::string ascii = "ply\nformat ascii 1.0\n";
    const std::string faceList = "element face 1\nproperty list uchar int vertex_indices\n";
    const Case cases[] = {
        {"not a ply", "PLY\n", "offset 0: expected the magic line 'ply' (a PLY file), found 'PLY'"},
        {"big endian", "ply\nformat binary_big_endian 1.0\n",
         "offset 4: unsupported format line 'format binary_big_endian 1.0'; valid: 'format ascii "
         "1.0', 'format binary_little_endian 1.0'"},
        {"unknown line", ascii + "colour red\n",
         "offset 21: unknown header line 'colour red'; valid: format, comment, obj_info, "
         "element, property, end_header"},
        {"other element", ascii + "element edge 2\n",
         "offset 21: unexpected element 'edge'; valid: element vertex, then optionally element "
         "face, each once"},
        {"bad count", ascii + "element vertex -1\n",
         "offset 36: count '-1' of element 'vertex' must be a whole number 0..2147483647"},
        {"double vertex", ascii + "element vertex 1\nproperty double x\n",
         "offset 38: unsupported vertex property 'property double x'; valid: 'property float "
         "<name>' in element vertex, 'property list uchar int vertex_indices' in element face"},
        {"no z", ascii + "element vertex 0\nproperty float x\nproperty float y\nend_header\n",
         "offset 83: element vertex has no float property 'z'; valid: float x, y and z"},
        {"ushort list", ascii + vertexXyz + "element face 0\nproperty list ushort int vertex_indices\n",
         "offset 104: unsupported face property 'property list ushort int vertex_indices'; valid: "
         "'property float <name>' in element vertex, 'property list uchar int vertex_indices' in "
         "element face (once)"},
        {"quad", ascii + vertexXyz + faceList + "end_header\n0 0 0\n4 0 0 0 0\n",
         "offset 160: face 0 is '4 0 0 0 0'; expected a triangle '3 a b c' on one line"},
        {"index out of range", ascii + vertexXyz + faceList + "end_header\n0 0 0\n3 0 0 1\n",
         "offset 166: face 0 names vertex 1; valid: 0..0"},
        {"bad float", ascii + vertexXyz + faceList + "end_header\n0 x 0\n3 0 0 0\n",
         "offset 156: 'x' is not a valid float"},
        // Long enough for the counts (6 bytes per vertex, 8 per face), so the line is read.
        {"short vertex line", ascii + vertexXyz + faceList + "end_header\n0 100\n3 0 0 0\n",
         "offset 154: vertex 0 has 2 values; expected 3 on one line"},
        {"trailing ascii", ascii + vertexXyz + faceList + "end_header\n0 0 0\n3 0 0 0\n\n",
         "offset 168: trailing data after the last face"},
        {"binary quad",
         "ply\nformat binary_little_endian 1.0\n" + vertexXyz + faceList + "end_header\n" +
             std::string(12, '\0') + bytesOf({4, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0}),
         "offset 181: face 0 has 4 vertices; only triangles (3) are read"},
        {"binary negative index",
         "ply\nformat binary_little_endian 1.0\n" + vertexXyz + faceList + "end_header\n" +
             std::string(12, '\0') + bytesOf({3, 0, 0, 0, 0, 0xff, 0xff, 0xff, 0xff, 0, 0, 0, 0}),
         "offset 186: face 0 names vertex -1; valid: 0..0"},
    };
    TempDir dir("ply");
    const auto path = dir / "bad.ply";
    for (const Case& c : cases) {
        INFO(c.what);
        writeFileBytes(path, c.bytes);
        CHECK(inputErrorOf(path) == path.string() + ": " + c.expected);
    }
}

TEST_CASE("the reader takes x, y, z from vertices with extra float properties and CRLF headers",
          "[operators][ply]") {
    TempDir dir("ply");
    writeFileBytes(dir / "normals.ply",
                   "ply\r\nformat ascii 1.0\r\ncomment from elsewhere\r\nelement vertex 3\r\n"
                   "property float nx\r\nproperty float z\r\nproperty float32 x\r\n"
                   "property float y\r\nelement face 1\r\n"
                   "property list uint8 int32 vertex_indices\r\nend_header\r\n"
                   "9 0 -2 0\n9 0 1 0\n9 0.5 0 1\n3 0 1 2\n");
    const PlyMesh mesh = readPly(dir / "normals.ply");
    CHECK(mesh.encoding == PlyEncoding::Ascii);
    CHECK(mesh.vertices == kTriangleVertices);
    CHECK(mesh.faces == kTriangleFaces);
    CHECK(mesh.normals.empty());  // nx alone is not a normal
    CHECK(mesh.confidence.empty());
}

TEST_CASE("a missing ply file is an input error naming it", "[operators][ply]") {
    TempDir dir("ply");
    CHECK_THAT(inputErrorOf(dir / "absent.ply"),
               Catch::StartsWith((dir / "absent.ply").string() + ": offset 0: cannot open"));
}

namespace {

const Vertices kTriangleNormals = {{0.0f, 0.0f, 1.0f}, {1.0f, 0.0f, 0.0f}, {0.0f, -1.0f, 0.0f}};
const std::vector<float> kTriangleConfidence = {1.0f, 0.5f, 0.25f};
const PlyVertexExtras kAllExtras{.normals = true, .confidence = true};

const std::string kExtrasHeader = "ply\n"
                                  "format binary_little_endian 1.0\n"
                                  "comment rangeflow                  \n"
                                  "element vertex 3\n"
                                  "property float x\n"
                                  "property float y\n"
                                  "property float z\n"
                                  "property float nx\n"
                                  "property float ny\n"
                                  "property float nz\n"
                                  "property float confidence\n"
                                  "element face 1\n"
                                  "property list uchar int vertex_indices\n"
                                  "end_header\n";

void writeMeshWithExtras(const std::filesystem::path& path, PlyEncoding encoding,
                         const Vertices& vertices, const Vertices& normals,
                         const std::vector<float>& confidence, const Faces& faces) {
    PlyWriter writer(path, encoding, kAllExtras);
    writer.addVertices(vertices, normals, confidence);
    writer.addFaces(faces);
    writer.commit();
}

} // namespace

TEST_CASE("ply writer with normals and confidence writes x y z nx ny nz confidence per vertex, "
          "byte for byte",
          "[operators][ply]") {
    TempDir dir("ply");
    writeMeshWithExtras(dir / "triangle.ply", PlyEncoding::BinaryLittleEndian, kTriangleVertices,
                        kTriangleNormals, kTriangleConfidence, kTriangleFaces);
    const std::string expected =
        kExtrasHeader +
        bytesOf({0x00, 0x00, 0x00, 0xc0, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,    // -2 0 0
                 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3f,    // 0 0 1
                 0x00, 0x00, 0x80, 0x3f,                                                    // 1
                 0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,    // 1 0 0
                 0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,    // 1 0 0
                 0x00, 0x00, 0x00, 0x3f,                                                    // .5
                 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x00, 0x3f,    // 0 1 .5
                 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0xbf, 0x00, 0x00, 0x00, 0x00,    // 0 -1 0
                 0x00, 0x00, 0x80, 0x3e,                                                    // .25
                 0x03, 0x00, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x02, 0x00, 0x00, 0x00});
    CHECK(readFileBytes(dir / "triangle.ply") == expected);
    CHECK(plyHeaderText(PlyEncoding::BinaryLittleEndian, 3, 1, kAllExtras) == kExtrasHeader);

    const PlyMesh mesh = readPly(dir / "triangle.ply");
    CHECK(mesh.vertices == kTriangleVertices);
    CHECK(mesh.normals == kTriangleNormals);
    CHECK(mesh.confidence == kTriangleConfidence);
    CHECK(mesh.faces == kTriangleFaces);
}

TEST_CASE("ascii ply writer with normals and confidence prints seven %.9g values per vertex line",
          "[operators][ply]") {
    TempDir dir("ply");
    const Vertices normals = {{0.6f, 0.0f, -0.8f}, {1, 0, 0}, {0, 0, 1}};
    const std::vector<float> confidence = {0.1f, 1.0f, 0.0f};
    writeMeshWithExtras(dir / "triangle.ply", PlyEncoding::Ascii, kTriangleVertices, normals,
                        confidence, kTriangleFaces);
    std::string header = kExtrasHeader;
    header.replace(header.find("binary_little_endian"), 20, "ascii");
    CHECK(readFileBytes(dir / "triangle.ply") == header +
                                                      "-2 0 0 0.600000024 0 -0.800000012 "
                                                      "0.100000001\n"
                                                      "1 0 0 1 0 0 1\n"
                                                      "0 1 0.5 0 0 1 0\n"
                                                      "3 0 1 2\n");
    const PlyMesh mesh = readPly(dir / "triangle.ply");
    CHECK(mesh.encoding == PlyEncoding::Ascii);
    CHECK(mesh.vertices == kTriangleVertices);
    CHECK(mesh.normals == normals);
    CHECK(mesh.confidence == confidence);
}

TEST_CASE("the header declares nx ny nz alone, or confidence alone, after z", "[operators][ply]") {
    const std::string normalsOnly = plyHeaderText(PlyEncoding::Ascii, 1, 0, {.normals = true});
    CHECK(normalsOnly.find("property float z\nproperty float nx\nproperty float ny\nproperty "
                           "float nz\nelement face 0\n") != std::string::npos);
    CHECK(normalsOnly.find("confidence") == std::string::npos);
    const std::string confidenceOnly =
        plyHeaderText(PlyEncoding::Ascii, 1, 0, {.normals = false, .confidence = true});
    CHECK(confidenceOnly.find("property float z\nproperty float confidence\nelement face 0\n") !=
          std::string::npos);
    CHECK(confidenceOnly.find("nx") == std::string::npos);
    CHECK(plyHeaderText(PlyEncoding::BinaryLittleEndian, 3, 1, {}) == kTriangleHeader);
}

TEST_CASE("a ply with confidence alone round-trips, and its size check counts 16 bytes per vertex",
          "[operators][ply]") {
    TempDir dir("ply");
    {
        PlyWriter writer(dir / "c.ply", PlyEncoding::BinaryLittleEndian, {.normals = false,
                                                                           .confidence = true});
        writer.addVertices(kTriangleVertices, {}, kTriangleConfidence);
        writer.addFaces(kTriangleFaces);
        writer.commit();
    }
    const PlyMesh mesh = readPly(dir / "c.ply");
    CHECK(mesh.vertices == kTriangleVertices);
    CHECK(mesh.normals.empty());
    CHECK(mesh.confidence == kTriangleConfidence);
    const std::string whole = readFileBytes(dir / "c.ply");
    writeFileBytes(dir / "short.ply", whole.substr(0, whole.size() - 1));
    CHECK_THAT(inputErrorOf(dir / "short.ply"), Catch::Contains("16 per vertex"));
}

TEST_CASE("a ply writer refuses normals or confidence it was not set up for, or missing ones",
          "[operators][ply]") {
    TempDir dir("ply");
    PlyWriter plain(dir / "plain.ply", PlyEncoding::BinaryLittleEndian);
    CHECK_THROWS_MATCHES(plain.addVertices(kTriangleVertices, kTriangleNormals, {}),
                         std::invalid_argument,
                         Catch::Matchers::Message((dir / "plain.ply").string() +
                                                  ": 3 normals for 3 vertices; this file takes 0"));
    PlyWriter extras(dir / "extras.ply", PlyEncoding::Ascii, kAllExtras);
    CHECK_THROWS_MATCHES(extras.addVertices(kTriangleVertices, kTriangleNormals, {}),
                         std::invalid_argument,
                         Catch::Matchers::Message((dir / "extras.ply").string() +
                                                  ": 0 confidence values for 3 vertices; this "
                                                  "file takes 3"));
    CHECK(plain.vertexCount() == 0);
    CHECK(extras.vertexCount() == 0);
}

TEST_CASE("every prefix of a ply file with normals and confidence is rejected with an offset",
          "[operators][ply]") {
    const PlyEncoding encoding = GENERATE(PlyEncoding::BinaryLittleEndian, PlyEncoding::Ascii);
    TempDir dir("ply");
    writeMeshWithExtras(dir / "whole.ply", encoding, kTriangleVertices, kTriangleNormals,
                        kTriangleConfidence, kTriangleFaces);
    const std::string whole = readFileBytes(dir / "whole.ply");
    const auto path = dir / "prefix.ply";
    for (std::size_t length = 0; length < whole.size(); ++length) {
        INFO("prefix of " << length << " of " << whole.size() << " bytes");
        writeFileBytes(path, whole.substr(0, length));
        const std::string message = inputErrorOf(path);
        const std::string prefix = path.string() + ": offset ";
        REQUIRE_THAT(message, Catch::StartsWith(prefix));
        CHECK(std::stoull(message.substr(prefix.size())) <= length);
    }
}

namespace {

/// A strip of `faces` triangles over faces + 2 vertices: enough faces to fill several batches.
struct Strip {
    Vertices vertices;
    Faces faces;
};

Strip makeStrip(std::uint32_t faces) {
    Strip strip;
    for (std::uint32_t v = 0; v < faces + 2; ++v)
        strip.vertices.push_back({0.25f * static_cast<float>(v / 2), static_cast<float>(v % 2),
                                  0.001f * static_cast<float>(v)});
    for (std::uint32_t f = 0; f < faces; ++f)
        strip.faces.push_back(f % 2 == 0 ? std::array<std::uint32_t, 3>{f, f + 1, f + 2}
                                         : std::array<std::uint32_t, 3>{f + 1, f, f + 2});
    return strip;
}

/// Writes the strip in pieces of 1000 vertices and 1000 faces, each piece's faces first.
void writeStrip(const std::filesystem::path& path, PlyEncoding encoding, const Strip& strip,
                PlyFaceMemory memory, std::vector<std::string>* filesWhileOpen = nullptr) {
    PlyWriter writer(path, encoding, {}, memory);
    const auto pieceOf = [](const auto& all, std::size_t at) {
        const std::size_t from = std::min(at, all.size());
        return std::span(all).subspan(from, std::min<std::size_t>(1000, all.size() - from));
    };
    for (std::size_t at = 0; at < strip.vertices.size() || at < strip.faces.size(); at += 1000) {
        writer.addFaces(pieceOf(strip.faces, at));
        writer.addVertices(pieceOf(strip.vertices, at));
    }
    if (filesWhileOpen) *filesWhileOpen = filesIn(path.parent_path());
    writer.commit();
}

} // namespace

TEST_CASE("the ply header has one length for any counts: the comment line is padded with 20 "
          "minus the counts' digits spaces",
          "[operators][ply]") {
    const PlyEncoding encoding = GENERATE(PlyEncoding::BinaryLittleEndian, PlyEncoding::Ascii);
    const PlyVertexExtras extras = GENERATE(PlyVertexExtras{}, PlyVertexExtras{true, true});
    const std::size_t length = plyHeaderText(encoding, 0, 0, extras).size();
    for (const std::uint64_t count : {std::uint64_t{0}, std::uint64_t{9}, std::uint64_t{10},
                                      std::uint64_t{123456}, kPlyMaxElements}) {
        CHECK(plyHeaderText(encoding, count, 0, extras).size() == length);
        CHECK(plyHeaderText(encoding, 0, count, extras).size() == length);
        CHECK(plyHeaderText(encoding, count, count, extras).size() == length);
    }
    const std::string widest = plyHeaderText(encoding, kPlyMaxElements, kPlyMaxElements, extras);
    CHECK_THAT(widest, Catch::Contains("\ncomment rangeflow\nelement vertex 2147483647\n"));
    CHECK_THAT(widest, Catch::Contains("\nelement face 2147483647\n"));
    CHECK_THAT(plyHeaderText(encoding, 0, 0, extras),
               Catch::Contains("\ncomment rangeflow" + std::string(18, ' ') + "\n"));
    CHECK_THAT(plyHeaderText(encoding, 12345, 678901, extras),
               Catch::Contains("\ncomment rangeflow" + std::string(9, ' ') + "\n"));
}

TEST_CASE("a ply file whose faces do not all fit its memory keeps the first in memory, the rest "
          "in a faces temporary, and has the bytes of one written from memory alone",
          "[operators][ply]") {
    const PlyEncoding encoding = GENERATE(PlyEncoding::BinaryLittleEndian, PlyEncoding::Ascii);
    TempDir dir("ply");
    const Strip strip = makeStrip(30000);  // 390 kB of binary records: six batches and more
    std::filesystem::create_directories(dir / "memory");
    std::filesystem::create_directories(dir / "split");
    std::filesystem::create_directories(dir / "temporary");
    writeStrip(dir / "memory" / "strip.ply", encoding, strip, {.bytes = 64 << 20, .hold = nullptr});
    std::vector<std::string> whileOpen;
    writeStrip(dir / "split" / "strip.ply", encoding, strip, {.bytes = 100 << 10, .hold = nullptr},
               &whileOpen);
    const std::string pid = std::to_string(::getpid());
    CHECK(whileOpen == std::vector<std::string>{".strip.ply.faces.rf-tmp." + pid,
                                                ".strip.ply.rf-tmp." + pid});
    writeStrip(dir / "temporary" / "strip.ply", encoding, strip, {});

    const std::string bytes = readFileBytes(dir / "memory" / "strip.ply");
    CHECK(readFileBytes(dir / "split" / "strip.ply") == bytes);
    CHECK(readFileBytes(dir / "temporary" / "strip.ply") == bytes);
    CHECK(filesIn(dir / "split") == std::vector<std::string>{"strip.ply"});
    CHECK(filesIn(dir / "temporary") == std::vector<std::string>{"strip.ply"});
    const PlyMesh mesh = readPly(dir / "split" / "strip.ply");
    CHECK(mesh.vertices == strip.vertices);
    CHECK(mesh.faces == strip.faces);
}

TEST_CASE("a ply writer says how many face bytes it kept in memory and how many in its temporary",
          "[operators][ply]") {
    TempDir dir("ply");
    const Strip strip = makeStrip(12000);  // 156,000 bytes of binary face records
    PlyWriter writer(dir / "count.ply", PlyEncoding::BinaryLittleEndian, {},
                     {.bytes = 100 << 10, .hold = nullptr});
    writer.addVertices(strip.vertices);
    writer.addFaces(std::span(strip.faces).first(4000));  // 52,000 bytes: fits
    CHECK(writer.faceBytesInMemory() == 52000);
    CHECK(writer.faceBytesInTemporary() == 0);
    CHECK(filesIn(dir.path()).size() == 1);  // the file's temporary alone
    writer.addFaces(std::span(strip.faces).subspan(4000));  // a batch that no longer fits
    CHECK(writer.faceBytesInMemory() + writer.faceBytesInTemporary() == 156000);
    CHECK(writer.faceBytesInMemory() <= 100 << 10);
    CHECK(writer.faceBytesInTemporary() > 0);
    CHECK(filesIn(dir.path()).size() == 2);
    writer.commit();
    CHECK(readPly(dir / "count.ply").faces == strip.faces);
}

TEST_CASE("a ply writer keeps its in-memory faces in the hold buffer it is given, which may "
          "spill them, and the file is the same",
          "[operators][ply]") {
    TempDir dir("ply");
    const Strip strip = makeStrip(20000);
    writeStrip(dir / "plain.ply", PlyEncoding::BinaryLittleEndian, strip,
               {.bytes = 1 << 20, .hold = nullptr});
    rf::test::FakeContext ctx;
    ctx.spillHeldPayloads(kPlyFaceRecordsKind, PlyFaceRecords::decode);
    const std::unique_ptr<HoldBuffer> hold = ctx.makeHoldBuffer();
    writeStrip(dir / "held.ply", PlyEncoding::BinaryLittleEndian, strip,
               {.bytes = 1 << 20, .hold = hold.get()});
    CHECK(ctx.holdCounts().pushes >= 4);  // 260 kB in batches of at most 64 KiB
    CHECK(hold->size() == 0);             // commit() took them all
    CHECK(readFileBytes(dir / "held.ply") == readFileBytes(dir / "plain.ply"));
}

TEST_CASE("an exception before commit leaves neither the file nor either temporary",
          "[operators][ply]") {
    TempDir dir("ply");
    const Strip strip = makeStrip(20000);
    struct Cut {};
    try {
        PlyWriter writer(dir / "cut.ply", PlyEncoding::BinaryLittleEndian, {},
                         {.bytes = 100 << 10, .hold = nullptr});
        writer.addVertices(strip.vertices);
        writer.addFaces(strip.faces);
        REQUIRE(writer.faceBytesInMemory() > 0);
        REQUIRE(writer.faceBytesInTemporary() > 0);
        REQUIRE(filesIn(dir.path()).size() == 2);
        throw Cut{};
    } catch (const Cut&) {
    }
    CHECK(filesIn(dir.path()).empty());
}

TEST_CASE("an ascii ply whose counts its data cannot hold is refused before any array is sized",
          "[operators][ply]") {
    // Issue 15: the reader sized its arrays from the header's counts first, so these few bytes
    // claiming 2^31 - 1 vertices and faces asked for about 50 GB before finding the file short.
    const std::string header = "ply\nformat ascii 1.0\nelement vertex 2147483647\n"
                               "property float x\nproperty float y\nproperty float z\n"
                               "element face 2147483647\n"
                               "property list uchar int vertex_indices\nend_header\n";
    const std::string bytes = header + "0 0 0\n3 0 0 0\n";
    try {
        parsePly(bytes, "huge.ply");
        FAIL("no error");
    } catch (const InputError& e) {
        CHECK(std::string(e.what()) ==
              "huge.ply: offset " + std::to_string(bytes.size()) +
                  ": header promises 2147483647 vertices and 2147483647 faces, which take at "
                  "least 30064771058 bytes of ASCII data (6 per vertex, 8 per face), but the file "
                  "has 14 after the header; the file is truncated or its counts are wrong");
    }
}

TEST_CASE("parsePly reads bytes in memory exactly as readPly reads the file", "[operators][ply]") {
    const PlyEncoding encoding = GENERATE(PlyEncoding::BinaryLittleEndian, PlyEncoding::Ascii);
    TempDir dir("ply");
    writeMesh(dir / "whole.ply", encoding, kTriangleVertices, kTriangleFaces);
    const PlyMesh fromMemory = parsePly(readFileBytes(dir / "whole.ply"), "whole.ply");
    CHECK(fromMemory.vertices == kTriangleVertices);
    CHECK(fromMemory.faces == kTriangleFaces);
    CHECK(fromMemory.encoding == encoding);
}
