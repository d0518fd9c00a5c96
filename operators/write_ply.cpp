/// @file
/// @brief write_ply (seed §3.4.3): file naming and claiming, in-order piece appends, commit, and
/// the per-directory manifest: one log line per file during the run, one manifest.json write at
/// its end.
#include "operators/write_ply.h"

#include "engine/atomic_file.h"
#include "engine/errors.h"
#include "engine/spill.h"
#include "operators/support/output_claims.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <span>
#include <stdexcept>
#include <system_error>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace rf {

namespace {

constexpr std::string_view kManifestName = "manifest.json";
/// The logs' folder in the work directory.
constexpr std::string_view kLogFolder = "manifests";

using Json = nlohmann::ordered_json;
/// A manifest's entries by file name: sorted, so the manifest's bytes do not depend on the order
/// in which streams closed.
using Entries = std::map<std::string, Json>;

/// `<work>/manifests/<crc32c of the manifest's path, hex>.jsonl`. Two manifests whose paths share
/// a CRC share a log; each line names its manifest, so they are told apart when read.
std::filesystem::path logPathOf(const std::filesystem::path& logDir,
                                const std::filesystem::path& manifest) {
    const std::string text = manifest.string();
    char name[16];
    std::snprintf(name, sizeof name, "%08x", crc32c(text.data(), text.size()));
    return logDir / (std::string(name) + ".jsonl");
}

/// A name that is one file or folder: not empty, no '/', not "." or "..".
bool isPlainName(std::string_view name) {
    return !name.empty() && name.find('/') == std::string_view::npos && name != "." &&
           name != "..";
}

/// What a manifest may list: a file in its own folder, or in a level's folder in it
/// ("20pct/voxel_1_2_3.ply"), never anything outside.
bool isManifestFileName(std::string_view file) {
    const std::size_t slash = file.find('/');
    if (slash == std::string_view::npos) return isPlainName(file);
    return isPlainName(file.substr(0, slash)) && isPlainName(file.substr(slash + 1));
}

/// Appends `line` (ending in "\n") to `log` with one write(), creating the log and its folder if
/// missing. No fsync: a line lost or torn by a crash belongs to a file whose unit was not
/// journaled yet (the line goes before the journal record), so the resumed run writes it again.
/// If the log ends in a torn line (a write cut short), "\n" goes first, so that line stays the
/// only one lost. @throw RuntimeError naming the log.
void appendLine(const std::filesystem::path& log, std::string line) {
    int fd = ::open(log.c_str(), O_RDWR | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0 && errno == ENOENT) {
        std::error_code ec;
        std::filesystem::create_directories(log.parent_path(), ec);
        fd = ::open(log.c_str(), O_RDWR | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
    }
    if (fd < 0)
        throw RuntimeError(log.string() + ": cannot open the manifest log in the work directory: " +
                           std::strerror(errno));
    struct stat st {};
    char last = '\n';
    if (::fstat(fd, &st) == 0 && st.st_size > 0 &&
        ::pread(fd, &last, 1, st.st_size - 1) == 1 && last != '\n')
        line.insert(line.begin(), '\n');
    ssize_t n = 0;
    do {
        n = ::write(fd, line.data(), line.size());
    } while (n < 0 && errno == EINTR);
    const int err = n < 0 ? errno : ENOSPC;
    ::close(fd);
    if (n != static_cast<ssize_t>(line.size()))
        throw RuntimeError(log.string() + ": cannot append " + std::to_string(line.size()) +
                           " bytes to the manifest log in the work directory: " +
                           std::strerror(err));
}

/// What a manifest holds now, as bytes ("" if there is none) and as entries (those with a file
/// name; an unreadable or foreign manifest has none: it only lists files, so it is replaced).
Entries entriesOf(const std::string& bytes) {
    Entries entries;
    const Json doc = Json::parse(bytes, nullptr, false);
    if (doc.is_discarded() || !doc.is_object() || !doc.contains("meshes") ||
        !doc["meshes"].is_array())
        return entries;
    for (const auto& e : doc["meshes"])
        if (e.is_object() && e.contains("file") && e["file"].is_string())
            entries[e["file"].get<std::string>()] = e;
    return entries;
}

std::string fileBytes(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

/// Writes `manifest` from what it lists now and `logged` (later entries win), keeping the entries
/// whose files exist, sorted by file name. Writes nothing when the bytes would not change, or when
/// there is no manifest and nothing to list.
void writeManifest(const std::filesystem::path& manifest, Entries logged) {
    const std::string before = fileBytes(manifest);
    Entries entries = entriesOf(before);
    for (auto& [file, entry] : logged) entries[file] = std::move(entry);
    Json meshes = Json::array();
    // Levels of detail (decimate's): their totals, by level name, so sorted like the meshes.
    std::map<std::string, Json> levels;
    for (auto& [file, entry] : entries) {
        if (!std::filesystem::exists(manifest.parent_path() / file)) continue;
        if (entry.contains("level") && entry["level"].is_string()) {
            Json& level = levels[entry["level"].get<std::string>()];
            if (level.is_null())
                level = {{"files", 0}, {"vertices", 0}, {"faces", 0}, {"max_error", 0.0}};
            level["files"] = level["files"].get<std::uint64_t>() + 1;
            level["vertices"] = level["vertices"].get<std::uint64_t>() +
                                entry.value("vertices", std::uint64_t{0});
            level["faces"] =
                level["faces"].get<std::uint64_t>() + entry.value("faces", std::uint64_t{0});
            level["max_error"] =
                std::max(level["max_error"].get<double>(), entry.value("error", 0.0));
        }
        meshes.push_back(std::move(entry));
    }
    std::error_code ec;
    if (meshes.empty() && !std::filesystem::exists(manifest, ec)) return;
    Json doc;
    doc["version"] = 1;
    if (!levels.empty()) {
        doc["levels"] = Json::object();
        for (auto& [name, totals] : levels) doc["levels"][name] = std::move(totals);
    }
    doc["meshes"] = std::move(meshes);
    const std::string after = doc.dump(2) + "\n";
    if (after != before) writeFileAtomically(manifest, after);
}

/// Merges a log into the manifests its lines name, then removes it. A line that is not a whole
/// entry (torn by a kill, or foreign) is skipped. Reads the log whole: this runs once per run.
/// @throw RuntimeError if a manifest cannot be written (the log is kept for the next run).
void mergeLog(const std::filesystem::path& log) {
    std::ifstream in(log, std::ios::binary);
    if (!in) return;
    std::map<std::filesystem::path, Entries> logged;
    for (std::string line; std::getline(in, line);) {
        if (line.empty()) continue;
        const Json doc = Json::parse(line, nullptr, false);
        if (doc.is_discarded() || !doc.is_object() || !doc.contains("manifest") ||
            !doc["manifest"].is_string() || !doc.contains("entry") || !doc["entry"].is_object())
            continue;
        const Json& entry = doc["entry"];
        if (!entry.contains("file") || !entry["file"].is_string()) continue;
        const std::string file = entry["file"].get<std::string>();
        const std::filesystem::path manifest = doc["manifest"].get<std::string>();
        if (!isManifestFileName(file) || !manifest.is_absolute() ||
            manifest.filename() != kManifestName)
            continue;
        logged[manifest][file] = entry;
    }
    in.close();
    for (auto& [manifest, entries] : logged) writeManifest(manifest, std::move(entries));
    std::error_code ec;
    std::filesystem::remove(log, ec);
}

/// Every log in `logDir`: those of folders no stream of this run wrote to, left by a run that was
/// killed before its end (its files are journaled, so this run skips them). Removes the folder
/// once empty.
void mergeLogs(const std::filesystem::path& logDir) {
    std::vector<std::filesystem::path> logs;
    std::error_code ec;
    for (std::filesystem::directory_iterator it(logDir, ec), end; !ec && it != end;
         it.increment(ec))
        if (it->path().extension() == ".jsonl") logs.push_back(it->path());
    std::sort(logs.begin(), logs.end());
    for (const auto& log : logs) mergeLog(log);
    std::filesystem::remove(logDir, ec);  // fails, harmlessly, unless empty
}

Json triple(const std::array<float, 3>& v) { return Json::array({v[0], v[1], v[2]}); }

} // namespace

OperatorSpec WritePly::spec() {
    ParamSpec dir;
    dir.name = "dir";
    dir.type = ParamType::String;
    dir.unit = "output folder";
    dir.doc = "output folder for <scan>_voxel_<x>_<y>_<z>.ply files (voxel_<x>_<y>_<z>.ply for "
              "merged voxels, <level>/voxel_<x>_<y>_<z>.ply for decimate's levels) and their "
              "manifest.json; {scan} is replaced by the scan name (not allowed for merged "
              "voxels); created if missing";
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
    // Every run merges the logs in the work directory: this run's, and those a killed run left
    // (their files are journaled, so this run may open no write_ply stream at all).
    spec.atEveryRunEnd = [](const std::filesystem::path& workDir) {
        mergeLogs(std::filesystem::absolute(workDir / kLogFolder).lexically_normal());
    };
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
    // The writer goes first, so its temporaries are gone before another stream may claim the file,
    // and before the hold it keeps faces in.
    mWriter.reset();
    mFaceHold.reset();
    if (!mClaim.empty()) releaseOutputPath(mClaim);
}

std::string WritePly::fileNameOf(const VoxelInfo& info) {
    if (info.isMerged()) return info.voxel.name() + ".ply";
    return info.scan->name + "_" + info.shardName() + ".ply";
}

StreamInfo WritePly::open(const StreamInfo& in, Context& ctx) {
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
    if (mInfo->hasLevel()) {
        // The level names a folder below dir: it must stay one.
        if (!isPlainName(mInfo->level))
            throw RuntimeError("stream '" + in.name + "' is level '" + mInfo->level +
                               "', which is not a plain folder name (no '/', not '.' or '..')");
        mPath = mDir / mInfo->level / fileNameOf(*mInfo);
    } else {
        mPath = mDir / fileNameOf(*mInfo);
    }

    mClaim = claimOutputPath(mPath, in.name, "dir", "stream",
                             mInfo->isMerged()
                                 ? "each voxel must be merged once; give each merge its own dir"
                                 : "to write several scans with one name, give each its own dir, "
                                   "e.g. \"out/{scan}\"");
    mFaceHold = ctx.makeHoldBuffer();
    mWriter = std::make_unique<PlyWriter>(mPath, mEncoding, mExtras,
                                          PlyFaceMemory{faceMemoryBytes(ctx.budgetBytes()),
                                                        mFaceHold.get()});

    // The manifest is written once, when the run ends (WritePly::spec().atEveryRunEnd), from
    // the lines the streams logged.
    mManifest = std::filesystem::absolute(mDir / kManifestName).lexically_normal();
    mLog = logPathOf(std::filesystem::absolute(ctx.workDir() / kLogFolder).lexically_normal(),
                     mManifest);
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
    // The engine makes it durable and publishes it off this thread; the unit is journaled after.
    out.commitOutput(mWriter->complete());
    out.count("face_bytes_in_memory", mWriter->faceBytesInMemory());
    out.count("face_bytes_in_temporaries", mWriter->faceBytesInTemporary());

    Json entry;
    entry["file"] = mInfo->hasLevel() ? mInfo->level + "/" + mPath.filename().string()
                                      : mPath.filename().string();
    if (mInfo->hasLevel()) {
        entry["level"] = mInfo->level;
        entry["error"] = mInfo->levelErrorM;
    }
    if (!mInfo->isMerged()) entry["scan"] = mInfo->scan->name;
    if (mInfo->isOutside)
        entry["voxel"] = std::string(VoxelInfo::kOutsideName);
    else
        entry["voxel"] = {mInfo->voxel.x, mInfo->voxel.y, mInfo->voxel.z};
    if (mInfo->isMerged()) entry["scans"] = mInfo->scans;
    entry["bounds"] = {{"min", triple(mMin)}, {"max", triple(mMax)}};
    entry["vertices"] = mWriter->vertexCount();
    entry["faces"] = mWriter->faceCount();
    // One line, O(1) whatever the number of files: the manifest itself is written at the run's
    // end. Before the engine journals this stream's unit, so a journaled file is always logged.
    Json line;
    line["manifest"] = mManifest.string();
    line["entry"] = std::move(entry);
    appendLine(mLog, line.dump() + "\n");
}

std::size_t WritePly::faceMemoryBytes(std::uint64_t budgetBytes) {
    return static_cast<std::size_t>(std::min<std::uint64_t>(kFaceMemoryBytes, budgetBytes / 1024));
}

std::size_t WritePly::workingBytes(const Chunk& in) const {
    (void)in;
    return kPlyBatchBytes + kPlyRecordBytesBound;
}

std::size_t WritePly::closeWorkingBytes() const {
    // commit() reads the held faces back one PlyFaceRecords at a time.
    return kPlyBatchBytes + kPlyRecordBytesBound;
}

} // namespace rf
