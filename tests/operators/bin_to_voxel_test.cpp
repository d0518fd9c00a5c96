/// @file
/// @brief Tests for the big-voxel grid, voxel shards and the `bin_to_voxel` operator.
#include "operators/bin_to_voxel.h"

#include "engine/errors.h"
#include "tests/support/image_kit.h"
#include "tests/support/operator_kit.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <random>
#include <string>
#include <thread>
#include <vector>

using namespace rf;

namespace {

std::vector<VoxelKey> voxelsOf(const VoxelGrid& grid, float x, float y, float z) {
    const float p[3] = {x, y, z};
    VoxelKey keys[8];
    const int n = grid.voxelsContaining(p, keys);
    return std::vector<VoxelKey>(keys, keys + n);
}

VoxelGrid unitGrid(double overlapMeters) {
    VoxelGrid grid;
    grid.origin = {0, 0, 0};
    grid.sizeMeters = 1.0;
    grid.counts = {3, 3, 3};
    grid.overlapMeters = overlapMeters;
    return grid;
}

bool isInClosedBox(const Box3& box, const float p[3]) {
    for (std::size_t a = 0; a < 3; ++a)
        if (!(box.min[a] <= p[a] && p[a] <= box.max[a])) return false;
    return true;
}

std::shared_ptr<const ScanInfo> makeScan(std::string name, std::int64_t width,
                                         std::int64_t height) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = std::move(name);
    scan->width = width;
    scan->height = height;
    scan->scanner = {1, 2, 3};
    return scan;
}

std::shared_ptr<const VoxelInfo> makeInfo(std::shared_ptr<const ScanInfo> scan, VoxelKey key) {
    auto info = std::make_shared<VoxelInfo>();
    info->scan = std::move(scan);
    info->voxel = key;
    info->extendedBox = unitGrid(0.1).extendedBox(key);
    return info;
}

ShardPoint pointAt(std::int32_t i, std::int32_t j) {
    return ShardPoint{i, j, static_cast<float>(i) + 0.5f, static_cast<float>(j) - 0.25f, 7.0f};
}

bool isSamePoint(const ShardPoint& a, const ShardPoint& b) {
    return a.i == b.i && a.j == b.j && a.x == b.x && a.y == b.y && a.z == b.z;
}

/// The whole shard of one voxel, rows [0, 6) of a 4-wide scan: the points of row j are at i in
/// {j % 2, 2, 3}, so every row has 3 points and ranks are 3 j + k.
std::vector<ShardPoint> wholeShard() {
    std::vector<ShardPoint> points;
    for (std::int32_t j = 0; j < 6; ++j)
        for (std::int32_t i : {j % 2, 2, 3}) points.push_back(pointAt(i, j));
    return points;
}

/// Pieces of wholeShard() covering `rowsPerPiece` rows each, with their ranks.
std::vector<std::shared_ptr<const VoxelShard>> piecesOf(
    const std::shared_ptr<const VoxelInfo>& info, int rowsPerPiece) {
    const auto all = wholeShard();
    std::vector<std::shared_ptr<const VoxelShard>> pieces;
    std::uint64_t rank = 0;
    for (int first = 0; first < 6; first += rowsPerPiece) {
        std::vector<ShardPoint> points;
        for (const auto& p : all)
            if (p.j >= first && p.j < first + rowsPerPiece) points.push_back(p);
        const std::size_t n = points.size();
        pieces.push_back(std::make_shared<const VoxelShard>(info, first, rowsPerPiece, rank,
                                                            std::move(points), 0, 0));
        rank += n;
    }
    return pieces;
}

/// Stored points of `shard` must be the points of wholeShard() with the ranks the contract gives.
void requireRanksMatchWholeShard(const VoxelShard& shard) {
    const auto all = wholeShard();
    const auto& stored = shard.storedPoints();
    for (std::size_t k = 0; k < stored.size(); ++k) {
        const std::uint64_t rank = shard.firstRank() - shard.haloAbovePoints() + k;
        REQUIRE(rank < all.size());
        REQUIRE(isSamePoint(stored[k], all[rank]));
    }
}

struct Emission {
    std::string name;
    PayloadPtr header;
    PayloadPtr payload;
    std::size_t port = 0;
};

/// Records sub-stream emissions (with their port); the main stream and counters as
/// CollectingEmitter does.
class SubstreamRecorder final : public Emitter {
public:
    void emit(PayloadPtr payload) override { mainStream.push_back(std::move(payload)); }
    void emitToSubstreamOn(std::size_t port, const std::string& name, PayloadPtr header,
                           PayloadPtr payload) override {
        substreams.push_back({name, std::move(header), std::move(payload), port});
    }
    void count(std::string_view counter, std::uint64_t n) override {
        counters[std::string(counter)] += n;
    }

    std::vector<PayloadPtr> mainStream;
    std::vector<Emission> substreams;
    std::map<std::string, std::uint64_t> counters;
};

/// Opens `op` on a stream of `scan`, its outside port taken or not.
void openOn(BinToVoxel& op, const std::shared_ptr<const ScanInfo>& scan, bool takesOutside) {
    test::FakeContext ctx(test::HoldBuffers::Forbidden);
    ctx.setOutputConnected(BinToVoxel::kOutsidePort, takesOutside);
    StreamInfo stream;
    stream.name = scan->name;
    stream.header = scan;
    op.open(stream, ctx);
}

/// What the engine does with one chunk of an ordered operator, all at once: process(), then
/// release() of each payload it emitted, which must be one binned tile. @return that payload's
/// bytes().
std::size_t processAndRelease(BinToVoxel& op, const Chunk& chunk, Emitter& out) {
    test::CollectingEmitter partials;
    op.process(chunk, partials);
    REQUIRE(partials.emitted.size() == 1);
    CHECK(partials.emitted[0]->kind() == BinToVoxel::kBinnedTileKind);
    CHECK(partials.counters.empty());  // counted when released, with the pieces
    const std::size_t bytes = partials.emitted[0]->bytes();
    op.release(std::move(partials.emitted[0]), out);
    return bytes;
}

/// Opens `op` on `scan` (its outside port taken or not) and bins the whole image in tiles of
/// `tileRows`, one tile after the other, checking per tile that the binned tile and the pieces
/// fit workingBytes() and that the pieces come in order: voxel pieces by voxel name, then the
/// outside piece.
SubstreamRecorder binWhole(BinToVoxel& op, const std::shared_ptr<const ScanInfo>& scan,
                           const std::vector<float>& image, int tileRows, bool takesOutside) {
    openOn(op, scan, takesOutside);
    SubstreamRecorder out;
    std::uint64_t seq = 0;
    for (const auto& tile : test::tilesOf(scan, image, tileRows)) {
        const Chunk chunk{0, seq++, tile};
        const std::size_t before = out.substreams.size();
        const std::size_t bound = op.workingBytes(chunk);
        CHECK(processAndRelease(op, chunk, out) <= bound);
        std::size_t bytes = 0;
        for (std::size_t k = before; k < out.substreams.size(); ++k)
            bytes += out.substreams[k].payload->bytes();
        CHECK(bytes <= bound);
        for (std::size_t k = before + 1; k < out.substreams.size(); ++k) {
            const Emission& a = out.substreams[k - 1];
            const Emission& b = out.substreams[k];
            CHECK((a.port < b.port || (a.port == b.port && a.name < b.name)));
        }
    }
    return out;
}

Params binParams(std::vector<double> origin, double size, std::vector<double> counts,
                 double overlap) {
    Params params;
    params.set("origin", std::move(origin));
    params.set("size", size);
    params.set("counts", std::move(counts));
    params.set("overlap", overlap);
    params.set("normal_reach", kDefaultNormalReach);
    return params;
}

