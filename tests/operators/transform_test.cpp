/// @file
/// @brief transform: identity, hand-computed rigid motions, no-return pixels, rigidity checks, the
/// updated scan header, and per-scan matrices from .aln and translation files.
#include "operators/transform.h"

#include "engine/errors.h"
#include "tests/support/image_kit.h"
#include "tests/support/operator_kit.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace {

using namespace rf;
using rf::test::CollectingEmitter;
using rf::test::FakeContext;
using rf::test::HoldBuffers;
using rf::test::rampImage;

// Rotation by 90° about z, then translation by (10, 20, 30): (x, y, z) → (10 − y, 20 + x, 30 + z).
const std::vector<double> kRz90Translate = {0, -1, 0, 10, 1, 0, 0, 20, 0, 0, 1, 30, 0, 0, 0, 1};

std::shared_ptr<const ScanInfo> makeScan(std::int64_t width, std::int64_t height) {
    auto scan = std::make_shared<ScanInfo>();
    scan->name = "ramp";
    scan->width = width;
    scan->height = height;
    scan->scanner = {1, 2, 3};
    scan->transform = {1, 0, 0, 5, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};  // translation (5, 0, 0)
    return scan;
}

// Every declared parameter at its default, as the graph loader hands them over.
Params defaultParams() {
    Params p;
    for (const ParamSpec& spec : Transform::spec().params)
        p.set(std::string(spec.name), *spec.defaultValue);
    return p;
}

Params matrixParams(std::vector<double> values) {
    Params p = defaultParams();
    p.set("matrix", std::move(values));
    return p;
}

Params fileParams(const std::string& param, const std::string& path,
                  const std::string& missing = "error") {
    Params p = defaultParams();
    p.set(param, path);
    p.set("missing", missing);
    return p;
}

StreamInfo streamOf(const std::shared_ptr<const ScanInfo>& scan) {
    StreamInfo info;
    info.id = 3;
    info.name = scan->name;
    info.header = scan;
    info.expectedChunks = 2;
    info.expectedPoints = static_cast<std::uint64_t>(scan->width * scan->height);
    return info;
}

Matrix4 toMatrix(const std::vector<double>& v) {
    Matrix4 m;
    std::copy(v.begin(), v.end(), m.begin());
    return m;
}

} // namespace

TEST_CASE("transform by the identity leaves every byte of a tile equal", "[operators][transform]") {
    auto scan = makeScan(7, 5);
    auto image = rampImage(7, 5);
    auto out = transformTile(ImageTile(scan, 0, 5, 0, 0, image), kIdentity4, scan);
    REQUIRE(out->xyz().size() == image.size());
    CHECK(std::memcmp(out->xyz().data(), image.data(), image.size() * sizeof(float)) == 0);
}

TEST_CASE("transform maps returns by a rotation and translation as computed by hand",
          "[operators][transform]") {
    auto scan = makeScan(2, 1);
    ImageTile tile(scan, 0, 1, 0, 0, {1, 2, 3, -4.5f, 0.25f, 7});
    auto out = transformTile(tile, toMatrix(kRz90Translate), scan);
    CHECK(out->xyz() == std::vector<float>{8, 21, 33, 9.75f, 15.5f, 37});

    // Rotation by 30° about x: (x, y, z) → (x, c y − s z, s y + c z), then translation (0, 0, 1).
    const double c = std::sqrt(3.0) / 2, s = 0.5;
    Matrix4 rx30 = {1, 0, 0, 0, 0, c, -s, 0, 0, s, c, 1, 0, 0, 0, 1};
    ImageTile one(makeScan(1, 1), 0, 1, 0, 0, {2, 4, 6});
    auto rotated = transformTile(one, rx30, one.scanPtr());
    CHECK(rotated->xyz()[0] == 2.0f);
    CHECK(rotated->xyz()[1] == static_cast<float>(2 * std::sqrt(3.0) - 3));
    CHECK(rotated->xyz()[2] == static_cast<float>(2 + 3 * std::sqrt(3.0) + 1));
}

