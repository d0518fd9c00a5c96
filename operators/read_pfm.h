/// @file
/// @brief The `read_pfm` source: range images (three-channel PFM + optional scan sidecar) as
/// streams of row-band image tiles, one stream per file.
#pragma once

#include "engine/operator.h"
#include "engine/params.h"

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace rf {

/// Reads each file named by `path` (files or glob patterns) as one stream named after its scan.
/// Tiles come top row first, without halos, `tileRows` rows each (the last may be shorter).
/// NaN/inf pixels become no-return (0,0,0); counters `nonfinite_pixels` (those converted) and
/// `no_return_pixels` (every (0,0,0) pixel emitted, converted ones included) are reported.
class ReadPfm final : public Source {
public:
    static OperatorSpec spec();
    /// @throw ParamError if `path` is an empty list.
    explicit ReadPfm(const Params& params);

    /// Expands the patterns, opens every file and its sidecar. Stream names are the scans'
    /// names. @throw ParamError for a pattern that matches nothing or two files with the same
    /// scan name; InputError for a missing or malformed file or sidecar.
    std::vector<StreamInfo> discover(Context& ctx) override;
    std::size_t chunkBytesBound(const StreamInfo& stream, Context& ctx) const override;
    /// Reopens the stream's file (safe to call for different streams concurrently).
    /// @throw InputError if the file changed since discover().
    std::unique_ptr<StreamProducer> openStream(const StreamInfo& stream, Context& ctx) override;
    /// The file's and its sidecar's identity now (path, size, modification time).
    std::string currentIdentity(const StreamInfo& stream) const override;

private:
    std::vector<std::string> mPatterns;
    std::map<std::string, std::filesystem::path> mFileOfStream; ///< filled by discover()
};

/// Expands each pattern with glob(3): a pattern with `*`, `?` or `[` becomes its matches in
/// byte-wise sorted order, any other entry is kept as a file path. Patterns keep their order and
/// a file named twice is kept once (first place).
/// @throw ParamError("path") for a pattern that matches nothing; RuntimeError on a glob I/O error.
std::vector<std::filesystem::path> expandPathPatterns(const std::vector<std::string>& patterns);

/// Rows per tile for a width × height image: `tileRows` if > 0, else as many rows as fit in
/// `tileBytesTarget` (at least 1); never more than `height`.
int pfmTileRows(std::int64_t width, std::int64_t height, int tileRows, std::size_t tileBytesTarget);

} // namespace rf
