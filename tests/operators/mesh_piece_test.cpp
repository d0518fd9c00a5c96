/// @file
/// @brief mesh_piece and voxel_info wire formats: seams, normals, confidence and merged-voxel
/// headers round-trip, every truncation and a foreign format version are refused, bad seams and
/// per-vertex arrays of the wrong size are refused at construction.
#include "operators/mesh/mesh_piece.h"

#include "engine/errors.h"
#include "operators/voxels/voxel_shard.h"

#include <catch2/catch.hpp>

#include <cstring>
#include <memory>
#include <stdexcept>
#include <vector>

namespace {

using namespace rf;

std::shared_ptr<const VoxelInfo> mergedVoxel() {
    auto info = std::make_shared<VoxelInfo>();
    info->voxel = {1, -2, 3};
    info->extendedBox = {{4.1, -8.5, 12.5}, {8.5, -4.1, 16.9}};
    info->ownBox = {{4.2, -8.4, 12.6}, {8.4, -4.2, 16.8}};
    info->scans = {"scan_a", "", "scan_c"};
    return info;
}

std::shared_ptr<const VoxelInfo> shardVoxel() {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "scan_7";
    scan->width = 4;
    scan->height = 6;
    scan->scanner = {0.5, 1.5, -2.0};
    auto info = std::make_shared<VoxelInfo>();
    info->scan = std::move(scan);
    info->voxel = {0, 0, 1};
    info->ownBox = {{0, 0, 4.2}, {4.2, 4.2, 8.4}};
    return info;
}

std::vector<std::byte> bytesOf(const Payload& payload) {
    std::vector<std::byte> bytes;
    payload.serialize(bytes);
    return bytes;
}

void checkSameInfo(const VoxelInfo& back, const VoxelInfo& info) {
    CHECK(back.isMerged() == info.isMerged());
    if (info.scan && back.scan) {
        CHECK(back.scan->name == info.scan->name);
        CHECK(back.scan->width == info.scan->width);
        CHECK(back.scan->scanner == info.scan->scanner);
    }
    CHECK(back.voxel == info.voxel);
    CHECK(back.extendedBox.min == info.extendedBox.min);
    CHECK(back.extendedBox.max == info.extendedBox.max);
    CHECK(back.ownBox.min == info.ownBox.min);
    CHECK(back.ownBox.max == info.ownBox.max);
    CHECK(back.scans == info.scans);
}

const MeshPiece kSeamPiece(mergedVoxel(), 5,
                           {{0.0f, 1.0f, 2.0f}, {3.0f, 4.0f, 5.0f}, {-1.0f, 0.5f, 0.25f}},
                           {{5, 6, 7}, {2, 6, 5}},
                           {{2, 0xfedcba9876543210ull}, {0, 7}});

const MeshPiece kNormalPiece(shardVoxel(), 2,
                             {{0.0f, 1.0f, 2.0f}, {3.0f, 4.0f, 5.0f}, {-1.0f, 0.5f, 0.25f}},
                             {{2, 3, 4}}, {},
                             {{0.0f, 0.0f, 1.0f}, {0.6f, 0.0f, -0.8f}, {0.0f, 0.0f, 0.0f}},
                             {1.0f, 0.25f, 0.0f});

} // namespace

TEST_CASE("a merged voxel_info (no scan, scan names, own box) survives serialization and every "
          "prefix is refused",
          "[operators][mesh_piece]") {
    const auto info = mergedVoxel();
    CHECK(info->isMerged());
    const auto bytes = bytesOf(*info);
    const auto back = VoxelInfo::decode(bytes);
    CHECK(back->scan == nullptr);
    checkSameInfo(*back, *info);
    CHECK(bytesOf(*back) == bytes);
    for (std::size_t n = 0; n < bytes.size(); ++n) {
        INFO("prefix of " << n << " bytes");
        CHECK_THROWS_AS(VoxelInfo::decode(std::span(bytes).first(n)), RuntimeError);
    }
}

TEST_CASE("a shard's voxel_info keeps its scan and own box through serialization",
          "[operators][mesh_piece]") {
    const auto info = shardVoxel();
    CHECK_FALSE(info->isMerged());
    const auto back = VoxelInfo::decode(bytesOf(*info));
    REQUIRE(back->scan != nullptr);
    checkSameInfo(*back, *info);
}

TEST_CASE("a voxel_info whose flags are not 0, 1, 3 or 4 is refused (outside needs a scan, a "
          "level needs a merged voxel)",
          "[operators][mesh_piece]") {
    auto bytes = bytesOf(*mergedVoxel());
    const std::uint32_t flag = GENERATE(2u, 5u, 7u, 8u);
    std::memcpy(bytes.data(), &flag, sizeof flag);
    CHECK_THROWS_MATCHES(VoxelInfo::decode(bytes), RuntimeError,
                         Catch::Matchers::Message("malformed voxel_info payload: flags " +
                                                  std::to_string(flag) +
                                                  " must be 0 (merged voxel), 1 (a scan's voxel), "
                                                  "3 (a scan's points outside the grid) or 4 (a "
                                                  "level of a merged voxel)"));
}