TEST_CASE("transform computes in double, so large coordinates that cancel keep their precision",
          "[operators][transform]") {
    // Rz(0.01) applied to (2^24, 2^24) and a translation that cancels the result down to 0.3:
    // in float, c·x and s·y would each be rounded to whole metres first.
    const double c = std::cos(0.01), s = std::sin(0.01), big = 16777216.0;
    Matrix4 m = {c, -s, 0, -(c - s) * big + 0.3, s, c, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    ImageTile tile(makeScan(1, 1), 0, 1, 0, 0, {16777216.0f, 16777216.0f, 1});
    auto out = transformTile(tile, m, tile.scanPtr());
    CHECK(out->xyz()[0] == Approx(0.3).margin(1e-6));
    CHECK(out->xyz()[1] == static_cast<float>((s + c) * big));
    CHECK(out->xyz()[2] == 1.0f);
}

TEST_CASE("transform leaves no-return pixels at (0, 0, 0) while moving returns",
          "[operators][transform]") {
    auto scan = makeScan(7, 5);
    auto image = rampImage(7, 5);
    auto out = transformTile(ImageTile(scan, 0, 5, 0, 0, image), toMatrix(kRz90Translate), scan);
    int noReturns = 0;
    for (std::size_t k = 0; k < image.size(); k += 3) {
        const float* before = image.data() + k;
        const float* after = out->xyz().data() + k;
        if (!isReturn(before)) {
            ++noReturns;
            CHECK(after[0] == 0.0f);
            CHECK(after[1] == 0.0f);
            CHECK(after[2] == 0.0f);
        } else {
            CHECK(after[0] == 10 - before[1]);
            CHECK(after[1] == 20 + before[0]);
            CHECK(after[2] == 30 + before[2]);
        }
    }
    CHECK(noReturns == 7);
}

TEST_CASE("a return mapped exactly onto the origin stays there", "[operators][transform]") {
    Matrix4 toOrigin = {1, 0, 0, -1, 0, 1, 0, -2, 0, 0, 1, -3, 0, 0, 0, 1};
    ImageTile tile(makeScan(1, 1), 0, 1, 0, 0, {1, 2, 3});
    CHECK(transformTile(tile, toOrigin, tile.scanPtr())->xyz() == std::vector<float>{0, 0, 0});
}

TEST_CASE("transform ignores its input's halo rows", "[operators][transform]") {
    auto scan = makeScan(2, 3);
    std::vector<float> junk(6, -9.0f), own = {1, 2, 3, 0, 0, 0};
    std::vector<float> stored = junk;
    stored.insert(stored.end(), own.begin(), own.end());
    stored.insert(stored.end(), junk.begin(), junk.end());
    ImageTile tile(scan, 1, 1, 1, 1, stored);
    auto out = transformTile(tile, toMatrix(kRz90Translate), scan);
    CHECK(out->firstRow() == 1);
    CHECK(out->rowCount() == 1);
    CHECK(out->haloAbove() == 0);
    CHECK(out->haloBelow() == 0);
    CHECK(out->xyz() == std::vector<float>{8, 21, 33, 0, 0, 0});
}

TEST_CASE("transform rejects a non-rigid matrix, naming the measured deviation",
          "[operators][transform]") {
    std::vector<double> stretched = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1.1, 0, 0, 0, 0, 1};
    CHECK_THROWS_WITH(Transform(matrixParams(stretched)),
                      "parameter 'matrix': matrix is not rigid: |R^T R - I| = 0.21 (max 1e-6)");
    std::vector<double> sheared = {1, 0.03, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    CHECK_THROWS_WITH(Transform(matrixParams(sheared)),
                      Catch::Contains("|R^T R - I| = 0.03 (max 1e-6)"));
}

TEST_CASE("transform rejects a reflection, a wrong last row, a wrong count and non-finite entries",
          "[operators][transform]") {
    std::vector<double> mirrored = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1};
    CHECK_THROWS_WITH(Transform(matrixParams(mirrored)),
                      Catch::Contains("det R = -1 (must be +1 within 1e-6)"));

    std::vector<double> projective = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0.5, 1};
    CHECK_THROWS_WITH(Transform(matrixParams(projective)),
                      "parameter 'matrix': last row must be exactly 0 0 0 1 (got 0 0 0.5 1)");

    std::vector<double> short15(kIdentity4.begin(), kIdentity4.end() - 1);
    CHECK_THROWS_WITH(Transform(matrixParams(short15)),
                      "parameter 'matrix': expected 16 numbers (a 4×4 matrix, row-major), got 15");

    std::vector<double> withNan(kIdentity4.begin(), kIdentity4.end());
    withNan[7] = std::numeric_limits<double>::quiet_NaN();
    CHECK_THROWS_WITH(Transform(matrixParams(withNan)),
                      "parameter 'matrix': entry 7 (row 1, column 3) is not finite");
    CHECK_THROWS_AS(Transform(matrixParams(withNan)), ParamError);
}

