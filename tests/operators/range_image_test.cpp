/// @file
/// @brief Range-image types and the scan sidecar: serialization round trips and truncation,
/// tile construction checks, halo assembly at borders and across short bands, stream headers.
#include "operators/range_image/range_image.h"

#include "engine/errors.h"
#include "operators/formats/scan_sidecar.h"
#include "tests/support/image_kit.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

namespace {

using namespace rf;
using rf::test::asTile;
using rf::test::readFileBytes;
using rf::test::TempDir;
using rf::test::writeFileBytes;

std::shared_ptr<const ScanInfo> makeScan(std::int64_t width, std::int64_t height) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "scan_a";
    scan->width = width;
    scan->height = height;
    scan->scanner = {12.5, -3.0, 0.1};
    scan->transform = {0, -1, 0, 2.5, 1, 0, 0, -1e-300, 0, 0, 1, 1.0 / 3.0, 0, 0, 0, 1};
    return scan;
}

/// Every float of global row `row` of a test grid: distinct and exact.
float gridValue(std::int64_t row, std::size_t k) {
    return static_cast<float>(row) * 1000.0f + static_cast<float>(k) + 0.5f;
}

std::vector<float> gridRows(std::int64_t width, std::int64_t first, std::int64_t end) {
    std::vector<float> xyz;
    for (std::int64_t row = first; row < end; ++row)
        for (std::size_t k = 0; k < static_cast<std::size_t>(3 * width); ++k)
            xyz.push_back(gridValue(row, k));
    return xyz;
}

/// A band of own rows [first, first + rows) of the test grid, without halos.
std::shared_ptr<const ImageTile> band(const std::shared_ptr<const ScanInfo>& scan,
                                      std::int64_t first, int rows) {
    return std::make_shared<ImageTile>(scan, first, rows, 0, 0,
                                       gridRows(scan->width, first, first + rows));
}

void checkSameScan(const ScanInfo& a, const ScanInfo& b) {
    CHECK(a.name == b.name);
    CHECK(a.width == b.width);
    CHECK(a.height == b.height);
    CHECK(a.scanner == b.scanner);
    CHECK(a.transform == b.transform);
    CHECK(a.horizontalFovDeg == b.horizontalFovDeg);
}

std::vector<std::byte> bytesOf(const Payload& p) {
    std::vector<std::byte> out;
    p.serialize(out);
    return out;
}

} // namespace

TEST_CASE("scan info survives serialize and decode exactly", "[operators][range_image]") {
    const auto scan = makeScan(18000, 3200);
    const auto bytes = bytesOf(*scan);
    const auto back = ScanInfo::decode(bytes);
    checkSameScan(*back, *scan);
    CHECK(bytesOf(*back) == bytes);
    CHECK(back->kind() == kScanInfoKind);
}

TEST_CASE("scan info decode rejects every truncated prefix and trailing bytes",
          "[operators][range_image][malformed]") {
    const auto bytes = bytesOf(*makeScan(4, 3));
    for (std::size_t length = 0; length < bytes.size(); ++length) {
        INFO("prefix length " << length);
        CHECK_THROWS_AS(ScanInfo::decode(std::span(bytes.data(), length)), RuntimeError);
    }
    auto longer = bytes;
    longer.push_back(std::byte{0});
    CHECK_THROWS_WITH(ScanInfo::decode(longer), Catch::Contains("1 trailing bytes"));
}

