/// @file
/// @brief `triangulate` (seed §3.4.2, §4.3.3, table 4.2): image-plane quads of a voxel shard,
/// split and kept by the connectivity function, wound to face the scanner.
#include "operators/triangulate.h"

#include "engine/errors.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <limits>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace rf {

namespace {

using Vec3 = std::array<double, 3>;

constexpr std::size_t kAbsent = std::numeric_limits<std::size_t>::max();

Vec3 position(const ShardPoint& p) { return {p.x, p.y, p.z}; }

Vec3 minus(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }

double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

Vec3 cross(const Vec3& a, const Vec3& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

double squaredDistance(const ShardPoint& a, const ShardPoint& b) {
    const Vec3 d = minus(position(a), position(b));
    return dot(d, d);
}

/// Finds column i in one row's points [cursor, end), which are sorted by i. Queries must come in
/// non-decreasing i, so each row is walked once per quad row.
std::size_t findColumn(const std::vector<ShardPoint>& points, std::size_t& cursor,
                       std::size_t end, std::int64_t i) {
    while (cursor < end && points[cursor].i < i) ++cursor;
    return cursor < end && points[cursor].i == i ? cursor : kAbsent;
}

class FaceBuilder {
public:
    FaceBuilder(const VoxelShard& shard, const TriangulateSettings& settings,
                std::vector<std::array<std::uint32_t, 3>>& faces)
        : mPoints(shard.storedPoints()), mScanner(shard.info().scan->scanner),
          mSettings(settings), mRankBase(shard.firstRank() - shard.haloAbovePoints()),
          mFaces(faces) {}

    /// Corners as stored indices, kAbsent when missing: p1, p2, p3, p4.
    void addQuad(const std::array<std::size_t, 4>& q) {
        const auto [p1, p2, p3, p4] = q;
        int present = 0;
        for (std::size_t k : q) present += k != kAbsent ? 1 : 0;
        if (present == 4) {
            if (squaredDistance(mPoints[p1], mPoints[p4]) <=
                squaredDistance(mPoints[p2], mPoints[p3])) {
                addTriangle(p1, p2, p4);
                addTriangle(p1, p4, p3);
            } else {
                addTriangle(p1, p2, p3);
                addTriangle(p2, p4, p3);
            }
        } else if (present == 3) {
            // The quad's cycle p1 → p2 → p4 → p3 with the missing corner skipped keeps every
            // triangle's image-plane winding the same as the full quad's.
            if (p1 == kAbsent) addTriangle(p2, p4, p3);
            else if (p2 == kAbsent) addTriangle(p1, p4, p3);
            else if (p3 == kAbsent) addTriangle(p1, p2, p4);
            else addTriangle(p1, p2, p3);
        }
    }

private:
    void addTriangle(std::size_t a, std::size_t b, std::size_t c) {
        const Vec3 pa = position(mPoints[a]), pb = position(mPoints[b]), pc = position(mPoints[c]);
        if (!connects(pa, pb, mScanner, mSettings) || !connects(pb, pc, mScanner, mSettings) ||
            !connects(pc, pa, mScanner, mSettings))
            return;
        const Vec3 normal = cross(minus(pb, pa), minus(pc, pa));
        const Vec3 centroid = {(pa[0] + pb[0] + pc[0]) / 3, (pa[1] + pb[1] + pc[1]) / 3,
                               (pa[2] + pb[2] + pc[2]) / 3};
        if (dot(normal, minus(mScanner, centroid)) < 0) std::swap(b, c);
        mFaces.push_back({rank(a), rank(b), rank(c)});
    }

    std::uint32_t rank(std::size_t stored) const {
        return static_cast<std::uint32_t>(mRankBase + stored);
    }

    const std::vector<ShardPoint>& mPoints;
    Vec3 mScanner;
    const TriangulateSettings& mSettings;
    std::uint64_t mRankBase;
    std::vector<std::array<std::uint32_t, 3>>& mFaces;
};

double checkedSetting(const Params& params, const char* name) {
    const double value = params.getDouble(name);
    if (!std::isfinite(value) || value < 0)
        throw ParamError(name, "value " + std::to_string(value) + " must be finite and >= 0");
    return value;
}

} // namespace

namespace {

/// The packed normal over 32767, renormalized; (0, 0, 0) when unknown.
Vec3 unpackedNormal(const ShardPoint& p) {
    const Vec3 n = {p.nx / 32767.0, p.ny / 32767.0, p.nz / 32767.0};
    const double length = std::sqrt(dot(n, n));
    if (length == 0) return {0, 0, 0};
    return {n[0] / length, n[1] / length, n[2] / length};
}

} // namespace

std::array<float, 3> vertexNormal(const ShardPoint& p) {
    const Vec3 n = unpackedNormal(p);
    return {static_cast<float>(n[0]), static_cast<float>(n[1]), static_cast<float>(n[2])};
}

float vertexConfidence(const ShardPoint& p, const std::array<double, 3>& scanner,
                       ConfidenceSource source) {
    const double level = unpackIntensity(p.intensity);
    if (source == ConfidenceSource::Intensity) return static_cast<float>(level);
    const Vec3 n = unpackedNormal(p);
    const Vec3 view = minus(scanner, position(p));
    const double range = std::sqrt(dot(view, view));
    if (range == 0) return 0;  // also covers an unknown normal, whose dot product is 0 anyway
    const double cosine = std::clamp(dot(n, view) / range, 0.0, 1.0);
    return static_cast<float>(source == ConfidenceSource::ViewingAngle ? cosine : cosine * level);
}

bool connects(const std::array<double, 3>& a, const std::array<double, 3>& b,
              const std::array<double, 3>& scanner, const TriangulateSettings& settings) {
    const Vec3 ab = minus(a, b), as = minus(a, scanner), bs = minus(b, scanner);
    const double length = std::sqrt(dot(ab, ab));
    if (length <= settings.maxEdgeMeters) return true;
    const double meanRange = (std::sqrt(dot(as, as)) + std::sqrt(dot(bs, bs))) / 2;
    return length <= settings.maxEdgeRatio * meanRange;
}

std::shared_ptr<const MeshPiece> triangulateShard(const VoxelShard& shard,
                                                  const TriangulateSettings& settings) {
    // VoxelShard guarantees points strictly increasing in (j, i) and firstRank >= haloAbove,
    // which the row index and the column walk rely on.
    const std::vector<ShardPoint>& points = shard.storedPoints();

    // rowStart[r] = first stored point on row firstRow + r or later, for the own rows and the
    // one below them; row r is [rowStart[r], rowStart[r + 1]).
    const int rows = shard.rowCount();
    std::vector<std::size_t> rowStart(static_cast<std::size_t>(rows) + 2);
    std::size_t k = 0;
    for (std::size_t r = 0; r < rowStart.size(); ++r) {
        const std::int64_t row = shard.firstRow() + static_cast<std::int64_t>(r);
        while (k < points.size() && points[k].j < row) ++k;
        rowStart[r] = k;
    }
    const std::uint64_t lastRankUsed =
        shard.firstRank() - shard.haloAbovePoints() + rowStart.back();
    if (rowStart.back() > 0 && lastRankUsed - 1 > std::numeric_limits<std::uint32_t>::max())
        throw std::invalid_argument("triangulateShard: vertex rank " +
                                    std::to_string(lastRankUsed - 1) +
                                    " does not fit in a 32-bit face index");

    const std::span<const ShardPoint> own = shard.ownPoints();
    const std::array<double, 3>& scanner = shard.info().scan->scanner;
    std::vector<std::array<float, 3>> vertices, normals;
    std::vector<float> confidence;
    vertices.reserve(own.size());
    normals.reserve(own.size());
    confidence.reserve(own.size());
    for (const ShardPoint& p : own) {
        vertices.push_back({p.x, p.y, p.z});
        normals.push_back(vertexNormal(p));
        confidence.push_back(vertexConfidence(p, scanner, settings.confidence));
    }

    std::vector<std::array<std::uint32_t, 3>> faces;
    faces.reserve(2 * own.size());
    FaceBuilder builder(shard, settings, faces);
    const ScanInfo& scan = *shard.info().scan;
    const bool wraps = scan.wrapsAround();
    const std::int64_t lastColumn = scan.width - 1;
    // A row [begin, end) is sorted by column: its first point is column 0 if any is, its last
    // the last column.
    const auto firstColumnOf = [&](std::size_t begin, std::size_t end) {
        return begin < end && points[begin].i == 0 ? begin : kAbsent;
    };
    const auto lastColumnOf = [&](std::size_t begin, std::size_t end) {
        return begin < end && points[end - 1].i == lastColumn ? end - 1 : kAbsent;
    };
    for (std::size_t r = 0; r < static_cast<std::size_t>(rows); ++r) {
        const std::size_t topEnd = rowStart[r + 1], bottomEnd = rowStart[r + 2];
        std::size_t top = rowStart[r], bottom = rowStart[r + 1];
        // A quad with three corners has one on the top row, so the quads worth visiting are the
        // two that each top point is a corner of, in increasing column.
        std::int64_t visited = std::numeric_limits<std::int64_t>::min();
        for (std::size_t t = rowStart[r]; t < topEnd; ++t) {
            for (std::int64_t c = std::int64_t{points[t].i} - 1; c <= points[t].i; ++c) {
                if (c <= visited) continue;
                visited = c;
                const std::size_t p1 = findColumn(points, top, topEnd, c);
                const std::size_t p3 = findColumn(points, bottom, bottomEnd, c);
                const std::size_t p2 = findColumn(points, top, topEnd, c + 1);
                const std::size_t p4 = findColumn(points, bottom, bottomEnd, c + 1);
                builder.addQuad({p1, p2, p3, p4});
            }
        }
        // The wrap's quad, last column to column 0: the walk above saw its corners only as
        // halves of quads that leave the image.
        if (wraps && rowStart[r] < topEnd) {
            builder.addQuad({lastColumnOf(rowStart[r], topEnd), firstColumnOf(rowStart[r], topEnd),
                             lastColumnOf(rowStart[r + 1], bottomEnd),
                             firstColumnOf(rowStart[r + 1], bottomEnd)});
        }
    }
    return std::make_shared<const MeshPiece>(shard.infoPtr(), shard.firstRank(),
                                             std::move(vertices), std::move(faces),
                                             std::vector<SeamVertex>{}, std::move(normals),
                                             std::move(confidence));
}

namespace {

/// The `confidence` parameter's values.
constexpr std::pair<std::string_view, ConfidenceSource> kConfidenceNames[] = {
    {"angle", ConfidenceSource::ViewingAngle},
    {"intensity", ConfidenceSource::Intensity},
    {"angle_intensity", ConfidenceSource::ViewingAngleIntensity},
};

std::string_view confidenceName(ConfidenceSource source) {
    for (const auto& [name, value] : kConfidenceNames)
        if (value == source) return name;
    return "?";
}

} // namespace

OperatorSpec Triangulate::spec() {
    ParamSpec maxEdge{
        .name = "max_edge",
        .type = ParamType::Double,
        .defaultValue = 0.03,
        .unit = "m",
        .doc = "distance threshold: edges this long or shorter connect (seed table 4.2: 0.03 at "
               "full resolution; after subsample by 2 use 0.06 and 0.0004; the graph sets them)",
        .min = 0.0,
        .max = std::nullopt,
        .choices = {},
    };
    ParamSpec maxEdgeRatio{
        .name = "max_edge_ratio",
        .type = ParamType::Double,
        .defaultValue = 0.0002,
        .unit = "",
        .doc = "scaled distance threshold: edges up to this times their mean range connect (seed "
               "table 4.2: 0.0002; after subsample by 2 use 0.06 and 0.0004; the graph sets them)",
        .min = 0.0,
        .max = std::nullopt,
        .choices = {},
    };
    ParamSpec confidence{
        .name = "confidence",
        .type = ParamType::String,
        .defaultValue = std::string("angle"),
        .unit = "",
        .doc = "each vertex's confidence (write_ply confidence: true writes it): angle = cosine "
               "of the viewing angle; intensity = the point's return intensity (PTX scans); "
               "angle_intensity = their product",
        .min = std::nullopt,
        .max = std::nullopt,
        .choices = {kConfidenceNames[0].first, kConfidenceNames[1].first,
                    kConfidenceNames[2].first},
    };
    return OperatorSpec{
        .op = "triangulate",
        .summary = "mesh each voxel shard in the image plane, connecting only close neighbours",
        .inputs = {{"in", kVoxelShardKind}},
        .outputs = {{"out", kMeshPieceKind}},
        .params = {maxEdge, maxEdgeRatio, confidence},
        .concurrency = Concurrency::Parallel,
    };
}

Triangulate::Triangulate(const Params& params) {
    mSettings.maxEdgeMeters = checkedSetting(params, "max_edge");
    mSettings.maxEdgeRatio = checkedSetting(params, "max_edge_ratio");
    // The graph loader always fills it in; Params built in code may leave it out.
    const std::string source = params.has("confidence") ? params.getString("confidence") : "angle";
    const auto named = std::find_if(std::begin(kConfidenceNames), std::end(kConfidenceNames),
                                    [&](const auto& entry) { return entry.first == source; });
    if (named == std::end(kConfidenceNames))
        throw ParamError("confidence", "must be angle, intensity or angle_intensity, got '" +
                                           source + "'");
    mSettings.confidence = named->second;
}

StreamInfo Triangulate::open(const StreamInfo& in, Context& ctx) {
    (void)ctx;
    if (!dynamic_cast<const VoxelInfo*>(in.header.get()))
        throw RuntimeError("stream '" + in.name + "' carries " +
                           (in.header ? "a '" + std::string(in.header->kind()) + "' header"
                                      : std::string("no header")) +
                           ", but triangulate needs a (scan, voxel) shard (voxel_info) header");
    const auto& info = static_cast<const VoxelInfo&>(*in.header);
    if (mSettings.confidence != ConfidenceSource::ViewingAngle && info.scan &&
        !info.scan->hasIntensity)
        throw RuntimeError("confidence: " + std::string(confidenceName(mSettings.confidence)) +
                           " needs the scan's intensity, but scan '" + info.scan->name +
                           "' carries none (PFM scans have no intensity; read_ptx carries it "
                           "unless intensity: false); use confidence: angle");
    return in;
}

std::size_t Triangulate::workingBytes(const Chunk& in) const {
    const auto& shard = in.as<VoxelShard>();
    const std::size_t own = shard.ownPoints().size();
    return sizeof(MeshPiece) + own * (2 * sizeof(std::array<float, 3>) + sizeof(float)) +
           2 * own * sizeof(std::array<std::uint32_t, 3>) +
           (static_cast<std::size_t>(shard.rowCount()) + 2) * sizeof(std::size_t);
}

void Triangulate::process(const Chunk& in, Emitter& out) {
    auto piece = triangulateShard(in.as<VoxelShard>(), mSettings);
    out.count("faces", piece->faces().size());
    out.emit(std::move(piece));
}

} // namespace rf