TEST_CASE("transform accepts a rotation whose entries are rounded to a few digits",
          "[operators][transform]") {
    // cos 30° and sin 30° to 9 digits, as a text file would carry them: off by < 1e-9.
    std::vector<double> rounded = {0.866025404, -0.5, 0, 1, 0.5, 0.866025404, 0, 2, 0, 0, 1, 3,
                                   0, 0, 0, 1};
    Transform op(matrixParams(rounded));
    CHECK(op.matrix()[0] == 0.866025404);
    CHECK(op.matrix()[3] == 1.0);
}

TEST_CASE("transform open moves the scanner and composes the matrix after the old transform",
          "[operators][transform]") {
    Transform op(matrixParams(kRz90Translate));
    FakeContext ctx(HoldBuffers::Forbidden);
    auto scan = makeScan(7, 5);
    StreamInfo in = streamOf(scan);
    StreamInfo opened = op.open(in, ctx);

    CHECK(opened.id == in.id);
    CHECK(opened.name == in.name);
    CHECK(opened.expectedChunks == in.expectedChunks);
    CHECK(opened.expectedPoints == in.expectedPoints);
    CHECK(opened.header != in.header);
    const ScanInfo& out = scanInfoOf(opened);
    CHECK(out.name == "ramp");
    CHECK(out.width == 7);
    CHECK(out.height == 5);
    CHECK(out.scanner == std::array<double, 3>{8, 21, 33});
    // M · T with T = translate(5, 0, 0): rotation of M, translation M·(5, 0, 0) = (10, 25, 30).
    // (T · M would translate by (15, 20, 30).)
    CHECK(out.transform == Matrix4{0, -1, 0, 10, 1, 0, 0, 25, 0, 0, 1, 30, 0, 0, 0, 1});
    CHECK(scan->scanner == std::array<double, 3>{1, 2, 3});
}

TEST_CASE("transform output tiles point to the new scan header", "[operators][transform]") {
    Transform op(matrixParams(kRz90Translate));
    FakeContext ctx(HoldBuffers::Forbidden);
    auto scan = makeScan(7, 5);
    StreamInfo opened = op.open(streamOf(scan), ctx);
    auto image = rampImage(7, 5);
    CollectingEmitter out;
    std::vector<float> first(image.begin(), image.begin() + 3 * 7 * 3);
    std::vector<float> rest(image.begin() + 3 * 7 * 3, image.end());
    Chunk a{3, 0, std::make_shared<ImageTile>(scan, 0, 3, 0, 0, first)};
    Chunk b{3, 1, std::make_shared<ImageTile>(scan, 3, 2, 0, 0, rest)};
    op.process(a, out);
    op.process(b, out);
    op.close(out);

    REQUIRE(out.emitted.size() == 2);
    const auto& ta = dynamic_cast<const ImageTile&>(*out.emitted[0]);
    const auto& tb = dynamic_cast<const ImageTile&>(*out.emitted[1]);
    CHECK(ta.scanPtr() == opened.header);
    CHECK(tb.scanPtr() == opened.header);
    CHECK(ta.firstRow() == 0);
    CHECK(tb.firstRow() == 3);
    CHECK(op.workingBytes(a) == ta.bytes());
    CHECK(op.workingBytes(b) == tb.bytes());

    auto whole = transformTile(ImageTile(scan, 0, 5, 0, 0, image), op.matrix(), scan);
    std::vector<float> joined = ta.xyz();
    joined.insert(joined.end(), tb.xyz().begin(), tb.xyz().end());
    CHECK(joined == whole->xyz());
}