TEST_CASE("a scan's field of view survives serialize and decode, and a scan without one keeps "
          "the bytes it had before the field existed",
          "[operators][range_image]") {
    const auto plain = makeScan(18000, 3200);
    auto panorama = std::make_shared<ScanInfo>(*plain);
    panorama->horizontalFovDeg = 360;
    const auto plainBytes = bytesOf(*plain);
    const auto panoramaBytes = bytesOf(*panorama);
    // Flags word last, 0: name, sizes, scanner and transform, then no intensity, no field of view.
    REQUIRE(plainBytes.size() >= 4);
    CHECK(std::all_of(plainBytes.end() - 4, plainBytes.end(),
                      [](std::byte b) { return b == std::byte{0}; }));
    CHECK(panoramaBytes.size() == plainBytes.size() + 8);
    CHECK(std::equal(plainBytes.begin(), plainBytes.end() - 4, panoramaBytes.begin()));
    const auto back = ScanInfo::decode(panoramaBytes);
    checkSameScan(*back, *panorama);
    CHECK(back->wrapsAround());
    CHECK_FALSE(ScanInfo::decode(plainBytes)->wrapsAround());
    for (std::size_t length = 0; length < panoramaBytes.size(); ++length) {
        INFO("prefix length " << length);
        CHECK_THROWS_AS(ScanInfo::decode(std::span(panoramaBytes.data(), length)), RuntimeError);
    }
}

TEST_CASE("scan info decode rejects unknown flags and a field of view not above 0 and up to 360",
          "[operators][range_image][malformed]") {
    auto scan = std::make_shared<ScanInfo>(*makeScan(4, 3));
    scan->horizontalFovDeg = 90;
    auto bytes = bytesOf(*scan);
    const std::size_t flagsAt = bytes.size() - 12;  // u32 flags, then the f64 field of view
    REQUIRE(bytes[flagsAt] == std::byte{2});
    auto unknown = bytes;
    unknown[flagsAt] = std::byte{6};
    CHECK_THROWS_WITH(ScanInfo::decode(unknown), Catch::Contains("flags 6 has bits other than"));
    for (double bad : {0.0, -1.0, 360.25, std::numeric_limits<double>::quiet_NaN()}) {
        INFO("field of view " << bad);
        scan->horizontalFovDeg = 90;
        auto tampered = bytesOf(*scan);
        std::memcpy(tampered.data() + flagsAt + 4, &bad, sizeof bad);
        CHECK_THROWS_WITH(ScanInfo::decode(tampered), Catch::Contains("outside (0, 360]"));
    }
}

TEST_CASE("a scan wraps around when its columns cover 360 degrees and there are 3 or more",
          "[operators][range_image]") {
    ScanInfo scan;
    scan.width = 3;
    scan.height = 1;
    CHECK_FALSE(scan.wrapsAround());
    scan.horizontalFovDeg = 360;
    CHECK(scan.wrapsAround());
    scan.width = 2;
    CHECK_FALSE(scan.wrapsAround());
    scan.width = 18000;
    scan.horizontalFovDeg = 359.98;
    CHECK_FALSE(scan.wrapsAround());
}

TEST_CASE("image tile survives serialize and decode with its halos and scan",
          "[operators][range_image]") {
    const auto scan = makeScan(3, 10);
    const ImageTile tile(scan, 4, 3, 1, 2, gridRows(3, 3, 9));
    CHECK(tile.points() == 9);
    CHECK(tile.storedRows() == 6);
    CHECK(tile.row(0)[0] == gridValue(4, 0));
    CHECK(tile.storedRow(0)[0] == gridValue(3, 0));

    const auto bytes = bytesOf(tile);
    const PayloadPtr back = ImageTile::decode(bytes);
    const ImageTile& decoded = asTile(back);
    CHECK(decoded.firstRow() == 4);
    CHECK(decoded.rowCount() == 3);
    CHECK(decoded.haloAbove() == 1);
    CHECK(decoded.haloBelow() == 2);
    CHECK(decoded.gridRows() == 10);
    CHECK(decoded.xyz() == tile.xyz());
    CHECK(decoded.bytes() == tile.bytes());
    checkSameScan(decoded.scan(), *scan);
    CHECK(bytesOf(decoded) == bytes);
}

