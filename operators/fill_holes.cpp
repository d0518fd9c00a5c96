#include "operators/fill_holes.h"

#include "engine/errors.h"
#include "engine/params.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/voxels/merged_voxel_header.h"
#include "operators/voxels/voxel_shard.h"

#include <string>
#include <utility>
#include <vector>

namespace rf {

struct FillHoles::State {
    std::shared_ptr<const VoxelInfo> info;
    std::string streamName;
    std::unique_ptr<HoldBuffer> hold;
    std::uint64_t vertices = 0;
    std::uint64_t faces = 0;
};

OperatorSpec FillHoles::spec() {
    OperatorSpec spec;
    spec.op = "fill_holes";
    spec.summary = "patch each merged voxel's small holes with faired surfaces that follow the "
                   "mesh around them (holes crossing voxel faces stay open for now)";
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
    spec.concurrency = Concurrency::Serial;
    return spec;
}

FillHoles::FillHoles(const Params& params) : mState(std::make_unique<State>()) {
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
    requireMergedVoxel(in.header, "stream '" + in.name + "'", "fill_holes",
                       "takes merge output, whose seam vertices it keeps, not per-scan meshes");
    mState->info = std::static_pointer_cast<const VoxelInfo>(in.header);
    mState->streamName = in.name;
    mState->hold = ctx.makeHoldBuffer();
    return in;
}

std::size_t FillHoles::workingBytes(const Chunk& in) const {
    (void)in;
    return 0;  // the piece moves into the hold buffer, which accounts for it
}

std::size_t FillHoles::closeWorkingBytes() const {
    return static_cast<std::size_t>(mState->vertices * kMeshBytesPerVertex +
                                    mState->faces * kMeshBytesPerFace) + kPatchBytes;
}

void FillHoles::process(const Chunk& in, Emitter& out) {
    (void)out;
    const auto& piece = in.as<MeshPiece>();
    if (piece.firstVertex() != mState->vertices)
        throw RuntimeError("stream '" + mState->streamName + "': a mesh piece starts at vertex " +
                           std::to_string(piece.firstVertex()) + " but the voxel has sent " +
                           std::to_string(mState->vertices) + " vertices; fill_holes needs a "
                           "voxel's pieces in order, as merge sends them");
    mState->vertices += piece.vertices().size();
    mState->faces += piece.faces().size();
    mState->hold->push(in.payload);
}

void FillHoles::close(Emitter& out) {
    State& st = *mState;
    if (st.hold->size() == 0) return;
    TriangleMesh mesh;
    mesh.vertices.reserve(st.vertices);
    mesh.faces.reserve(st.faces);
    std::vector<bool> locked(st.vertices, false);
    // A full cycle through the FIFO leaves the pieces in order for sending.
    const std::size_t chunks = st.hold->size();
    for (std::size_t k = 0; k < chunks; ++k) {
        PayloadPtr payload = st.hold->pop();
        const auto& piece = static_cast<const MeshPiece&>(*payload);
        mesh.vertices.insert(mesh.vertices.end(), piece.vertices().begin(), piece.vertices().end());
        for (const auto& f : piece.faces()) {
            for (std::uint32_t v : f)
                if (v >= st.vertices)
                    throw RuntimeError("stream '" + st.streamName + "': a face names vertex " +
                                       std::to_string(v) + " but the voxel has " +
                                       std::to_string(st.vertices) + " vertices");
            mesh.faces.push_back(f);
        }
        for (const SeamVertex& seam : piece.seams()) locked[piece.firstVertex() + seam.vertex] = true;
        st.hold->push(std::move(payload));
    }
    const HoleFillingReport report = fillHoles(mesh, locked, mSettings);
    std::vector<bool>().swap(locked);
    for (std::size_t k = 0; k < chunks; ++k) out.emit(st.hold->pop());
    if (report.addedFaces > 0) {
        std::vector<std::array<float, 3>> vertices(mesh.vertices.begin() +
                                                       static_cast<std::ptrdiff_t>(st.vertices),
                                                   mesh.vertices.end());
        std::vector<std::array<std::uint32_t, 3>> faces(
            mesh.faces.begin() + static_cast<std::ptrdiff_t>(st.faces), mesh.faces.end());
        out.emit(std::make_shared<MeshPiece>(st.info, st.vertices, std::move(vertices),
                                             std::move(faces)));
    }
    out.count("loops", report.loops);
    out.count("holes_filled", report.filled);
    out.count("holes_too_large", report.tooLarge);
    out.count("holes_on_seams", report.locked);
    out.count("holes_ambiguous", report.ambiguous);
    out.count("added_faces", report.addedFaces);
    out.count("added_vertices", report.addedVertices);
    st.hold.reset();
}

} // namespace rf