TEST_CASE("transform kernel rejects an output scan of another size", "[operators][transform]") {
    auto scan = makeScan(7, 5);
    ImageTile tile(scan, 0, 5, 0, 0, rampImage(7, 5));
    CHECK_THROWS_AS(transformTile(tile, kIdentity4, makeScan(7, 6)), std::invalid_argument);
    CHECK_THROWS_AS(transformTile(tile, kIdentity4, nullptr), std::invalid_argument);
}

TEST_CASE("transform spec declares a 16-number matrix defaulting to the identity",
          "[operators][transform]") {
    OperatorSpec spec = Transform::spec();
    CHECK(spec.op == "transform");
    CHECK(spec.concurrency == Concurrency::Parallel);
    REQUIRE(spec.inputs.size() == 1);
    CHECK(spec.inputs[0].kind == kImageTileKind);
    REQUIRE(spec.outputs.size() == 1);
    CHECK(spec.outputs[0].kind == kImageTileKind);
    REQUIRE(spec.params.size() == 4);
    CHECK(spec.params[0].name == "matrix");
    CHECK(spec.params[0].type == ParamType::DoubleList);
    REQUIRE(spec.params[0].defaultValue);
    const auto& identity = std::get<std::vector<double>>(*spec.params[0].defaultValue);
    CHECK(identity == std::vector<double>(kIdentity4.begin(), kIdentity4.end()));
    CHECK_NOTHROW(Transform(matrixParams(identity)));
}

TEST_CASE("transform spec declares aln and translations files, off by default, and a missing "
          "policy",
          "[operators][transform]") {
    OperatorSpec spec = Transform::spec();
    REQUIRE(spec.params.size() == 4);
    for (std::size_t k : {1, 2}) {
        CHECK(spec.params[k].type == ParamType::String);
        REQUIRE(spec.params[k].defaultValue);
        CHECK(std::get<std::string>(*spec.params[k].defaultValue).empty());
    }
    CHECK(spec.params[1].name == "aln");
    CHECK(spec.params[2].name == "translations");
    CHECK(spec.params[3].name == "missing");
    CHECK(spec.params[3].type == ParamType::String);
    REQUIRE(spec.params[3].defaultValue);
    CHECK(std::get<std::string>(*spec.params[3].defaultValue) == "error");
    CHECK(spec.params[3].choices == std::vector<std::string_view>{"error", "identity"});
}

namespace {

// Three meshes: scan_a the identity, scan_b kRz90Translate, scan_c a translation by (0.5, 0, -2).
const std::string kAln = "3\n"
                         "scans/scan_a.ply\n#\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n"
                         "scans/scan_b.pfm\n#\n0 -1 0 10\n1 0 0 20\n0 0 1 30\n0 0 0 1\n"
                         "scan_c.ply\n#\n1 0 0 0.5\n0 1 0 0\n0 0 1 -2\n0 0 0 1\n"
                         "0\n";

struct AlignmentFile {
    rf::test::TempDir dir{"transform"};
    std::string path;
    AlignmentFile(const std::string& name, const std::string& text)
        : path((dir / name).string()) {
        rf::test::writeFileBytes(path, text);
    }
};

std::shared_ptr<const ScanInfo> namedScan(const std::string& name) {
    auto scan = std::make_shared<ScanInfo>(*makeScan(2, 1));
    scan->name = name;
    return scan;
}

// The one tile a 2×1 scan {(1, 2, 3), no return} becomes.
std::vector<float> transformedPixels(Transform& op, const std::shared_ptr<const ScanInfo>& scan) {
    FakeContext ctx(HoldBuffers::Forbidden);
    op.open(streamOf(scan), ctx);
    CollectingEmitter out;
    op.process(Chunk{3, 0, std::make_shared<ImageTile>(scan, 0, 1, 0, 0,
                                                       std::vector<float>{1, 2, 3, 0, 0, 0})},
               out);
    REQUIRE(out.emitted.size() == 1);
    return dynamic_cast<const ImageTile&>(*out.emitted[0]).xyz();
}

} // namespace