/// 12 × 9 pixels over a 2 × 2 × 1 grid of 1 m voxels with a 0.1 m overlap: x runs from -0.2 to
/// 2.2 along i and y from -0.05 to 2.05 along j, so the first and last columns are outside the
/// margin; every 7th pixel (by i + 2 j) is no-return, and pixels with (3 i + j) % 11 == 5 have
/// z = 1.5, outside the grid.
std::vector<float> syntheticImage() {
    std::vector<float> xyz;
    for (int j = 0; j < 9; ++j)
        for (int i = 0; i < 12; ++i) {
            if ((i + 2 * j) % 7 == 0) {
                xyz.insert(xyz.end(), {0.0f, 0.0f, 0.0f});
                continue;
            }
            xyz.push_back(static_cast<float>(-0.2 + 2.4 * i / 11.0));
            xyz.push_back(static_cast<float>(-0.05 + 2.1 * j / 8.0));
            xyz.push_back((3 * i + j) % 11 == 5 ? 1.5f : 0.5f);
        }
    return xyz;
}

/// In-core reference: every voxel's points, found by testing every pixel of the whole image
/// against every voxel's closed extended box.
std::map<std::string, std::vector<ShardPoint>> referenceShards(const std::vector<float>& xyz,
                                                               int width, int height,
                                                               const VoxelGrid& grid) {
    std::map<std::string, std::vector<ShardPoint>> shards;
    for (int j = 0; j < height; ++j)
        for (int i = 0; i < width; ++i) {
            const float* p = xyz.data() + 3 * (j * width + i);
            if (!isReturn(p)) continue;
            for (std::int32_t x = 0; x < grid.counts[0]; ++x)
                for (std::int32_t y = 0; y < grid.counts[1]; ++y)
                    for (std::int32_t z = 0; z < grid.counts[2]; ++z) {
                        const VoxelKey key{x, y, z};
                        if (isInClosedBox(grid.extendedBox(key), p))
                            shards[key.name()].push_back(ShardPoint{i, j, p[0], p[1], p[2]});
                    }
        }
    return shards;
}

} // namespace

TEST_CASE("voxel names read voxel_x_y_z as in the seed's files", "[operators][voxel]") {
    CHECK(VoxelKey{3, 0, 12}.name() == "voxel_3_0_12");
    CHECK(VoxelKey{7, 4, 16}.name() == "voxel_7_4_16");
}

TEST_CASE("own and extended boxes are the grid cell and the cell grown by the overlap",
          "[operators][voxel]") {
    VoxelGrid grid;
    grid.origin = {10, -5, 2};
    grid.sizeMeters = 4.0;
    grid.counts = {8, 5, 17};
    grid.overlapMeters = 0.5;
    const Box3 own = grid.ownBox({1, 2, 3});
    CHECK(own.min == std::array<double, 3>{14, 3, 14});
    CHECK(own.max == std::array<double, 3>{18, 7, 18});
    const Box3 ext = grid.extendedBox({1, 2, 3});
    CHECK(ext.min == std::array<double, 3>{13.5, 2.5, 13.5});
    CHECK(ext.max == std::array<double, 3>{18.5, 7.5, 18.5});
}

TEST_CASE("a point near a voxel corner lands in the 8 voxels around it, in x, y, z order",
          "[operators][voxel]") {
    const auto keys = voxelsOf(unitGrid(0.1), 1.05f, 0.95f, 1.0f);
    const std::vector<VoxelKey> expected = {{0, 0, 0}, {0, 0, 1}, {0, 1, 0}, {0, 1, 1},
                                            {1, 0, 0}, {1, 0, 1}, {1, 1, 0}, {1, 1, 1}};
    CHECK(keys == expected);
}

TEST_CASE("a point near a face lands in 2 voxels and one inside a voxel in 1",
          "[operators][voxel]") {
    const VoxelGrid grid = unitGrid(0.1);
    CHECK(voxelsOf(grid, 1.05f, 0.5f, 0.5f) == std::vector<VoxelKey>{{0, 0, 0}, {1, 0, 0}});
    CHECK(voxelsOf(grid, 1.5f, 2.5f, 1.95f) == std::vector<VoxelKey>{{1, 2, 1}, {1, 2, 2}});
    CHECK(voxelsOf(grid, 0.5f, 0.5f, 0.5f) == std::vector<VoxelKey>{{0, 0, 0}});
    CHECK(voxelsOf(grid, 2.5f, 1.5f, 0.2f) == std::vector<VoxelKey>{{2, 1, 0}});
}

TEST_CASE("a point beyond the grid's outer face but within the margin lands in the edge voxel",
          "[operators][voxel]") {
    const VoxelGrid grid = unitGrid(0.1);
    CHECK(voxelsOf(grid, -0.05f, 0.5f, 3.05f) == std::vector<VoxelKey>{{0, 0, 2}});
    CHECK(voxelsOf(grid, 3.05f, -0.05f, -0.05f) == std::vector<VoxelKey>{{2, 0, 0}});
}

TEST_CASE("a point outside the grid and its margin lands nowhere", "[operators][voxel]") {
    const VoxelGrid grid = unitGrid(0.1);
    CHECK(voxelsOf(grid, -0.2f, 0.5f, 0.5f).empty());
    CHECK(voxelsOf(grid, 0.5f, 3.2f, 0.5f).empty());
    CHECK(voxelsOf(grid, 0.5f, 0.5f, -1e30f).empty());
    CHECK(voxelsOf(grid, std::numeric_limits<float>::infinity(), 0.5f, 0.5f).empty());
    CHECK(voxelsOf(grid, std::numeric_limits<float>::quiet_NaN(), 0.5f, 0.5f).empty());
    VoxelKey owner;
    const float p[3] = {-0.05f, 0.5f, 0.5f};
    CHECK_FALSE(grid.ownerOf(p, owner));
}

TEST_CASE("with an overlap the extended box is closed: a point on its face belongs to it",
          "[operators][voxel]") {
    const VoxelGrid grid = unitGrid(0.25);
    CHECK(voxelsOf(grid, 1.25f, 0.5f, 0.5f) == std::vector<VoxelKey>{{0, 0, 0}, {1, 0, 0}});
    CHECK(voxelsOf(grid, 0.75f, 0.5f, 0.5f) == std::vector<VoxelKey>{{0, 0, 0}, {1, 0, 0}});
    CHECK(voxelsOf(grid, -0.25f, 0.5f, 0.5f) == std::vector<VoxelKey>{{0, 0, 0}});
}

TEST_CASE("with overlap 0 boxes are half-open, so a point on a face is in exactly one voxel",
          "[operators][voxel]") {
    const VoxelGrid grid = unitGrid(0.0);
    CHECK(voxelsOf(grid, 1.0f, 2.0f, 0.0f) == std::vector<VoxelKey>{{1, 2, 0}});
    CHECK(voxelsOf(grid, 3.0f, 0.5f, 0.5f).empty());
    CHECK(voxelsOf(grid, 0.5f, 0.5f, -0.0f) == std::vector<VoxelKey>{{0, 0, 0}});
    VoxelKey owner;
    const float onFace[3] = {1.0f, 2.0f, 0.0f};
    REQUIRE(grid.ownerOf(onFace, owner));
    CHECK(owner == VoxelKey{1, 2, 0});
    const float onUpperFace[3] = {0.5f, 3.0f, 0.5f};
    CHECK_FALSE(grid.ownerOf(onUpperFace, owner));
}

