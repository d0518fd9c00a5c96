/// @file
/// @brief How a rerun recognises files: inputs by metadata (absolute path, size, modification
/// time in nanoseconds: cheap, and what make-style tools trust), outputs the job wrote by content
/// (size and CRC-32C: a corrupted or replaced output is recomputed, never trusted).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

namespace rf {

/// "ABSPATH size=N mtime=NS", or "ABSPATH missing".
std::string fileIdentity(const std::filesystem::path& path);

struct FileContent {
    bool exists = false;
    std::uint64_t size = 0;
    std::uint32_t crc32c = 0;
    bool operator==(const FileContent&) const = default;
};

/// Reads the whole file (in 1 MiB blocks). A missing or unreadable file gives exists = false.
FileContent fileContent(const std::filesystem::path& path);

/// "size=N mtime=NS ctime=NS inode=I device=D", or "" for a missing file: what a rerun compares
/// before it reads an output back. Writing, truncating, renaming over or touching a file changes
/// its ctime or inode (ctime cannot be set by a user), so an equal stamp means the file is as it
/// was when journaled, and its CRC is not recomputed (git's index skips hashing the same way);
/// only a different stamp costs a full read.
std::string fileStamp(const std::filesystem::path& path);

} // namespace rf
