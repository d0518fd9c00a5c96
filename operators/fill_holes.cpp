/// @file
/// @brief fill_holes (seed §3.6.2, §4.5.2): inner holes filled per voxel while the pieces are
/// held, then the crossing holes joined from every voxel's seam runs and each voxel sent.
#include "operators/fill_holes.h"

#include "engine/errors.h"
#include "engine/params.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/mesh/seam_holes.h"
#include "operators/mesh/seam_runs_payload.h"
#include "operators/voxels/merged_voxel_header.h"
#include "operators/voxels/voxel_shard.h"

#include <algorithm>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace rf {

struct FillHoles::VoxelRecord {
    std::shared_ptr<const VoxelInfo> info;
    std::uint32_t pieces = 0;       ///< the voxel's own pieces in mHeld
    bool hasInnerPatch = false;     ///< then one more: its inner holes' patches
    std::uint64_t vertices = 0;     ///< the voxel's vertices, with the inner patches'
};

/// What close() decided, per voxel ordinal.
struct FillHoles::Sending {
    std::vector<SeamPatch> patches;
    std::vector<std::vector<std::size_t>> owned;   ///< the patches each voxel takes
    std::vector<std::vector<std::uint32_t>> marks; ///< ranks other voxels' patches use, sorted
};

namespace {

constexpr std::uint32_t kUnknownRank = 0xffffffffu;

constexpr std::string_view kPerScanHint =
    "takes merge output, whose seam vertices it keeps, not per-scan meshes";

const VoxelInfo& mergedInfoOf(const PayloadPtr& header, const std::string& what) {
    return requireMergedVoxel(header, what, "fill_holes", kPerScanHint);
}

} // namespace

OperatorSpec FillHoles::spec() {
    OperatorSpec spec;
    spec.op = "fill_holes";
    spec.summary = "patch the merged model's small holes, also those crossing voxel faces, with "
                   "faired surfaces that follow the mesh around them; each voxel's mesh on a "
                   "sub-stream of its own";
    spec.inputs = {{"mesh", kMeshPieceKind}};
    spec.outputs = {{"mesh", kMeshPieceKind}};
    spec.params = {
        paramSpec("max_edges", ParamType::Int, std::int64_t{200}, "",
                  "fill boundary loops of at most this many edges; longer ones are the scanned "
                  "surface's border",
                  3, 100000),
        paramSpec("max_diameter", ParamType::Double, 0.5, "m",
                  "fill only loops whose bounding-box diagonal is at most this", 1e-6, 1e6),
        paramSpec("refine", ParamType::Bool, true, "",
                  "add vertices inside a patch until its triangles are as large as the edges "
                  "around the hole"),
        paramSpec("fair", ParamType::Bool, true, "",
                  "move the added vertices onto a smooth surface that continues the curvature "
                  "around the hole (needs refine)"),
    };
    // Serial: a crossing hole needs every voxel it reaches, and sub-streams are made in order.
    spec.concurrency = Concurrency::Serial;
    spec.gather = Gather::All;
    spec.makesSubstreams = true;
    return spec;
}

FillHoles::FillHoles(const Params& params) {
    mSettings.maxEdges = static_cast<std::size_t>(params.getInt("max_edges"));
    mSettings.maxDiameter = params.getDouble("max_diameter");
    mSettings.refine = params.getBool("refine");
    mSettings.fair = params.getBool("fair");
    if (mSettings.fair && !mSettings.refine)
        throw ParamError("fair", "needs refine: true (a patch without inner vertices has "
                                 "nothing to fair); set fair: false or refine: true");
}

FillHoles::~FillHoles() = default;

StreamInfo FillHoles::open(const StreamInfo& in, Context& ctx) {
    if (mHeld) throw std::logic_error("fill_holes: open() called twice on one instance");
    requireMergedVoxels(in, "fill_holes", kPerScanHint);
    mHeld = ctx.makeHoldBuffer();
    mRunsHeld = ctx.makeHoldBuffer();
    StreamInfo info = in;
    info.memberNames.clear();
    info.memberHeaders.clear();
    return info;
}

bool FillHoles::startsVoxel(const Chunk& in) const {
    const auto& piece = in.as<MeshPiece>();
    return !mIsInVoxel || piece.info().voxel != mVoxels.back().info->voxel ||
           (piece.firstVertex() == 0 && mVertices > 0);
}

