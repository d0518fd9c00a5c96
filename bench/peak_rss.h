/// @file
/// @brief The process's peak resident set so far, as the kernel counts it: what a machine with
/// that much memory would have had to hold (bench tools print it next to their own estimates).
#pragma once

#include <sys/resource.h>

#include <cstdint>

namespace rf {

/// Peak resident set size of this process so far, in bytes (getrusage; Linux counts KiB).
inline std::uint64_t peakRssBytes() {
    rusage usage{};
    if (getrusage(RUSAGE_SELF, &usage) != 0) return 0;
    return static_cast<std::uint64_t>(usage.ru_maxrss) * 1024;
}

} // namespace rf
