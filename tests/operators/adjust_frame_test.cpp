/// @file
/// @brief adjust_frame: a rotated basis and an anchor map points to hand-computed coordinates,
/// the structure's min corner makes it all non-negative, bad bases are rejected with their
/// measured deviation, and the scan header follows.
#include "operators/adjust_frame.h"

#include "engine/errors.h"
#include "operators/transform.h"
#include "tests/support/operator_kit.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace {

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;
using rf::test::HoldBuffers;
using Vec = std::array<double, 3>;

const double kCos30 = std::sqrt(3.0) / 2;
const double kSin30 = 0.5;
// The seed's situation: the structure stands rotated by 30° about z in the scanner's frame.
const Vec kX30 = {kCos30, kSin30, 0};
const Vec kY30 = {-kSin30, kCos30, 0};
const Vec kZ = {0, 0, 1};
const Vec kAnchor = {10, 20, 1};

Params frameParams(const Vec& x, const Vec& y, const Vec& z, const Vec& anchor,
                   double tolerance = 1e-6) {
    Params p;
    p.set("x_axis", std::vector<double>(x.begin(), x.end()));
    p.set("y_axis", std::vector<double>(y.begin(), y.end()));
    p.set("z_axis", std::vector<double>(z.begin(), z.end()));
    p.set("anchor", std::vector<double>(anchor.begin(), anchor.end()));
    p.set("tolerance", tolerance);
    return p;
}

std::shared_ptr<const ScanInfo> makeScan(std::int64_t width, std::int64_t height) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "north_03";
    scan->width = width;
    scan->height = height;
    scan->scanner = {12, 20, 1};
    scan->transform = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 3, 0, 0, 0, 1}; // translation (0, 0, 3)
    return scan;
}

StreamInfo streamOf(const std::shared_ptr<const ScanInfo>& scan) {
    StreamInfo info;
    info.id = 4;
    info.name = scan->name;
    info.header = scan;
    info.expectedChunks = 1;
    info.expectedPoints = static_cast<std::uint64_t>(scan->width * scan->height);
    return info;
}

std::vector<float> adjusted(const AdjustFrame& op, std::vector<float> xyz) {
    const auto width = static_cast<std::int64_t>(xyz.size() / 3);
    auto scan = makeScan(width, 1);
    return transformTile(ImageTile(scan, 0, 1, 0, 0, std::move(xyz)), op.matrix(), scan)->xyz();
}

} // namespace

TEST_CASE("adjust_frame maps points through a 30-degree basis to hand-computed coordinates",
          "[operators][adjust_frame]") {
    AdjustFrame op(frameParams(kX30, kY30, kZ, kAnchor));
    // p' = (x·d, y·d, z·d) with d = p - anchor:
    //   d = (2, 0, 0) → (2 cos30, -2 sin30, 0) = (√3, -1, 0)
    //   d = (0, 2, 0) → (2 sin30, 2 cos30, 0) = (1, √3, 0)
    //   d = (1, 1, 3) → (cos30 + sin30, cos30 - sin30, 3)
    //   d = (0, 0, -4) → (0, 0, -4)
    const std::vector<float> out = adjusted(op, {12, 20, 1, 10, 22, 1, 11, 21, 4, 10, 20, -3});
    const std::vector<double> expected = {
        std::sqrt(3.0), -1, 0, 1, std::sqrt(3.0), 0, kCos30 + kSin30, kCos30 - kSin30, 3, 0, 0, -4};
    REQUIRE(out.size() == expected.size());
    for (std::size_t k = 0; k < out.size(); ++k) {
        INFO("coordinate " << k);
        CHECK(out[k] == Approx(expected[k]).margin(1e-6));
    }

    // R's rows are the axes, and the translation is -R·anchor.
    const Matrix4& m = op.matrix();
    CHECK(m[0] == kCos30);
    CHECK(m[1] == kSin30);
    CHECK(m[4] == -kSin30);
    CHECK(m[5] == kCos30);
    CHECK(m[10] == 1.0);
    CHECK(m[3] == Approx(-(10 * kCos30 + 20 * kSin30)));
    CHECK(m[7] == Approx(-(-10 * kSin30 + 20 * kCos30)));
    CHECK(m[11] == -1.0);
    CHECK(findNonRigidity(m).empty());
}

TEST_CASE("adjust_frame makes the anchor the new origin", "[operators][adjust_frame]") {
    AdjustFrame op(frameParams(kX30, kY30, kZ, kAnchor));
    auto scan = std::make_shared<ScanInfo>(*makeScan(1, 1));
    scan->scanner = kAnchor;
    FakeContext ctx(HoldBuffers::Forbidden);
    StreamInfo opened = op.open(streamOf(scan), ctx);
    CHECK(scanInfoOf(opened).scanner == Vec{0, 0, 0});
    // A return exactly at the anchor lands on (0, 0, 0) and so reads as no-return, as documented.
    CHECK(adjusted(op, {10, 20, 1}) == std::vector<float>{0, 0, 0});
    // One voxel (4.2 m) along the new x axis from the anchor is (4.2, 0, 0).
    const Vec corner = {10 + 4.2 * kCos30, 20 + 4.2 * kSin30, 1};
    scan->scanner = corner;
    AdjustFrame again(frameParams(kX30, kY30, kZ, kAnchor));
    const auto& moved = scanInfoOf(again.open(streamOf(scan), ctx)).scanner;
    CHECK(moved[0] == Approx(4.2));
    CHECK(moved[1] == Approx(0).margin(1e-12));
    CHECK(moved[2] == 0.0);
}