std::size_t FillHoles::runBytesCap() const {
    return std::clamp(static_cast<std::size_t>(mFaces) * kRunBytesPerFace, kMinRunBytes,
                      kMaxRunBytesPerVoxel);
}

std::size_t FillHoles::finishBytes() const {
    return static_cast<std::size_t>(mVertices * kMeshBytesPerVertex + mFaces * kMeshBytesPerFace) +
           kPatchBytes + runBytesCap() + 2 * static_cast<std::size_t>(mMostPieceBytes);
}

std::size_t FillHoles::workingBytes(const Chunk& in) const {
    // The piece goes into the hold buffer, which accounts for it; ending the voxel before it
    // builds that voxel's mesh.
    return kVoxelEntryBytes + (mIsInVoxel && startsVoxel(in) ? finishBytes() : 0);
}

std::size_t FillHoles::closeWorkingBytes() const {
    // The last voxel's end, every voxel's runs with the join's tables (about as large again),
    // the kept patches (at most the runs' bytes and kPatchBytes, see close()), one patch being
    // made, and one voxel's piece being re-sent with its marks.
    return (mIsInVoxel ? finishBytes() : 0) +
           3 * (static_cast<std::size_t>(mRunBytes) + (mIsInVoxel ? runBytesCap() : 0)) +
           2 * kPatchBytes + 2 * static_cast<std::size_t>(mMostPieceBytes) +
           (mVoxels.size() + 1) * kVoxelEntryBytes;
}

std::size_t FillHoles::heldBytesBound(const StreamInfo& in) const {
    // Every expected point a vertex with two faces and a seam key, plus the runs at their cap.
    const auto vertices = static_cast<std::size_t>(in.expectedPoints);
    const std::size_t voxels = std::max<std::size_t>(in.memberHeaders.size(), 1);
    const std::size_t perVertex = sizeof(std::array<float, 3>) +
                                  2 * sizeof(std::array<std::uint32_t, 3>) + sizeof(SeamVertex);
    return vertices * perVertex + voxels * kVoxelEntryBytes;
}

void FillHoles::process(const Chunk& in, Emitter& out) {
    (void)out;
    if (!mHeld) throw std::logic_error("fill_holes: process() before open()");
    const auto& piece = in.as<MeshPiece>();
    mergedInfoOf(piece.infoPtr(), "piece " + std::to_string(in.seq));
    if (startsVoxel(in)) {
        if (mIsInVoxel) finishVoxel();
        const VoxelKey voxel = piece.info().voxel;
        if (!mVoxelsSeen.insert(voxel).second)
            throw RuntimeError("fill_holes: piece " + std::to_string(in.seq) + " starts " +
                               voxel.name() + " again, after it was read; each voxel must come "
                               "from one merge stream, once");
        mVoxels.push_back({piece.infoPtr(), 0, false, 0});
        mIsInVoxel = true;
        mVertices = mFaces = 0;
    }
    if (piece.firstVertex() != mVertices)
        throw RuntimeError("fill_holes: " + piece.info().voxel.name() + ": a mesh piece starts "
                           "at vertex " + std::to_string(piece.firstVertex()) + " but the voxel "
                           "has sent " + std::to_string(mVertices) + " vertices; fill_holes "
                           "needs a voxel's pieces in order, as merge sends them");
    mVertices += piece.vertices().size();
    mFaces += piece.faces().size();
    mMostPieceBytes = std::max<std::uint64_t>(mMostPieceBytes, piece.bytes());
    ++mVoxels.back().pieces;
    mHeld->push(in.payload);
}