TEST_CASE("transform with an .aln file applies to each scan the matrix of the mesh of its name",
          "[operators][transform]") {
    AlignmentFile aln("scans.aln", kAln);
    const std::vector<std::pair<std::string, Matrix4>> expected = {
        {"scan_a", kIdentity4},
        {"scan_b", toMatrix(kRz90Translate)},
        {"scan_c", Matrix4{1, 0, 0, 0.5, 0, 1, 0, 0, 0, 0, 1, -2, 0, 0, 0, 1}},
    };
    for (const auto& [name, matrix] : expected) {
        INFO("scan " << name);
        Transform op(fileParams("aln", aln.path));
        FakeContext ctx(HoldBuffers::Forbidden);
        auto scan = namedScan(name);
        StreamInfo opened = op.open(streamOf(scan), ctx);
        CHECK(op.matrix() == matrix);
        CHECK(scanInfoOf(opened).transform == matrixProduct(matrix, scan->transform));
    }
    Transform op(fileParams("aln", aln.path));
    CHECK(transformedPixels(op, namedScan("scan_b")) == std::vector<float>{8, 21, 33, 0, 0, 0});
    Transform opC(fileParams("aln", aln.path));
    CHECK(transformedPixels(opC, namedScan("scan_c")) ==
          std::vector<float>{1.5f, 2, 1, 0, 0, 0});
}

TEST_CASE("transform rejects a scan missing from the .aln file, naming the scan and the file",
          "[operators][transform]") {
    AlignmentFile aln("scans.aln", kAln);
    Transform op(fileParams("aln", aln.path));
    FakeContext ctx(HoldBuffers::Forbidden);
    StreamInfo in = streamOf(namedScan("scan_z"));
    CHECK_THROWS_WITH(op.open(in, ctx),
                      "parameter 'aln': scan 'scan_z' has no entry in '" + aln.path +
                          "' (it has scan_a, scan_b, scan_c); add one, or set `missing: "
                          "identity` to pass scans without an entry unchanged");
    CHECK_THROWS_AS(op.open(in, ctx), ParamError);
}

TEST_CASE("transform with missing: identity passes a scan without an entry unchanged",
          "[operators][transform]") {
    AlignmentFile aln("scans.aln", kAln);
    Transform op(fileParams("aln", aln.path, "identity"));
    FakeContext ctx(HoldBuffers::Forbidden);
    auto scan = makeScan(7, 5);  // named "ramp", which the file does not list
    StreamInfo opened = op.open(streamOf(scan), ctx);
    CHECK(op.matrix() == kIdentity4);
    CHECK(scanInfoOf(opened).scanner == scan->scanner);
    CHECK(scanInfoOf(opened).transform == scan->transform);

    auto image = rampImage(7, 5);
    CollectingEmitter out;
    op.process(Chunk{3, 0, std::make_shared<ImageTile>(scan, 0, 5, 0, 0, image)}, out);
    REQUIRE(out.emitted.size() == 1);
    const auto& tile = dynamic_cast<const ImageTile&>(*out.emitted[0]);
    REQUIRE(tile.xyz().size() == image.size());
    CHECK(std::memcmp(tile.xyz().data(), image.data(), image.size() * sizeof(float)) == 0);

    // A scan the file lists still gets its matrix.
    Transform listed(fileParams("aln", aln.path, "identity"));
    listed.open(streamOf(namedScan("scan_b")), ctx);
    CHECK(listed.matrix() == toMatrix(kRz90Translate));
}

