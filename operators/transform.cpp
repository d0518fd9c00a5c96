/// @file
/// @brief `transform` (seed §3.3.4): apply a rigid matrix to every return, in double precision.
#include "operators/transform.h"

#include "engine/errors.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace rf {

namespace {

// Enough to recognise the file, without turning a 120-scan message into a page.
std::string listNames(const std::vector<AlignmentEntry>& entries) {
    constexpr std::size_t kShown = 8;
    std::string names;
    for (std::size_t k = 0; k < entries.size() && k < kShown; ++k)
        names += (k ? ", " : "") + entries[k].name;
    if (entries.size() > kShown)
        names += ", ... (" + std::to_string(entries.size()) + " entries)";
    return names;
}

} // namespace

OperatorSpec Transform::spec() {
    ParamSpec matrix;
    matrix.name = "matrix";
    matrix.type = ParamType::DoubleList;
    matrix.defaultValue = std::vector<double>(kIdentity4.begin(), kIdentity4.end());
    matrix.doc = "4×4 rigid matrix, row-major, applied as p' = M p; stays the identity when aln "
                 "or translations is set";

    ParamSpec aln;
    aln.name = "aln";
    aln.type = ParamType::String;
    aln.defaultValue = std::string();
    aln.unit = "input file";
    aln.doc = "MeshAlign .aln file: each scan gets the matrix of the mesh with its name (file "
              "stem); \"\" = not used";

    ParamSpec translations;
    translations.name = "translations";
    translations.type = ParamType::String;
    translations.defaultValue = std::string();
    translations.unit = "input file";
    translations.doc = "pre-alignment file of '<scan name> <tx> <ty> <tz>' lines (m, relative to "
                       "the sequence's identity scan); \"\" = not used";

    ParamSpec missing;
    missing.name = "missing";
    missing.type = ParamType::String;
    missing.defaultValue = std::string("error");
    missing.doc = "a scan without an entry in the aln or translations file: error, or identity "
                  "(pass it unchanged)";
    missing.choices = {"error", "identity"};

    return OperatorSpec{
        .op = "transform",
        .summary = "apply a rigid 4x4 matrix, given or per scan from a file, to every return",
        .inputs = {{"in", kImageTileKind}},
        .outputs = {{"out", kImageTileKind}},
        .params = {matrix, aln, translations, missing},
        .concurrency = Concurrency::Parallel,
    };
}

Transform::Transform(const Params& params)
    : mMatrix(checkRigid(params.getDoubleList("matrix"), "matrix")) {
    const std::string& aln = params.getString("aln");
    const std::string& translations = params.getString("translations");
    const std::string& missing = params.getString("missing");
    if (missing != "error" && missing != "identity")
        throw ParamError("missing", "must be 'error' or 'identity', got '" + missing + "'");
    if (!aln.empty() && !translations.empty())
        throw ParamError("translations",
                         "aln and translations are both set; the matrices come from one source, "
                         "so give one of them");
    mIsMissingIdentity = missing == "identity";
    if (aln.empty() && translations.empty()) {
        if (mIsMissingIdentity)
            throw ParamError("missing", "'identity' applies to scans missing from an aln or "
                                        "translations file, and neither is set");
        return;
    }

    mSourceParam = aln.empty() ? "translations" : "aln";
    mSourceFile = aln.empty() ? translations : aln;
    if (mMatrix != kIdentity4)
        throw ParamError("matrix", "matrix and " + mSourceParam +
                                       " are both set; the matrices come from one source, so "
                                       "leave matrix at the identity or drop " +
                                       mSourceParam);
    mEntries = aln.empty() ? readTranslations(translations) : readAln(aln);
    for (std::size_t k = 0; k < mEntries.size(); ++k) {
        const AlignmentEntry& entry = mEntries[k];
        const std::string problem = findNonRigidity(entry.matrix, kFileRigidTolerance);
        if (!problem.empty())
            throw InputError::atLine(mSourceFile, entry.matrixLine,
                                     (aln.empty() ? "scan '" : "mesh '") + entry.written + "': " +
                                         problem);
        mEntryOfScan.emplace(entry.name, k);
    }
}

StreamInfo Transform::open(const StreamInfo& in, Context& ctx) {
    (void)ctx;
    const ScanInfo& scan = scanInfoOf(in);
    if (!mSourceFile.empty()) {
        const auto entry = mEntryOfScan.find(scan.name);
        if (entry != mEntryOfScan.end())
            mMatrix = mEntries[entry->second].matrix;
        else if (mIsMissingIdentity)
            mMatrix = kIdentity4;
        else
            throw ParamError(mSourceParam,
                             "scan '" + scan.name + "' has no entry in '" + mSourceFile +
                                 "' (it has " + listNames(mEntries) +
                                 "); add one, or set `missing: identity` to pass scans without "
                                 "an entry unchanged");
    }
    mOutScan = transformedScan(scan, mMatrix);

    StreamInfo out = in;
    out.header = mOutScan;
    return out;
}

std::size_t Transform::workingBytes(const Chunk& in) const {
    return transformTileBytes(in.as<ImageTile>());
}

void Transform::process(const Chunk& in, Emitter& out) {
    out.emit(transformTile(in.as<ImageTile>(), mMatrix, mOutScan));
}

