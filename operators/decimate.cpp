/// @file
/// @brief decimate (seed §3.6.3): held voxel pieces → one welded mesh → levels of detail, each
/// emitted on its own sub-stream in pieces.
#include "operators/decimate.h"

#include "engine/errors.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/voxels/merged_voxel_header.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace rf {

namespace {

// Faces per emitted piece, as merge cuts them: about 1.6 MiB of vertices and faces.
constexpr std::size_t kFacesPerPiece = std::size_t{1} << 16;

std::string metres(double m) {
    char text[32];
    std::snprintf(text, sizeof text, "%.4g m", m);
    return text;
}

std::string listText(const std::vector<double>& values) {
    std::string text = "[";
    for (std::size_t k = 0; k < values.size(); ++k) {
        char value[32];
        std::snprintf(value, sizeof value, "%.6g", values[k]);
        text += (k ? ", " : "") + std::string(value);
    }
    return text + "]";
}

const VoxelInfo& mergedInfoOf(const PayloadPtr& header, const std::string& streamName) {
    const VoxelInfo& info =
        requireMergedVoxel(header, "stream '" + streamName + "'", "decimate",
                           "takes merge output, one mesh per voxel, not per-scan meshes");
    if (info.hasLevel())
        throw RuntimeError("stream '" + streamName + "' is already level '" + info.level +
                           "' of " + info.voxel.name() +
                           " (decimate's output); decimate takes merge output");
    return info;
}

} // namespace

std::string decimateLevelName(double ratio) {
    char text[32];
    std::snprintf(text, sizeof text, "%.6gpct", ratio * 100.0);
    return text;
}

struct Decimate::State {
    std::shared_ptr<const VoxelInfo> info;
    std::unique_ptr<HoldBuffer> hold;
    std::uint64_t vertices = 0, faces = 0, seams = 0;
    std::size_t largestPieceBytes = 0;
};

OperatorSpec Decimate::spec() {
    OperatorSpec spec;
    spec.op = "decimate";
    spec.summary = "simplify every merged voxel mesh into levels of detail (full, then a share of "
                   "its faces each) whose seams stay exact, so any mix of levels welds without "
                   "cracks";
    spec.inputs = {{"mesh", kMeshPieceKind}};
    spec.outputs = {{"levels", kMeshPieceKind}};
    spec.params = {
        paramSpec("levels", ParamType::DoubleList, std::vector<double>{0.2, 0.1, 0.05}, "",
              "the levels after full, as shares of the full level's faces, each made from the "
              "one before: strictly decreasing, each in (0, 1] (seed: 20, 10 and 5 %)"),
        paramSpec("max_error", ParamType::Double, 0.01, "m",
              "no level deviates from merge's mesh by more than this (meshoptimizer's estimate, "
              "summed over the passes that made the level); a level stops short of its share "
              "where it would",
              0.0, std::nullopt),
        paramSpec("full_error", ParamType::Double, 0.003, "m",
              "the full level is merge's mesh simplified as far as this error allows, which "
              "removes thin marching-tetrahedra triangles (default: a quarter of the 1.2 cm "
              "lattice); 0 = merge's mesh as it is; at most max_error",
              0.0, std::nullopt),
        paramSpec("block_faces", ParamType::Int, std::int64_t{500000}, "",
              "advanced: most faces and vertices one simplification call takes (about 240 B "
              "each); a voxel with more is simplified in blocks split by face centroid, "
              "their cuts kept like seams; changes the result, unlike the budget",
              64, double(1u << 31)),
    };
    spec.concurrency = Concurrency::Serial;
    spec.makesSubstreams = true;
    return spec;
}

