/// @file
/// @brief clean (seed §3.6.2, §4.5.2): components labeled per voxel and joined through seam keys
/// while the pieces are held, then every voxel replayed without its dropped components.
#include "operators/clean.h"

#include "engine/errors.h"
#include "engine/params.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/voxels/merged_voxel_header.h"
#include "operators/voxels/voxel_shard.h"

#include <algorithm>
#include <limits>
#include <stdexcept>

namespace rf {

namespace {

// Fates of a voxel's components once decided; below these, a node of the joiner.
constexpr std::uint32_t kKeep = std::numeric_limits<std::uint32_t>::max();
constexpr std::uint32_t kDrop = kKeep - 1;

constexpr std::string_view kPerScanHint =
    "takes merge output, whose components span the scans, not per-scan meshes";

const VoxelInfo& mergedInfoOf(const PayloadPtr& header, const std::string& what) {
    return requireMergedVoxel(header, what, "clean", kPerScanHint);
}

} // namespace

bool isComponentDropped(const ComponentSummary& component, const CleanSettings& settings) {
    if (settings.minTriangles > 0 && component.triangles < settings.minTriangles) return true;
    return settings.minDiameter > 0 && component.diameter() < settings.minDiameter;
}

OperatorSpec Clean::spec() {
    return OperatorSpec{
        .op = "clean",
        .summary = "drop the merged model's small connected components (floaters), whole across "
                   "voxel faces; each voxel's remaining mesh on a sub-stream of its own",
        .inputs = {{"mesh", kMeshPieceKind}},
        .outputs = {{"mesh", kMeshPieceKind}},
        .params =
            {
                paramSpec("min_triangles", ParamType::Int, std::int64_t{100}, "triangles",
                          "drop a connected component of the whole model (joined across voxel "
                          "faces) with fewer triangles than this; 0 = no count check",
                          0.0),
                paramSpec("min_diameter", ParamType::Double, 0.0, "m",
                          "drop a component whose bounding box has a shorter diagonal than this; "
                          "0 = no size check (a component goes when either check says so)",
                          0.0),
            },
        // Serial: a component's fate needs every voxel, and sub-streams are made in voxel order.
        .concurrency = Concurrency::Serial,
        .gather = Gather::All,
        .makesSubstreams = true,
    };
}

Clean::Clean(const Params& params) {
    const std::int64_t minTriangles = params.getInt("min_triangles");
    if (minTriangles < 0)
        throw ParamError("min_triangles",
                         "must be >= 0 (0 turns the triangle count check off), got " +
                             std::to_string(minTriangles));
    mSettings.minTriangles = static_cast<std::uint64_t>(minTriangles);
    mSettings.minDiameter = params.getDouble("min_diameter");
    if (!(mSettings.minDiameter >= 0))
        throw ParamError("min_diameter", "must be >= 0 m (0 turns the size check off), got " +
                                             std::to_string(mSettings.minDiameter));
}

Clean::~Clean() = default;

StreamInfo Clean::open(const StreamInfo& in, Context& ctx) {
    if (mHeld) throw std::logic_error("clean: open() called twice on one instance");
    requireMergedVoxels(in, "clean", kPerScanHint);
    mHeld = ctx.makeHoldBuffer();
    StreamInfo info = in;
    info.memberNames.clear();
    info.memberHeaders.clear();
    return info;
}

bool Clean::startsVoxel(const MeshPiece& piece) const {
    return !mIsInVoxel || piece.info().voxel != mVoxels.back().voxel ||
           (piece.firstVertex() == 0 && mLabeler.vertexCount() > 0);
}

void Clean::startVoxel(const MeshPiece& piece, std::uint64_t seq) {
    const VoxelKey voxel = piece.info().voxel;
    if (!mVoxelsSeen.insert(voxel).second)
        throw RuntimeError("clean: piece " + std::to_string(seq) + " starts " + voxel.name() +
                           " again, after it was read; each voxel must come from one merge "
                           "stream, once");
    mVoxels.push_back({voxel, 0, 0, mFates.size()});
    mIsInVoxel = true;
}

void Clean::finishVoxel() {
    VoxelRecord& record = mVoxels.back();
    mMostVoxelVertices = std::max(mMostVoxelVertices, mLabeler.vertexCount());
    mMostVoxelSeams = std::max(mMostVoxelSeams, mLabeler.seamCount());
    mMostFinishBytes = std::max<std::uint64_t>(mMostFinishBytes, mLabeler.finishBytesBound());
    const VoxelComponents voxel = mLabeler.finish();
    const std::vector<std::uint32_t> nodes = mJoiner.addVoxel(voxel);
    record.components = static_cast<std::uint32_t>(voxel.components.size());
    for (std::size_t c = 0; c < nodes.size(); ++c) {
        if (nodes[c] != SeamComponentJoiner::kWithinVoxel) {
            if (nodes[c] >= kDrop)
                throw RuntimeError("clean: more than " + std::to_string(kDrop) +
                                   " components touch voxel seams");
            mFates.push_back(nodes[c]);
            continue;
        }
        // Whole within its voxel: decided now, so only its fate is kept.
        const bool isDropped = isComponentDropped(voxel.components[c], mSettings);
        mFates.push_back(isDropped ? kDrop : kKeep);
        ++mComponents;
        if (isDropped) ++mComponentsDropped;
    }
    mIsInVoxel = false;
}

void Clean::process(const Chunk& in, Emitter& out) {
    (void)out;
    if (!mHeld) throw std::logic_error("clean: process() before open()");
    const MeshPiece& piece = in.as<MeshPiece>();
    mergedInfoOf(piece.infoPtr(), "piece " + std::to_string(in.seq));
    if (startsVoxel(piece)) {
        if (mIsInVoxel) finishVoxel();
        startVoxel(piece, in.seq);
    }
    try {
        mLabeler.addPiece(piece);
    } catch (const std::invalid_argument& e) {
        throw RuntimeError("clean: piece " + std::to_string(in.seq) + " of " +
                           mVoxels.back().voxel.name() + ": " + e.what());
    }
    mVoxels.back().pieces += 1;
    mMostPieceBytes = std::max<std::uint64_t>(mMostPieceBytes, piece.bytes());
    mHeld->push(in.payload);
}

void Clean::decideJoinedComponents() {
    mJoiner.forgetSeams();
    // A joined component's nodes all answer with its root, which decides once for all of them.
    std::vector<std::uint32_t> decided(mJoiner.nodeCount(), kKeep);
    for (std::uint32_t node = 0; node < mJoiner.nodeCount(); ++node) {
        if (mJoiner.rootOf(node) != node) continue;
        const bool isDropped = isComponentDropped(mJoiner.summary(node), mSettings);
        decided[node] = isDropped ? kDrop : kKeep;
        ++mComponents;
        if (isDropped) ++mComponentsDropped;
    }
    for (std::uint32_t& fate : mFates)
        if (fate < kDrop) fate = decided[mJoiner.rootOf(fate)];
    mJoiner = SeamComponentJoiner();
}

void Clean::cleanVoxel(const VoxelRecord& record, Emitter& out) {
    // Labeling the voxel again numbers its components as process() did, so mFates applies.
    std::shared_ptr<const VoxelInfo> info;
    // Read in place, popped below: a spilled piece is read twice but written once.
    for (std::uint32_t k = 0; k < record.pieces; ++k) {
        const PayloadPtr payload = mHeld->read(k);
        if (!payload)
            throw std::logic_error("clean: the hold buffer ran out in " + record.voxel.name());
        const auto& piece = dynamic_cast<const MeshPiece&>(*payload);
        if (k == 0) info = piece.infoPtr();
        mLabeler.addPiece(piece);
    }
    VoxelComponents voxel = mLabeler.finish();
    if (voxel.components.size() != record.components)
        throw std::logic_error("clean: " + record.voxel.name() + " has " +
                               std::to_string(voxel.components.size()) +
                               " components when read back, " +
                               std::to_string(record.components) + " when first read");
    // Each vertex's new rank, in place of its component: the kept vertices, renumbered in order.
    std::vector<std::uint32_t>& newRank = voxel.vertexComponent;
    std::uint32_t kept = 0;
    for (std::uint32_t& rank : newRank) {
        const bool isKept = rank != kNoComponent && mFates[record.firstFate + rank] == kKeep;
        rank = isKept ? kept++ : kNoComponent;
    }
    mVerticesDropped += newRank.size() - kept;
    if (kept == 0) ++mVoxelsEmptied;

    const std::string name = record.voxel.name();
    std::uint32_t sent = 0;  // kept vertices in the pieces before this one
    for (std::uint32_t k = 0; k < record.pieces; ++k) {
        const PayloadPtr payload = mHeld->pop();
        const auto& piece = dynamic_cast<const MeshPiece&>(*payload);
        const std::uint64_t first = piece.firstVertex();
        const auto& vertices = piece.vertices();
        const bool hasNormals = !piece.normals().empty();
        const bool hasConfidence = !piece.confidence().empty();
        std::vector<std::array<float, 3>> keptVertices, keptNormals;
        std::vector<float> keptConfidence;
        keptVertices.reserve(vertices.size());
        for (std::size_t v = 0; v < vertices.size(); ++v) {
            if (newRank[first + v] == kNoComponent) continue;
            keptVertices.push_back(vertices[v]);
            if (hasNormals) keptNormals.push_back(piece.normals()[v]);
            if (hasConfidence) keptConfidence.push_back(piece.confidence()[v]);
        }
        std::vector<SeamVertex> keptSeams;
        for (const SeamVertex& seam : piece.seams())
            if (const std::uint32_t rank = newRank[first + seam.vertex]; rank != kNoComponent)
                keptSeams.push_back({rank - sent, seam.key});
        std::vector<std::array<std::uint32_t, 3>> keptFaces;
        keptFaces.reserve(piece.faces().size());
        for (const auto& face : piece.faces()) {
            // A face's three vertices are in one component, so the first decides.
            if (newRank[face[0]] == kNoComponent) {
                ++mFacesDropped;
                continue;
            }
            keptFaces.push_back({newRank[face[0]], newRank[face[1]], newRank[face[2]]});
        }
        mFacesKept += keptFaces.size();
        const auto added = static_cast<std::uint32_t>(keptVertices.size());
        if (keptVertices.empty() && keptFaces.empty()) continue;
        out.emitToSubstream(name, info,
                            std::make_shared<MeshPiece>(info, sent, std::move(keptVertices),
                                                        std::move(keptFaces), std::move(keptSeams),
                                                        std::move(keptNormals),
                                                        std::move(keptConfidence)));
        sent += added;
    }
}

void Clean::close(Emitter& out) {
    if (!mHeld) throw std::logic_error("clean: close() before open()");
    if (mIsInVoxel) finishVoxel();
    mVoxelsSeen.clear();
    decideJoinedComponents();
    for (const VoxelRecord& record : mVoxels) cleanVoxel(record, out);
    out.count("components", mComponents);
    out.count("components_dropped", mComponentsDropped);
    out.count("faces_kept", mFacesKept);
    out.count("faces_dropped", mFacesDropped);
    out.count("vertices_dropped", mVerticesDropped);
    out.count("voxels_emptied", mVoxelsEmptied);
    mHeld.reset();
}

std::size_t Clean::heldBytesBound(const StreamInfo& in) const {
    const auto vertices = static_cast<std::size_t>(in.expectedPoints);
    const std::size_t voxels = std::max<std::size_t>(in.memberHeaders.size(), 1);
    const std::size_t pieceBytesPerVertex = sizeof(std::array<float, 3>) +
                                            2 * sizeof(std::array<std::uint32_t, 3>) +
                                            sizeof(SeamVertex);
    const std::size_t tableBytesPerVertex =
        SeamComponentJoiner::kSeamEntryBytes + SeamComponentJoiner::kNodeBytes + kFateBytes;
    return vertices * (pieceBytesPerVertex + tableBytesPerVertex) + voxels * kVoxelEntryBytes;
}

std::size_t Clean::workingBytes(const Chunk& in) const {
    const MeshPiece& piece = in.as<MeshPiece>();
    std::size_t bytes = mLabeler.addBytesBound(piece) + kVoxelEntryBytes;
    if (mIsInVoxel && startsVoxel(piece)) {
        // finishVoxel(): the voxel's component list, the joiner's growth, a fate per component.
        const std::size_t components =
            std::min<std::uint64_t>(mLabeler.faceCount(), mLabeler.vertexCount() / 3);
        bytes += mLabeler.finishBytesBound() + mJoiner.addBytesBound(mLabeler) +
                 2 * (mFates.size() + components) * kFateBytes;
    }
    return bytes;
}

std::size_t Clean::closeWorkingBytes() const {
    const std::size_t lastComponents =
        std::min<std::uint64_t>(mLabeler.faceCount(), mLabeler.vertexCount() / 3);
    const std::uint64_t mostVertices = std::max(mMostVoxelVertices, mLabeler.vertexCount());
    const std::uint64_t mostSeams = std::max(mMostVoxelSeams, mLabeler.seamCount());
    const std::uint64_t mostFinish =
        std::max<std::uint64_t>(mMostFinishBytes, mLabeler.finishBytesBound());
    // What exists when close() starts, and what finishing the last voxel adds to it.
    const std::size_t tables = mJoiner.heldBytes() + mJoiner.addBytesBound(mLabeler) +
                               2 * (mFates.size() + lastComponents) * kFateBytes +
                               (mVoxels.size() + 1) * kVoxelEntryBytes + mLabeler.heldBytes();
    // The joined components' decisions, one per node, made while the joiner still exists.
    const std::size_t decisions = (mJoiner.nodeCount() + lastComponents) * sizeof(std::uint32_t);
    // Per voxel replayed: its labels at their largest, which the new ranks then reuse; a piece
    // read back from the hold buffer and the cleaned piece being built.
    const auto replay =
        static_cast<std::size_t>(2 * mostVertices * VoxelComponentLabeler::kBytesPerVertex +
                                 2 * mostSeams * VoxelComponentLabeler::kBytesPerSeam +
                                 mostFinish + 2 * mMostPieceBytes);
    return tables + decisions + replay;
}

} // namespace rf
