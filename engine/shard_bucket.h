/// @file
/// @brief The hash bucket of a group (a voxel): a checkpoint files its sub-streams' index entries
/// by the bucket of the group each joins, and part K of N of the per-group phase holds the
/// buckets b with b mod N = K - 1. So a part reads only its own buckets' entries from each
/// checkpoint above it, and the bucket count is fixed (never N), so that checkpoints written by
/// any run serve parts of any N.
#pragma once

#include <cstdint>
#include <string_view>

namespace rf {

/// Parts of the per-group phase are at most this many (more would hold nothing). A power of two,
/// so that for N a power of two up to it a group's part is its name's hash mod N.
inline constexpr std::uint32_t kShardBuckets = 4096;

/// FNV-1a: fixed by this file, unlike std::hash, so every build and host agrees.
constexpr std::uint64_t fnv1a(std::string_view text) {
    std::uint64_t h = 1469598103934665603ull;
    for (const char c : text) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
    return h;
}

/// The bucket of the group named `groupName`.
constexpr std::uint32_t shardBucketOf(std::string_view groupName) {
    return static_cast<std::uint32_t>(fnv1a(groupName) % kShardBuckets);
}

/// The group a sub-stream named `name` joins at a node that gathers by sub-stream name: the part
/// of its name after the last '/' (all of it without one).
constexpr std::string_view groupNameOf(std::string_view name) {
    const auto slash = name.rfind('/');
    return slash == std::string_view::npos ? name : name.substr(slash + 1);
}

} // namespace rf
