#include "operators/mesh/seam_runs_payload.h"

#include "engine/errors.h"

#include <string>

namespace rf {

namespace {

constexpr std::size_t kKeyedVertexWireBytes = sizeof(std::uint64_t) + 3 * sizeof(float);

void writeVertex(ByteWriter& w, const KeyedVertex& v) {
    w.u64(v.key);
    w.raw(v.position.data(), sizeof(v.position));
}

KeyedVertex readVertex(ByteReader& r) {
    KeyedVertex v;
    v.key = r.u64();
    r.raw(v.position.data(), sizeof(v.position));
    return v;
}

/// A count of items of at least `itemBytes` each, checked against the bytes left before anything
/// is allocated, since it comes from untrusted bytes.
std::size_t readCount(ByteReader& r, std::size_t itemBytes, const char* what) {
    const std::uint64_t count = r.u64();
    if (count > r.remaining() / itemBytes)
        throw RuntimeError("malformed seam_runs payload: " + std::to_string(count) + " " + what +
                           " need " + std::to_string(itemBytes) + " bytes each, only " +
                           std::to_string(r.remaining()) + " bytes remain");
    return static_cast<std::size_t>(count);
}

} // namespace

void SeamRunsPayload::serialize(std::vector<std::byte>& out) const {
    ByteWriter w(out);
    w.u32(kSeamRunsFormat);
    w.u32(mRuns.voxel);
    w.u64(mRuns.cappedRuns);
    w.u64(mRuns.runs.size());
    for (const SeamRun& run : mRuns.runs) {
        w.u64(run.from);
        w.u64(run.to);
        w.u32(run.edges);
        w.u32(run.isAmbiguous ? 1 : 0);
        w.u64(run.vertices.size());
        for (const KeyedVertex& v : run.vertices) writeVertex(w, v);
        w.u64(run.outsideNormals.size());
        for (const auto& n : run.outsideNormals) w.raw(n.data(), sizeof(n));
    }
    w.u64(mRuns.rings.size());
    for (const SeamRing& ring : mRuns.rings) {
        w.u64(ring.key);
        w.f64(ring.edgeLengthSum);
        w.u32(ring.edgeCount);
        w.u64(ring.neighbours.size());
        for (const KeyedVertex& v : ring.neighbours) writeVertex(w, v);
    }
}

PayloadPtr SeamRunsPayload::decode(std::span<const std::byte> bytes) {
    ByteReader r(bytes);
    const std::uint32_t format = r.u32();
    if (format != kSeamRunsFormat)
        throw RuntimeError("malformed seam_runs payload: format " + std::to_string(format) +
                           ", this build reads format " + std::to_string(kSeamRunsFormat));
    VoxelSeamRuns runs;
    runs.voxel = r.u32();
    runs.cappedRuns = r.u64();
    runs.runs.resize(readCount(r, 40, "runs"));
    for (SeamRun& run : runs.runs) {
        run.from = r.u64();
        run.to = r.u64();
        run.edges = r.u32();
        run.isAmbiguous = r.u32() != 0;
        run.vertices.resize(readCount(r, kKeyedVertexWireBytes, "run vertices"));
        for (KeyedVertex& v : run.vertices) v = readVertex(r);
        run.outsideNormals.resize(readCount(r, 3 * sizeof(float), "outside normals"));
        for (auto& n : run.outsideNormals) r.raw(n.data(), sizeof(n));
    }
    runs.rings.resize(readCount(r, 28, "rings"));
    for (SeamRing& ring : runs.rings) {
        ring.key = r.u64();
        ring.edgeLengthSum = r.f64();
        ring.edgeCount = r.u32();
        ring.neighbours.resize(readCount(r, kKeyedVertexWireBytes, "ring neighbours"));
        for (KeyedVertex& v : ring.neighbours) v = readVertex(r);
    }
    if (r.remaining() != 0)
        throw RuntimeError("malformed seam_runs payload: " + std::to_string(r.remaining()) +
                           " trailing bytes");
    return std::make_shared<SeamRunsPayload>(std::move(runs));
}

} // namespace rf
