/// @file
/// @brief The `write_pfm` sink: each stream (scan) becomes a little-endian PFM file plus its
/// scan sidecar, so the output carries its scanner position and transform.
#pragma once

#include "engine/operator.h"
#include "engine/params.h"
#include "operators/support/output_claims.h"
#include "operators/formats/pfm_format.h"
#include "operators/range_image/range_image.h"

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>

namespace rf {

/// Writes one scan to `path` (with `{scan}` replaced by the scan name). The PFM appears under its
/// final name only when every row has arrived (atomic write); its sidecar `<path>.json` follows.
/// Serial: tiles may come in any row order, each lands at its own offset.
///
/// Two streams writing one file: open() claims the resolved path (absolute, normalised) in a
/// process-wide registry until this instance is destroyed, and a second claim is a ParamError.
/// So a graph that sends several scans to a path without `{scan}` fails when the second stream
/// opens, as long as the engine opens every stream before destroying the first one's instance.
class WritePfm final : public Operator {
public:
    static OperatorSpec spec();
    /// @throw ParamError if `path` is empty.
    explicit WritePfm(const Params& params);
    ~WritePfm() override;
    WritePfm(const WritePfm&) = delete;
    WritePfm& operator=(const WritePfm&) = delete;

    /// Resolves and claims the path, creates missing parent directories and the temporary file.
    /// @throw ParamError if another stream is writing the same path; RuntimeError if the stream
    /// has no scan header, the scan does not fit a PFM, or the file cannot be created.
    StreamInfo open(const StreamInfo& in, Context& ctx) override;
    /// Writes the tile's own rows (halos are ignored). @throw RuntimeError on a write error or a
    /// tile that does not belong to the scan's grid.
    void process(const Chunk& in, Emitter& out) override;
    /// Publishes the PFM, then writes its sidecar. @throw RuntimeError if rows are missing (no
    /// file is published then) or on an I/O error.
    void close(Emitter& out) override;
    /// Nothing is allocated per tile: rows are written straight from the input.
    std::size_t workingBytes(const Chunk& in) const override;

private:
    std::string mPathPattern;
    std::filesystem::path mPath;           ///< resolved output path, claimed by open()
    std::filesystem::path mClaim;          ///< registry key; empty until claimed
    std::shared_ptr<const ScanInfo> mScan; ///< the stream header given to open()
    std::unique_ptr<PfmWriter> mWriter;
    std::int64_t mRowsWritten = 0;
};


} // namespace rf