TEST_CASE("a merged voxel_info with a level keeps its name and error through serialization, and "
          "every prefix is refused",
          "[operators][mesh_piece]") {
    auto info = std::make_shared<VoxelInfo>(*mergedVoxel());
    const std::size_t withoutLevel = bytesOf(*info).size();
    info->level = "20pct";
    info->levelErrorM = 0.00125;
    const auto bytes = bytesOf(*info);
    // The level adds its name and error at the end, so bytes written before levels existed are
    // the same bytes a merged voxel without a level has now.
    CHECK(bytes.size() == withoutLevel + 4 + 5 + 8);
    const auto back = VoxelInfo::decode(bytes);
    checkSameInfo(*back, *info);
    CHECK(back->level == "20pct");
    CHECK(back->levelErrorM == 0.00125);
    CHECK(bytesOf(*back) == bytes);
    for (std::size_t n = 0; n < bytes.size(); ++n) {
        INFO("prefix of " << n << " bytes");
        CHECK_THROWS_AS(VoxelInfo::decode(std::span(bytes).first(n)), RuntimeError);
    }
}

TEST_CASE("a voxel_info level with an empty name or a negative error is refused",
          "[operators][mesh_piece]") {
    auto info = std::make_shared<VoxelInfo>(*mergedVoxel());
    info->level = "full";
    info->levelErrorM = -0.5;
    CHECK_THROWS_WITH(VoxelInfo::decode(bytesOf(*info)),
                      Catch::Contains("malformed voxel_info payload: level 'full' with error "
                                      "-0.500000 m; a level needs a name and an error >= 0"));
    // An empty name is written as no level at all, so forge one: flags 4 and an empty string.
    auto bytes = bytesOf(*mergedVoxel());
    const std::uint32_t flag = 4;
    std::memcpy(bytes.data(), &flag, sizeof flag);
    bytes.resize(bytes.size() + 4 + 8, std::byte{0});
    CHECK_THROWS_WITH(VoxelInfo::decode(bytes), Catch::Contains("a level needs a name"));
}

TEST_CASE("a mesh_piece's seam vertices survive serialization, and it re-serializes to the same "
          "bytes",
          "[operators][mesh_piece]") {
    const auto bytes = bytesOf(kSeamPiece);
    const auto back = std::dynamic_pointer_cast<const MeshPiece>(MeshPiece::decode(bytes));
    REQUIRE(back);
    checkSameInfo(back->info(), kSeamPiece.info());
    CHECK(back->firstVertex() == 5);
    CHECK(back->vertices() == kSeamPiece.vertices());
    CHECK(back->faces() == kSeamPiece.faces());
    CHECK(back->seams() == kSeamPiece.seams());
    CHECK(bytesOf(*back) == bytes);
}

TEST_CASE("a mesh_piece made without seams has none and counts no seam bytes",
          "[operators][mesh_piece]") {
    const MeshPiece plain(shardVoxel(), 0, {{0, 0, 0}}, {});
    CHECK(plain.seams().empty());
    CHECK(kSeamPiece.bytes() - kSeamPiece.seams().size() * sizeof(SeamVertex) ==
          sizeof(MeshPiece) + 3 * sizeof(kSeamPiece.vertices()[0]) +
              2 * sizeof(kSeamPiece.faces()[0]));
    const auto back = std::dynamic_pointer_cast<const MeshPiece>(MeshPiece::decode(bytesOf(plain)));
    REQUIRE(back);
    CHECK(back->seams().empty());
    CHECK(back->info().scan->name == "scan_7");
}

TEST_CASE("every truncation of a mesh_piece with seams is refused", "[operators][mesh_piece]") {
    const auto bytes = bytesOf(kSeamPiece);
    for (std::size_t n = 0; n < bytes.size(); ++n) {
        INFO("prefix of " << n << " bytes");
        CHECK_THROWS_AS(MeshPiece::decode(std::span(bytes).first(n)), RuntimeError);
    }
    auto longer = bytes;
    longer.push_back(std::byte{0});
    CHECK_THROWS_WITH(MeshPiece::decode(longer),
                      "malformed mesh_piece payload: 1 trailing bytes");
}

TEST_CASE("a mesh_piece of another format version is refused", "[operators][mesh_piece]") {
    auto bytes = bytesOf(kSeamPiece);
    const std::uint32_t version = kMeshPieceFormat - 1;
    std::memcpy(bytes.data(), &version, sizeof version);
    CHECK_THROWS_WITH(MeshPiece::decode(bytes),
                      "malformed mesh_piece payload: format 2, this build reads format 3");
}

