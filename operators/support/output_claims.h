/// @file
/// @brief Output paths of sinks: `{scan}` patterns, and the files being written in this process,
/// each claimed by the stream writing it.
/// Sink instances (one per stream) never see each other, so this is the one place where two
/// streams aiming at the same file can meet, and the second is refused instead of overwriting.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

namespace rf {

/// The placeholder output paths may contain, replaced by the stream's scan name.
inline constexpr std::string_view kScanPlaceholder = "{scan}";

/// `pattern` with every `{scan}` replaced by `scanName`.
std::filesystem::path resolveOutputPath(std::string_view pattern, std::string_view scanName);

/// Claims `path` (made absolute and normal) for `owner`.
/// @throw ParamError on `param`: "'<path>' is already being written for <noun> '<other>'
/// (<noun> '<owner>' would overwrite it); <hint>". Thread-safe.
/// @return the normalised path to pass to releaseOutputPath().
std::filesystem::path claimOutputPath(const std::filesystem::path& path, const std::string& owner,
                                      std::string_view param, std::string_view ownerNoun,
                                      std::string_view hint);

/// Gives the claim up (the file is complete or abandoned). Thread-safe.
void releaseOutputPath(const std::filesystem::path& claimed);

} // namespace rf
