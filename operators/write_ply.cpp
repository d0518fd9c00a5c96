/// @file
/// @brief write_ply (seed §3.4.3): file naming and claiming, in-order piece appends, commit, and
/// the shared per-directory manifest.
#include "operators/write_ply.h"

#include "engine/atomic_file.h"
#include "engine/errors.h"
#include "operators/common/output_claims.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <fstream>
#include <map>
#include <mutex>
#include <span>
#include <stdexcept>

namespace rf {

namespace {

constexpr std::string_view kManifestName = "manifest.json";

/// Manifest path → its entries by file name. Streams of one directory close on any thread and in
/// any order; rewriting the whole sorted list under the lock makes the last write complete and
/// the bytes independent of that order. A manifest already on disk is read first, keeping the
/// entries whose files are still there: a rerun that skips finished scans (the journal) then
/// lists their files too, and the folder's manifest always describes the folder.
class Manifests {
public:
    static Manifests& instance() {
        static Manifests manifests;
        return manifests;
    }

    void record(const std::filesystem::path& manifest, const std::string& file,
                nlohmann::ordered_json entry) {
        const std::lock_guard lock(mMutex);
        if (!mEntries.count(manifest)) mEntries[manifest] = entriesOnDisk(manifest);
        auto& entries = mEntries[manifest];
        entries[file] = std::move(entry);
        nlohmann::ordered_json meshes = nlohmann::ordered_json::array();
        for (const auto& [name, listed] : entries) meshes.push_back(listed);
        nlohmann::ordered_json doc;
        doc["version"] = 1;
        doc["meshes"] = std::move(meshes);
        writeFileAtomically(manifest, doc.dump(2) + "\n");
    }

private:
    using Entries = std::map<std::string, nlohmann::ordered_json>;

    /// An unreadable or foreign manifest is replaced, not an error: it only lists files.
    static Entries entriesOnDisk(const std::filesystem::path& manifest) {
        Entries entries;
        std::ifstream in(manifest);
        if (!in) return entries;
        const auto doc = nlohmann::ordered_json::parse(in, nullptr, false);
        if (doc.is_discarded() || !doc.contains("meshes") || !doc["meshes"].is_array())
            return entries;
        for (const auto& e : doc["meshes"])
            if (e.contains("file") && e["file"].is_string() &&
                std::filesystem::exists(manifest.parent_path() / e["file"].get<std::string>()))
                entries[e["file"].get<std::string>()] = e;
        return entries;
    }