TEST_CASE("voxelsContaining agrees with testing every extended box, faces included",
          "[operators][voxel]") {
    VoxelGrid grid;
    grid.origin = {-3.3, 0.7, 12.1};
    grid.sizeMeters = 4.2;
    grid.counts = {4, 3, 2};
    grid.overlapMeters = GENERATE(0.0, 0.05, 1.0);
    std::mt19937 rng(12345);
    std::uniform_real_distribution<double> unit(-0.1, 1.1);
    for (int n = 0; n < 5000; ++n) {
        float p[3];
        for (std::size_t a = 0; a < 3; ++a) {
            const double extent = grid.sizeMeters * grid.counts[a];
            double c = grid.origin[a] + unit(rng) * extent;
            // Every fourth coordinate sits exactly on a face or an extended face.
            if (n % 4 == 0) {
                const auto k = static_cast<std::int32_t>(rng() % 5);
                const double shift = rng() % 2 ? grid.overlapMeters : -grid.overlapMeters;
                c = grid.ownBox({k, k, k}).min[a] + shift;
            }
            p[a] = static_cast<float>(c);
        }
        std::vector<VoxelKey> expected;
        for (std::int32_t x = 0; x < grid.counts[0]; ++x)
            for (std::int32_t y = 0; y < grid.counts[1]; ++y)
                for (std::int32_t z = 0; z < grid.counts[2]; ++z) {
                    const Box3 box = grid.extendedBox({x, y, z});
                    bool holds = true;
                    for (std::size_t a = 0; a < 3; ++a)
                        holds = holds && box.min[a] <= p[a] &&
                                (grid.overlapMeters > 0 ? p[a] <= box.max[a] : p[a] < box.max[a]);
                    if (holds) expected.push_back({x, y, z});
                }
        INFO("point " << p[0] << ", " << p[1] << ", " << p[2]);
        REQUIRE(voxelsOf(grid, p[0], p[1], p[2]) == expected);
        VoxelKey owner;
        if (grid.overlapMeters == 0.0) {
            REQUIRE(grid.ownerOf(p, owner) == !expected.empty());
            if (!expected.empty()) REQUIRE(owner == expected.front());
        }
    }
}

TEST_CASE("a grid whose overlap is half its size or more is rejected", "[operators][voxel]") {
    VoxelKey keys[8];
    const float p[3] = {0.5f, 0.5f, 0.5f};
    CHECK_THROWS_AS(unitGrid(0.5).voxelsContaining(p, keys), std::invalid_argument);
    CHECK_THROWS_AS(unitGrid(-0.1).voxelsContaining(p, keys), std::invalid_argument);
    VoxelGrid empty = unitGrid(0.1);
    empty.counts = {3, 0, 3};
    CHECK_THROWS_AS(empty.voxelsContaining(p, keys), std::invalid_argument);
}

TEST_CASE("voxel_info and voxel_shard survive serialization, every prefix is rejected",
          "[operators][voxel]") {
    const auto info = makeInfo(makeScan("scan_7", 4, 6), {1, 0, 2});
    std::vector<std::byte> infoBytes;
    info->serialize(infoBytes);
    const auto infoBack = VoxelInfo::decode(infoBytes);
    CHECK(infoBack->scan->name == "scan_7");
    CHECK(infoBack->scan->width == 4);
    CHECK(infoBack->scan->scanner == info->scan->scanner);
    CHECK(infoBack->voxel == info->voxel);
    CHECK(infoBack->extendedBox.min == info->extendedBox.min);
    CHECK(infoBack->extendedBox.max == info->extendedBox.max);

    const auto all = wholeShard();
    const VoxelShard shard(info, 2, 2, 6,
                           std::vector<ShardPoint>(all.begin() + 3, all.begin() + 15), 3, 3);
    std::vector<std::byte> bytes;
    shard.serialize(bytes);
    const auto back = std::dynamic_pointer_cast<const VoxelShard>(VoxelShard::decode(bytes));
    REQUIRE(back);
    CHECK(back->info().voxel == info->voxel);
    CHECK(back->info().scan->name == "scan_7");
    CHECK(back->firstRow() == 2);
    CHECK(back->rowCount() == 2);
    CHECK(back->gridRows() == 6);
    CHECK(back->firstRank() == 6);
    CHECK(back->haloAbovePoints() == 3);
    CHECK(back->haloBelowPoints() == 3);
    CHECK(back->points() == 6);
    REQUIRE(back->storedPoints().size() == shard.storedPoints().size());
    for (std::size_t k = 0; k < shard.storedPoints().size(); ++k)
        CHECK(isSamePoint(back->storedPoints()[k], shard.storedPoints()[k]));
    std::vector<std::byte> again;
    back->serialize(again);
    CHECK(again == bytes);

    for (std::size_t n = 0; n < bytes.size(); ++n) {
        INFO("prefix of " << n << " bytes");
        CHECK_THROWS_AS(VoxelShard::decode(std::span(bytes).first(n)), RuntimeError);
    }
    for (std::size_t n = 0; n < infoBytes.size(); ++n) {
        INFO("prefix of " << n << " bytes");
        CHECK_THROWS_AS(VoxelInfo::decode(std::span(infoBytes).first(n)), RuntimeError);
    }
}

TEST_CASE("a voxel_shard whose stored points contradict its rows or counts is rejected",
          "[operators][voxel]") {
    const auto info = makeInfo(makeScan("s", 4, 6), {0, 0, 0});
    const auto all = wholeShard();
    const std::vector<ShardPoint> rows2to4(all.begin() + 6, all.begin() + 12);
    CHECK_NOTHROW(VoxelShard(info, 2, 2, 0, rows2to4, 0, 0));
    SECTION("halo counts exceed the points") {
        CHECK_THROWS_AS(VoxelShard(info, 2, 2, 10, rows2to4, 4, 3), std::invalid_argument);
        CHECK_THROWS_AS(VoxelShard(info, 2, 2, 10, rows2to4, 7, 0), std::invalid_argument);
    }
    SECTION("an own point outside the own rows") {
        CHECK_THROWS_AS(VoxelShard(info, 2, 1, 0, rows2to4, 0, 0), std::invalid_argument);
        CHECK_THROWS_AS(VoxelShard(info, 3, 2, 0, rows2to4, 0, 0), std::invalid_argument);
    }
    SECTION("a halo point inside the own rows") {
        CHECK_THROWS_AS(VoxelShard(info, 2, 2, 5, rows2to4, 1, 0), std::invalid_argument);
        CHECK_THROWS_AS(VoxelShard(info, 2, 2, 0, rows2to4, 0, 1), std::invalid_argument);
    }
    SECTION("points out of (j, i) order, duplicated, or outside the image") {
        auto swapped = rows2to4;
        std::swap(swapped[0], swapped[1]);
        CHECK_THROWS_AS(VoxelShard(info, 2, 2, 0, swapped, 0, 0), std::invalid_argument);
        auto duplicated = rows2to4;
        duplicated[1] = duplicated[0];
        CHECK_THROWS_AS(VoxelShard(info, 2, 2, 0, duplicated, 0, 0), std::invalid_argument);
        auto wide = rows2to4;
        wide.back().i = 4;
        CHECK_THROWS_AS(VoxelShard(info, 2, 2, 0, wide, 0, 0), std::invalid_argument);
    }
    SECTION("rows outside the scan, or a first rank that leaves the halo no ranks") {
        CHECK_THROWS_AS(VoxelShard(info, 5, 2, 0, {}, 0, 0), std::invalid_argument);
        CHECK_THROWS_AS(VoxelShard(info, -1, 1, 0, {}, 0, 0), std::invalid_argument);
        CHECK_THROWS_AS(VoxelShard(info, 2, 2, 2, std::vector<ShardPoint>(all.begin() + 3,
                                                                          all.begin() + 12),
                                   3, 0),
                        std::invalid_argument);
        CHECK_THROWS_AS(VoxelShard(nullptr, 0, 1, 0, {}, 0, 0), std::invalid_argument);
    }
}