TEST_CASE("image tile decode rejects every truncated prefix and a grown one",
          "[operators][range_image][malformed]") {
    const auto bytes = bytesOf(ImageTile(makeScan(2, 5), 1, 2, 1, 1, gridRows(2, 0, 4)));
    for (std::size_t length = 0; length < bytes.size(); ++length) {
        INFO("prefix length " << length);
        CHECK_THROWS_AS(ImageTile::decode(std::span(bytes.data(), length)), RuntimeError);
    }
    auto longer = bytes;
    longer.resize(bytes.size() + 24); // one more row of pixels than the counts say
    CHECK_THROWS_WITH(ImageTile::decode(longer), Catch::Contains("malformed image_tile payload"));
}

TEST_CASE("image tile rejects pixel data that does not match its rows, or rows off the grid",
          "[operators][range_image]") {
    const auto scan = makeScan(2, 5);
    CHECK_THROWS_AS(ImageTile(scan, 0, 2, 0, 0, std::vector<float>(11)), std::invalid_argument);
    CHECK_THROWS_AS(ImageTile(scan, 0, 2, 0, 1, std::vector<float>(12)), std::invalid_argument);
    CHECK_THROWS_AS(ImageTile(scan, 4, 2, 0, 0, std::vector<float>(12)), std::invalid_argument);
    CHECK_THROWS_AS(ImageTile(scan, 1, 1, 2, 0, std::vector<float>(18)), std::invalid_argument);
    CHECK_THROWS_AS(ImageTile(scan, 0, -1, 0, 0, {}), std::invalid_argument);
    CHECK_THROWS_AS(ImageTile(nullptr, 0, 0, 0, 0, {}), std::invalid_argument);
    CHECK_NOTHROW(ImageTile(scan, 3, 2, 0, 0, std::vector<float>(12)));
}

TEST_CASE("an intensity plane is present exactly when the scan carries intensity, survives "
          "serialize and decode, and withHalo gathers it with the rows",
          "[operators][range_image][intensity]") {
    auto withLevels = std::make_shared<ScanInfo>(*makeScan(2, 6));
    withLevels->hasIntensity = true;
    const std::shared_ptr<const ScanInfo> scan = withLevels;
    const auto back = ScanInfo::decode(bytesOf(*scan));
    CHECK(back->hasIntensity);
    CHECK_FALSE(ScanInfo::decode(bytesOf(*makeScan(2, 6)))->hasIntensity);

    auto levels = [](std::int64_t first, std::int64_t end) {
        std::vector<float> out;
        for (std::int64_t row = first; row < end; ++row)
            for (int i = 0; i < 2; ++i) out.push_back(static_cast<float>(row) / 10 + 0.01f * static_cast<float>(i));
        return out;
    };
    CHECK_THROWS_AS(ImageTile(scan, 0, 2, 0, 0, gridRows(2, 0, 2)), std::invalid_argument);
    CHECK_THROWS_AS(ImageTile(scan, 0, 2, 0, 0, gridRows(2, 0, 2), levels(0, 1)),
                    std::invalid_argument);
    CHECK_THROWS_AS(ImageTile(makeScan(2, 6), 0, 2, 0, 0, gridRows(2, 0, 2), levels(0, 2)),
                    std::invalid_argument);

    const ImageTile tile(scan, 2, 2, 1, 1, gridRows(2, 1, 5), levels(1, 5));
    CHECK(tile.bytes() == sizeof(ImageTile) + 16 * sizeof(float) * 2);
    CHECK(tile.intensityRow(0)[1] == levels(2, 3)[1]);
    CHECK(tile.storedIntensityRow(0)[0] == levels(1, 2)[0]);
    CHECK(tile.ownIntensityRows(1, 1) == levels(3, 4));
    const auto bytes = bytesOf(tile);
    const PayloadPtr decodedPayload = ImageTile::decode(bytes);
    const ImageTile& decoded = asTile(decodedPayload);
    CHECK(decoded.intensity() == tile.intensity());
    CHECK(decoded.xyz() == tile.xyz());
    CHECK(bytesOf(decoded) == bytes);
    for (std::size_t length = 0; length < bytes.size(); length += 5)
        CHECK_THROWS_AS(ImageTile::decode(std::span(bytes.data(), length)), RuntimeError);

    const ImageTile above(scan, 0, 2, 0, 0, gridRows(2, 0, 2), levels(0, 2));
    const ImageTile middle(scan, 2, 2, 0, 0, gridRows(2, 2, 4), levels(2, 4));
    const ImageTile below(scan, 4, 2, 0, 0, gridRows(2, 4, 6), levels(4, 6));
    const PayloadPtr haloPayload = middle.withHalo({&above}, {&below}, 2);
    const ImageTile& halo = asTile(haloPayload);
    CHECK(halo.xyz() == gridRows(2, 0, 6));
    CHECK(halo.intensity() == levels(0, 6));
}