void FillHoles::finishVoxel() {
    VoxelRecord& record = mVoxels.back();
    const auto ordinal = static_cast<std::uint32_t>(mVoxels.size() - 1);
    const std::string name = record.info->voxel.name();
    TriangleMesh mesh;
    mesh.vertices.reserve(mVertices);
    mesh.faces.reserve(mFaces);
    std::vector<std::uint64_t> seamKeys(mVertices, 0);
    // The voxel's pieces are the newest held (nothing is popped before close()); read in place,
    // a spilled one is read back without being written again.
    const std::size_t first = mHeld->size() - record.pieces;
    for (std::size_t k = 0; k < record.pieces; ++k) {
        const PayloadPtr payload = mHeld->read(first + k);
        if (!payload) throw std::logic_error("fill_holes: the hold buffer ran out in " + name);
        const auto& piece = static_cast<const MeshPiece&>(*payload);
        mesh.vertices.insert(mesh.vertices.end(), piece.vertices().begin(), piece.vertices().end());
        for (const auto& f : piece.faces()) {
            for (std::uint32_t v : f)
                if (v >= mVertices)
                    throw RuntimeError("fill_holes: " + name + ": a face names vertex " +
                                       std::to_string(v) + " but the voxel has " +
                                       std::to_string(mVertices) + " vertices");
            mesh.faces.push_back(f);
        }
        for (const SeamVertex& seam : piece.seams())
            seamKeys[piece.firstVertex() + seam.vertex] = seam.key;
    }
    record.vertices = mVertices;
    // The runs first: the inner patches never touch a seam vertex's loop.
    const std::vector<BoundaryHalfEdge> boundary = boundaryHalfEdges(mesh);
    const BoundaryExits exits(mesh, boundary);
    auto runs = std::make_shared<SeamRunsPayload>(extractSeamRuns(
        mesh, exits, seamKeys, ordinal, mSettings.maxEdges, runBytesCap()));
    mRunBytes += runs->bytes();
    mRunsHeld->push(std::move(runs));
    std::vector<bool> locked(seamKeys.size());
    for (std::size_t v = 0; v < seamKeys.size(); ++v) locked[v] = seamKeys[v] != 0;
    std::vector<std::uint64_t>().swap(seamKeys);
    const HoleFillingReport report = fillHoles(mesh, exits, locked, mSettings);
    mInner.loops += report.loops;
    mInner.filled += report.filled;
    mInner.tooLarge += report.tooLarge;
    mInner.locked += report.locked;
    mInner.ambiguous += report.ambiguous;
    mInner.addedFaces += report.addedFaces;
    mInner.addedVertices += report.addedVertices;
    if (report.addedFaces > 0) {
        std::vector<std::array<float, 3>> vertices(
            mesh.vertices.begin() + static_cast<std::ptrdiff_t>(mVertices), mesh.vertices.end());
        std::vector<std::array<std::uint32_t, 3>> faces(
            mesh.faces.begin() + static_cast<std::ptrdiff_t>(mFaces), mesh.faces.end());
        record.vertices += vertices.size();
        mHeld->push(std::make_shared<MeshPiece>(record.info, mVertices, std::move(vertices),
                                                std::move(faces)));
        record.hasInnerPatch = true;
    }
    mIsInVoxel = false;
}

void FillHoles::sendVoxel(const VoxelRecord& record, Sending& sending, Emitter& out) {
    const auto ordinal = static_cast<std::uint32_t>(&record - mVoxels.data());
    const std::string name = record.info->voxel.name();
    const std::vector<std::uint32_t>& marks = sending.marks[ordinal];
    const std::vector<std::size_t>& owned = sending.owned[ordinal];
    // The seam keys the voxel's own patches name, to find the voxel's vertex of each.
    std::map<std::uint64_t, std::uint32_t> rankOfKey;
    for (std::size_t p : owned)
        for (const KeyedVertex& v : sending.patches[p].loop)
            if (!isAliasKey(v.key)) rankOfKey.emplace(v.key, kUnknownRank);
    auto mark = marks.begin();
    for (std::uint32_t k = 0; k < record.pieces; ++k) {
        PayloadPtr payload = mHeld->pop();
        if (!payload) throw std::logic_error("fill_holes: the hold buffer ran out in " + name);
        const auto& piece = static_cast<const MeshPiece&>(*payload);
        const std::uint64_t first = piece.firstVertex();
        const std::uint64_t end = first + piece.vertices().size();
        for (const SeamVertex& seam : piece.seams())
            if (const auto it = rankOfKey.find(seam.key); it != rankOfKey.end())
                it->second = static_cast<std::uint32_t>(first + seam.vertex);
        if (mark == marks.end() || *mark >= end) {
            out.emitToSubstream(name, record.info, std::move(payload));
            continue;
        }
        std::vector<SeamVertex> seams = piece.seams();
        for (; mark != marks.end() && *mark < end; ++mark)
            seams.push_back({static_cast<std::uint32_t>(*mark - first), aliasKey(ordinal, *mark)});
        out.emitToSubstream(name, record.info,
                            std::make_shared<MeshPiece>(record.info, first, piece.vertices(),
                                                        piece.faces(), std::move(seams),
                                                        piece.normals(), piece.confidence()));
    }
    if (record.hasInnerPatch) out.emitToSubstream(name, record.info, mHeld->pop());
    if (owned.empty()) return;
    // The crossing patches the voxel takes: copies of the other voxels' vertices, under their
    // keys, then the patches' new vertices.
    std::vector<std::array<float, 3>> vertices;
    std::vector<std::array<std::uint32_t, 3>> faces;
    std::vector<SeamVertex> seams;
    std::map<std::uint64_t, std::uint32_t> copyOfKey;
    const std::uint64_t first = record.vertices;
    for (std::size_t p : owned) {
        const SeamPatch& patch = sending.patches[p];
        std::vector<std::uint32_t> rank(patch.loop.size() + patch.added.size());
        for (std::size_t i = 0; i < patch.loop.size(); ++i) {
            const KeyedVertex& v = patch.loop[i];
            if (isAliasKey(v.key) && aliasVoxel(v.key) == ordinal) {
                rank[i] = aliasRank(v.key);
                continue;
            }
            if (const auto own = rankOfKey.find(v.key);
                own != rankOfKey.end() && own->second != kUnknownRank) {
                rank[i] = own->second;
                continue;
            }
            const auto [it, isNew] = copyOfKey.try_emplace(
                v.key, static_cast<std::uint32_t>(first + vertices.size()));
            if (isNew) {
                seams.push_back({static_cast<std::uint32_t>(vertices.size()), v.key});
                vertices.push_back(v.position);
            }
            rank[i] = it->second;
        }
        for (std::size_t a = 0; a < patch.added.size(); ++a) {
            rank[patch.loop.size() + a] = static_cast<std::uint32_t>(first + vertices.size());
            vertices.push_back(patch.added[a]);
        }
        for (const auto& f : patch.faces) faces.push_back({rank[f[0]], rank[f[1]], rank[f[2]]});
    }
    out.emitToSubstream(name, record.info,
                        std::make_shared<MeshPiece>(record.info, first, std::move(vertices),
                                                    std::move(faces), std::move(seams)));
}

