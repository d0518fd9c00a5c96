/// @file
/// @brief point_samples payload: the bytes round trip, and bad bytes are refused by name.
#include "operators/registration/point_samples_payload.h"

#include "engine/errors.h"

#include <catch2/catch.hpp>

#include <cstring>

using namespace rf;

namespace {

PointSamples someSamples() {
    PointSamples s;
    s.scan = "north_03";
    s.scanner = {1.5, -2.25, 1.7};
    for (int k = 0; k < 5; ++k) {
        s.points.emplace_back(float(k), 0.5f * float(k), -1.0f);
        Eigen::Vector3f n(float(k), 1.0f, 2.0f);
        s.normals.push_back(n.normalized());
    }
    return s;
}

std::vector<std::byte> bytesOf(const PointSamples& s) {
    std::vector<std::byte> bytes;
    PointSamplesPayload(s).serialize(bytes);
    return bytes;
}

} // namespace

TEST_CASE("point_samples payload round-trips its bytes", "[registration]") {
    const PointSamples s = someSamples();
    const CellSet cells{3, 17, 1ull << 50};
    std::vector<std::byte> bytes;
    PointSamplesPayload(s, cells, 0.75).serialize(bytes);
    const auto back = PointSamplesPayload::decode(bytes);
    CHECK(back->cells() == cells);
    CHECK(back->cellSize() == 0.75);
    CHECK(back->kind() == kPointSamplesKind);
    CHECK(back->samples().scan == s.scan);
    CHECK(back->samples().scanner == s.scanner);
    CHECK(back->samples().points == s.points);
    CHECK(back->samples().normals == s.normals);
    CHECK(back->bytes() == PointSamplesPayload(s, cells, 0.75).bytes());
    CHECK(back->role() == SampleRole::Source);
    std::vector<std::byte> again;
    back->serialize(again);
    CHECK(again == bytes);
    const auto empty = PointSamplesPayload::decode(bytesOf(PointSamples{}));
    CHECK(empty->samples().size() == 0);
}

TEST_CASE("point_samples payload keeps its role, and refuses an unknown one", "[registration]") {
    std::vector<std::byte> bytes;
    PointSamplesPayload(someSamples(), CellSet{}, 1.0, SampleRole::Target).serialize(bytes);
    CHECK(PointSamplesPayload::decode(bytes)->role() == SampleRole::Target);
    bytes[bytes.size() - 4] = std::byte{7};  // the role, a u32 at the end
    CHECK_THROWS_WITH(PointSamplesPayload::decode(bytes),
                      Catch::Contains("north_03") && Catch::Contains("role 7"));
}

TEST_CASE("point_samples payload refuses truncated, trailing and impossible bytes", "[registration]") {
    const auto bytes = bytesOf(someSamples());
    SECTION("truncated") {
        // Into the samples: past the role (4), the cell count and size (16) and one more byte.
        const std::vector<std::byte> cut(bytes.begin(), bytes.end() - 21);
        CHECK_THROWS_WITH(PointSamplesPayload::decode(cut),
                          Catch::Contains("north_03") && Catch::Contains("bytes follow"));
    }
    SECTION("trailing") {
        auto longer = bytes;
        longer.push_back(std::byte{0});
        CHECK_THROWS_WITH(PointSamplesPayload::decode(longer),
                          Catch::Contains("1 trailing bytes"));
    }
    SECTION("a count the bytes cannot hold") {
        auto huge = bytes;
        const std::size_t countAt = 4 + 8 + 3 * 8;  // name length + "north_03" + scanner
        const std::uint64_t count = ~std::uint64_t{0} >> 4;
        std::memcpy(huge.data() + countAt, &count, sizeof count);
        CHECK_THROWS_WITH(PointSamplesPayload::decode(huge), Catch::Contains("says"));
    }
    SECTION("a normal that is not unit") {
        PointSamples s = someSamples();
        s.normals[2] *= 2.0f;
        CHECK_THROWS_WITH(PointSamplesPayload::decode(bytesOf(s)),
                          Catch::Contains("sample 2") && Catch::Contains("normal of length"));
    }
    SECTION("a point that is not finite") {
        PointSamples s = someSamples();
        s.points[4].y() = std::numeric_limits<float>::quiet_NaN();
        CHECK_THROWS_WITH(PointSamplesPayload::decode(bytesOf(s)),
                          Catch::Contains("sample 4") && Catch::Contains("not finite"));
    }
    SECTION("cells out of order") {
        std::vector<std::byte> unordered;
        PointSamplesPayload(someSamples(), CellSet{5, 5}, 1.0).serialize(unordered);
        CHECK_THROWS_WITH(PointSamplesPayload::decode(unordered),
                          Catch::Contains("cell 1") && Catch::Contains("sorted and unique"));
    }
    SECTION("a cell size that is not positive") {
        std::vector<std::byte> zero;
        PointSamplesPayload(someSamples(), CellSet{}, 0.0).serialize(zero);
        CHECK_THROWS_WITH(PointSamplesPayload::decode(zero), Catch::Contains("cell size"));
    }
    SECTION("cells out of order") {
        std::vector<std::byte> unordered;
        PointSamplesPayload(someSamples(), CellSet{5, 5}, 1.0).serialize(unordered);
        CHECK_THROWS_WITH(PointSamplesPayload::decode(unordered),
                          Catch::Contains("cell 1") && Catch::Contains("sorted and unique"));
    }
    SECTION("a cell size that is not positive") {
        std::vector<std::byte> zero;
        PointSamplesPayload(someSamples(), CellSet{}, 0.0).serialize(zero);
        CHECK_THROWS_WITH(PointSamplesPayload::decode(zero), Catch::Contains("cell size"));
    }
    SECTION("a scanner that is not finite") {
        PointSamples s = someSamples();
        s.scanner[1] = std::numeric_limits<double>::infinity();
        CHECK_THROWS_AS(PointSamplesPayload::decode(bytesOf(s)), RuntimeError);
    }
}
