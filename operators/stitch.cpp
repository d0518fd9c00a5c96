/// @file
/// @brief stitch (seed §4.5): seam welding by lattice-edge key, rank remapping, one atomic PLY.
#include "operators/stitch.h"

#include "engine/errors.h"
#include "operators/support/output_claims.h"
#include "operators/voxels/merged_voxel_header.h"

#include <algorithm>
#include <bit>
#include <cstdio>
#include <set>
#include <stdexcept>
#include <string_view>

namespace rf {

namespace {

const VoxelInfo& mergedInfoOf(const PayloadPtr& header, const std::string& streamName) {
    return requireMergedVoxel(header, "stream '" + streamName + "'", "stitch",
                              "takes merge output, not per-scan meshes (write those with "
                              "write_ply)");
}

bool isSameBits(const std::array<float, 3>& a, const std::array<float, 3>& b) {
    for (std::size_t k = 0; k < 3; ++k)
        if (std::bit_cast<std::uint32_t>(a[k]) != std::bit_cast<std::uint32_t>(b[k])) return false;
    return true;
}

std::string positionText(const std::array<float, 3>& v) {
    char text[96];
    std::snprintf(text, sizeof text, "(%.9g, %.9g, %.9g)", static_cast<double>(v[0]),
                  static_cast<double>(v[1]), static_cast<double>(v[2]));
    return text;
}

} // namespace

OperatorSpec Stitch::spec() {
    ParamSpec file;
    file.name = "file";
    file.type = ParamType::String;
    file.unit = "output file";
    file.doc = "output PLY path for the welded union of all merged voxel meshes; {scan} is not "
               "allowed (the union belongs to no scan); parent folders are created";
    ParamSpec ascii;
    ascii.name = "ascii";
    ascii.type = ParamType::Bool;
    ascii.defaultValue = false;
    ascii.doc = "write ASCII PLY (for debugging) instead of binary little-endian";
    ParamSpec level;
    level.name = "level";
    level.type = ParamType::String;
    level.defaultValue = std::string();
    level.doc = "behind decimate: the level of detail to weld (\"full\", \"20pct\", ...; the "
                "others are passed over); empty for merge's output, which has no levels";
    OperatorSpec spec;
    spec.op = "stitch";
    spec.summary = "weld all merged voxel meshes (or one level of detail of them) along their "
                   "seams into one PLY file, atomically";
    spec.inputs = {{"mesh", kMeshPieceKind}};
    spec.params = {file, ascii, level};
    // Serial: output indices are assigned in arrival order, which must be the gathered order.
    spec.concurrency = Concurrency::Serial;
    spec.gather = Gather::All;
    return spec;
}

Stitch::Stitch(const Params& params)
    : mPath(params.getString("file")),
      mEncoding(params.getBool("ascii") ? PlyEncoding::Ascii : PlyEncoding::BinaryLittleEndian),
      mLevel(params.getString("level")) {
    if (mLevel.find('/') != std::string::npos || mLevel == "." || mLevel == "..")
        throw ParamError("level", "'" + mLevel + "' is not a level name; levels are named "
                                  "like \"full\" or \"20pct\" (rangeflow ops decimate)");
    const std::string file = mPath.string();
    if (file.empty())
        throw ParamError("file", "must name the output PLY file, e.g. \"out/model.ply\"");
    if (file.find(kScanPlaceholder) != std::string::npos)
        throw ParamError("file", "'" + file + "' contains " + std::string(kScanPlaceholder) +
                                     ", but stitch writes the union of all merged voxels, which "
                                     "belongs to no scan; give one path, e.g. \"out/model.ply\"");
}

Stitch::~Stitch() {
    // The writer goes first, so its temporaries are gone before another stream may claim the file.
    mWriter.reset();
    if (!mClaim.empty()) releaseOutputPath(mClaim);
}

StreamInfo Stitch::open(const StreamInfo& in, Context& ctx) {
    (void)ctx;
    if (mWriter) throw std::logic_error("stitch: open() called twice on one instance");
    // An input with no voxels at all is an empty union, not an error.
    if (in.header || !in.memberHeaders.empty()) mergedInfoOf(in.header, in.name);
    std::set<std::string> levels;
    bool isLevelFound = false;
    for (std::size_t m = 0; m < in.memberHeaders.size(); ++m) {
        const std::string& name = m < in.memberNames.size() ? in.memberNames[m] : in.name;
        const VoxelInfo& info = mergedInfoOf(in.memberHeaders[m], name);
        if (mLevel.empty() && info.hasLevel())
            throw RuntimeError("stream '" + name + "' is level '" + info.level + "' of " +
                               info.voxel.name() + " (decimate's output), where every voxel "
                               "comes once per level; give stitch a level to weld");
        if (!mLevel.empty() && !info.hasLevel())
            throw RuntimeError("stitch was given level '" + mLevel + "' but stream '" + name +
                               "' carries no level (merge's output); take decimate's output, "
                               "or leave level empty");
        levels.insert(info.level);
        isLevelFound = isLevelFound || info.level == mLevel;
    }
    if (!in.memberHeaders.empty() && !isLevelFound) {
        std::string known;
        for (const auto& name : levels) known += (known.empty() ? "" : ", ") + name;
        throw RuntimeError("stitch was given level '" + mLevel + "' but no stream carries it; "
                           "the levels here are " + known);
    }
    mClaim = claimOutputPath(mPath, in.name, "file", "stream",
                             "give each stitch node its own file");
    mWriter = std::make_unique<PlyWriter>(mPath, mEncoding);
    return in;
}

void Stitch::startVoxel(const VoxelInfo& info, std::uint64_t seq) {
    if (!mVoxelsSeen.insert(info.voxel).second)
        throw RuntimeError("stitch: '" + mPath.string() + "': piece " + std::to_string(seq) +
                           " starts " + info.voxel.name() +
                           " again, after it was stitched; each voxel must come from one merge "
                           "stream, once");
    mVoxel = info.voxel;
    ++mVoxelOrdinal;
    mRankToOutput.clear();
}

void Stitch::process(const Chunk& in, Emitter& out) {
    if (!mWriter) throw std::logic_error("stitch: process() before open()");
    const MeshPiece& piece = in.as<MeshPiece>();
    const VoxelInfo& info = mergedInfoOf(piece.infoPtr(), "piece " + std::to_string(in.seq));
    if (info.level != mLevel) return;
    const bool isNewVoxel = mVoxelOrdinal == 0 || info.voxel != mVoxel ||
                            (piece.firstVertex() == 0 && !mRankToOutput.empty());
    if (isNewVoxel) startVoxel(info, in.seq);
    if (piece.firstVertex() != mRankToOutput.size())
        throw std::logic_error("stitch: '" + mPath.string() + "': piece " +
                               std::to_string(in.seq) + " of " + mVoxel.name() +
                               " starts at vertex rank " + std::to_string(piece.firstVertex()) +
                               " but the voxel has sent " + std::to_string(mRankToOutput.size()) +
                               " vertices; pieces must arrive in order, each continuing the "
                               "ranks of the one before");

    std::vector<SeamVertex> seams = piece.seams();
    std::sort(seams.begin(), seams.end(),
              [](const SeamVertex& a, const SeamVertex& b) { return a.vertex < b.vertex; });
    auto seam = seams.begin();
    const auto& vertices = piece.vertices();
    std::vector<std::array<float, 3>> fresh;
    fresh.reserve(vertices.size());
    std::uint64_t welded = 0;
    for (std::size_t k = 0; k < vertices.size(); ++k) {
        const std::uint64_t output = mWriter->vertexCount() + fresh.size();
        if (output >= kPlyMaxElements)
            throw RuntimeError("stitch: '" + mPath.string() + "': more than " +
                               std::to_string(kPlyMaxElements) +
                               " vertices, the most a PLY file with int indices can hold");
        if (seam == seams.end() || seam->vertex != k) {
            mRankToOutput.push_back(static_cast<std::uint32_t>(output));
            fresh.push_back(vertices[k]);
            continue;
        }
        const std::uint64_t key = seam->key;
        ++seam;
        const auto [it, isNewKey] = mSeams.try_emplace(key);
        SeamEntry& entry = it->second;
        if (isNewKey) {
            entry = {static_cast<std::uint32_t>(output), mVoxelOrdinal, vertices[k], mVoxel};
            mRankToOutput.push_back(entry.output);
            fresh.push_back(vertices[k]);
            continue;
        }
        const std::uint64_t rank = piece.firstVertex() + k;
        // One lattice edge holds one vertex per voxel; a second one is a merge bug, and welding it
        // would silently fold two of the voxel's vertices into one.
        if (entry.lastVoxel == mVoxelOrdinal)
            throw RuntimeError("stitch: '" + mPath.string() + "': " + mVoxel.name() +
                               " names seam key " + std::to_string(key) +
                               " twice (again at vertex rank " + std::to_string(rank) +
                               "); a lattice edge holds one vertex per voxel");
        if (!isSameBits(entry.position, vertices[k]))
            throw RuntimeError("stitch: '" + mPath.string() + "': seam key " +
                               std::to_string(key) + " is at " + positionText(entry.position) +
                               " in " + entry.firstVoxel.name() + " but at " +
                               positionText(vertices[k]) + " in " + mVoxel.name() +
                               " (vertex rank " + std::to_string(rank) +
                               "); seam vertices must be bit-identical, so the voxels were not "
                               "merged on one lattice");
        entry.lastVoxel = mVoxelOrdinal;
        mRankToOutput.push_back(entry.output);
        ++welded;
    }

    // Faces are remapped in full before anything is written, so a bad face writes nothing.
    std::vector<std::array<std::uint32_t, 3>> faces;
    faces.reserve(piece.faces().size());
    for (std::size_t f = 0; f < piece.faces().size(); ++f) {
        std::array<std::uint32_t, 3> face{};
        for (std::size_t c = 0; c < 3; ++c) {
            const std::uint32_t rank = piece.faces()[f][c];
            if (rank >= mRankToOutput.size())
                throw RuntimeError("stitch: '" + mPath.string() + "': piece " +
                                   std::to_string(in.seq) + " of " + mVoxel.name() + ": face " +
                                   std::to_string(f) + " names vertex rank " +
                                   std::to_string(rank) + " but the voxel has sent " +
                                   std::to_string(mRankToOutput.size()) +
                                   " vertices; a face may name only vertices of its own or "
                                   "earlier pieces");
            face[c] = mRankToOutput[rank];
        }
        faces.push_back(face);
    }
    mWriter->addVertices(fresh);
    mWriter->addFaces(faces);
    out.count("welded_vertices", welded);
    out.count("faces", faces.size());
}

void Stitch::close(Emitter& out) {
    if (!mWriter) throw std::logic_error("stitch: close() before open()");
    mWriter->commit();
    out.recordOutput(mPath);
}

std::size_t Stitch::heldBytesBound(const StreamInfo& in) const {
    const std::size_t voxels = std::max<std::size_t>(in.memberHeaders.size(), 1);
    return static_cast<std::size_t>(in.expectedPoints) * (kSeamEntryBytes + kRankEntryBytes) +
           voxels * kVoxelEntryBytes;
}

std::size_t Stitch::workingBytes(const Chunk& in) const {
    const MeshPiece& piece = in.as<MeshPiece>();
    const std::size_t vertices = piece.vertices().size();
    const std::size_t temporaries = vertices * sizeof(std::array<float, 3>) +
                                    piece.faces().size() * sizeof(std::array<std::uint32_t, 3>) +
                                    piece.seams().size() * sizeof(SeamVertex);
    const std::size_t growth = piece.seams().size() * kSeamEntryBytes +
                               (mRankToOutput.size() + vertices) * kRankEntryBytes +
                               kVoxelEntryBytes;
    return temporaries + growth;
}

} // namespace rf