Decimate::Decimate(const Params& params) : mState(std::make_unique<State>()) {
    mSettings.ratios = params.getDoubleList("levels");
    mSettings.maxErrorM = params.getDouble("max_error");
    mSettings.fullErrorM = params.getDouble("full_error");
    mSettings.blockFaces = static_cast<std::size_t>(params.getInt("block_faces"));
    const auto& ratios = mSettings.ratios;
    for (std::size_t k = 0; k < ratios.size(); ++k) {
        if (!(ratios[k] > 0.0 && ratios[k] <= 1.0))
            throw ParamError("levels", "every level must be a share of the full level's faces "
                                       "in (0, 1], got " + listText(ratios) + " (level " +
                                       std::to_string(k + 1) + ")");
        if (k > 0 && !(ratios[k] < ratios[k - 1]))
            throw ParamError("levels", "must be strictly decreasing, each level made from the "
                                       "one before, e.g. [0.2, 0.1, 0.05], got " +
                                       listText(ratios));
    }
    mLevelNames.emplace_back(kFullLevel);
    for (double ratio : ratios) {
        const std::string name = decimateLevelName(ratio);
        if (std::find(mLevelNames.begin(), mLevelNames.end(), name) != mLevelNames.end())
            throw ParamError("levels", "two levels of " + listText(ratios) + " are both named '" +
                                           name + "'; give ratios that differ in their first "
                                           "six digits");
        mLevelNames.push_back(name);
    }
    // The full level's error counts towards every level's, so it must leave room in max_error.
    if (mSettings.fullErrorM > mSettings.maxErrorM)
        throw ParamError("full_error", "must be at most max_error (" +
                                           metres(mSettings.maxErrorM) + "), got " +
                                           metres(mSettings.fullErrorM));
}

Decimate::~Decimate() = default;

StreamInfo Decimate::open(const StreamInfo& in, Context& ctx) {
    mergedInfoOf(in.header, in.name);
    mState->info = std::static_pointer_cast<const VoxelInfo>(in.header);
    mState->hold = ctx.makeHoldBuffer();
    // The stream ends here: only its levels' sub-streams go on.
    StreamInfo out = in;
    out.expectedChunks = 0;
    out.expectedPoints = 0;
    return out;
}

std::size_t Decimate::workingBytes(const Chunk& in) const {
    (void)in;
    return 0;
}

std::size_t Decimate::closeWorkingBytes() const {
    const State& st = *mState;
    if (st.faces == 0) return st.largestPieceBytes;
    const std::uint64_t piece = VoxelMesh::bytesFor(
        std::min<std::uint64_t>(st.vertices, 3 * kFacesPerPiece),
        std::min<std::uint64_t>(st.faces, kFacesPerPiece),
        std::min<std::uint64_t>(st.seams, 3 * kFacesPerPiece));
    return static_cast<std::size_t>(VoxelMesh::bytesFor(st.vertices, st.faces, st.seams) +
                                    simplifyWorkingBytes(st.vertices, st.faces, st.seams,
                                                         mSettings.blockFaces) +
                                    st.largestPieceBytes + piece + sizeof(MeshPiece));
}

void Decimate::process(const Chunk& in, Emitter& out) {
    (void)out;
    State& st = *mState;
    const MeshPiece& piece = in.as<MeshPiece>();
    mergedInfoOf(piece.infoPtr(), "piece " + std::to_string(in.seq) + " of " +
                                      st.info->voxel.name());
    if (piece.firstVertex() != st.vertices)
        throw std::logic_error("decimate: " + st.info->voxel.name() + ": piece " +
                               std::to_string(in.seq) + " starts at vertex rank " +
                               std::to_string(piece.firstVertex()) + " but the voxel has sent " +
                               std::to_string(st.vertices) +
                               " vertices; pieces must arrive in order, each continuing the "
                               "ranks of the one before");
    st.vertices += piece.vertices().size();
    st.faces += piece.faces().size();
    st.seams += piece.seams().size();
    st.largestPieceBytes = std::max(st.largestPieceBytes, piece.bytes());
    st.hold->push(in.payload);
}

