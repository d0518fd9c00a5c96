/// @file
/// @brief A checkpoint rewritten to declare one huge chunk, as a corrupt or crafted file would:
/// for the tests that a replay refuses it before allocating, whether run in-process or by the
/// binary.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

namespace rf::test {

/// A valid zstd frame declaring `mib` MiB of zeros, held as 128 KiB RLE blocks of 4 bytes: 900
/// MiB take 29 KB, within zstd's own bound (a frame of Z bytes may hold 32768 Z).
std::string rleZstdFrame(std::uint64_t mib);

/// Rewrites the checkpoint at `path` in place, keeping its size (so the journal's record still
/// takes it as intact): its file header and first record (the unit's own stream) as they were,
/// then a chunk record of that stream whose zstd frame declares `mib` MiB (payload kind: that of
/// the file's first chunk record; CRC valid), then zeros, never read.
/// @return the forged chunk record's offset. @throw std::runtime_error if the file has no chunk
/// record or is too small to hold the forged one.
std::uint64_t declareHugeChunk(const std::filesystem::path& path, std::uint64_t mib);

} // namespace rf::test