TEST_CASE("withHalo takes the adjacent rows of the same voxel and scan, with contiguous ranks",
          "[operators][voxel]") {
    const auto scan = makeScan("s", 4, 6);
    const auto info = makeInfo(scan, {0, 0, 0});
    const auto pieces = piecesOf(info, 2);  // rows [0,2) [2,4) [4,6), ranks 0, 6, 12
    const auto otherVoxel = piecesOf(makeInfo(scan, {1, 0, 0}), 2);
    const auto otherScan = piecesOf(makeInfo(makeScan("t", 4, 6), {0, 0, 0}), 2);

    const auto withHalo1 = std::dynamic_pointer_cast<const VoxelShard>(
        pieces[1]->withHalo({otherVoxel[0].get(), pieces[0].get(), otherScan[0].get()},
                            {otherScan[2].get(), pieces[2].get(), otherVoxel[2].get()}, 1));
    REQUIRE(withHalo1);
    CHECK(withHalo1->firstRow() == 2);
    CHECK(withHalo1->rowCount() == 2);
    CHECK(withHalo1->firstRank() == 6);
    CHECK(withHalo1->haloAbovePoints() == 3);  // row 1
    CHECK(withHalo1->haloBelowPoints() == 3);  // row 4
    CHECK(withHalo1->ownPoints().size() == 6);
    for (std::size_t k = 0; k < 3; ++k) CHECK(withHalo1->storedPoints()[k].j == 1);
    CHECK(withHalo1->storedPoints().back().j == 4);
    requireRanksMatchWholeShard(*withHalo1);

    const auto withHalo2 = std::dynamic_pointer_cast<const VoxelShard>(
        pieces[1]->withHalo({pieces[0].get()}, {pieces[2].get()}, 2));
    CHECK(withHalo2->haloAbovePoints() == 6);
    CHECK(withHalo2->haloBelowPoints() == 6);
    requireRanksMatchWholeShard(*withHalo2);

    const auto unrelated = std::dynamic_pointer_cast<const VoxelShard>(
        pieces[1]->withHalo({otherVoxel[0].get(), otherScan[0].get()}, {otherVoxel[2].get()}, 1));
    CHECK(unrelated->haloAbovePoints() == 0);
    CHECK(unrelated->haloBelowPoints() == 0);
    CHECK(unrelated->storedPoints().size() == 6);
}

TEST_CASE("withHalo gathers a deep halo from several one-row pieces, clipped at the border",
          "[operators][voxel]") {
    const auto info = makeInfo(makeScan("s", 4, 6), {0, 0, 0});
    const auto pieces = piecesOf(info, 1);
    const auto middle = std::dynamic_pointer_cast<const VoxelShard>(pieces[2]->withHalo(
        {pieces[0].get(), pieces[1].get()}, {pieces[3].get(), pieces[4].get(), pieces[5].get()},
        3));
    CHECK(middle->haloAbovePoints() == 6);  // rows 0, 1: the border clips the third
    CHECK(middle->haloBelowPoints() == 9);  // rows 3, 4, 5
    requireRanksMatchWholeShard(*middle);

    const auto top = std::dynamic_pointer_cast<const VoxelShard>(
        pieces[0]->withHalo({}, {pieces[1].get()}, 1));
    CHECK(top->haloAbovePoints() == 0);
    CHECK(top->haloBelowPoints() == 3);
    requireRanksMatchWholeShard(*top);
}

TEST_CASE("withHalo ignores pieces whose rows are not adjacent", "[operators][voxel]") {
    const auto info = makeInfo(makeScan("s", 4, 6), {0, 0, 0});
    const auto all = wholeShard();
    // Rows 1 and 2 hold no points of this voxel: the piece of row 0 is the previous one.
    const auto row0 = std::make_shared<const VoxelShard>(
        info, 0, 1, 0, std::vector<ShardPoint>(all.begin(), all.begin() + 3), 0, 0);
    const auto row3 = std::make_shared<const VoxelShard>(
        info, 3, 1, 3, std::vector<ShardPoint>(all.begin() + 9, all.begin() + 12), 0, 0);
    const auto row3Halo =
        std::dynamic_pointer_cast<const VoxelShard>(row3->withHalo({row0.get()}, {}, 2));
    CHECK(row3Halo->haloAbovePoints() == 0);
    CHECK(row3Halo->storedPoints().size() == 3);
    const auto row0Halo =
        std::dynamic_pointer_cast<const VoxelShard>(row0->withHalo({}, {row3.get()}, 3));
    CHECK(row0Halo->haloBelowPoints() == 3);
    CHECK(row0Halo->storedPoints().back().j == 3);
}

TEST_CASE("withHalo refuses neighbours whose ranks are not contiguous with the piece",
          "[operators][voxel]") {
    const auto info = makeInfo(makeScan("s", 4, 6), {0, 0, 0});
    const auto pieces = piecesOf(info, 2);
    const auto all = wholeShard();
    const auto wrongRank = std::make_shared<const VoxelShard>(
        info, 0, 2, 1, std::vector<ShardPoint>(all.begin(), all.begin() + 6), 0, 0);
    CHECK_THROWS_AS(pieces[1]->withHalo({wrongRank.get()}, {}, 1), std::logic_error);
    const auto wrongBelow = std::make_shared<const VoxelShard>(
        info, 4, 2, 11, std::vector<ShardPoint>(all.begin() + 12, all.end()), 0, 0);
    CHECK_THROWS_AS(pieces[1]->withHalo({}, {wrongBelow.get()}, 1), std::logic_error);
    // Nearest-last order broken: the farther piece comes after the nearer one.
    const auto onePerRow = piecesOf(info, 1);
    CHECK_THROWS_AS(onePerRow[2]->withHalo({onePerRow[1].get(), onePerRow[0].get()}, {}, 2),
                    std::logic_error);
}

TEST_CASE("bin_to_voxel: pieces per voxel equal the in-core reference for tile rows 1, 3, 7",
          "[operators][bin_to_voxel]") {
    const int width = 12, height = 9;
    const auto scan = makeScan("scan_a", width, height);
    const auto image = syntheticImage();
    BinToVoxel op(binParams({0, 0, 0}, 1.0, {2, 2, 1}, 0.1));
    const auto reference = referenceShards(image, width, height, op.grid());
    REQUIRE(reference.size() == 4);

    const int tileRows = GENERATE(1, 3, 7);
    INFO("tile rows " << tileRows);
    const SubstreamRecorder out = binWhole(op, scan, image, tileRows, false);
    CHECK(out.mainStream.empty());

    std::map<std::string, std::vector<ShardPoint>> unions;
    std::map<std::string, PayloadPtr> headers;
    std::map<std::string, std::int64_t> nextRow;
    for (const Emission& e : out.substreams) {
        const auto& piece = dynamic_cast<const VoxelShard&>(*e.payload);
        const auto& header = dynamic_cast<const VoxelInfo&>(*e.header);
        CHECK(&piece.info() == &header);
        CHECK(header.voxel.name() == e.name);
        CHECK(header.scan == scan);
        CHECK(header.extendedBox.min == op.grid().extendedBox(header.voxel).min);
        CHECK(header.extendedBox.max == op.grid().extendedBox(header.voxel).max);
        // One header per voxel, shared by all its pieces.
        CHECK(headers.emplace(e.name, e.header).first->second == e.header);
        CHECK(piece.haloAbovePoints() == 0);
        CHECK(piece.haloBelowPoints() == 0);
        CHECK(piece.firstRow() >= nextRow[e.name]);
        CHECK(piece.firstRow() % tileRows == 0);
        nextRow[e.name] = piece.firstRow() + piece.rowCount();
        auto& u = unions[e.name];
        CHECK(piece.firstRank() == u.size());
        CHECK_FALSE(piece.storedPoints().empty());
        u.insert(u.end(), piece.storedPoints().begin(), piece.storedPoints().end());
    }
    REQUIRE(unions.size() == reference.size());
    std::uint64_t binned = 0;
    for (const auto& [name, points] : reference) {
        INFO("voxel " << name);
        REQUIRE(unions.count(name) == 1);
        const auto& got = unions.at(name);
        REQUIRE(got.size() == points.size());
        for (std::size_t k = 0; k < points.size(); ++k) REQUIRE(isSamePoint(got[k], points[k]));
        binned += points.size();
    }

    std::uint64_t returns = 0, outside = 0;
    for (int p = 0; p < width * height; ++p) {
        const float* xyz = image.data() + 3 * p;
        if (!isReturn(xyz)) continue;
        ++returns;
        VoxelKey keys[8];
        if (op.grid().voxelsContaining(xyz, keys) == 0) ++outside;
    }
    CHECK(outside >= 2 * 9 - 4);  // first and last columns, at least
    CHECK(binned > returns - outside);  // some points are in more than one voxel
    CHECK(out.counters.at("returns_in") == returns);
    CHECK(out.counters.at("outside_points") == outside);
    CHECK(out.counters.at("binned_points") == binned);
}