TEST_CASE("withHalo in the middle gathers halo rows from bands shorter than the halo",
          "[operators][range_image][halo]") {
    const auto scan = makeScan(2, 20);
    const auto a5 = band(scan, 5, 1), a6 = band(scan, 6, 1), a7 = band(scan, 7, 1);
    const auto b10 = band(scan, 10, 1), b11 = band(scan, 11, 2);
    const auto own = band(scan, 8, 2);
    const PayloadPtr result =
        own->withHalo({a5.get(), a6.get(), a7.get()}, {b10.get(), b11.get()}, 3);
    const ImageTile& tile = asTile(result);
    CHECK(tile.firstRow() == 8);
    CHECK(tile.rowCount() == 2);
    CHECK(tile.haloAbove() == 3);
    CHECK(tile.haloBelow() == 3);
    CHECK(tile.xyz() == gridRows(2, 5, 13));
}

TEST_CASE("withHalo clips at the top and bottom border of the grid",
          "[operators][range_image][halo]") {
    const auto scan = makeScan(3, 6);
    const auto top = band(scan, 0, 2), middle = band(scan, 2, 2), bottom = band(scan, 4, 2);

    const PayloadPtr topResult = top->withHalo({}, {middle.get(), bottom.get()}, 3);
    const ImageTile& atTop = asTile(topResult);
    CHECK(atTop.haloAbove() == 0);
    CHECK(atTop.haloBelow() == 3);
    CHECK(atTop.xyz() == gridRows(3, 0, 5));

    const PayloadPtr bottomResult = bottom->withHalo({top.get(), middle.get()}, {}, 3);
    const ImageTile& atBottom = asTile(bottomResult);
    CHECK(atBottom.haloAbove() == 3);
    CHECK(atBottom.haloBelow() == 0);
    CHECK(atBottom.xyz() == gridRows(3, 1, 6));

    const auto whole = band(scan, 0, 6);
    const PayloadPtr aloneResult = whole->withHalo({}, {}, 2);
    const ImageTile& alone = asTile(aloneResult);
    CHECK(alone.storedRows() == 6);
    CHECK(alone.xyz() == whole->xyz());
}

TEST_CASE("withHalo takes neighbours' own rows, never their halos, and replaces its own halos",
          "[operators][range_image][halo]") {
    const auto scan = makeScan(1, 9);
    auto withJunkHalos = [&](std::int64_t first, int rows) {
        std::vector<float> xyz(3, -1.0f);
        const auto own = gridRows(1, first, first + rows);
        xyz.insert(xyz.end(), own.begin(), own.end());
        xyz.insert(xyz.end(), 3, -1.0f);
        return std::make_shared<ImageTile>(scan, first, rows, 1, 1, std::move(xyz));
    };
    const auto above = withJunkHalos(1, 2), self = withJunkHalos(3, 3), below = withJunkHalos(6, 2);
    const PayloadPtr result = self->withHalo({above.get()}, {below.get()}, 2);
    const ImageTile& tile = asTile(result);
    CHECK(tile.haloAbove() == 2);
    CHECK(tile.haloBelow() == 2);
    CHECK(tile.xyz() == gridRows(1, 1, 8));

    const PayloadPtr noHalo = self->withHalo({above.get()}, {below.get()}, 0);
    const ImageTile& none = asTile(noHalo);
    CHECK(none.storedRows() == 3);
    CHECK(none.xyz() == gridRows(1, 3, 6));
}

