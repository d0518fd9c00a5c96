/// @file
/// @brief read_pfm: glob expansion, stream discovery and the tile-by-tile producer.
#include "operators/read_pfm.h"

#include "engine/errors.h"
#include "engine/file_identity.h"
#include "operators/formats/pfm_format.h"
#include "operators/range_image/range_image.h"
#include "operators/formats/scan_sidecar.h"

#include <algorithm>
#include <glob.h>

namespace rf {

namespace {

constexpr std::uint64_t kPixelBytes = 3 * sizeof(float);

bool isGlobPattern(const std::string& pattern) {
    return pattern.find_first_of("*?[") != std::string::npos;
}

std::vector<std::filesystem::path> globSorted(const std::string& pattern) {
    glob_t matches{};
    // GLOB_NOSORT: glob sorts with strcoll, which depends on the locale; we sort byte-wise so the
    // stream order is the same everywhere.
    const int rc = ::glob(pattern.c_str(), GLOB_NOSORT, nullptr, &matches);
    std::vector<std::filesystem::path> paths;
    if (rc == 0)
        for (std::size_t i = 0; i < matches.gl_pathc; ++i) paths.emplace_back(matches.gl_pathv[i]);
    ::globfree(&matches);
    if (rc == GLOB_NOMATCH) throw ParamError("path", "pattern '" + pattern + "' matches no file");
    if (rc != 0)
        throw RuntimeError("path pattern '" + pattern +
                           "': glob failed (read error or out of memory)");
    std::sort(paths.begin(), paths.end(),
              [](const auto& a, const auto& b) { return a.native() < b.native(); });
    return paths;
}

class PfmTileProducer final : public StreamProducer {
public:
    PfmTileProducer(const std::filesystem::path& file, std::shared_ptr<const ScanInfo> scan,
                    int tileRows)
        : mReader(file), mScan(std::move(scan)), mTileRows(tileRows) {
        const PfmHeader& header = mReader.header();
        if (header.width != mScan->width || header.height != mScan->height)
            throw InputError(file.string(), 0,
                             "header now says " + std::to_string(header.width) + "x" +
                                 std::to_string(header.height) + ", but " +
                                 std::to_string(mScan->width) + "x" +
                                 std::to_string(mScan->height) +
                                 " when the run started; the file changed during the run");
    }

