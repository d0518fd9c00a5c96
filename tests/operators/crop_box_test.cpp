/// @file
/// @brief crop_box: exactly the returns on the kept side of the box survive (against an in-core
/// reference, for any tiling, both modes), halo rows, intensity, pass-through, bad parameters.
#include "operators/crop_box.h"

#include "engine/errors.h"
#include "tests/support/image_kit.h"
#include "tests/support/operator_kit.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <string>

namespace {

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;
using rf::test::HoldBuffers;
using rf::test::intensityOf;
using rf::test::rampImage;
using rf::test::rowsOf;
using rf::test::tilesOf;

constexpr std::int64_t kWidth = 10, kHeight = 9;

std::shared_ptr<const ScanInfo> makeScan(bool withIntensity = false) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "ramp";
    scan->width = kWidth;
    scan->height = kHeight;
    scan->hasIntensity = withIntensity;
    return scan;
}

Params cropParams(std::vector<double> min, std::vector<double> max, std::string keep) {
    Params p;
    p.set("min", std::move(min));
    p.set("max", std::move(max));
    p.set("keep", std::move(keep));
    return p;
}

// Ramp pixel (i, j) is (i + 0.25, j + 0.5, 100 j + i + 1). This box holds columns 2..6 of rows
// 3..7 where 100 j + i + 1 <= 705: column 6 (x = 6.25), row 7 (y = 7.5) and pixel (4, 7)
// (z = 705) lie on its faces, which belong to the box; z cuts row 7 after column 4.
const std::vector<double> kMin = {2.0, 3.0, 0.0};
const std::vector<double> kMax = {6.25, 7.5, 705.0};

// The in-core reference: the whole image, one pixel at a time, written from the definition.
std::vector<float> referenceCrop(const std::vector<float>& image, bool keepInside,
                                 std::uint64_t& kept, std::uint64_t& dropped) {
    std::vector<float> out = image;
    kept = dropped = 0;
    for (std::size_t k = 0; k < image.size(); k += 3) {
        const float* p = &image[k];
        if (p[0] == 0 && p[1] == 0 && p[2] == 0) continue;
        bool inside = true;
        for (std::size_t a = 0; a < 3; ++a)
            inside = inside && double(p[a]) >= kMin[a] && double(p[a]) <= kMax[a];
        if (inside == keepInside) {
            ++kept;
        } else {
            ++dropped;
            out[k] = out[k + 1] = out[k + 2] = 0.0f;
        }
    }
    return out;
}

StreamInfo streamOf(const std::shared_ptr<const ScanInfo>& scan) {
    StreamInfo info;
    info.id = 3;
    info.name = scan->name;
    info.header = scan;
    return info;
}

} // namespace

TEST_CASE("crop_box keeps exactly the returns inside the closed box, or with keep outside "
          "exactly the others, for tiles of 1, 3 and 7 rows",
          "[operators][crop_box]") {
    const std::string keep = GENERATE(std::string("inside"), std::string("outside"));
    const int tileRows = GENERATE(1, 3, 7);
    INFO("keep " << keep << ", tile rows " << tileRows);
    auto scan = makeScan();
    const auto image = rampImage(kWidth, kHeight);
    std::uint64_t kept = 0, dropped = 0;
    const auto expected = referenceCrop(image, keep == "inside", kept, dropped);
    REQUIRE(kept > 5);
    REQUIRE(dropped > 5);

    CropBox op(cropParams(kMin, kMax, keep));
    FakeContext ctx(HoldBuffers::Forbidden);
    const StreamInfo opened = op.open(streamOf(scan), ctx);
    CHECK(opened.header == scan);
    CollectingEmitter out;
    const auto tiles = tilesOf(scan, image, tileRows);
    for (std::size_t k = 0; k < tiles.size(); ++k) op.process(Chunk{3, k, tiles[k]}, out);
    op.close(out);

    std::vector<float> joined;
    std::int64_t nextRow = 0;
    for (const auto& payload : out.emitted) {
        const auto& tile = rf::test::asTile(payload);
        CHECK(tile.firstRow() == nextRow);
        CHECK(tile.haloAbove() == 0);
        CHECK(tile.haloBelow() == 0);
        CHECK(tile.scanPtr() == scan);
        nextRow += tile.rowCount();
        joined.insert(joined.end(), tile.xyz().begin(), tile.xyz().end());
    }
    CHECK(nextRow == kHeight);
    CHECK(joined == expected);
    CHECK(out.counters["kept_points"] == kept);
    CHECK(out.counters["dropped_points"] == dropped);
}