TEST_CASE("binTile ignores halo rows and numbers pixels by global row",
          "[operators][bin_to_voxel]") {
    const auto scan = makeScan("s", 2, 4);
    // Rows 1 (halo), 2 (own), 3 (halo); every pixel a return inside voxel 0 of a unit grid.
    std::vector<float> xyz;
    for (int r = 0; r < 3; ++r)
        for (int i = 0; i < 2; ++i)
            xyz.insert(xyz.end(), {0.5f, 0.5f, 0.1f * static_cast<float>(r + 1)});
    const ImageTile tile(scan, 2, 1, 1, 1, xyz);
    BinCounts counts;
    const auto pieces = binTile(tile, unitGrid(0.1), &counts);
    REQUIRE(pieces.size() == 1);
    CHECK(pieces[0].first == VoxelKey{0, 0, 0});
    REQUIRE(pieces[0].second.size() == 2);
    CHECK(pieces[0].second[0].i == 0);
    CHECK(pieces[0].second[1].i == 1);
    CHECK(pieces[0].second[0].j == 2);
    CHECK(pieces[0].second[0].z == 0.2f);
    CHECK(pieces[0].second.capacity() == 2);
    CHECK(counts.returns == 2);
    CHECK(counts.binned == 2);
    CHECK(counts.outside == 0);
}

TEST_CASE("bin_to_voxel rejects grids it cannot bin into", "[operators][bin_to_voxel]") {
    CHECK_NOTHROW(BinToVoxel(binParams({0, 0, 0}, 4.2, {8, 5, 17}, 0.05)));
    CHECK_THROWS_AS(BinToVoxel(binParams({0, 0, 0}, 1.0, {2, 2, 1}, 0.5)), ParamError);
    CHECK_THROWS_AS(BinToVoxel(binParams({0, 0, 0}, 1.0, {2, 2.5, 1}, 0.1)), ParamError);
    CHECK_THROWS_AS(BinToVoxel(binParams({0, 0, 0}, 1.0, {2, 0, 1}, 0.1)), ParamError);
    CHECK_THROWS_AS(BinToVoxel(binParams({0, 0, 0}, 1.0, {2, 2}, 0.1)), ParamError);
    CHECK_THROWS_AS(BinToVoxel(binParams({0, 0, 0}, 1.0, {4096, 4096, 1}, 0.1)), ParamError);
    CHECK_THROWS_AS(BinToVoxel(binParams({0, 0}, 1.0, {2, 2, 1}, 0.1)), ParamError);
    CHECK_THROWS_AS(BinToVoxel(binParams({0, std::nan(""), 0}, 1.0, {2, 2, 1}, 0.1)),
                    ParamError);
    CHECK_THROWS_AS(BinToVoxel(binParams({0, 0, 0}, 0.0, {2, 2, 1}, 0.0)), ParamError);
}

TEST_CASE("bin_to_voxel declares an ordered image_tile to voxel_shard node with the seed's grid",
          "[operators][bin_to_voxel]") {
    const OperatorSpec spec = BinToVoxel::spec();
    CHECK(spec.op == "bin_to_voxel");
    CHECK(spec.concurrency == Concurrency::ParallelOrdered);
    CHECK(spec.makesSubstreams);
    REQUIRE(spec.inputs.size() == 1);
    CHECK(spec.inputs[0].kind == kImageTileKind);
    REQUIRE(spec.outputs.size() == 2);
    CHECK(spec.outputs[0].name == "out");
    CHECK(spec.outputs[0].kind == kVoxelShardKind);
    CHECK(spec.outputs[BinToVoxel::kOutsidePort].name == "outside");
    CHECK(spec.outputs[BinToVoxel::kOutsidePort].kind == kVoxelShardKind);
    Params defaults;
    for (const ParamSpec& p : spec.params) {
        REQUIRE(p.defaultValue);
        defaults.set(std::string(p.name), *p.defaultValue);
    }
    const BinToVoxel op(defaults);
    CHECK(op.grid().counts == std::array<std::int32_t, 3>{8, 5, 17});
    CHECK(op.grid().sizeMeters == 4.2);
    CHECK(op.grid().overlapMeters == 0.05);
    CHECK(op.heldBytesBound(StreamInfo{}) >= 8 * 5 * 17 * sizeof(VoxelInfo));
}

TEST_CASE("bin_to_voxel refuses a stream without a scan header", "[operators][bin_to_voxel]") {
    BinToVoxel op(binParams({0, 0, 0}, 1.0, {2, 2, 1}, 0.1));
    test::FakeContext ctx;
    CHECK_THROWS_AS(op.open(StreamInfo{}, ctx), RuntimeError);
}

TEST_CASE("bin_to_voxel sends the returns in no voxel to its 'outside' port when that port is "
          "taken: one shard per scan equal to the in-core reference, voxel pieces unchanged",
          "[operators][bin_to_voxel]") {
    const int width = 12, height = 9;
    const auto scan = makeScan("scan_a", width, height);
    const auto image = syntheticImage();
    const Params params = binParams({0, 0, 0}, 1.0, {2, 2, 1}, 0.1);
    std::vector<ShardPoint> reference;
    {
        const BinToVoxel probe(params);
        for (int j = 0; j < height; ++j)
            for (int i = 0; i < width; ++i) {
                const float* p = image.data() + 3 * (j * width + i);
                VoxelKey keys[8];
                if (isReturn(p) && probe.grid().voxelsContaining(p, keys) == 0)
                    reference.push_back(ShardPoint{i, j, p[0], p[1], p[2]});
            }
    }
    REQUIRE(reference.size() >= 2 * 9 - 4);

    const int tileRows = GENERATE(1, 3, 7);
    INFO("tile rows " << tileRows);
    BinToVoxel withoutOp(params), withOp(params);
    const SubstreamRecorder without = binWhole(withoutOp, scan, image, tileRows, false);
    const SubstreamRecorder with = binWhole(withOp, scan, image, tileRows, true);

    std::vector<ShardPoint> outside;
    std::vector<const Emission*> voxelPieces;
    PayloadPtr outsideHeader;
    for (const Emission& e : with.substreams) {
        const auto& piece = dynamic_cast<const VoxelShard&>(*e.payload);
        if (e.port == 0) {
            voxelPieces.push_back(&e);
            continue;
        }
        REQUIRE(e.port == BinToVoxel::kOutsidePort);
        CHECK(e.name == "outside");
        const auto& header = dynamic_cast<const VoxelInfo&>(*e.header);
        CHECK(header.isOutside);
        CHECK(header.shardName() == "outside");
        CHECK(header.scan == scan);
        CHECK(header.extendedBox.min[0] == -std::numeric_limits<double>::infinity());
        CHECK(header.ownBox.max[2] == std::numeric_limits<double>::infinity());
        if (!outsideHeader) outsideHeader = e.header;
        CHECK(outsideHeader == e.header);  // one header for the scan's whole outside shard
        CHECK(piece.firstRank() == outside.size());
        CHECK(piece.firstRow() % tileRows == 0);
        outside.insert(outside.end(), piece.storedPoints().begin(), piece.storedPoints().end());
    }
    REQUIRE(outside.size() == reference.size());
    for (std::size_t k = 0; k < reference.size(); ++k) REQUIRE(isSamePoint(outside[k], reference[k]));
    CHECK(with.counters.at("outside_points") == reference.size());
    CHECK(without.counters.at("outside_points") == reference.size());
    for (const Emission& e : without.substreams) CHECK(e.port == 0);

    // The voxel pieces do not depend on whether the outside port is taken.
    REQUIRE(voxelPieces.size() == without.substreams.size());
    for (std::size_t k = 0; k < voxelPieces.size(); ++k) {
        CHECK(voxelPieces[k]->name == without.substreams[k].name);
        std::vector<std::byte> a, b;
        voxelPieces[k]->payload->serialize(a);
        without.substreams[k].payload->serialize(b);
        CHECK(a == b);
    }
}