TEST_CASE("transform takes matrices from one source only", "[operators][transform]") {
    AlignmentFile aln("scans.aln", kAln);
    AlignmentFile translations("north.txt", "scan_a 1 2 3\n");
    Params both = fileParams("aln", aln.path);
    both.set("matrix", kRz90Translate);
    CHECK_THROWS_WITH(Transform(both),
                      "parameter 'matrix': matrix and aln are both set; the matrices come from one "
                      "source, so leave matrix at the identity or drop aln");
    CHECK_THROWS_AS(Transform(both), ParamError);

    Params matrixAndTranslations = fileParams("translations", translations.path);
    matrixAndTranslations.set("matrix", kRz90Translate);
    CHECK_THROWS_WITH(
        Transform(matrixAndTranslations),
        Catch::StartsWith("parameter 'matrix': matrix and translations are both set"));

    Params twoFiles = fileParams("aln", aln.path);
    twoFiles.set("translations", translations.path);
    CHECK_THROWS_WITH(Transform(twoFiles), "parameter 'translations': aln and translations are "
                                           "both set; the matrices come from one source, so give "
                                           "one of them");

    // An identity written in the graph is the default, so it does not conflict.
    Params identity = fileParams("aln", aln.path);
    identity.set("matrix", std::vector<double>(kIdentity4.begin(), kIdentity4.end()));
    CHECK_NOTHROW(Transform(identity));

    Params orphan = defaultParams();
    orphan.set("missing", std::string("identity"));
    CHECK_THROWS_WITH(Transform(orphan), "parameter 'missing': 'identity' applies to scans missing "
                                         "from an aln or translations file, and neither is set");
    Params unknown = defaultParams();
    unknown.set("missing", std::string("skip"));
    CHECK_THROWS_WITH(Transform(unknown),
                      "parameter 'missing': must be 'error' or 'identity', got 'skip'");
}

TEST_CASE("transform with a translation file moves each scan by its translation",
          "[operators][transform]") {
    AlignmentFile file("north.txt", "# north sequence\nscan_a 0 0 0\nscan_b 4.25 -0.5 0\n");
    Transform op(fileParams("translations", file.path));
    FakeContext ctx(HoldBuffers::Forbidden);
    auto scan = namedScan("scan_b");
    StreamInfo opened = op.open(streamOf(scan), ctx);
    CHECK(op.matrix() == Matrix4{1, 0, 0, 4.25, 0, 1, 0, -0.5, 0, 0, 1, 0, 0, 0, 0, 1});
    CHECK(scanInfoOf(opened).scanner == std::array<double, 3>{5.25, 1.5, 3});
    Transform again(fileParams("translations", file.path));
    CHECK(transformedPixels(again, scan) == std::vector<float>{5.25f, 1.5f, 3, 0, 0, 0});

    Transform missing(fileParams("translations", file.path));
    CHECK_THROWS_WITH(missing.open(streamOf(namedScan("scan_q")), ctx),
                      Catch::StartsWith("parameter 'translations': scan 'scan_q' has no entry in "
                                        "'" + file.path + "' (it has scan_a, scan_b);"));
}

TEST_CASE("transform lists at most eight names of a large file when a scan is missing",
          "[operators][transform]") {
    std::string text;
    for (int k = 0; k < 10; ++k) text += "s" + std::to_string(k) + " 0 0 0\n";
    AlignmentFile file("many.txt", text);
    Transform op(fileParams("translations", file.path));
    FakeContext ctx(HoldBuffers::Forbidden);
    CHECK_THROWS_WITH(
        op.open(streamOf(namedScan("other")), ctx),
        Catch::Contains("(it has s0, s1, s2, s3, s4, s5, s6, s7, ... (10 entries));"));
}

TEST_CASE("transform reads its alignment file when constructed, so a bad one fails at load",
          "[operators][transform]") {
    AlignmentFile broken("broken.aln", "1\nscan_a.ply\n#\n1 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n0\n");
    CHECK_THROWS_WITH(Transform(fileParams("aln", broken.path)),
                      broken.path + ":4: mesh 'scan_a.ply': matrix row 1: expected 4 numbers, got "
                                    "3: '1 0 0'");
    CHECK_THROWS_AS(Transform(fileParams("aln", broken.path)), InputError);

    AlignmentFile rotating("north.txt", "scan_a 0 0 0\nscan_b 1 0 0 0 1 0 0 0 1 4 5 6\n");
    CHECK_THROWS_WITH(
        Transform(fileParams("translations", rotating.path)),
        Catch::StartsWith(rotating.path + ":2: expected '<scan name> <tx> <ty> <tz>'"));

    const std::string absent = (broken.dir / "absent.aln").string();
    CHECK_THROWS_WITH(Transform(fileParams("aln", absent)),
                      absent + ": offset 0: cannot open: No such file or directory");
}

