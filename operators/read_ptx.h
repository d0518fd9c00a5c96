/// @file
/// @brief The `read_ptx` source: Leica PTX scans (ASCII, column-major, one or more scans per
/// file) as streams of row-band image tiles, one stream per scan, with the grid kept intact.
#pragma once

#include "engine/operator.h"
#include "engine/params.h"
#include "operators/formats/ptx_format.h"
#include "operators/range_image/range_image.h"

#include <cstddef>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace rf {

/// Reads each scan of each file named by `path` (files or glob patterns, as read_pfm) as one
/// stream. Layout and missing points follow ptx_format.h: file column c is image column c, the
/// first point of a column is the image's bottom row, `0 0 0` points stay no-return pixels in
/// place. Tiles come top row first, without halos, tileRows rows each (the last may be shorter;
/// sized as read_pfm does). Counters: `nonfinite_pixels` (points whose x, y or z is nan/inf or
/// beyond float range, read as no return) and `no_return_pixels` (every (0,0,0) pixel emitted,
/// those included).
/// Intensity (param `intensity`, default true) is carried as the tiles' intensity plane, mapped
/// from `intensity_range` onto [0, 1] (ptx_format.h), so triangulate can use it as vertex
/// confidence; a value outside the range is an error at its line. Colour is parsed and checked
/// but not stored.
///
/// Stream names: `<file stem>` for a file with one scan, `<file stem>_<k>` (k = 0, 1, ... in
/// file order) for a file with several.
///
/// Frames (param `apply_transform`):
/// - true (default): every point is mapped by the file's matrix to the registered frame; the
///   ScanInfo carries the scanner position of header line 3 and, as the transform applied so
///   far, that matrix (in range_image.h's column-vector convention: ptxToColumnVectorMatrix).
///   Registered coordinates are stored as float32 (about 7 digits: 0.5 m at 5e6 m), so for
///   georeferenced projects read with false and move the frame later.
/// - false: points stay in the scanner's own frame; the ScanInfo carries the scanner at the
///   origin and the identity transform (ScanInfo.transform is what has been applied, and nothing
///   has). The file's matrix is not applied: register such scans with a `transform` node (e.g.
///   from an .aln file).
class ReadPtx final : public Source {
public:
    static OperatorSpec spec();
    /// @throw ParamError if `path` is an empty list, or intensity_range is not two finite
    /// numbers low < high.
    explicit ReadPtx(const Params& params);

    /// Expands the patterns and indexes every file completely (one sequential pass each), so a
    /// malformed file fails here, before any tile. @throw ParamError for a pattern that matches
    /// nothing or two scans with the same stream name; InputError at the line for anything
    /// indexPtxFile() rejects.
    std::vector<StreamInfo> discover(Context& ctx) override;
    std::size_t chunkBytesBound(const StreamInfo& stream, Context& ctx) const override;
    /// Opens the scan's file again (safe to call for different streams concurrently; streams of
    /// the same file read it through separate descriptors).
    /// @throw InputError if the file changed size since discover().
    std::unique_ptr<StreamProducer> openStream(const StreamInfo& stream, Context& ctx) override;
    /// The file's identity now (path, size, modification time) and the scan's index in it.
    std::string currentIdentity(const StreamInfo& stream) const override;

private:
    struct ScanSource {
        std::shared_ptr<const PtxFileIndex> file;
        std::shared_ptr<const PtxScanIndex> scan;
    };
    std::vector<std::string> mPatterns;
    bool mApplyTransform;
    bool mCarriesIntensity;
    PtxIntensityRange mIntensityRange;
    std::map<std::string, ScanSource> mSourceOfStream; ///< filled by discover()
};

/// The stream header of one indexed scan, per the frame policy above.
ScanInfo ptxScanInfo(const PtxScanIndex& scan, std::string name, bool applyTransform,
                     bool carriesIntensity = false);

} // namespace rf