    bool produce(Emitter& out) override {
        if (mNextRow >= mScan->height) return false;
        const int rows =
            static_cast<int>(std::min<std::int64_t>(mTileRows, mScan->height - mNextRow));
        const std::size_t pixels =
            static_cast<std::size_t>(mScan->width) * static_cast<std::size_t>(rows);
        std::vector<float> xyz(3 * pixels);
        const std::uint64_t nonFinite = mReader.readRows(mNextRow, rows, xyz.data());
        std::uint64_t noReturn = 0;
        for (std::size_t i = 0; i < pixels; ++i) noReturn += isReturn(&xyz[3 * i]) ? 0 : 1;
        out.count("nonfinite_pixels", nonFinite);
        out.count("no_return_pixels", noReturn);
        out.emit(std::make_shared<ImageTile>(mScan, mNextRow, rows, 0, 0, std::move(xyz)));
        mNextRow += rows;
        return mNextRow < mScan->height;
    }

private:
    PfmReader mReader;
    std::shared_ptr<const ScanInfo> mScan;
    int mTileRows;
    std::int64_t mNextRow = 0;
};

} // namespace

OperatorSpec ReadPfm::spec() {
    ParamSpec path;
    path.name = "path";
    path.type = ParamType::StringList;
    path.unit = "input files";
    path.doc = "PFM files or glob patterns (\"scans/*.pfm\"), one stream per file; a pattern's "
               "matches are read in sorted order; NaN/inf pixels become no return";
    OperatorSpec spec;
    spec.op = "read_pfm";
    spec.summary = "read range images (3-channel PFM + optional .json sidecar) as row-band "
                   "tiles, top row first; NaN/inf pixels are read as no return (0,0,0)";
    spec.outputs = {{"tiles", kImageTileKind}};
    spec.params = {path};
    return spec;
}

ReadPfm::ReadPfm(const Params& params) : mPatterns(params.getStringList("path")) {
    if (mPatterns.empty())
        throw ParamError("path", "needs at least one file or glob pattern, e.g. \"scans/*.pfm\"");
}

std::vector<std::filesystem::path> expandPathPatterns(const std::vector<std::string>& patterns) {
    std::vector<std::filesystem::path> files;
    for (const std::string& pattern : patterns) {
        const std::vector<std::filesystem::path> matches =
            isGlobPattern(pattern) ? globSorted(pattern)
                                   : std::vector<std::filesystem::path>{pattern};
        for (const auto& file : matches)
            if (std::find(files.begin(), files.end(), file) == files.end()) files.push_back(file);
    }
    return files;
}

int pfmTileRows(std::int64_t width, std::int64_t height, int tileRows,
                std::size_t tileBytesTarget) {
    std::int64_t rows = tileRows;
    if (rows <= 0)
        rows = std::max<std::int64_t>(
            1, static_cast<std::int64_t>(tileBytesTarget /
                                         (static_cast<std::uint64_t>(width) * kPixelBytes)));
    return static_cast<int>(std::min(rows, height));
}

namespace {

std::string identityOf(const std::filesystem::path& file) {
    return fileIdentity(file) + " " + fileIdentity(sidecarPathFor(file));
}

} // namespace

std::string ReadPfm::currentIdentity(const StreamInfo& stream) const {
    const auto it = mFileOfStream.find(stream.name);
    return it == mFileOfStream.end() ? stream.sourceIdentity : identityOf(it->second);
}

std::vector<StreamInfo> ReadPfm::discover(Context& ctx) {
    std::vector<StreamInfo> streams;
    mFileOfStream.clear();
    for (const std::filesystem::path& file : expandPathPatterns(mPatterns)) {
        const PfmReader reader(file);
        const PfmHeader& header = reader.header();
        auto scan = std::make_shared<ScanInfo>(readScanSidecar(file, header.width, header.height));
        const auto [it, isNew] = mFileOfStream.emplace(scan->name, file);
        if (!isNew)
            throw ParamError("path", "'" + it->second.string() + "' and '" + file.string() +
                                         "' are both scan '" + scan->name +
                                         "'; scan names must be unique (rename a file or set "
                                         "\"name\" in its .json sidecar)");
        const int rows =
            pfmTileRows(header.width, header.height, ctx.tileRows(), ctx.tileBytesTarget());
        StreamInfo stream;
        stream.name = scan->name;
        stream.expectedChunks = static_cast<std::uint64_t>((header.height + rows - 1) / rows);
        stream.expectedPoints =
            static_cast<std::uint64_t>(header.width) * static_cast<std::uint64_t>(header.height);
        stream.header = std::move(scan);
        stream.sourceIdentity = identityOf(file);
        streams.push_back(std::move(stream));
    }
    return streams;
}

std::size_t ReadPfm::chunkBytesBound(const StreamInfo& stream, Context& ctx) const {
    const ScanInfo& scan = scanInfoOf(stream);
    const int rows = pfmTileRows(scan.width, scan.height, ctx.tileRows(), ctx.tileBytesTarget());
    return sizeof(ImageTile) +
           static_cast<std::size_t>(scan.width) * static_cast<std::size_t>(rows) * kPixelBytes;
}

std::unique_ptr<StreamProducer> ReadPfm::openStream(const StreamInfo& stream, Context& ctx) {
    const auto it = mFileOfStream.find(stream.name);
    if (it == mFileOfStream.end())
        throw std::logic_error("read_pfm: openStream for stream '" + stream.name +
                               "', which discover() did not return");
    const ScanInfo& scan = scanInfoOf(stream);
    const int rows = pfmTileRows(scan.width, scan.height, ctx.tileRows(), ctx.tileBytesTarget());
    return std::make_unique<PfmTileProducer>(
        it->second, std::static_pointer_cast<const ScanInfo>(stream.header), rows);
}

} // namespace rf