void Decimate::close(Emitter& out) {
    State& st = *mState;
    if (!st.hold || st.faces == 0) return;
    const std::string voxel = st.info->voxel.name();
    if (st.vertices > std::numeric_limits<std::uint32_t>::max())
        throw RuntimeError(voxel + ": " + std::to_string(st.vertices) +
                           " vertices, more than a mesh indexed by 32 bits can hold");

    VoxelMesh mesh;
    mesh.vertices.reserve(st.vertices);
    mesh.faces.reserve(st.faces);
    mesh.seams.reserve(st.seams);
    while (PayloadPtr payload = st.hold->pop()) {
        const auto& piece = static_cast<const MeshPiece&>(*payload);
        const auto first = static_cast<std::uint32_t>(piece.firstVertex());
        mesh.vertices.insert(mesh.vertices.end(), piece.vertices().begin(),
                             piece.vertices().end());
        mesh.faces.insert(mesh.faces.end(), piece.faces().begin(), piece.faces().end());
        for (const SeamVertex& seam : piece.seams())
            mesh.seams.push_back({first + seam.vertex, seam.key});
    }
    st.hold.reset();
    std::sort(mesh.seams.begin(), mesh.seams.end(),
              [](const SeamVertex& a, const SeamVertex& b) { return a.vertex < b.vertex; });

    std::uint64_t fullFacesIn = 0, fullFacesOut = 0;
    const auto emitLevel = [&](const MeshLevel& level) {
        const std::string& name = mLevelNames[level.index];
        const auto& faces = level.mesh.faces;
        out.count(name + "_faces_in", level.inputFaces);
        out.count(name + "_faces_out", faces.size());
        // Micrometres, rounded up, so that the counter stays an upper bound.
        out.countMax(name + "_max_error_um",
                     static_cast<std::uint64_t>(std::ceil(level.errorM * 1e6)));
        if (level.index == 0) {
            fullFacesIn = level.inputFaces;
            fullFacesOut = faces.size();
        }
        auto info = std::make_shared<VoxelInfo>(*st.info);
        info->level = name;
        info->levelErrorM = level.errorM;
        // A level can lose every face (small pieces with no seam simplify away): its stream
        // still comes, empty, so stitch finds the level (write_ply writes no file for it).
        if (faces.empty()) {
            out.emitToSubstream(name, info,
                                std::make_shared<MeshPiece>(info, 0,
                                                            std::vector<std::array<float, 3>>{},
                                                            std::vector<std::array<std::uint32_t, 3>>{}));
            return;
        }
        // Vertices are numbered in order of first use, so each run of faces adds a contiguous
        // run of vertices and never names a later one.
        const auto& vertices = level.mesh.vertices;
        const auto& seams = level.mesh.seams;
        std::size_t vertexEnd = 0;
        auto seam = seams.begin();
        for (std::size_t f0 = 0; f0 < faces.size(); f0 += kFacesPerPiece) {
            const std::size_t f1 = std::min(faces.size(), f0 + kFacesPerPiece);
            const std::size_t vertexBegin = vertexEnd;
            for (std::size_t f = f0; f < f1; ++f)
                for (std::uint32_t v : faces[f])
                    vertexEnd = std::max<std::size_t>(vertexEnd, v + 1);
            std::vector<SeamVertex> pieceSeams;
            for (; seam != seams.end() && seam->vertex < vertexEnd; ++seam)
                pieceSeams.push_back({static_cast<std::uint32_t>(seam->vertex - vertexBegin),
                                      seam->key});
            using Offset = std::ptrdiff_t;
            out.emitToSubstream(
                name, info,
                std::make_shared<MeshPiece>(
                    info, vertexBegin,
                    std::vector<std::array<float, 3>>(
                        vertices.begin() + static_cast<Offset>(vertexBegin),
                        vertices.begin() + static_cast<Offset>(vertexEnd)),
                    std::vector<std::array<std::uint32_t, 3>>(
                        faces.begin() + static_cast<Offset>(f0),
                        faces.begin() + static_cast<Offset>(f1)),
                    std::move(pieceSeams)));
        }
    };
    SimplifyReport report;
    try {
        report = simplifyVoxelMesh(std::move(mesh), mSettings, emitLevel);
    } catch (const RuntimeError& e) {
        throw RuntimeError(voxel + ": " + e.what());
    }
    out.count("full_removed_faces", fullFacesIn - fullFacesOut);
    out.count("blocks", report.blocks);
    if (report.blocks > 1) out.count("voxels_in_blocks", 1);
    out.count("locked_vertices", report.lockedVertices);
    out.count("flipped_edges", report.flippedEdges);
    out.count("simplify_passes", report.passes);
    out.count("border_locked_blocks", report.borderLockedBlocks);
    if (report.unsimplifiedBlocks > 0) out.count("unsimplified_blocks", report.unsimplifiedBlocks);
}

} // namespace rf
