/// @file
/// @brief write_pfm: output path resolution and claiming, row-band writes, commit and sidecar.
#include "operators/write_pfm.h"

#include "engine/errors.h"
#include "operators/support/output_claims.h"
#include "operators/formats/scan_sidecar.h"

#include <stdexcept>

namespace rf {

OperatorSpec WritePfm::spec() {
    ParamSpec path;
    path.name = "path";
    path.type = ParamType::String;
    path.unit = "output file";
    path.doc = "output PFM file, relative to the current directory; {scan} is replaced by the "
               "scan name (required when several scans reach this node); parents are created";
    OperatorSpec spec;
    spec.op = "write_pfm";
    spec.summary = "write each scan as a little-endian PFM plus its .json sidecar (scanner "
                   "position, transform), atomically";
    spec.inputs = {{"tiles", kImageTileKind}};
    spec.params = {path};
    // Serial: one writer per file and the row count checked at close need one call at a time.
    spec.concurrency = Concurrency::Serial;
    return spec;
}

WritePfm::WritePfm(const Params& params) : mPathPattern(params.getString("path")) {
    if (mPathPattern.empty())
        throw ParamError("path", "must name an output file, e.g. \"out/{scan}.pfm\"");
}

WritePfm::~WritePfm() {
    // The writer goes first, so its temporary is removed before another stream may claim the path.
    mWriter.reset();
    if (!mClaim.empty()) releaseOutputPath(mClaim);
}

StreamInfo WritePfm::open(const StreamInfo& in, Context& ctx) {
    (void)ctx;
    if (mWriter) throw std::logic_error("write_pfm: open() called twice on one instance");
    const ScanInfo& scan = scanInfoOf(in);
    mScan = std::static_pointer_cast<const ScanInfo>(in.header);
    mPath = resolveOutputPath(mPathPattern, scan.name);

    mClaim = claimOutputPath(mPath, scan.name, "path", "scan",
                             "to write several scans, put " + std::string(kScanPlaceholder) +
                                 " in the path, e.g. \"out/{scan}.pfm\"");

    if (scan.width < 1 || scan.width > kPfmMaxDimension || scan.height < 1 ||
        scan.height > kPfmMaxDimension)
        throw RuntimeError("'" + mPath.string() + "': scan '" + scan.name + "' is " +
                           std::to_string(scan.width) + "x" + std::to_string(scan.height) +
                           " pixels; a PFM holds 1.." + std::to_string(kPfmMaxDimension) +
                           " per side");
    // AtomicFile creates missing parent directories.
    mWriter = std::make_unique<PfmWriter>(mPath, scan.width, scan.height);
    return in;
}

void WritePfm::process(const Chunk& in, Emitter& out) {
    (void)out;
    if (!mWriter) throw std::logic_error("write_pfm: process() before open()");
    const ImageTile& tile = in.as<ImageTile>();
    if (tile.width() != mScan->width || tile.gridRows() != mScan->height)
        throw RuntimeError("'" + mPath.string() + "': a tile of a " + std::to_string(tile.width()) +
                           "x" + std::to_string(tile.gridRows()) + " grid arrived in the " +
                           std::to_string(mScan->width) + "x" + std::to_string(mScan->height) +
                           " stream of scan '" + mScan->name + "'");
    if (tile.rowCount() == 0) return;
    mWriter->writeRows(tile.firstRow(), tile.rowCount(), tile.row(0));
    mRowsWritten += tile.rowCount();
}

void WritePfm::close(Emitter& out) {
    if (!mWriter) throw std::logic_error("write_pfm: close() before open()");
    // Tiles never overlap in their own rows, so a count short of the height means lost rows; the
    // uncommitted temporary is then removed and no half-filled image appears.
    if (mRowsWritten != mScan->height)
        throw RuntimeError("'" + mPath.string() + "': received " + std::to_string(mRowsWritten) +
                           " of the " + std::to_string(mScan->height) + " rows of scan '" +
                           mScan->name + "'; the file was not written");
    mWriter->commit();
    writeScanSidecar(mPath, *mScan);
    out.recordOutput(mPath);
    out.recordOutput(sidecarPathFor(mPath));
}

std::size_t WritePfm::workingBytes(const Chunk& in) const {
    (void)in;
    return 0;
}

} // namespace rf