TEST_CASE("a mesh_piece refuses a seam outside its vertices or two seams on one vertex",
          "[operators][mesh_piece]") {
    const std::vector<std::array<float, 3>> two = {{0, 0, 0}, {1, 0, 0}};
    CHECK_THROWS_MATCHES(MeshPiece(mergedVoxel(), 0, two, {}, {{2, 9}}), std::invalid_argument,
                         Catch::Matchers::Message(
                             "MeshPiece: seam 0 names vertex 2 but the piece has 2 vertices"));
    CHECK_THROWS_MATCHES(MeshPiece(mergedVoxel(), 0, two, {}, {{1, 9}, {1, 10}}),
                         std::invalid_argument,
                         Catch::Matchers::Message("MeshPiece: seam 1 names vertex 1 again; a "
                                                  "vertex lies on at most one lattice edge"));

    // The same check guards decode, reported as a malformed payload.
    const MeshPiece good(mergedVoxel(), 0, two, {}, {{1, 9}});
    auto bytes = bytesOf(good);
    const std::uint32_t badVertex = 5;
    // The last seam (u32 vertex, u64 key) comes before the empty normal and confidence counts.
    std::memcpy(bytes.data() + bytes.size() - 12 - 2 * 8, &badVertex, sizeof badVertex);
    CHECK_THROWS_WITH(MeshPiece::decode(bytes),
                      "malformed mesh_piece payload: MeshPiece: seam 0 names vertex 5 but the "
                      "piece has 2 vertices");
}

TEST_CASE("a mesh_piece's normals and confidence survive serialization and count in bytes()",
          "[operators][mesh_piece]") {
    const auto bytes = bytesOf(kNormalPiece);
    const auto back = std::dynamic_pointer_cast<const MeshPiece>(MeshPiece::decode(bytes));
    REQUIRE(back);
    CHECK(back->vertices() == kNormalPiece.vertices());
    CHECK(back->faces() == kNormalPiece.faces());
    CHECK(back->normals() == kNormalPiece.normals());
    CHECK(back->confidence() == std::vector<float>{1.0f, 0.25f, 0.0f});
    CHECK(bytesOf(*back) == bytes);
    CHECK(kNormalPiece.bytes() == sizeof(MeshPiece) + 3 * 12 + 1 * 12 + 3 * 12 + 3 * 4);
    CHECK(kSeamPiece.normals().empty());
    CHECK(kSeamPiece.confidence().empty());
}

TEST_CASE("every truncation of a mesh_piece with normals and confidence is refused",
          "[operators][mesh_piece]") {
    const auto bytes = bytesOf(kNormalPiece);
    for (std::size_t n = 0; n < bytes.size(); ++n) {
        INFO("prefix of " << n << " bytes");
        CHECK_THROWS_AS(MeshPiece::decode(std::span(bytes).first(n)), RuntimeError);
    }
}

TEST_CASE("a mesh_piece refuses normals or confidence that are not one per vertex, and "
          "confidence outside 0..1",
          "[operators][mesh_piece]") {
    const std::vector<std::array<float, 3>> two = {{0, 0, 0}, {1, 0, 0}};
    CHECK_THROWS_MATCHES(MeshPiece(shardVoxel(), 0, two, {}, {}, {{0, 0, 1}}),
                         std::invalid_argument,
                         Catch::Matchers::Message("MeshPiece: 1 normals for 2 vertices; give none "
                                                  "or one per vertex"));
    CHECK_THROWS_MATCHES(MeshPiece(shardVoxel(), 0, two, {}, {}, {}, {0.5f, 0.5f, 0.5f}),
                         std::invalid_argument,
                         Catch::Matchers::Message("MeshPiece: 3 confidence values for 2 "
                                                  "vertices; give none or one per vertex"));
    CHECK_THROWS_MATCHES(MeshPiece(shardVoxel(), 0, two, {}, {}, {}, {0.5f, 1.5f}),
                         std::invalid_argument,
                         Catch::Matchers::Message("MeshPiece: confidence 1.500000 of vertex 1 is "
                                                  "outside [0, 1]"));
    CHECK_NOTHROW(MeshPiece(shardVoxel(), 0, two, {}, {}, {{0, 0, 1}, {0, 0, 0}}, {}));

    // The same checks guard decode: a confidence count of 2 for 3 vertices, shortened to match.
    auto bytes = bytesOf(kNormalPiece);
    bytes.resize(bytes.size() - 4);
    const std::uint64_t count = 2;
    std::memcpy(bytes.data() + bytes.size() - 8 - 2 * 4, &count, sizeof count);
    CHECK_THROWS_WITH(MeshPiece::decode(bytes),
                      "malformed mesh_piece payload: MeshPiece: 2 confidence values for 3 "
                      "vertices; give none or one per vertex");
}
