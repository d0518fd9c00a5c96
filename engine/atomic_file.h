/// @file
/// @brief Files that appear under their final name only when complete: written under a temporary
/// name in the same directory, fsync'd, renamed, and the directory fsync'd. Their size and
/// CRC-32C are summed as the bytes are written, so that no one reads a file back to learn them.
#pragma once

#include "engine/file_identity.h"

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>

namespace rf {

/// Removes the temporaries that processes no longer alive left in `dir` (a run killed outright
/// cannot clean up): files named `.` + anything + `.rf-tmp.<pid>` where no process <pid> exists.
/// Temporaries of live processes are left alone. Lists the folder. Never throws.
void removeDeadTemporaries(const std::filesystem::path& dir) noexcept;

/// removeDeadTemporaries(dir) the first time this process asks for `dir` (as spelled, made
/// absolute), nothing after: writers of many files into one folder (checkpoints, voxel PLYs) list
/// it once per run instead of once per file. Remembers one path per folder, for the process's
/// life (folders, not files: a run writes into few). Thread-safe. Never throws.
void removeDeadTemporariesOnce(const std::filesystem::path& dir) noexcept;

/// fsyncs a directory, so that renames into it survive a crash: the last step of a commit, shared
/// by the files committed together (CommitQueue). A file system that cannot fsync a directory
/// (EINVAL) has nothing to do. @param forFile names what was renamed there, for messages.
/// @throw RuntimeError naming `forFile` and the directory.
void syncDirectory(const std::filesystem::path& dir, const std::filesystem::path& forFile);

/// Writes a file atomically. Not thread-safe (one writer per file).
/// Usage: AtomicFile f(path); f.write(...) / f.writeAt(...); f.commit();
/// The file's content (size and CRC-32C) is known without reading it back as long as every byte
/// is written once: appends, bytes written at an offset into a region not yet written (a header
/// left room for with resize()), and appendFrom() given the source's CRC; the CRCs of the
/// regions are combined (crc32cCombine). A byte overwritten, a shrink, or appendFrom() without
/// a CRC make it unknown (content() is then nullopt and a reader must sum the file itself).
/// If commit() is never reached (exception, crash), the final path is untouched and the
/// destructor removes the temporary (a crash leaves only a `.rf-tmp` file, never a partial final).
/// Each time another kWritebackStepBytes have been written, the kernel is asked to start writing
/// the file's dirty pages to disk (sync_file_range, without waiting), so that a large file's
/// writeback overlaps the work that produces it and commit()'s fsync finds little left to write.
class AtomicFile {
public:
    static constexpr std::uint64_t kWritebackStepBytes = 4ull << 20;

    /// Creates `<dir>/.<name>.rf-tmp.<pid>` (mode 0644), creating `<dir>` if missing; first
    /// removes dead processes' temporaries in `<dir>` if this process has not yet
    /// (removeDeadTemporariesOnce).
    /// @throw RuntimeError naming the path on failure.
    explicit AtomicFile(std::filesystem::path finalPath);
    ~AtomicFile();
    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;

    /// Appends at the current end: the furthest byte written so far, or the size last set by
    /// resize() if that came later. @throw RuntimeError naming the path, the bytes and the offset
    /// (on a full disk, how many more bytes were needed).
    void write(const void* data, std::size_t size);
    /// Writes at an absolute offset (the file grows as needed). @throw RuntimeError as write().
    void writeAt(std::uint64_t offset, const void* data, std::size_t size);
    /// Appends the first `size` bytes of the open file `fd` (read from offset 0, whatever its
    /// position), copied inside the kernel (copy_file_range) where the file systems allow it,
    /// else read and written in 1 MiB blocks. @param source names `fd` in messages.
    /// @param sourceCrc32c the CRC-32C of those bytes, if the caller summed them as it wrote
    /// them; without it the file's content becomes unknown (the bytes are not read here).
    /// @throw RuntimeError as write(), or naming `source` if it cannot be read or is shorter.
    void appendFrom(int fd, std::uint64_t size, const std::filesystem::path& source,
                    std::optional<std::uint32_t> sourceCrc32c = std::nullopt);
    /// Sets the size (sparse until written). @throw RuntimeError.
    void resize(std::uint64_t size);
    /// fsync, rename over the final path, fsync the directory. @return content() (what was
    /// published). @throw RuntimeError if any step fails (the final path then keeps its old
    /// contents unless the rename already happened).
    /// @throw std::logic_error if called twice or after a write, writeAt or resize has failed
    /// (the temporary may be incomplete, so it is never published).
    std::optional<FileContent> commit();
    /// commit() but for the directory's fsync, which the caller owes (syncDirectory) before it
    /// counts the file durable: so that many files renamed into one directory share one.
    /// @throw as commit().
    std::optional<FileContent> commitExceptDirectory();
    /// Asks the kernel to start writing what is not on disk yet (no wait), so that the fsync of
    /// a commit soon after finds it under way. Only a hint: failures show at the fsync.
    void startWriteback() noexcept;

    /// The size and CRC-32C of the bytes written so far, if every byte of the file was written
    /// once (see the class comment); nullopt otherwise.
    std::optional<FileContent> content() const;

    const std::filesystem::path& finalPath() const { return mFinal; }
    const std::filesystem::path& tempPath() const { return mTemp; }

private:
    /// A run of written bytes [offset, end) and their CRC-32C.
    struct Region {
        std::uint64_t end = 0;
        std::uint32_t crc32c = 0;
    };

    [[noreturn]] void fail(const std::string& what, int err, std::size_t missingBytes);
    void noteWritten(std::uint64_t bytes) noexcept;
    /// Adds written bytes [offset, offset + size) with their CRC to the regions, merging
    /// neighbours; overlapping bytes already written makes the content unknown.
    void noteRegion(std::uint64_t offset, std::uint64_t size, std::uint32_t crc32c);

    std::filesystem::path mFinal, mTemp;
    /// Written regions by offset, disjoint, neighbours merged: one region [0, mEnd) when the
    /// whole file is known. Appends extend the last (no search).
    std::map<std::uint64_t, Region> mRegions;
    bool mIsContentKnown = true;
    int mFd = -1;
    std::uint64_t mEnd = 0;
    std::uint64_t mWrittenSinceWriteback = 0;
    bool mCommitted = false;
    bool mFailed = false;
};

/// Writes a whole small file atomically (metrics.json, manifest.json). @throw RuntimeError.
void writeFileAtomically(const std::filesystem::path& path, const std::string& contents);

} // namespace rf