TEST_CASE("withHalo refuses neighbours that leave a gap or are another width",
          "[operators][range_image][halo]") {
    const auto scan = makeScan(2, 6);
    const auto own = band(scan, 4, 2), far = band(scan, 1, 2), near = band(scan, 3, 1);
    CHECK_THROWS_AS(own->withHalo({far.get()}, {}, 2), std::logic_error);
    const auto otherWidth =
        std::make_shared<ImageTile>(makeScan(3, 10), 3, 1, 0, 0, gridRows(3, 3, 4));
    CHECK_THROWS_AS(own->withHalo({otherWidth.get()}, {}, 1), std::logic_error);
    CHECK_NOTHROW(own->withHalo({far.get(), near.get()}, {}, 2));
}

TEST_CASE("scanInfoOf returns the stream's scan header and names a stream without one",
          "[operators][range_image]") {
    StreamInfo stream;
    stream.name = "scan_a";
    CHECK_THROWS_WITH(scanInfoOf(stream), Catch::StartsWith("stream 'scan_a' carries no header"));
    stream.header = band(makeScan(1, 2), 0, 1);
    CHECK_THROWS_WITH(scanInfoOf(stream), Catch::Contains("'image_tile' header"));
    const auto scan = makeScan(1, 2);
    stream.header = scan;
    CHECK(&scanInfoOf(stream) == scan.get());
}

TEST_CASE("scan sidecar round-trips name, scanner and transform exactly in fixed text",
          "[operators][sidecar]") {
    TempDir dir("sidecar");
    const auto image = dir / "scan.pfm";
    writeScanSidecar(image, *makeScan(4, 3));
    CHECK(sidecarPathFor(image) == dir / "scan.pfm.json");
    CHECK(readFileBytes(dir / "scan.pfm.json") ==
          "{\n"
          "  \"format\": \"rangeflow-scan\",\n"
          "  \"version\": 1,\n"
          "  \"name\": \"scan_a\",\n"
          "  \"width\": 4,\n"
          "  \"height\": 3,\n"
          "  \"scanner\": [12.5, -3.0, 0.1],\n"
          "  \"transform\": [0.0, -1.0, 0.0, 2.5,\n"
          "                1.0, 0.0, 0.0, -1e-300,\n"
          "                0.0, 0.0, 1.0, 0.3333333333333333,\n"
          "                0.0, 0.0, 0.0, 1.0]\n"
          "}\n");
    checkSameScan(readScanSidecar(image, 4, 3), *makeScan(4, 3));
}

TEST_CASE("scan sidecar writes and reads back a horizontal field of view, last",
          "[operators][sidecar]") {
    TempDir dir("sidecar");
    const auto image = dir / "scan.pfm";
    ScanInfo scan = *makeScan(4, 3);
    scan.horizontalFovDeg = 360;
    writeScanSidecar(image, scan);
    const std::string text = readFileBytes(sidecarPathFor(image));
    CHECK(text.ends_with("                0.0, 0.0, 0.0, 1.0],\n"
                         "  \"horizontal_fov_deg\": 360.0\n"
                         "}\n"));
    const ScanInfo back = readScanSidecar(image, 4, 3);
    checkSameScan(back, scan);
    CHECK(back.wrapsAround());
    writeFileBytes(sidecarPathFor(image),
                   R"({"format": "rangeflow-scan", "version": 1, "horizontal_fov_deg": 120.5})");
    const ScanInfo partial = readScanSidecar(image, 4, 3);
    CHECK(partial.horizontalFovDeg == 120.5);
    CHECK_FALSE(partial.wrapsAround());
}

TEST_CASE("writing a sidecar with a field of view above 360 degrees fails naming it",
          "[operators][sidecar]") {
    TempDir dir("sidecar");
    ScanInfo scan = *makeScan(1, 1);
    scan.horizontalFovDeg = 400;
    CHECK_THROWS_WITH(writeScanSidecar(dir / "x.pfm", scan),
                      Catch::Contains("horizontal field of view of 400.0 degrees"));
    CHECK(std::filesystem::is_empty(dir.path()));
}