TEST_CASE("adjust_frame anchored at the structure's min corner leaves all of it non-negative",
          "[operators][adjust_frame]") {
    // A 8.4 × 4.2 × 12.6 m box standing rotated by 30° whose min corner (in the new axes) is
    // kAnchor: input points anchor + q0 x + q1 y + q2 z for q inside the box.
    std::vector<float> xyz;
    std::vector<Vec> qs;
    for (double q0 : {0.05, 4.2, 8.4})
        for (double q1 : {0.05, 2.1, 4.2})
            for (double q2 : {0.05, 6.3, 12.6}) {
                qs.push_back({q0, q1, q2});
                for (std::size_t c = 0; c < 3; ++c)
                    xyz.push_back(
                        static_cast<float>(kAnchor[c] + q0 * kX30[c] + q1 * kY30[c] + q2 * kZ[c]));
            }
    AdjustFrame op(frameParams(kX30, kY30, kZ, kAnchor));
    const std::vector<float> out = adjusted(op, xyz);
    for (std::size_t k = 0; k < qs.size(); ++k)
        for (std::size_t c = 0; c < 3; ++c) {
            INFO("point " << k << ", coordinate " << c);
            CHECK(out[3 * k + c] > 0.0f);
            CHECK(out[3 * k + c] == Approx(qs[k][c]).margin(1e-5));
        }
}

TEST_CASE("adjust_frame rejects axes that are not orthonormal, with every measured deviation",
          "[operators][adjust_frame]") {
    CHECK_THROWS_WITH(AdjustFrame(frameParams({1, 0, 0}, {0.012, 1, 0}, kZ, kAnchor)),
                      "parameter 'y_axis': axes are not orthonormal: |x·y| = 0.012, |y·z| = 0, "
                      "|z·x| = 0, ||x|| - 1 = 0, ||y|| - 1 = 7.2e-5, ||z|| - 1 = 0 (tolerance "
                      "1e-6)");
    CHECK_THROWS_WITH(AdjustFrame(frameParams({1.0003, 0, 0}, {0, 1, 0}, {0, 0, 0.9999}, kAnchor)),
                      "parameter 'x_axis': axes are not orthonormal: |x·y| = 0, |y·z| = 0, "
                      "|z·x| = 0, ||x|| - 1 = 0.0003, ||y|| - 1 = 0, ||z|| - 1 = -0.0001 "
                      "(tolerance 1e-6)");
    CHECK_THROWS_WITH(AdjustFrame(frameParams({1, 0, 0}, {0, 1, 0}, {0, 0, 0}, kAnchor)),
                      Catch::StartsWith("parameter 'z_axis': axes are not orthonormal:") &&
                          Catch::Contains("||z|| - 1 = -1 (tolerance 1e-6)"));
    CHECK_THROWS_AS(AdjustFrame(frameParams({1, 0, 0}, {0.012, 1, 0}, kZ, kAnchor)), ParamError);

    // A looser tolerance accepts the measured basis; the seed's "perfectly orthonormal" default
    // does not.
    CHECK_NOTHROW(
        AdjustFrame(frameParams({1.0003, 0, 0}, {0, 1, 0}, {0, 0, 0.9999}, kAnchor, 1e-3)));
}

TEST_CASE("adjust_frame rejects a left-handed basis and says which z would fix it",
          "[operators][adjust_frame]") {
    CHECK_THROWS_WITH(AdjustFrame(frameParams({1, 0, 0}, {0, 1, 0}, {0, 0, -1}, kAnchor)),
                      "parameter 'z_axis': axes form a left-handed basis: x·(y×z) = -1 (must be "
                      "+1: z_axis would be x×y = [0, 0, 1])");
    // Swapping two axes of a right-handed basis flips it.
    CHECK_THROWS_WITH(AdjustFrame(frameParams(kY30, kX30, kZ, kAnchor)),
                      Catch::Contains("left-handed basis: x·(y×z) = -1"));
    CHECK_THROWS_AS(AdjustFrame(frameParams(kY30, kX30, kZ, kAnchor)), ParamError);
}

TEST_CASE("adjust_frame rejects vectors that are not 3 finite numbers and a tolerance out of range",
          "[operators][adjust_frame]") {
    Params shortAxis = frameParams(kX30, kY30, kZ, kAnchor);
    shortAxis.set("x_axis", std::vector<double>{1, 0});
    CHECK_THROWS_WITH(AdjustFrame(shortAxis),
                      "parameter 'x_axis': expected 3 numbers (x, y, z), got 2");
    Params badAnchor = frameParams(kX30, kY30, kZ, kAnchor);
    badAnchor.set("anchor", std::vector<double>{0, std::numeric_limits<double>::infinity(), 0});
    CHECK_THROWS_WITH(AdjustFrame(badAnchor), "parameter 'anchor': every number must be finite");
    CHECK_THROWS_WITH(AdjustFrame(frameParams(kX30, kY30, kZ, kAnchor, 0.5)),
                      "parameter 'tolerance': value 0.5 must be 0..0.001");
}