TEST_CASE("an outside voxel_info survives serialization", "[operators][voxel]") {
    auto info = std::make_shared<VoxelInfo>();
    info->scan = makeScan("scan_7", 4, 6);
    info->isOutside = true;
    const double inf = std::numeric_limits<double>::infinity();
    info->extendedBox = Box3{{-inf, -inf, -inf}, {inf, inf, inf}};
    info->ownBox = info->extendedBox;
    std::vector<std::byte> bytes;
    info->serialize(bytes);
    const auto back = VoxelInfo::decode(bytes);
    CHECK(back->isOutside);
    CHECK(back->scan->name == "scan_7");
    CHECK(back->extendedBox.min[1] == -inf);
    CHECK(back->ownBox.max[0] == inf);
    CHECK(back->shardName() == "outside");
}

TEST_CASE("bin_to_voxel gives each shard point its pixel's intensity, packed, and 0 without one",
          "[operators][bin_to_voxel][intensity]") {
    auto withLevels = std::make_shared<ScanInfo>(*makeScan("lit", 12, 9));
    withLevels->hasIntensity = true;
    const std::shared_ptr<const ScanInfo> scan = withLevels;
    const auto image = syntheticImage();
    const auto levels = test::intensityOf(image);
    const VoxelGrid grid = BinToVoxel(binParams({0, 0, 0}, 1.0, {2, 2, 1}, 0.1)).grid();
    std::size_t seen = 0;
    for (const auto& tile : test::tilesOf(scan, image, 4, levels)) {
        std::vector<ShardPoint> outside;
        for (const auto& [key, points] : binTile(*tile, grid, nullptr, kDefaultNormalReach, &outside))
            for (const ShardPoint& p : points) {
                CHECK(p.intensity == packIntensity(levels[static_cast<std::size_t>(12 * p.j + p.i)]));
                ++seen;
            }
        for (const ShardPoint& p : outside)
            CHECK(p.intensity == packIntensity(levels[static_cast<std::size_t>(12 * p.j + p.i)]));
    }
    CHECK(seen > 20);
    for (const auto& tile : test::tilesOf(makeScan("dark", 12, 9), image, 4))
        for (const auto& [key, points] : binTile(*tile, grid))
            for (const ShardPoint& p : points) CHECK(p.intensity == 0);
}

namespace {

/// A random range image over `grid`: coordinates uniform over the grid and a little beyond,
/// every third one exactly on a face or an extended face (the grids below have faces that are
/// floats), neighbours close to each other so most normals exist, some depth jumps, 1 in 9
/// pixels no-return.
std::vector<float> randomImage(const VoxelGrid& grid, int width, int height, std::mt19937& rng) {
    std::uniform_real_distribution<double> unit(-0.1, 1.1);
    std::uniform_real_distribution<double> jitter(-0.004, 0.004);
    std::vector<float> xyz;
    std::array<double, 3> previous{};
    for (int j = 0; j < height; ++j)
        for (int i = 0; i < width; ++i) {
            if (rng() % 9 == 0) {
                xyz.insert(xyz.end(), {0.0f, 0.0f, 0.0f});
                continue;
            }
            const bool jump = i == 0 || rng() % 6 == 0;
            for (std::size_t a = 0; a < 3; ++a) {
                const double extent = grid.sizeMeters * grid.counts[a];
                double c = jump ? grid.origin[a] + unit(rng) * extent : previous[a] + jitter(rng);
                if (rng() % 3 == 0) {
                    const auto k = static_cast<std::int32_t>(rng() % static_cast<unsigned>(
                                                                 grid.counts[a] + 1));
                    const double shift = std::array<double, 3>{-grid.overlapMeters, 0.0,
                                                               grid.overlapMeters}[rng() % 3];
                    c = grid.ownBox({k, k, k}).min[a] + shift;
                }
                previous[a] = c;
                xyz.push_back(static_cast<float>(c));
            }
        }
    return xyz;
}

/// The voxels holding p, by testing every voxel's extended box (closed with an overlap, the
/// half-open own box without), in (x, y, z) order.
std::vector<VoxelKey> bruteForceVoxels(const VoxelGrid& grid, const float p[3]) {
    std::vector<VoxelKey> keys;
    for (std::int32_t x = 0; x < grid.counts[0]; ++x)
        for (std::int32_t y = 0; y < grid.counts[1]; ++y)
            for (std::int32_t z = 0; z < grid.counts[2]; ++z) {
                const Box3 box = grid.extendedBox({x, y, z});
                bool holds = true;
                for (std::size_t a = 0; a < 3; ++a)
                    holds = holds && box.min[a] <= p[a] &&
                            (grid.overlapMeters > 0 ? p[a] <= box.max[a] : p[a] < box.max[a]);
                if (holds) keys.push_back({x, y, z});
            }
    return keys;
}

bool isSameBytes(const ShardPoint& a, const ShardPoint& b) {
    return std::memcmp(&a, &b, sizeof(ShardPoint)) == 0;
}

/// What checkAgainstReference() saw, for the callers' coverage checks.
struct ReferenceFigures {
    std::size_t onFaces = 0;     ///< coordinates exactly on a face or an extended face
    std::size_t inSeveral = 0;   ///< returns in more than one voxel
    std::size_t inEight = 0;     ///< returns in 8 voxels
    std::size_t outside = 0;     ///< returns in none
};

/// binTile(tile) against the in-core reference: per own return (image order), its point with
/// the normal and intensity the contract gives, in every voxel found by brute force, voxels
/// ascending; the returns in none in `outside`; the counts; exact capacities; and the same
/// pieces when the outside points are not asked for.
ReferenceFigures checkAgainstReference(const ImageTile& tile, const VoxelGrid& grid,
                                       double reach) {
    ReferenceFigures figures;
    std::map<VoxelKey, std::vector<ShardPoint>> expected;
    std::vector<ShardPoint> expectedOutside;
    BinCounts expectedCounts;
    const auto width = static_cast<int>(tile.width());
    for (int r = 0; r < tile.rowCount(); ++r)
        for (int i = 0; i < width; ++i) {
            const float* p = tile.row(r) + 3 * i;
            if (!isReturn(p)) continue;
            const auto n = packNormal(gridNormal(tile, r, i, reach));
            const float* levels = tile.intensityRow(r);
            const std::uint16_t intensity = levels ? packIntensity(levels[i]) : 0;
            const ShardPoint point{i, static_cast<std::int32_t>(tile.firstRow() + r), p[0], p[1],
                                   p[2], n[0], n[1], n[2], intensity};
            const auto keys = bruteForceVoxels(grid, p);
            ++expectedCounts.returns;
            expectedCounts.binned += keys.size();
            if (keys.empty()) {
                ++expectedCounts.outside;
                expectedOutside.push_back(point);
            }
            for (const VoxelKey& key : keys) expected[key].push_back(point);
            figures.inSeveral += keys.size() > 1 ? 1 : 0;
            figures.inEight += keys.size() == 8 ? 1 : 0;
            for (std::size_t a = 0; a < 3; ++a)
                for (std::int32_t k = 0; k <= grid.counts[a]; ++k) {
                    const double face = grid.ownBox({k, k, k}).min[a];
                    figures.onFaces += (p[a] == face - grid.overlapMeters || p[a] == face ||
                                        p[a] == face + grid.overlapMeters)
                                           ? 1
                                           : 0;
                }
        }

    BinCounts counts;
    std::vector<ShardPoint> outside;
    const auto pieces = binTile(tile, grid, &counts, reach, &outside);
    CHECK(counts.returns == expectedCounts.returns);
    CHECK(counts.binned == expectedCounts.binned);
    CHECK(counts.outside == expectedCounts.outside);
    REQUIRE(pieces.size() == expected.size());
    auto want = expected.begin();
    for (const auto& [key, points] : pieces) {
        INFO("rows from " << tile.firstRow() << ", voxel " << key.name());
        REQUIRE(key == want->first);
        REQUIRE(points.size() == want->second.size());
        CHECK(points.capacity() == points.size());
        for (std::size_t k = 0; k < points.size(); ++k)
            REQUIRE(isSameBytes(points[k], want->second[k]));
        ++want;
    }
    REQUIRE(outside.size() == expectedOutside.size());
    CHECK(outside.capacity() == outside.size());
    for (std::size_t k = 0; k < outside.size(); ++k)
        REQUIRE(isSameBytes(outside[k], expectedOutside[k]));
    figures.outside = outside.size();

    // Without the outside vector, the same pieces.
    BinCounts again;
    const auto without = binTile(tile, grid, &again, reach);
    CHECK(again.binned == counts.binned);
    REQUIRE(without.size() == pieces.size());
    for (std::size_t k = 0; k < pieces.size(); ++k) {
        REQUIRE(without[k].first == pieces[k].first);
        REQUIRE(without[k].second.size() == pieces[k].second.size());
        for (std::size_t m = 0; m < pieces[k].second.size(); ++m)
            REQUIRE(isSameBytes(without[k].second[m], pieces[k].second[m]));
    }
    return figures;
}
} // namespace