TEST_CASE("transform rejects a non-rigid .aln matrix at the line of its first row",
          "[operators][transform]") {
    AlignmentFile stretched(
        "stretched.aln",
        "2\nscan_a.ply\n#\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n"
        "scans/scan_b.pfm\n#\n1 0 0 0\n0 1 0 0\n0 0 1.1 0\n0 0 0 1\n0\n");
    CHECK_THROWS_WITH(Transform(fileParams("aln", stretched.path)),
                      stretched.path + ":10: mesh 'scans/scan_b.pfm': matrix is not rigid: "
                                       "|R^T R - I| = 0.21 (max 1e-5)");
    CHECK_THROWS_AS(Transform(fileParams("aln", stretched.path)), InputError);

    AlignmentFile projective("projective.aln",
                             "1\nscan_a.ply\n#\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0.5 1\n0\n");
    CHECK_THROWS_WITH(Transform(fileParams("aln", projective.path)),
                      projective.path + ":4: mesh 'scan_a.ply': last row must be exactly 0 0 0 1 "
                                        "(got 0 0 0.5 1)");

    AlignmentFile mirrored("mirrored.aln",
                           "1\nscan_a.ply\n#\n1 0 0 0\n0 1 0 0\n0 0 -1 0\n0 0 0 1\n0\n");
    CHECK_THROWS_WITH(Transform(fileParams("aln", mirrored.path)),
                      Catch::Contains(":4: mesh 'scan_a.ply': matrix is a reflection"));
}

TEST_CASE("transform accepts .aln rotations rounded to MeshLab's six decimals",
          "[operators][transform]") {
    // A rotation (Euler angles 0.77, -0.58, 1.47) printed with "%lf": |R^T R - I| = 1.59e-6.
    const std::vector<double> rounded = {0.084170, -0.752655, 0.653012, 1.5, 0.832217, -0.307322,
                                         -0.461484, 2.5, 0.548024, 0.582291, 0.600505, 3.5,
                                         0, 0, 0, 1};
    CHECK_THROWS_WITH(Transform(matrixParams(rounded)), Catch::Contains("= 1.59e-6 (max 1e-6)"));

    std::string text = "1\nscan_a.ply\n#\n";
    for (std::size_t r = 0; r < 4; ++r) {
        char row[128];
        std::snprintf(row, sizeof row, "%lf %lf %lf %lf \n", rounded[4 * r], rounded[4 * r + 1],
                      rounded[4 * r + 2], rounded[4 * r + 3]);
        text += row;
    }
    AlignmentFile aln("meshlab.aln", text + "0\n");
    Transform op(fileParams("aln", aln.path));
    FakeContext ctx(HoldBuffers::Forbidden);
    op.open(streamOf(namedScan("scan_a")), ctx);
    CHECK(op.matrix() == toMatrix(rounded));
}

TEST_CASE("transform moves points and keeps each pixel's intensity unchanged",
          "[operators][transform][intensity]") {
    auto withLevels = std::make_shared<ScanInfo>(*makeScan(2, 3));
    withLevels->hasIntensity = true;
    const std::shared_ptr<const ScanInfo> scan = withLevels;
    // Rows 0..2 stored, own rows 1..1: the halo rows' intensity is not carried.
    const ImageTile tile(scan, 1, 1, 1, 1, {1, 2, 3, 0, 0, 0, 4, 5, 6, 7, 8, 9, 1, 1, 1, 2, 2, 2},
                         {0.1f, 0.0f, 0.3f, 0.4f, 0.5f, 0.6f});
    const auto out = transformTile(tile, toMatrix(kRz90Translate), scan);
    CHECK(out->intensity() == std::vector<float>{0.3f, 0.4f});
    CHECK(out->bytes() == transformTileBytes(tile));
    CHECK(out->xyz() == transformTile(ImageTile(makeScan(2, 3), 1, 1, 0, 0, {4, 5, 6, 7, 8, 9}),
                                      toMatrix(kRz90Translate), makeScan(2, 3))
                            ->xyz());
}
