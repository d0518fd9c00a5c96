/// @file
/// @brief The `write_ply` sink (seed §3.4.3): each (scan, voxel) mesh becomes
/// `<dir>/<scan>_voxel_<x>_<y>_<z>.ply`, each merged voxel mesh `<dir>/voxel_<x>_<y>_<z>.ply`
/// and each level of one (decimate's) `<dir>/<level>/voxel_<x>_<y>_<z>.ply`, listed in
/// `<dir>/manifest.json`.
#pragma once

#include "engine/operator.h"
#include "engine/params.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/formats/ply_format.h"
#include "operators/voxels/voxel_shard.h"

#include <array>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>

namespace rf {

/// Writes one (scan, voxel) sub-stream of mesh pieces, or one merged voxel's stream (merge's
/// output, VoxelInfo::isMerged()), to one PLY file (binary little-endian, or
/// ASCII with `ascii: true`), handed complete to the engine at close, which publishes it atomically
/// off the worker threads (Emitter::commitOutput). Each byte is written once where it
/// can be (PlyWriter): vertices go straight into the file's temporary, and a file's first
/// faceMemoryBytes() of faces wait for close() in an accounted hold buffer (the engine spills
/// it when memory is short), the rest in a temporary beside the file, so only files with more
/// faces than that write those twice. Counters "face_bytes_in_memory" and
/// "face_bytes_in_temporaries" say how the faces went. With `normals: true` and/or
/// `confidence: true` every vertex also gets float nx, ny, nz and/or confidence (ply_format.h);
/// every piece of the stream must then carry them (triangulate's do; merge's carry none yet). Pieces must arrive in order, each
/// one's vertices being the next shard-wide ranks, so face ranks are the file's vertex indices
/// as they are. Serial per stream, so the files of different streams are written at the same
/// time on different threads; one writer per file.
///
/// Manifest: `<dir>/manifest.json` lists every file of the folder, one entry each
/// {file, scan, voxel [x, y, z], bounds {min, max} of the written vertices, vertices, faces} (for a
/// merged voxel {file, voxel, scans [names], bounds, vertices, faces}: no "scan"; for a level of
/// one {file "<level>/voxel_...ply", level, error (m, VoxelInfo::levelErrorM), voxel, scans,
/// bounds, vertices, faces}), sorted by file name, so its bytes do not depend on the order (or
/// threads) in which streams close. With levels, a "levels" object before "meshes" gives per
/// level name {files, vertices, faces, max_error} over the entries listed. It is
/// written once per run, atomically, when the run ends (OperatorSpec::atEveryRunEnd; also after a
/// failure or a clean stop, for the files that were completed), not per file: per file, close()
/// appends one JSON line {"manifest": <absolute manifest path>, "entry": {...}} to a log in the
/// run's work directory, `<work>/manifests/<crc32c of the manifest path, hex>.jsonl` (one write(),
/// no fsync), before the engine journals the stream. At the run's end every log there is merged
/// into the manifests it names, later winning for a file name: the entries of the manifest
/// already there (a rerun that skips finished units keeps listing their files), then the log's
/// lines (a torn or malformed line is skipped); the entries whose files exist are kept, the
/// manifest is written if its bytes change, and the log is removed. After a kill (no run end) the
/// logs stay, and the next run with the same work directory merges them, even one that opens no
/// write_ply stream because all its files were journaled. The merge holds one log's entries in
/// memory (about 300 B per file), once, when no job runs.
///
/// Empty shards (no vertices and no faces) write no PLY file and no manifest entry.
///
/// Two streams writing one file: open() claims the resolved path in a process-wide registry until
/// this instance is destroyed, and a second claim is a ParamError (as write_pfm does).
class WritePly final : public Operator {
public:
    static OperatorSpec spec();
    /// @throw ParamError if `dir` is empty.
    explicit WritePly(const Params& params);
    ~WritePly() override;
    WritePly(const WritePly&) = delete;
    WritePly& operator=(const WritePly&) = delete;

    /// Resolves `{scan}` in `dir`, claims the file and creates the PLY writer's temporaries.
    /// @throw RuntimeError if the stream header is not a VoxelInfo, its level is not a plain
    /// folder name, or the temporaries cannot be created; ParamError if another stream is writing the same file, or if `dir` holds `{scan}`
    /// and the stream is a merged voxel (it belongs to no scan).
    StreamInfo open(const StreamInfo& in, Context& ctx) override;
    /// Appends the piece's vertices (with the normals and confidence asked for) and faces.
    /// @throw std::logic_error if the piece's first vertex is not the number of vertices written
    /// so far (pieces out of order or missing); RuntimeError naming the file and the piece if
    /// normals or confidence are asked for but the piece carries none (nothing is published), or
    /// on an I/O error.
    void process(const Chunk& in, Emitter& out) override;
    /// Hands the complete PLY to the engine to publish, then appends its manifest entry to the
    /// work directory's log (the manifest itself is written when the run ends). @throw RuntimeError if a face names a
    /// vertex that never arrived (nothing is published then) or on an I/O error (also the log's).
    void close(Emitter& out) override;
    /// A PlyWriter batch: what a call allocates besides the faces it holds, which the hold
    /// buffer accounts itself.
    std::size_t workingBytes(const Chunk& in) const override;
    /// One held batch of faces read back at a time.
    std::size_t closeWorkingBytes() const override;

    /// Most face bytes of one file kept in memory: kFaceMemoryBytes, or 1/1024 of the budget if
    /// less, so the files open at once (hundreds for one scan) hold a small share of it.
    static std::size_t faceMemoryBytes(std::uint64_t budgetBytes);
    static constexpr std::size_t kFaceMemoryBytes = std::size_t{1} << 20;

    /// "<scan>_voxel_<x>_<y>_<z>.ply", or "voxel_<x>_<y>_<z>.ply" for a merged voxel (also at a
    /// level, whose folder holds it).
    static std::string fileNameOf(const VoxelInfo& info);

private:
    static constexpr float kInf = std::numeric_limits<float>::infinity();
    std::string mDirPattern;
    PlyEncoding mEncoding;
    PlyVertexExtras mExtras;
    std::filesystem::path mDir, mPath;
    std::filesystem::path mClaim;  ///< registry key; empty until claimed
    std::filesystem::path mManifest;  ///< `<dir>/manifest.json`, absolute and normal
    std::filesystem::path mLog;       ///< its log in the work directory
    std::shared_ptr<const VoxelInfo> mInfo;
    std::unique_ptr<HoldBuffer> mFaceHold;  ///< the writer's faces in memory, accounted
    std::unique_ptr<PlyWriter> mWriter;
    /// Bounds of the vertices written so far (+inf / -inf before the first).
    std::array<float, 3> mMin{kInf, kInf, kInf}, mMax{-kInf, -kInf, -kInf};
};

} // namespace rf