TEST_CASE("bin_to_voxel: binTile equals a brute-force in-core reference on random tiles with "
          "halos, faces, overlaps, outside points and intensities",
          "[operators][bin_to_voxel]") {
    VoxelGrid grid;
    // Faces and extended faces are floats here, so points land exactly on them.
    grid.origin = {-1.5, 0.25, -0.75};
    grid.sizeMeters = 0.5;
    grid.counts = {4, 3, 2};
    grid.overlapMeters = GENERATE(0.0, 0.0625, 0.125);
    const bool withIntensity = GENERATE(false, true);
    const int tileRows = GENERATE(1, 4, 7);
    INFO("overlap " << grid.overlapMeters << ", intensity " << withIntensity << ", tile rows "
                    << tileRows);
    std::mt19937 rng(static_cast<unsigned>(1000 * grid.overlapMeters + tileRows));
    const int width = 23, height = 17;
    auto scanInfo = std::make_shared<ScanInfo>(*makeScan("r", width, height));
    scanInfo->scanner = {0.0, 1.0, 2.5};
    scanInfo->hasIntensity = withIntensity;
    const std::shared_ptr<const ScanInfo> scan = scanInfo;
    const auto image = randomImage(grid, width, height, rng);
    const auto levels = withIntensity ? test::intensityOf(image) : std::vector<float>();
    const double reach = 0.01;

    ReferenceFigures seen;
    for (int first = 0; first < height; first += tileRows) {
        // Own rows [first, first + rows), one halo row each side where the image has one.
        const int rows = std::min(tileRows, height - first);
        const int above = first > 0 ? 1 : 0, below = first + rows < height ? 1 : 0;
        const std::ptrdiff_t from = width * (first - above);
        const std::ptrdiff_t to = width * (first + rows + below);
        const std::vector<float> xyz(image.begin() + 3 * from, image.begin() + 3 * to);
        const std::vector<float> level =
            withIntensity ? std::vector<float>(levels.begin() + from, levels.begin() + to)
                          : std::vector<float>();
        const ImageTile tile(scan, first, rows, above, below, xyz, level);
        const ReferenceFigures figures = checkAgainstReference(tile, grid, reach);
        seen.onFaces += figures.onFaces;
        seen.inSeveral += figures.inSeveral;
        seen.outside += figures.outside;
    }
    // The image exercises what it is meant to.
    CHECK(seen.onFaces > 50);
    CHECK(seen.outside > 10);
    if (grid.overlapMeters > 0) CHECK(seen.inSeveral > 20);
}

TEST_CASE("bin_to_voxel: binTile equals the reference when nearly every return is in 8 voxels "
          "and the voxel sets keep changing (its second pass then locates returns again)",
          "[operators][bin_to_voxel]") {
    const VoxelGrid grid = unitGrid(0.25);
    // Returns alternate between the corners (1, 1, 1) and (2, 1, 1), within the overlap of
    // both: 8 voxels each and a new set at every return. The first `ordinary` pixels (in one
    // voxel each) leave binTile room to keep runs of sets: for none (0), some (80: 20 own
    // returns leave room for about 30 runs) or all (200) of the corner returns.
    const int ordinary = GENERATE(0, 80, 200);
    INFO(ordinary << " ordinary returns first");
    const int width = 60, height = 5;
    std::vector<float> xyz;
    for (int j = 0; j < height; ++j)
        for (int i = 0; i < width; ++i) {
            const int k = j * width + i;
            const float wiggle = 0.01f * static_cast<float>(k % 7);
            if (k < ordinary) xyz.insert(xyz.end(), {0.5f + wiggle, 0.5f, 0.5f});
            else if (k % 13 == 0) xyz.insert(xyz.end(), {0.0f, 0.0f, 0.0f});
            else if (k % 17 == 0) xyz.insert(xyz.end(), {5.0f, 0.5f, 0.5f});  // outside
            else xyz.insert(xyz.end(), {(k % 2 == 0 ? 1.0f : 2.0f) + wiggle - 0.03f,
                                        1.0f - wiggle, 0.9f + wiggle});
        }
    const auto scan = makeScan("corners", width, height);
    const ImageTile tile(scan, 1, height - 2, 1, 1, xyz);
    const ReferenceFigures figures = checkAgainstReference(tile, grid, 0.05);
    CHECK(figures.inEight > 30);
    CHECK(figures.outside > 1);
}