    std::mutex mMutex;
    std::map<std::filesystem::path, Entries> mEntries;
};

nlohmann::ordered_json triple(const std::array<float, 3>& v) {
    return nlohmann::ordered_json::array({v[0], v[1], v[2]});
}

} // namespace

OperatorSpec WritePly::spec() {
    ParamSpec dir;
    dir.name = "dir";
    dir.type = ParamType::String;
    dir.unit = "output folder";
    dir.doc = "output folder for <scan>_voxel_<x>_<y>_<z>.ply files (voxel_<x>_<y>_<z>.ply for "
              "merged voxels) and their manifest.json; {scan} is replaced by the scan name (not "
              "allowed for merged voxels); created if missing";
    ParamSpec ascii;
    ascii.name = "ascii";
    ascii.type = ParamType::Bool;
    ascii.defaultValue = false;
    ascii.doc = "write ASCII PLY (for debugging) instead of binary little-endian";
    ParamSpec normals{
        .name = "normals",
        .type = ParamType::Bool,
        .defaultValue = false,
        .unit = "",
        .doc = "also write each vertex's unit normal (float nx, ny, nz) from the shard's grid "
               "normals; needs pieces that carry them (triangulate's, not merge's)",
        .min = std::nullopt,
        .max = std::nullopt,
        .choices = {},
    };
    ParamSpec confidence{
        .name = "confidence",
        .type = ParamType::Bool,
        .defaultValue = false,
        .unit = "",
        .doc = "also write each vertex's confidence (float confidence in [0, 1], what "
               "triangulate's confidence parameter says: by default the cosine of its viewing "
               "angle); needs pieces that carry it (triangulate's, not merge's)",
        .min = std::nullopt,
        .max = std::nullopt,
        .choices = {},
    };
    OperatorSpec spec;
    spec.op = "write_ply";
    spec.summary = "write each (scan, voxel) or merged voxel mesh as a PLY file, atomically, "
                   "listed in the folder's manifest.json";
    spec.inputs = {{"mesh", kMeshPieceKind}};
    spec.params = {dir, ascii, normals, confidence};
    // Serial: pieces append to one file in order, and the vertex count check needs that order.
    spec.concurrency = Concurrency::Serial;
    return spec;
}

WritePly::WritePly(const Params& params)
    : mDirPattern(params.getString("dir")),
      mEncoding(params.getBool("ascii") ? PlyEncoding::Ascii : PlyEncoding::BinaryLittleEndian),
      mExtras{.normals = params.getBool("normals"), .confidence = params.getBool("confidence")} {
    if (mDirPattern.empty())
        throw ParamError("dir", "must name an output folder, e.g. \"out/meshes\"");
}

WritePly::~WritePly() {
    // The writer goes first, so its temporaries are gone before another stream may claim the file.
    mWriter.reset();
    if (!mClaim.empty()) releaseOutputPath(mClaim);
}

std::string WritePly::fileNameOf(const VoxelInfo& info) {
    if (info.isMerged()) return info.voxel.name() + ".ply";
    return info.scan->name + "_" + info.shardName() + ".ply";
}

StreamInfo WritePly::open(const StreamInfo& in, Context& ctx) {
    (void)ctx;
    if (mWriter) throw std::logic_error("write_ply: open() called twice on one instance");
    mInfo = std::dynamic_pointer_cast<const VoxelInfo>(in.header);
    if (!mInfo)
        throw RuntimeError("stream '" + in.name + "' carries " +
                           (in.header ? "a '" + std::string(in.header->kind()) + "' header"
                                      : std::string("no header")) +
                           ", but write_ply needs a (scan, voxel) stream with a '" +
                           std::string(kVoxelInfoKind) +
                           "' header (the mesh pieces of triangulate)");
    if (mInfo->isMerged() && mDirPattern.find(kScanPlaceholder) != std::string::npos)
        throw ParamError("dir", "'" + mDirPattern + "' contains " +
                                    std::string(kScanPlaceholder) + ", but stream '" + in.name +
                                    "' is a merged voxel, which belongs to no scan; give a plain "
                                    "folder, e.g. \"out/merged\"");
    mDir = mInfo->isMerged() ? std::filesystem::path(mDirPattern)
                             : resolveOutputPath(mDirPattern, mInfo->scan->name);
    mPath = mDir / fileNameOf(*mInfo);

    mClaim = claimOutputPath(mPath, in.name, "dir", "stream",
                             mInfo->isMerged()
                                 ? "each voxel must be merged once; give each merge its own dir"
                                 : "to write several scans with one name, give each its own dir, "
                                   "e.g. \"out/{scan}\"");
    mWriter = std::make_unique<PlyWriter>(mPath, mEncoding, mExtras);
    return in;
}

void WritePly::process(const Chunk& in, Emitter& out) {
    (void)out;
    if (!mWriter) throw std::logic_error("write_ply: process() before open()");
    const MeshPiece& piece = in.as<MeshPiece>();
    if (piece.firstVertex() != mWriter->vertexCount())
        throw std::logic_error("write_ply: '" + mPath.string() + "': piece " +
                               std::to_string(in.seq) + " starts at vertex rank " +
                               std::to_string(piece.firstVertex()) + " but " +
                               std::to_string(mWriter->vertexCount()) +
                               " vertices were written; pieces must arrive in order, each "
                               "continuing the ranks of the one before");
    const auto refuseMissing = [&](const char* what, const char* param) {
        throw RuntimeError(mPath.string() + ": piece " + std::to_string(in.seq) + " carries no " +
                           what + ", but write_ply was given " + param +
                           ": true; this input carries no " + what +
                           " (triangulate's pieces do, merge's do not): set " + param +
                           ": false for it");
    };
    if (mExtras.normals && piece.normals().size() != piece.vertices().size())
        refuseMissing("normals", "normals");
    if (mExtras.confidence && piece.confidence().size() != piece.vertices().size())
        refuseMissing("confidence", "confidence");
    for (const auto& v : piece.vertices())
        for (std::size_t a = 0; a < 3; ++a) {
            mMin[a] = std::min(mMin[a], v[a]);
            mMax[a] = std::max(mMax[a], v[a]);
        }
    mWriter->addVertices(piece.vertices(),
                         mExtras.normals ? std::span(piece.normals())
                                         : std::span<const std::array<float, 3>>(),
                         mExtras.confidence ? std::span(piece.confidence())
                                            : std::span<const float>());
    mWriter->addFaces(piece.faces());
}

void WritePly::close(Emitter& out) {
    if (!mWriter) throw std::logic_error("write_ply: close() before open()");
    // An empty shard (a voxel the scan only grazed) is not a mesh: no file, no entry.
    if (mWriter->vertexCount() == 0 && mWriter->faceCount() == 0) {
        mWriter.reset();
        return;
    }
    mWriter->commit();
    out.recordOutput(mPath);

    nlohmann::ordered_json entry;
    entry["file"] = mPath.filename().string();
    if (!mInfo->isMerged()) entry["scan"] = mInfo->scan->name;
    if (mInfo->isOutside)
        entry["voxel"] = std::string(VoxelInfo::kOutsideName);
    else
        entry["voxel"] = {mInfo->voxel.x, mInfo->voxel.y, mInfo->voxel.z};
    if (mInfo->isMerged()) entry["scans"] = mInfo->scans;
    entry["bounds"] = {{"min", triple(mMin)}, {"max", triple(mMax)}};
    entry["vertices"] = mWriter->vertexCount();
    entry["faces"] = mWriter->faceCount();
    const std::filesystem::path manifest =
        std::filesystem::absolute(mDir / kManifestName).lexically_normal();
    Manifests::instance().record(manifest, mPath.filename().string(), std::move(entry));
}

std::size_t WritePly::workingBytes(const Chunk& in) const {
    (void)in;
    return 0;
}

} // namespace rf
