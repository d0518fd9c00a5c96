/// @file
/// @brief Files that appear under their final name only when complete: written under a temporary
/// name in the same directory, fsync'd, renamed, and the directory fsync'd.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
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

/// Writes a file atomically. Not thread-safe (one writer per file).
/// Usage: AtomicFile f(path); f.write(...) / f.writeAt(...); f.commit();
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
    /// @throw RuntimeError as write(), or naming `source` if it cannot be read or is shorter.
    void appendFrom(int fd, std::uint64_t size, const std::filesystem::path& source);
    /// Sets the size (sparse until written). @throw RuntimeError.
    void resize(std::uint64_t size);
    /// fsync, rename over the final path, fsync the directory. @throw RuntimeError if any step
    /// fails (the final path then keeps its old contents unless the rename already happened).
    /// @throw std::logic_error if called twice or after a write, writeAt or resize has failed
    /// (the temporary may be incomplete, so it is never published).
    void commit();

    const std::filesystem::path& finalPath() const { return mFinal; }
    const std::filesystem::path& tempPath() const { return mTemp; }

private:
    [[noreturn]] void fail(const std::string& what, int err, std::size_t missingBytes);
    void noteWritten(std::uint64_t bytes) noexcept;

    std::filesystem::path mFinal, mTemp;
    int mFd = -1;
    std::uint64_t mEnd = 0;
    std::uint64_t mWrittenSinceWriteback = 0;
    bool mCommitted = false;
    bool mFailed = false;
};

/// Writes a whole small file atomically (metrics.json, manifest.json). @throw RuntimeError.
void writeFileAtomically(const std::filesystem::path& path, const std::string& contents);

} // namespace rf