namespace {

/// The whole `image` as tiles of `tileRows` own rows (the last one shorter) with one halo row on
/// each side where the image has one, as the engine hands them to bin_to_voxel.
std::vector<std::shared_ptr<const ImageTile>> haloTilesOf(
    const std::shared_ptr<const ScanInfo>& scan, const std::vector<float>& image,
    const std::vector<float>& levels, int tileRows) {
    const auto width = static_cast<std::ptrdiff_t>(scan->width);
    const auto height = static_cast<int>(scan->height);
    std::vector<std::shared_ptr<const ImageTile>> tiles;
    for (int first = 0; first < height; first += tileRows) {
        const int rows = std::min(tileRows, height - first);
        const int above = first > 0 ? 1 : 0, below = first + rows < height ? 1 : 0;
        const std::ptrdiff_t from = width * (first - above), to = width * (first + rows + below);
        tiles.push_back(std::make_shared<const ImageTile>(
            scan, first, rows, above, below,
            std::vector<float>(image.begin() + 3 * from, image.begin() + 3 * to),
            levels.empty() ? std::vector<float>()
                           : std::vector<float>(levels.begin() + from, levels.begin() + to)));
    }
    return tiles;
}

/// One sub-stream emission as bytes: its header's and its piece's wire format.
struct PieceBytes {
    std::size_t port = 0;
    std::string name;
    std::vector<std::byte> header, payload;
};

PieceBytes bytesOf(const Emission& e) {
    PieceBytes piece{e.port, e.name, {}, {}};
    e.header->serialize(piece.header);
    e.payload->serialize(piece.payload);
    return piece;
}

/// What bin_to_voxel sent when it was serial (process() binning and sending each tile, in row
/// order), rebuilt from the kernel: per tile, binTile()'s pieces in VoxelKey order with ranks
/// counted on per voxel, then the tile's outside piece if the port is taken and it has one.
std::vector<PieceBytes> serialPieces(const VoxelGrid& grid, double reach,
                                     const std::vector<std::shared_ptr<const ImageTile>>& tiles,
                                     bool takesOutside, BinCounts& total) {
    std::map<VoxelKey, std::shared_ptr<const VoxelInfo>> headers;
    std::map<VoxelKey, std::uint64_t> sent;
    std::shared_ptr<const VoxelInfo> outsideHeader;
    std::uint64_t outsideSent = 0;
    std::vector<PieceBytes> pieces;
    const auto add = [&](std::size_t port, const std::string& name,
                         const std::shared_ptr<const VoxelInfo>& header, const ImageTile& tile,
                         std::uint64_t firstRank, std::vector<ShardPoint> points) {
        PieceBytes piece{port, name, {}, {}};
        header->serialize(piece.header);
        VoxelShard(header, tile.firstRow(), tile.rowCount(), firstRank, std::move(points), 0, 0)
            .serialize(piece.payload);
        pieces.push_back(std::move(piece));
    };
    for (const auto& tile : tiles) {
        BinCounts counts;
        std::vector<ShardPoint> outside;
        for (auto& [key, points] :
             binTile(*tile, grid, &counts, reach, takesOutside ? &outside : nullptr)) {
            auto& header = headers[key];
            if (!header) {
                auto info = std::make_shared<VoxelInfo>();
                info->scan = tile->scanPtr();
                info->voxel = key;
                info->extendedBox = grid.extendedBox(key);
                info->ownBox = grid.ownBox(key);
                header = std::move(info);
            }
            const std::uint64_t firstRank = sent[key];
            sent[key] += points.size();
            add(0, key.name(), header, *tile, firstRank, std::move(points));
        }
        if (!outside.empty()) {
            if (!outsideHeader) {
                auto info = std::make_shared<VoxelInfo>();
                info->scan = tile->scanPtr();
                info->isOutside = true;
                const double inf = std::numeric_limits<double>::infinity();
                info->extendedBox = Box3{{-inf, -inf, -inf}, {inf, inf, inf}};
                info->ownBox = info->extendedBox;
                outsideHeader = std::move(info);
            }
            const std::uint64_t firstRank = outsideSent;
            outsideSent += outside.size();
            add(BinToVoxel::kOutsidePort, "outside", outsideHeader, *tile, firstRank,
                std::move(outside));
        }
        total.returns += counts.returns;
        total.binned += counts.binned;
        total.outside += counts.outside;
    }
    return pieces;
}

} // namespace

TEST_CASE("bin_to_voxel: tiles processed concurrently and out of order, then released in row "
          "order, give byte for byte the pieces, headers and counts of binning them one after "
          "another",
          "[operators][bin_to_voxel][ordered]") {
    VoxelGrid grid;
    grid.origin = {-1.5, 0.25, -0.75};
    grid.sizeMeters = 0.5;
    grid.counts = {4, 3, 2};
    grid.overlapMeters = GENERATE(0.0, 0.0625);
    const bool takesOutside = GENERATE(false, true);
    const int tileRows = GENERATE(1, 3, 8);
    INFO("overlap " << grid.overlapMeters << ", outside taken " << takesOutside << ", tile rows "
                    << tileRows);
    std::mt19937 rng(static_cast<unsigned>(7 + tileRows + 100 * grid.overlapMeters));
    const int width = 23, height = 40;
    auto scanInfo = std::make_shared<ScanInfo>(*makeScan("ordered", width, height));
    scanInfo->scanner = {0.0, 1.0, 2.5};
    scanInfo->hasIntensity = true;
    const std::shared_ptr<const ScanInfo> scan = scanInfo;
    const auto image = randomImage(grid, width, height, rng);
    const auto tiles = haloTilesOf(scan, image, test::intensityOf(image), tileRows);
    const double reach = 0.01;

    BinCounts expectedCounts;
    const std::vector<PieceBytes> expected =
        serialPieces(grid, reach, tiles, takesOutside, expectedCounts);
    REQUIRE(expected.size() > tiles.size());
    if (takesOutside)
        CHECK(std::any_of(expected.begin(), expected.end(),
                          [](const PieceBytes& p) { return p.port == BinToVoxel::kOutsidePort; }));

    Params params = binParams({grid.origin[0], grid.origin[1], grid.origin[2]}, grid.sizeMeters,
                              {4, 3, 2}, grid.overlapMeters);
    params.set("normal_reach", reach);
    BinToVoxel op(params);
    openOn(op, scan, takesOutside);

    // Two threads process the tiles of a shuffled order, alternately, on the one instance.
    std::vector<std::size_t> order(tiles.size());
    for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
    std::shuffle(order.begin(), order.end(), rng);
    std::vector<std::vector<PayloadPtr>> partials(tiles.size());
    std::vector<std::map<std::string, std::uint64_t>> processCounters(2);
    const auto work = [&](std::size_t from) {
        for (std::size_t k = from; k < order.size(); k += 2) {
            test::CollectingEmitter out;
            const std::size_t tile = order[k];
            op.process(Chunk{0, tile, tiles[tile]}, out);
            partials[tile] = std::move(out.emitted);
            for (const auto& [name, n] : out.counters) processCounters[from][name] += n;
        }
    };
    std::thread second(work, 1);
    work(0);
    second.join();
    CHECK(processCounters[0].empty());
    CHECK(processCounters[1].empty());

    // Released in row order; every other tile's binned tile is still referenced elsewhere (so
    // release() copies its points instead of moving them), which must not change the result.
    SubstreamRecorder out;
    std::vector<PayloadPtr> kept;
    for (std::size_t tile = 0; tile < tiles.size(); ++tile) {
        INFO("tile " << tile);
        REQUIRE(partials[tile].size() == 1);
        PayloadPtr binned = std::move(partials[tile][0]);
        CHECK(binned->kind() == BinToVoxel::kBinnedTileKind);
        const std::size_t bytes = binned->bytes();
        CHECK(bytes <= op.workingBytes(Chunk{0, tile, tiles[tile]}));
        if (tile % 2 == 1) kept.push_back(binned);
        op.release(std::move(binned), out);
        if (tile % 2 == 1) CHECK(kept.back()->bytes() == bytes);
    }
    CHECK(out.mainStream.empty());
    REQUIRE(out.substreams.size() == expected.size());
    std::map<std::pair<std::size_t, std::string>, PayloadPtr> headers;
    for (std::size_t k = 0; k < expected.size(); ++k) {
        INFO("piece " << k << " of " << expected.size());
        const PieceBytes got = bytesOf(out.substreams[k]);
        REQUIRE(got.port == expected[k].port);
        REQUIRE(got.name == expected[k].name);
        REQUIRE(got.header == expected[k].header);
        REQUIRE(got.payload == expected[k].payload);
        // One header object per sub-stream, as the serial operator shared it.
        const auto& header =
            headers.emplace(std::make_pair(got.port, got.name), out.substreams[k].header)
                .first->second;
        CHECK(header == out.substreams[k].header);
    }
    CHECK(out.counters.at("returns_in") == expectedCounts.returns);
    CHECK(out.counters.at("binned_points") == expectedCounts.binned);
    CHECK(out.counters.at("outside_points") == expectedCounts.outside);
}

TEST_CASE("bin_to_voxel's binned tile stays inside the operator: it has no wire format and "
          "release() takes nothing else",
          "[operators][bin_to_voxel][ordered]") {
    const auto scan = makeScan("scan_a", 12, 9);
    BinToVoxel op(binParams({0, 0, 0}, 1.0, {2, 2, 1}, 0.1));
    openOn(op, scan, true);
    test::CollectingEmitter partials;
    op.process(Chunk{0, 0, test::tilesOf(scan, syntheticImage(), 9).at(0)}, partials);
    REQUIRE(partials.emitted.size() == 1);
    std::vector<std::byte> bytes;
    CHECK_THROWS_AS(partials.emitted[0]->serialize(bytes), std::logic_error);
    SubstreamRecorder out;
    CHECK_THROWS_AS(op.release(test::tilesOf(scan, syntheticImage(), 9).at(0), out),
                    std::logic_error);
    CHECK(out.substreams.empty());
}