TEST_CASE("a missing scan sidecar gives the file stem, the origin and the identity",
          "[operators][sidecar]") {
    TempDir dir("sidecar");
    const ScanInfo scan = readScanSidecar(dir / "north_03.pfm", 7, 5);
    CHECK(scan.name == "north_03");
    CHECK(scan.width == 7);
    CHECK(scan.height == 5);
    CHECK(scan.scanner == std::array<double, 3>{0, 0, 0});
    CHECK(scan.transform == kIdentity4);
}

TEST_CASE("a sidecar without optional keys keeps their defaults", "[operators][sidecar]") {
    TempDir dir("sidecar");
    writeFileBytes(dir / "s.pfm.json",
                   R"({"format": "rangeflow-scan", "version": 1, "scanner": [1, 2, 3]})");
    const ScanInfo scan = readScanSidecar(dir / "s.pfm", 2, 2);
    CHECK(scan.name == "s");
    CHECK(scan.scanner == std::array<double, 3>{1, 2, 3});
    CHECK(scan.transform == kIdentity4);
    CHECK(scan.horizontalFovDeg == 0);
    CHECK_FALSE(scan.wrapsAround());
}

TEST_CASE("a malformed scan sidecar is an InputError naming the file, the line and the problem",
          "[operators][sidecar][malformed]") {
    TempDir dir("sidecar");
    const std::string head = "{\n  \"format\": \"rangeflow-scan\",\n  \"version\": 1,\n";
    struct Case {
        const char* what;
        std::string text;
        const char* expected; // after "<file>:"
    };
    const std::vector<Case> cases = {
        {"bad json", head + "  \"name\": nope\n}\n",
         "4: column 12: invalid JSON in scan sidecar: syntax error"},
        {"empty", "", "1: column 1: invalid JSON in scan sidecar"},
        {"not an object", "[1, 2]", "1: a scan sidecar must be a JSON object"},
        {"wrong format", "{\"format\": \"ply\", \"version\": 1}",
         "1: \"format\" must be \"rangeflow-scan\""},
        {"no version", "{\"format\": \"rangeflow-scan\"}", "1: \"version\" must be 1"},
        {"unknown key", head + "  \"scaner\": [0, 0, 0]\n}\n",
         "4: unknown key \"scaner\" (known: format, version, name, width, height, scanner, "
         "transform, horizontal_fov_deg)"},
        {"short scanner", head + "  \"scanner\": [0, 0]\n}\n",
         "4: \"scanner\" must be an array of 3 numbers, found [0,0]"},
        {"text in transform",
         head + "  \"transform\": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,\"1\"]\n}\n",
         "4: \"transform\" must be an array of 16 numbers, element 15 is \"1\""},
        {"width mismatch", head + "  \"width\": 5\n}\n", "4: \"width\" is 5 but the image is 4x3"},
        {"fractional height", head + "  \"height\": 3.0\n}\n",
         "4: \"height\" must be a whole number, found 3.0"},
        {"name with slash", head + "  \"name\": \"../x\"\n}\n",
         "4: \"name\" must not contain '/' or '\\' (path separators)"},
        {"name not text", head + "  \"name\": 7\n}\n", "4: \"name\" must be a string"},
        // Issue 15 fuzzing (corpus/sidecar/number_overflow.json): nlohmann's out_of_range
        // escaped as an uncaught exception.
        {"number beyond double", head + "  \"scanner\": [1, 2e999, 3]\n}\n",
         "4: column 18: invalid JSON in scan sidecar: the number '2e999' is beyond the range of a "
         "double (about 1.8e308)"},
        {"field of view as text", head + "  \"horizontal_fov_deg\": \"360\"\n}\n",
         "4: \"horizontal_fov_deg\" must be a number, found \"360\""},
        {"field of view of 0", head + "  \"horizontal_fov_deg\": 0\n}\n",
         "4: \"horizontal_fov_deg\" must be more than 0 and at most 360 degrees (360 for a full "
         "panorama, whose first and last columns are neighbours), found 0"},
        {"field of view past a turn", head + "  \"horizontal_fov_deg\": 360.5\n}\n",
         "4: \"horizontal_fov_deg\" must be more than 0 and at most 360 degrees"},
        {"negative field of view", head + "  \"horizontal_fov_deg\": -90\n}\n",
         "4: \"horizontal_fov_deg\" must be more than 0 and at most 360 degrees"},
    };
    const auto image = dir / "scan.pfm";
    const std::string file = sidecarPathFor(image).string();
    for (const Case& c : cases) {
        writeFileBytes(sidecarPathFor(image), c.text);
        std::string message;
        try {
            readScanSidecar(image, 4, 3);
        } catch (const InputError& e) {
            message = e.what();
            CHECK(e.file() == file);
        }
        INFO(c.what << ": " << message);
        CHECK(message.rfind(file + ":" + c.expected, 0) == 0);
    }
}