void FillHoles::close(Emitter& out) {
    if (!mHeld) throw std::logic_error("fill_holes: close() before open()");
    if (mIsInVoxel) finishVoxel();
    mVoxelsSeen.clear();
    SeamHoleReport seam;
    Sending sending;
    {
        std::vector<VoxelSeamRuns> runs;
        runs.reserve(mVoxels.size());
        for (std::size_t k = 0; k < mVoxels.size(); ++k) {
            const PayloadPtr payload = mRunsHeld->pop();
            if (!payload) throw std::logic_error("fill_holes: the seam runs ran out");
            runs.push_back(static_cast<const SeamRunsPayload&>(*payload).runs());
        }
        mRunsHeld.reset();
        // Kept patches stay within what closeWorkingBytes reserved for them.
        sending.patches = fillSeamHoles(runs, mSettings, seam,
                                        static_cast<std::size_t>(mRunBytes) + kPatchBytes);
    }
    sending.owned.resize(mVoxels.size());
    sending.marks.resize(mVoxels.size());
    for (std::size_t p = 0; p < sending.patches.size(); ++p) {
        const SeamPatch& patch = sending.patches[p];
        sending.owned[patch.owner].push_back(p);
        for (const KeyedVertex& v : patch.loop)
            if (isAliasKey(v.key) && aliasVoxel(v.key) != patch.owner)
                sending.marks[aliasVoxel(v.key)].push_back(aliasRank(v.key));
    }
    for (auto& marks : sending.marks) {
        std::sort(marks.begin(), marks.end());
        marks.erase(std::unique(marks.begin(), marks.end()), marks.end());
    }
    for (const VoxelRecord& record : mVoxels) sendVoxel(record, sending, out);
    out.count("loops", mInner.loops);
    out.count("holes_filled", mInner.filled);
    out.count("holes_too_large", mInner.tooLarge);
    out.count("holes_on_seams", mInner.locked);
    out.count("holes_ambiguous", mInner.ambiguous);
    out.count("seam_loops", seam.loops);
    out.count("seam_holes_filled", seam.filled);
    out.count("seam_holes_too_large", seam.tooLarge);
    out.count("seam_holes_ambiguous", seam.ambiguous);
    out.count("seam_holes_capped", seam.capped);
    out.count("seam_holes_unowned", seam.unowned);
    out.count("added_faces", mInner.addedFaces + seam.addedFaces);
    out.count("added_vertices", mInner.addedVertices + seam.addedVertices);
    mHeld.reset();
}

} // namespace rf