TEST_CASE("crop_box's two modes split the returns between them", "[operators][crop_box]") {
    auto scan = makeScan();
    const auto image = rampImage(kWidth, kHeight);
    const ImageTile whole(scan, 0, static_cast<int>(kHeight), 0, 0, image);
    CropSettings inside;
    inside.min = {kMin[0], kMin[1], kMin[2]};
    inside.max = {kMax[0], kMax[1], kMax[2]};
    CropSettings outside = inside;
    outside.keepsInside = false;
    CropCounts a, b;
    const auto in = cropBoxTile(whole, inside, &a);
    const auto out = cropBoxTile(whole, outside, &b);
    CHECK(a.kept == b.dropped);
    CHECK(a.dropped == b.kept);
    CHECK(countCropped(whole, inside).kept == a.kept);
    for (std::size_t k = 0; k < image.size(); k += 3) {
        const bool wasReturn = isReturn(&image[k]);
        const bool inKept = isReturn(&in->xyz()[k]);
        const bool outKept = isReturn(&out->xyz()[k]);
        CHECK((inKept || outKept) == wasReturn);
        CHECK_FALSE((inKept && outKept));
    }
}

TEST_CASE("crop_box reads only a tile's own rows and zeroes a dropped return's intensity",
          "[operators][crop_box][intensity]") {
    auto scan = makeScan(true);
    const auto image = rampImage(kWidth, kHeight);
    const auto levels = intensityOf(image);
    // Rows 2..6 stored, own rows 3..5 (one halo row above and below).
    const auto stored = rowsOf(image, kWidth, 2, 5);
    const std::vector<float> storedLevels(levels.begin() + 2 * kWidth, levels.begin() + 7 * kWidth);
    const ImageTile tile(scan, 3, 3, 1, 1, stored, storedLevels);
    CropSettings box;
    box.min = {kMin[0], kMin[1], kMin[2]};
    box.max = {kMax[0], kMax[1], kMax[2]};
    CropCounts counts;
    const auto out = cropBoxTile(tile, box, &counts);
    REQUIRE(out->firstRow() == 3);
    REQUIRE(out->rowCount() == 3);
    CHECK(out->haloAbove() == 0);
    CHECK(out->haloBelow() == 0);
    REQUIRE(out->intensity().size() == 3 * kWidth);
    std::uint64_t returns = 0;
    for (std::int64_t k = 0; k < 3 * kWidth; ++k) {
        const float* was = &image[static_cast<std::size_t>(3 * (3 * kWidth + k))];
        const float* now = &out->xyz()[static_cast<std::size_t>(3 * k)];
        const float level = levels[static_cast<std::size_t>(3 * kWidth + k)];
        const float outLevel = out->intensity()[static_cast<std::size_t>(k)];
        returns += isReturn(was) ? 1 : 0;
        if (isReturn(now)) {
            CHECK(now[0] == was[0]);
            CHECK(now[1] == was[1]);
            CHECK(now[2] == was[2]);
            CHECK(outLevel == level);
        } else {
            CHECK(outLevel == 0.0f);
        }
    }
    CHECK(counts.kept + counts.dropped == returns);
    CHECK(counts.dropped > 0);
}

TEST_CASE("crop_box passes a tile that loses no return on as the same payload",
          "[operators][crop_box]") {
    auto scan = makeScan();
    const auto image = rampImage(kWidth, kHeight);
    // Nothing of the ramp lies beyond x = 100: keep inside a box holding all of it.
    CropBox op(cropParams({-1, -1, -1}, {100, 100, 1e6}, "inside"));
    FakeContext ctx(HoldBuffers::Forbidden);
    op.open(streamOf(scan), ctx);
    CollectingEmitter out;
    const Chunk whole{3, 0, std::make_shared<ImageTile>(scan, 0, static_cast<int>(kHeight), 0, 0,
                                                        image)};
    op.process(whole, out);
    REQUIRE(out.emitted.size() == 1);
    CHECK(out.emitted[0] == whole.payload);
    CHECK(out.counters["dropped_points"] == 0);
    CHECK(op.workingBytes(whole) == cropBoxTileBytes(whole.as<ImageTile>()));
}

TEST_CASE("crop_box refuses a box that is not one, naming the parameter and the axis",
          "[operators][crop_box]") {
    const auto paramOf = [](const Params& p) {
        try {
            CropBox op(p);
        } catch (const ParamError& e) {
            return e.param() + ": " + e.what();
        }
        return std::string("accepted");
    };
    using Catch::Contains;
    CHECK_THAT(paramOf(cropParams({0, 0, 0}, {1, 0, 1}, "inside")),
               Contains("max: ") && Contains("y = 0 must be above min's y = 0"));
    CHECK_THAT(paramOf(cropParams({0, 2, 0}, {1, 1, 1}, "outside")),
               Contains("max: ") && Contains("y = 1 must be above min's y = 2"));
    CHECK_THAT(paramOf(cropParams({0, 0}, {1, 1, 1}, "inside")),
               Contains("min: ") && Contains("expected 3 numbers (x, y, z), got 2"));
    CHECK_THAT(paramOf(cropParams({0, 0, 0}, {1, std::nan(""), 1}, "inside")),
               Contains("max: ") && Contains("finite"));
    CHECK_THAT(paramOf(cropParams({0, 0, 0}, {1, 1, 1}, "sideways")), Contains("keep: "));
    CHECK(paramOf(cropParams({0, 0, 0}, {1, 1, 1}, "outside")) == "accepted");
}