TEST_CASE("writing a sidecar with a non-finite transform fails instead of writing null",
          "[operators][sidecar]") {
    TempDir dir("sidecar");
    ScanInfo scan = *makeScan(1, 1);
    scan.transform[3] = std::numeric_limits<double>::quiet_NaN();
    CHECK_THROWS_AS(writeScanSidecar(dir / "x.pfm", scan), RuntimeError);
    CHECK(std::filesystem::is_empty(dir.path()));
}

TEST_CASE("a sidecar name that would leave its output folder is refused naming the sidecar",
          "[operators][sidecar][malformed]") {
    // Issue 15: "..", "." and control characters were accepted, so `dir: out/{scan}` could
    // write outside out/ or make names a terminal misprints.
    TempDir dir("sidecar");
    const std::string head = "{\n  \"format\": \"rangeflow-scan\",\n  \"version\": 1,\n";
    struct Case {
        const char* name;      ///< as JSON text
        const char* expected;  ///< after "<file>:4: \"name\" "
    };
    const Case cases[] = {
        {R"("..")", "must not be '.' or '..' (they name a folder, not a file), found \"..\""},
        {R"(".")", "must not be '.' or '..'"},
        {R"("")", "must not be empty"},
        {R"("a\\b")", "must not contain '/' or '\\' (path separators)"},
        {R"("scan\n01")", "must not contain control characters (byte 10)"},
        {R"("scan\u0000")", "must not contain control characters (byte 0)"},
        {R"("scan\u007f")", "must not contain control characters (byte 127)"},
    };
    const auto image = dir / "scan.pfm";
    const std::string file = sidecarPathFor(image).string();
    for (const Case& c : cases) {
        writeFileBytes(sidecarPathFor(image), head + "  \"name\": " + c.name + "\n}\n");
        std::string message = "(no error)";
        try {
            readScanSidecar(image, 4, 3);
        } catch (const InputError& e) {
            message = e.what();
        }
        INFO(c.name << ": " << message);
        CHECK(message.rfind(file + ":4: \"name\" " + c.expected, 0) == 0);
        CHECK_THAT(message, Catch::Contains("rename the scan in this sidecar"));
    }
    writeFileBytes(sidecarPathFor(image), head + "  \"name\": \"north..03 (2)\"\n}\n");
    CHECK(readScanSidecar(image, 4, 3).name == "north..03 (2)");
}

TEST_CASE("parseScanSidecar reads a sidecar's text as readScanSidecar reads the file",
          "[operators][sidecar]") {
    const ScanInfo scan = parseScanSidecar(
        R"({"format": "rangeflow-scan", "version": 1, "name": "n", "scanner": [1, 2, 3]})",
        "mem.json", "fallback", 2, 2);
    CHECK(scan.name == "n");
    CHECK(scan.scanner == std::array<double, 3>{1, 2, 3});
    CHECK(parseScanSidecar(R"({"format": "rangeflow-scan", "version": 1})", "mem.json",
                           "fallback", 2, 2)
              .name == "fallback");
}
