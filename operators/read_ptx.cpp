/// @file
/// @brief read_ptx: stream discovery (one full index pass per file) and the band producer.
#include "operators/read_ptx.h"

#include "engine/errors.h"
#include "engine/file_identity.h"
#include "operators/read_pfm.h"

#include <algorithm>
#include <cmath>

namespace rf {

namespace {

class PtxTileProducer final : public StreamProducer {
public:
    PtxTileProducer(const PtxFileIndex& file, std::shared_ptr<const PtxScanIndex> scanIndex,
                    std::shared_ptr<const ScanInfo> scan, bool applyTransform, int tileRows,
                    PtxIntensityRange intensityRange)
        : mReader(file, std::move(scanIndex), applyTransform), mScan(std::move(scan)),
          mTileRows(tileRows), mIntensityRange(intensityRange) {}

    bool produce(Emitter& out) override {
        const std::int64_t firstRow = mReader.nextRow();
        if (firstRow >= mScan->height) return false;
        const int rows =
            static_cast<int>(std::min<std::int64_t>(mTileRows, mScan->height - firstRow));
        const std::size_t pixels =
            static_cast<std::size_t>(mScan->width) * static_cast<std::size_t>(rows);
        std::vector<float> xyz(3 * pixels);
        std::vector<float> intensity(mScan->hasIntensity ? pixels : 0);
        const std::uint64_t nonFinite =
            mReader.readRows(firstRow, rows, xyz.data(),
                             mScan->hasIntensity ? intensity.data() : nullptr, mIntensityRange);
        std::uint64_t noReturn = 0;
        for (std::size_t i = 0; i < pixels; ++i) noReturn += isReturn(&xyz[3 * i]) ? 0 : 1;
        out.count("nonfinite_pixels", nonFinite);
        out.count("no_return_pixels", noReturn);
        out.emit(std::make_shared<ImageTile>(mScan, firstRow, rows, 0, 0, std::move(xyz),
                                             std::move(intensity)));
        return mReader.nextRow() < mScan->height;
    }

private:
    PtxBandReader mReader;
    std::shared_ptr<const ScanInfo> mScan;
    int mTileRows;
    PtxIntensityRange mIntensityRange;
};

} // namespace

OperatorSpec ReadPtx::spec() {
    ParamSpec path;
    path.name = "path";
    path.type = ParamType::StringList;
    path.unit = "input files";
    path.doc = "PTX files or glob patterns (\"scans/*.ptx\"), one stream per scan; a pattern's "
               "matches are read in sorted order";
    ParamSpec applyTransform;
    applyTransform.name = "apply_transform";
    applyTransform.type = ParamType::Bool;
    applyTransform.defaultValue = true;
    applyTransform.doc = "map points to the registered frame with each scan's header matrix "
                         "(the scan header records it as applied); false keeps the scanner "
                         "frame and applies nothing";
    ParamSpec intensity;
    intensity.name = "intensity";
    intensity.type = ParamType::Bool;
    intensity.defaultValue = true;
    intensity.doc = "carry each point's intensity in the tiles (normalized to 0..1), for "
                    "triangulate's confidence: intensity; false reads none and saves a quarter "
                    "of every tile";
    ParamSpec intensityRange;
    intensityRange.name = "intensity_range";
    intensityRange.type = ParamType::DoubleList;
    intensityRange.defaultValue = std::vector<double>{0, 1};
    intensityRange.doc = "[low, high]: the intensities the file uses, mapped onto 0..1 (Cyclone: "
                         "[0, 1]); a value outside is an error at its line";
    return OperatorSpec{
        .op = "read_ptx",
        .summary = "read Leica PTX scans (ASCII, column-major) as row-band tiles, top row "
                   "first; 0 0 0 points stay no return, so the grid is kept",
        .inputs = {},
        .outputs = {{"tiles", kImageTileKind}},
        .params = {path, applyTransform, intensity, intensityRange},
        .concurrency = Concurrency::Parallel,
    };
}

ReadPtx::ReadPtx(const Params& params)
    : mPatterns(params.getStringList("path")), mApplyTransform(params.getBool("apply_transform")),
      mCarriesIntensity(params.getBool("intensity")) {
    if (mPatterns.empty())
        throw ParamError("path", "needs at least one file or glob pattern, e.g. \"scans/*.ptx\"");
    const std::vector<double>& range = params.getDoubleList("intensity_range");
    if (range.size() != 2 || !std::isfinite(range[0]) || !std::isfinite(range[1]) ||
        !(range[0] < range[1]))
        throw ParamError("intensity_range", "expected two finite numbers [low, high] with "
                                            "low < high, e.g. [0, 1]");
    mIntensityRange = PtxIntensityRange{range[0], range[1]};
}

ScanInfo ptxScanInfo(const PtxScanIndex& scan, std::string name, bool applyTransform,
                     bool carriesIntensity) {
    ScanInfo info;
    info.hasIntensity = carriesIntensity;
    info.name = std::move(name);
    info.width = scan.columns;
    info.height = scan.rows;
    if (applyTransform) {
        info.scanner = scan.scannerPosition;
        // What has been applied: the file's matrix, so a later transform composes with it and
        // a sidecar written downstream says where the points came from.
        info.transform = ptxToColumnVectorMatrix(scan.fileMatrix);
    } else {
        info.scanner = {0, 0, 0};
        info.transform = kIdentity4;
    }
    return info;
}

namespace {

std::string identityOf(const std::filesystem::path& path, int scanInFile) {
    return fileIdentity(path) + " scan " + std::to_string(scanInFile);
}

} // namespace

std::vector<StreamInfo> ReadPtx::discover(Context& ctx) {
    std::vector<StreamInfo> streams;
    mSourceOfStream.clear();
    for (const std::filesystem::path& path : expandPathPatterns(mPatterns)) {
        const auto file = std::make_shared<const PtxFileIndex>(
            indexPtxFile(path, mCarriesIntensity ? &mIntensityRange : nullptr));
        const bool isMultiScan = file->scans.size() > 1;
        for (const auto& scanIndex : file->scans) {
            std::string name = path.stem().string();
            if (isMultiScan) name += "_" + std::to_string(scanIndex->scanInFile);
            const auto [it, isNew] = mSourceOfStream.emplace(name, ScanSource{file, scanIndex});
            if (!isNew)
                throw ParamError("path", "'" + it->second.file->path.string() + "' and '" +
                                             path.string() + "' both give a scan named '" + name +
                                             "'; stream names (file stem, plus _k for the k-th "
                                             "of several scans in a file) must be unique");
            const int rows = pfmTileRows(scanIndex->columns, scanIndex->rows, ctx.tileRows(),
                                         ctx.tileBytesTarget());
            StreamInfo stream;
            stream.name = name;
            stream.expectedChunks = static_cast<std::uint64_t>((scanIndex->rows + rows - 1) / rows);
            stream.expectedPoints = static_cast<std::uint64_t>(scanIndex->columns) *
                                    static_cast<std::uint64_t>(scanIndex->rows);
            stream.header = std::make_shared<const ScanInfo>(
                ptxScanInfo(*scanIndex, std::move(name), mApplyTransform, mCarriesIntensity));
            stream.sourceIdentity = identityOf(path, scanIndex->scanInFile);
            streams.push_back(std::move(stream));
        }
    }
    return streams;
}

std::string ReadPtx::currentIdentity(const StreamInfo& stream) const {
    const auto it = mSourceOfStream.find(stream.name);
    if (it == mSourceOfStream.end()) return stream.sourceIdentity;
    return identityOf(it->second.file->path, it->second.scan->scanInFile);
}

std::size_t ReadPtx::chunkBytesBound(const StreamInfo& stream, Context& ctx) const {
    const ScanInfo& scan = scanInfoOf(stream);
    const int rows = pfmTileRows(scan.width, scan.height, ctx.tileRows(), ctx.tileBytesTarget());
    return sizeof(ImageTile) + static_cast<std::size_t>(scan.width) *
                                   static_cast<std::size_t>(rows) * floatsPerPixel(scan) *
                                   sizeof(float);
}

std::unique_ptr<StreamProducer> ReadPtx::openStream(const StreamInfo& stream, Context& ctx) {
    const auto it = mSourceOfStream.find(stream.name);
    if (it == mSourceOfStream.end())
        throw std::logic_error("read_ptx: openStream for stream '" + stream.name +
                               "', which discover() did not return");
    const ScanInfo& scan = scanInfoOf(stream);
    const int rows = pfmTileRows(scan.width, scan.height, ctx.tileRows(), ctx.tileBytesTarget());
    return std::make_unique<PtxTileProducer>(
        *it->second.file, it->second.scan, std::static_pointer_cast<const ScanInfo>(stream.header),
        mApplyTransform, rows, mIntensityRange);
}

} // namespace rf