TEST_CASE("adjust_frame moves the scanner into the new frame and composes the transform",
          "[operators][adjust_frame]") {
    AdjustFrame op(frameParams(kX30, kY30, kZ, kAnchor));
    FakeContext ctx(HoldBuffers::Forbidden);
    auto scan = makeScan(3, 2);
    StreamInfo in = streamOf(scan);
    StreamInfo opened = op.open(in, ctx);
    CHECK(opened.id == in.id);
    CHECK(opened.name == in.name);
    CHECK(opened.expectedChunks == in.expectedChunks);
    CHECK(opened.expectedPoints == in.expectedPoints);
    const ScanInfo& out = scanInfoOf(opened);
    CHECK(out.name == "north_03");
    CHECK(out.width == 3);
    CHECK(out.height == 2);
    // The scanner at anchor + (2, 0, 0) ends at (√3, -1, 0), as the first point above.
    CHECK(out.scanner[0] == Approx(std::sqrt(3.0)));
    CHECK(out.scanner[1] == Approx(-1.0));
    CHECK(out.scanner[2] == 0.0);
    CHECK(out.transform == matrixProduct(op.matrix(), scan->transform));
    CHECK(out.transform[11] == 3.0 - 1.0);
    CHECK(scan->scanner == Vec{12, 20, 1});

    std::vector<float> image = {12, 20, 1, 0, 0, 0, 10, 22, 1, 11, 21, 4, 0, 0, 0, 10, 20, -3};
    Chunk top{4, 0,
              std::make_shared<ImageTile>(scan, 0, 1, 0, 0,
                                          std::vector<float>(image.begin(), image.begin() + 9))};
    Chunk bottom{4, 1,
                 std::make_shared<ImageTile>(scan, 1, 1, 0, 0,
                                             std::vector<float>(image.begin() + 9, image.end()))};
    CollectingEmitter emitted;
    op.process(top, emitted);
    op.process(bottom, emitted);
    op.close(emitted);
    REQUIRE(emitted.emitted.size() == 2);
    const auto& a = dynamic_cast<const ImageTile&>(*emitted.emitted[0]);
    const auto& b = dynamic_cast<const ImageTile&>(*emitted.emitted[1]);
    CHECK(a.scanPtr() == opened.header);
    CHECK(b.scanPtr() == opened.header);
    CHECK(b.firstRow() == 1);
    CHECK(op.workingBytes(top) == a.bytes());
    CHECK(op.workingBytes(bottom) == b.bytes());
    // No-return pixels stay no-return.
    CHECK(a.xyz()[3] == 0.0f);
    CHECK(a.xyz()[4] == 0.0f);
    CHECK(a.xyz()[5] == 0.0f);
    CHECK(a.xyz()[0] == Approx(std::sqrt(3.0)).margin(1e-6));
    CHECK(b.xyz()[8] == -4.0f);
}

TEST_CASE("adjust_frame spec declares unit axes, a zero anchor and a tolerance, all defaulted",
          "[operators][adjust_frame]") {
    const OperatorSpec spec = AdjustFrame::spec();
    CHECK(spec.op == "adjust_frame");
    CHECK(spec.concurrency == Concurrency::Parallel);
    REQUIRE(spec.inputs.size() == 1);
    CHECK(spec.inputs[0].kind == kImageTileKind);
    REQUIRE(spec.outputs.size() == 1);
    CHECK(spec.outputs[0].kind == kImageTileKind);
    REQUIRE(spec.params.size() == 5);
    const std::vector<std::pair<std::string_view, std::vector<double>>> vectors = {
        {"x_axis", {1, 0, 0}}, {"y_axis", {0, 1, 0}}, {"z_axis", {0, 0, 1}}, {"anchor", {0, 0, 0}}};
    Params defaults;
    for (std::size_t k = 0; k < vectors.size(); ++k) {
        CHECK(spec.params[k].name == vectors[k].first);
        CHECK(spec.params[k].type == ParamType::DoubleList);
        REQUIRE(spec.params[k].defaultValue);
        CHECK(std::get<std::vector<double>>(*spec.params[k].defaultValue) == vectors[k].second);
        defaults.set(std::string(spec.params[k].name), *spec.params[k].defaultValue);
    }
    CHECK(spec.params[3].unit == "m");
    CHECK(spec.params[4].name == "tolerance");
    CHECK(spec.params[4].type == ParamType::Double);
    REQUIRE(spec.params[4].defaultValue);
    CHECK(std::get<double>(*spec.params[4].defaultValue) == 1e-6);
    CHECK(spec.params[4].min == 0.0);
    CHECK(spec.params[4].max == 1e-3);
    defaults.set("tolerance", *spec.params[4].defaultValue);
    CHECK(AdjustFrame(defaults).matrix() == kIdentity4);
}