std::string formatDeviation(double value) {
    // "%.3g" pads the exponent to two digits; drop the pad so the tolerance reads "1e-6".
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", value);
    std::string s = buf;
    for (const char* pad : {"e-0", "e+0"})
        if (auto at = s.find(pad); at != std::string::npos) s.erase(at + 2, 1);
    return s;
}

std::string findNonRigidity(const Matrix4& m, double tolerance) {
    if (m[12] != 0 || m[13] != 0 || m[14] != 0 || m[15] != 1)
        return "last row must be exactly 0 0 0 1 (got " + formatDeviation(m[12]) + " " +
               formatDeviation(m[13]) + " " + formatDeviation(m[14]) + " " +
               formatDeviation(m[15]) + ")";

    auto rot = [&m](int r, int c) { return m[static_cast<std::size_t>(4 * r + c)]; };
    double orthoDeviation = 0;
    for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) {
            double dot = rot(0, a) * rot(0, b) + rot(1, a) * rot(1, b) + rot(2, a) * rot(2, b);
            orthoDeviation = std::max(orthoDeviation, std::abs(dot - (a == b ? 1.0 : 0.0)));
        }
    if (orthoDeviation > tolerance)
        return "matrix is not rigid: |R^T R - I| = " + formatDeviation(orthoDeviation) + " (max " +
               formatDeviation(tolerance) + ")";

    const double det = rot(0, 0) * (rot(1, 1) * rot(2, 2) - rot(1, 2) * rot(2, 1)) -
                       rot(0, 1) * (rot(1, 0) * rot(2, 2) - rot(1, 2) * rot(2, 0)) +
                       rot(0, 2) * (rot(1, 0) * rot(2, 1) - rot(1, 1) * rot(2, 0));
    if (std::abs(det - 1.0) > tolerance)
        return "matrix is a reflection, not a rotation: det R = " + formatDeviation(det) +
               " (must be +1 within " + formatDeviation(tolerance) + ")";
    return {};
}

Matrix4 checkRigid(const std::vector<double>& values, const std::string& param) {
    if (values.size() != 16)
        throw ParamError(param, "expected 16 numbers (a 4×4 matrix, row-major), got " +
                                    std::to_string(values.size()));
    Matrix4 m;
    for (std::size_t k = 0; k < 16; ++k) {
        if (!std::isfinite(values[k]))
            throw ParamError(param, "entry " + std::to_string(k) + " (row " +
                                        std::to_string(k / 4) + ", column " +
                                        std::to_string(k % 4) + ") is not finite");
        m[k] = values[k];
    }
    if (const std::string problem = findNonRigidity(m); !problem.empty())
        throw ParamError(param, problem);
    return m;
}

Matrix4 matrixProduct(const Matrix4& a, const Matrix4& b) {
    Matrix4 p{};
    for (std::size_t r = 0; r < 4; ++r)
        for (std::size_t c = 0; c < 4; ++c)
            for (std::size_t k = 0; k < 4; ++k) p[4 * r + c] += a[4 * r + k] * b[4 * k + c];
    return p;
}

std::shared_ptr<ScanInfo> transformedScan(const ScanInfo& scan, const Matrix4& m) {
    auto out = std::make_shared<ScanInfo>(scan);
    for (std::size_t r = 0; r < 3; ++r)
        out->scanner[r] = m[4 * r + 0] * scan.scanner[0] + m[4 * r + 1] * scan.scanner[1] +
                          m[4 * r + 2] * scan.scanner[2] + m[4 * r + 3];
    out->transform = matrixProduct(m, scan.transform);
    return out;
}

std::size_t transformTileBytes(const ImageTile& tile) {
    // Mirrors ImageTile::bytes() of the halo-free tile transformTile() builds.
    return sizeof(ImageTile) + floatsPerPixel(tile.scan()) * sizeof(float) *
                                   static_cast<std::size_t>(tile.width()) *
                                   static_cast<std::size_t>(tile.rowCount());
}

std::shared_ptr<const ImageTile> transformTile(const ImageTile& tile, const Matrix4& m,
                                               std::shared_ptr<const ScanInfo> outScan) {
    if (!outScan || outScan->width != tile.width() || outScan->height != tile.gridRows())
        throw std::invalid_argument("transformTile: outScan differs in size from the tile's scan");

    const std::size_t pixels =
        static_cast<std::size_t>(tile.width()) * static_cast<std::size_t>(tile.rowCount());
    const float* src = tile.row(0);
    std::vector<float> xyz(3 * pixels, 0.0f);
    for (std::size_t k = 0; k < 3 * pixels; k += 3) {
        const float* p = src + k;
        if (!isReturn(p)) continue;
        const double x = p[0], y = p[1], z = p[2];
        for (std::size_t r = 0; r < 3; ++r)
            xyz[k + r] = static_cast<float>(m[4 * r] * x + m[4 * r + 1] * y + m[4 * r + 2] * z +
                                            m[4 * r + 3]);
    }
    // Moving a point does not change how strongly it returned.
    return std::make_shared<const ImageTile>(std::move(outScan), tile.firstRow(), tile.rowCount(),
                                             0, 0, std::move(xyz),
                                             tile.ownIntensityRows(0, tile.rowCount()));
}

} // namespace rf
