/// @file
/// @brief `rangeflow synth`: argument parsing, the row-band loop, progress and the summary line.
#include "engine/cli/synth_command.h"

#include "engine/atomic_file.h"
#include "engine/errors.h"
#include "operators/formats/aln_format.h"
#include "operators/formats/pfm_format.h"
#include "operators/range_image/range_image.h"
#include "operators/formats/scan_sidecar.h"
#include "operators/synth/scanner.h"
#include "operators/synth/scene.h"
#include "operators/synth/sites.h"

#include <Eigen/Geometry>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <limits>
#include <numeric>
#include <optional>
#include <set>
#include <sstream>
#include <string_view>

namespace rf {
namespace {

constexpr std::string_view kHelp = R"(Usage: rangeflow synth --out FILE.pfm [options]

Writes a synthetic panoramic range scan of a built-in scene with known geometry: a small temple
(a 36 x 18 m platform of three steps, 46 columns, two cella walls) and a block on open ground,
in metres, z up; or, with --site ruins, that temple ruined, among rubble and beside a building.
The scanner imitates the seed's (section 3.1): 360 x 74.5 degrees, 40 m range,
range noise growing from 0.5 cm at 0 m to 3 cm at 40 m, 0.3% dropouts. Points are in the world
frame, as if pre-aligned (unless --move moves them); FILE.pfm.json records the scan name, size,
scanner position and horizontal field of view (360: a full panorama, whose last and first
columns are neighbours, so filter, the grid normals and triangulate join them).
Pixels without a return are (0, 0, 0). Row 0 (the top of the image) looks 37.25 degrees up.
The same arguments give the same bytes, whatever --threads.

Options:
  --out FILE.pfm     range image to write (required); its sidecar is FILE.pfm.json
  --width W          columns, 1..1000000 (default 18000)
  --height H         rows, 1..1000000 (default 3200)
  --scanner X,Y,Z    scanner position in metres, in free space (default -20,-12,1.7)
  --site NAME        the scene (default temple):
                       temple  the intact temple, the same turned by 180 degrees, with
                               colonnades that repeat every 2 m
                       ruins   8 columns gone and 8 broken, the cella walls in pieces, 9 blocks
                               of rubble around the platform and a 6 x 4 x 5 m building at
                               x -31..-25, y 17..21: no motion but the identity maps it onto
                               itself, as on a real site (for registration without pre-alignment)
  --seed S           noise and dropout seed, 0..18446744073709551615 (default 1)
  --name NAME        scan name for the sidecar (default: the file stem)
  --threads N        worker threads, 1..1024 (default: all cores)
  --noise MIN,MAX    range noise sigma in metres at 0 m and at 40 m, 0 <= MIN <= MAX <= 1
                     (default 0.005,0.03)
  --dropout F        fraction of pixels that lose their return, 0..1 (default 0.003)
  --horizontal-fov D degrees the columns cover, from +x towards +y, more than 0 and at most
                     360 (default 360, a full panorama)
  --move YAW,TX,TY,TZ[,ROLL,PITCH]
                     write the points and the scanner position moved by the rigid motion
                     M = translate(TX,TY,TZ) * rotZ(YAW) * rotY(PITCH) * rotX(ROLL) (degrees,
                     metres, about the world origin): the scan as a scanner that was not
                     pre-aligned gives it, for testing registration (default: no motion)
  --truth FILE.aln   write M^-1, the motion that maps the written points back into the world,
                     as a one-scan MeshAlign .aln (mesh line NAME.ply); needs --move
  -h, --help         show this text

Example:
  rangeflow synth --width 1800 --height 320 --out small.pfm
)";

// One band holds at most this many rows and bytes: 64 rows of the seed's 18000 columns.
constexpr int kMaxBandRows = 64;
constexpr std::size_t kMaxBandBytes = std::size_t{32} << 20;

struct SynthOptions {
    std::string outText;
    std::string name;
    int threads = 0; // 0 = TBB's default
    synth::ScannerSetup setup;
    std::optional<Eigen::Matrix4d> move;  ///< M, applied to what is written
    std::string truthText;
    std::string site = "temple";
    std::string scannerText = "-20,-12,1.7";
};

// translate(t) · Rz(yaw) · Ry(pitch) · Rx(roll): a level scanner's error is yaw and t alone.
Eigen::Matrix4d rigidMotion(const std::vector<double>& v) {
    constexpr double kRadians = 3.14159265358979323846 / 180.0;
    const double roll = v.size() > 4 ? v[4] : 0.0, pitch = v.size() > 5 ? v[5] : 0.0;
    const Eigen::Matrix3d r =
        (Eigen::AngleAxisd(v[0] * kRadians, Eigen::Vector3d::UnitZ()) *
         Eigen::AngleAxisd(pitch * kRadians, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(roll * kRadians, Eigen::Vector3d::UnitX()))
            .toRotationMatrix();
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = r;
    m.topRightCorner<3, 1>() = Eigen::Vector3d(v[1], v[2], v[3]);
    return m;
}

struct Flag {
    std::string_view name;
    std::string_view valid; // completes "--flag must be ..."
};

constexpr std::array kFlags = {
    Flag{"--out", "a path ending in .pfm"},
    Flag{"--width", "an integer 1..1000000"},
    Flag{"--height", "an integer 1..1000000"},
    Flag{"--scanner", "three numbers X,Y,Z (metres) in free space"},
    Flag{"--site", "one of: temple, ruins"},
    Flag{"--seed", "an integer 0..18446744073709551615"},
    Flag{"--name", "a non-empty scan name"},
    Flag{"--threads", "an integer 1..1024"},
    Flag{"--noise", "two numbers MIN,MAX with 0 <= MIN <= MAX <= 1 (metres)"},
    Flag{"--dropout", "a number 0..1"},
    Flag{"--horizontal-fov", "a number of degrees more than 0 and at most 360"},
    Flag{"--move", "four or six numbers YAW,TX,TY,TZ[,ROLL,PITCH] (degrees, metres)"},
    Flag{"--truth", "a path ending in .aln"},
};

[[noreturn]] void badValue(const Flag& flag, const std::string& value) {
    throw UsageError(std::string(flag.name) + " must be " + std::string(flag.valid) + ", got '" +
                     value + "'");
}

template <class Int>
Int parseInteger(const Flag& flag, const std::string& value, Int lo, Int hi) {
    Int parsed{};
    const char* end = value.data() + value.size();
    const auto [ptr, ec] = std::from_chars(value.data(), end, parsed);
    if (ec != std::errc() || ptr != end || parsed < lo || parsed > hi) badValue(flag, value);
    return parsed;
}

std::vector<double> parseNumbers(const Flag& flag, const std::string& value, std::size_t count,
                                 std::size_t orCount = 0) {
    std::vector<double> numbers;
    std::string_view rest = value;
    while (true) {
        const std::size_t comma = rest.find(',');
        const std::string_view item = rest.substr(0, comma);
        double parsed = 0;
        const auto [ptr, ec] = std::from_chars(item.data(), item.data() + item.size(), parsed);
        if (item.empty() || ec != std::errc() || ptr != item.data() + item.size() ||
            !std::isfinite(parsed)) {
            badValue(flag, value);
        }
        numbers.push_back(parsed);
        if (comma == std::string_view::npos) break;
        rest.remove_prefix(comma + 1);
    }
    if (numbers.size() != count && (orCount == 0 || numbers.size() != orCount))
        badValue(flag, value);
    return numbers;
}

bool hasPfmExtension(const std::filesystem::path& path) {
    std::string ext = path.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return ext == ".pfm" && !path.stem().empty();
}

void applyFlag(const Flag& flag, const std::string& value, SynthOptions& options) {
    synth::ScannerSetup& setup = options.setup;
    const std::string_view name = flag.name;
    if (name == "--out") {
        if (!hasPfmExtension(value)) badValue(flag, value);
        options.outText = value;
    } else if (name == "--width") {
        setup.width = parseInteger<int>(flag, value, 1, static_cast<int>(kPfmMaxDimension));
    } else if (name == "--height") {
        setup.height = parseInteger<int>(flag, value, 1, static_cast<int>(kPfmMaxDimension));
    } else if (name == "--scanner") {
        const std::vector<double> xyz = parseNumbers(flag, value, 3);
        setup.position = Eigen::Vector3d(xyz[0], xyz[1], xyz[2]);
        options.scannerText = value;
    } else if (name == "--site") {
        if (!synth::isSite(value)) badValue(flag, value);
        options.site = value;
    } else if (name == "--seed") {
        setup.seed =
            parseInteger<std::uint64_t>(flag, value, 0, std::numeric_limits<std::uint64_t>::max());
    } else if (name == "--name") {
        if (value.empty()) badValue(flag, value);
        options.name = value;
    } else if (name == "--threads") {
        options.threads = parseInteger<int>(flag, value, 1, 1024);
    } else if (name == "--noise") {
        const std::vector<double> sigma = parseNumbers(flag, value, 2);
        if (sigma[0] < 0 || sigma[0] > sigma[1] || sigma[1] > 1) badValue(flag, value);
        setup.minNoiseM = sigma[0];
        setup.maxNoiseM = sigma[1];
    } else if (name == "--dropout") {
        const double f = parseNumbers(flag, value, 1)[0];
        if (f < 0 || f > 1) badValue(flag, value);
        setup.dropoutFraction = f;
    } else if (name == "--move") {
        options.move = rigidMotion(parseNumbers(flag, value, 4, 6));
    } else if (name == "--truth") {
        const std::filesystem::path path = value;
        if (path.extension() != ".aln" || path.stem().empty()) badValue(flag, value);
        options.truthText = value;
    } else if (name == "--horizontal-fov") {
        const double degrees = parseNumbers(flag, value, 1)[0];
        if (!(degrees > 0 && degrees <= 360)) badValue(flag, value);
        setup.horizontalFovDeg = degrees;
    }
}

std::string knownFlags() {
    std::string known;
    for (const Flag& f : kFlags) known += (known.empty() ? "" : ", ") + std::string(f.name);
    return known + ", --help";
}

// Returns nullopt when help was asked for.
std::optional<SynthOptions> parseSynthArgs(const std::vector<std::string>& args) {
    SynthOptions options;
    options.setup.width = 18000;
    options.setup.height = 3200;
    options.setup.position = Eigen::Vector3d(-20, -12, 1.7);
    std::set<std::string_view> seen;
    for (std::size_t i = 0; i < args.size(); ++i) {
        const std::string& arg = args[i];
        if (arg == "-h" || arg == "--help") return std::nullopt;
        const std::size_t eq = arg.find('=');
        const std::string flagName = arg.substr(0, eq);
        const auto flag = std::find_if(kFlags.begin(), kFlags.end(),
                                       [&](const Flag& f) { return f.name == flagName; });
        if (flag == kFlags.end()) {
            throw UsageError(
                std::string(arg.starts_with("-") ? "unknown option '" : "unexpected argument '") +
                flagName + "' (known: " + knownFlags() + ")");
        }
        if (!seen.insert(flag->name).second) throw UsageError(flagName + " is given twice");
        std::string value;
        if (eq != std::string::npos) {
            value = arg.substr(eq + 1);
        } else if (i + 1 < args.size()) {
            value = args[++i];
        } else {
            throw UsageError(flagName + " needs a value: " + std::string(flag->valid));
        }
        applyFlag(*flag, value, options);
    }
    if (options.outText.empty()) throw UsageError("--out is required: the .pfm file to write");
    if (options.name.empty()) options.name = std::filesystem::path(options.outText).stem().string();
    if (!options.truthText.empty() && !options.move)
        throw UsageError("--truth writes the inverse of --move's motion, and --move is not given");
    return options;
}

synth::Scene sceneWithScanner(const SynthOptions& options) {
    synth::Scene scene = *synth::makeSite(options.site);
    if (scene.isInsideSolid(options.setup.position))
        throw UsageError("--scanner must be in free space (above the ground z = 0, outside the " +
                         std::string(options.site == "temple" ? "platform, columns, walls and block"
                                                              : "platform, columns, walls, rubble "
                                                                "and building") +
                         " of --site " + options.site + "), got '" + options.scannerText + "'");
    return scene;
}

std::string withThousands(std::int64_t n) {
    std::string digits = std::to_string(n);
    for (auto at = static_cast<std::ptrdiff_t>(digits.size()) - 3; at > 0; at -= 3)
        digits.insert(static_cast<std::size_t>(at), ",");
    return digits;
}

// A percentage rewritten in place on a terminal; silent otherwise (logs get the summary only).
class Progress {
public:
    Progress(std::ostream& err, std::int64_t totalRows)
        : mErr(err), mTotalRows(totalRows),
          mEnabled(&err == &std::cerr && isatty(STDERR_FILENO) == 1) {}
    ~Progress() {
        if (mEnabled && mLastPercent >= 0) mErr << "\r                    \r" << std::flush;
    }
    Progress(const Progress&) = delete;
    Progress& operator=(const Progress&) = delete;

    void update(std::int64_t doneRows) {
        if (!mEnabled) return;
        const auto percent = static_cast<int>(doneRows * 100 / mTotalRows);
        if (percent == mLastPercent) return;
        mLastPercent = percent;
        mErr << "\rsynth: " << percent << "%" << std::flush;
    }

private:
    std::ostream& mErr;
    std::int64_t mTotalRows;
    bool mEnabled;
    int mLastPercent = -1;
};

// In double, as transform applies matrices; a pixel without a return stays (0, 0, 0).
void moveBand(const Eigen::Matrix4d& m, float* xyz, std::size_t floats) {
    for (std::size_t k = 0; k < floats; k += 3) {
        float* p = xyz + k;
        if (!isReturn(p)) continue;
        const Eigen::Vector3d q = m.topLeftCorner<3, 3>() * Eigen::Vector3d(p[0], p[1], p[2]) +
                                  m.topRightCorner<3, 1>();
        for (Eigen::Index a = 0; a < 3; ++a) p[a] = static_cast<float>(q[a]);
    }
}

void writeTruth(const SynthOptions& options, const Eigen::Matrix4d& move) {
    Eigen::Matrix4d inverse = Eigen::Matrix4d::Identity();
    const Eigen::Matrix3d rt = move.topLeftCorner<3, 3>().transpose();
    inverse.topLeftCorner<3, 3>() = rt;
    inverse.topRightCorner<3, 1>() = -rt * move.topRightCorner<3, 1>();
    AlignmentEntry entry;
    entry.written = options.name + ".ply";
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) entry.matrix[static_cast<std::size_t>(4 * r + c)] = inverse(r, c);
    writeFileAtomically(options.truthText, formatAln({entry}));
}

std::int64_t writeScan(const synth::Scene& scene, const SynthOptions& options, std::ostream& err) {
    const synth::ScannerSetup& setup = options.setup;
    const std::filesystem::path outPath = options.outText;
    const auto rowFloats = 3 * static_cast<std::size_t>(setup.width);
    const int bandRows = static_cast<int>(
        std::clamp<std::size_t>(kMaxBandBytes / (rowFloats * sizeof(float)), 1, kMaxBandRows));
    std::vector<float> band(rowFloats * static_cast<std::size_t>(bandRows));
    std::vector<std::int64_t> rowReturns(static_cast<std::size_t>(bandRows));

    tbb::task_arena arena(options.threads > 0 ? options.threads : tbb::task_arena::automatic);
    PfmWriter writer(outPath, setup.width, setup.height);
    Progress progress(err, setup.height);
    std::int64_t returns = 0;
    for (std::int64_t first = 0; first < setup.height; first += bandRows) {
        const int rows = static_cast<int>(std::min<std::int64_t>(bandRows, setup.height - first));
        arena.execute([&] {
            tbb::parallel_for(0, rows, [&](int r) {
                const auto at = static_cast<std::size_t>(r);
                rowReturns[at] =
                    synth::scanRow(scene, setup, first + r, band.data() + at * rowFloats);
            });
        });
        if (options.move) moveBand(*options.move, band.data(), rowFloats * static_cast<std::size_t>(rows));
        writer.writeRows(first, rows, band.data());
        returns = std::accumulate(rowReturns.begin(), rowReturns.begin() + rows, returns);
        progress.update(first + rows);
    }
    writer.commit();

    ScanInfo scan;
    scan.name = options.name;
    scan.width = setup.width;
    scan.height = setup.height;
    const Eigen::Matrix4d move = options.move.value_or(Eigen::Matrix4d::Identity());
    const Eigen::Vector3d scanner = move.topLeftCorner<3, 3>() * setup.position +
                                    move.topRightCorner<3, 1>();
    scan.scanner = {scanner.x(), scanner.y(), scanner.z()};
    // A scanner that was not pre-aligned knows of no transform: its own frame is all it has.
    scan.transform = kIdentity4;
    scan.horizontalFovDeg = setup.horizontalFovDeg;
    writeScanSidecar(outPath, scan);
    if (!options.truthText.empty()) writeTruth(options, move);
    return returns;
}

} // namespace

int runSynthCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
    const auto start = std::chrono::steady_clock::now();
    std::optional<SynthOptions> options;
    std::optional<synth::Scene> scene;
    try {
        options = parseSynthArgs(args);
        if (options) scene = sceneWithScanner(*options);
    } catch (const UsageError& e) {
        err << "rangeflow synth: " << e.what() << " (see 'rangeflow synth --help')\n";
        return 2;
    }
    if (!options) {
        out << kHelp;
        return 0;
    }
    try {
        const std::int64_t returns = writeScan(*scene, *options, err);
        const double seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::ostringstream line;
        line << "wrote " << options->outText << ": " << options->setup.width << "×"
             << options->setup.height << ", "
             << withThousands(std::int64_t{options->setup.width} * options->setup.height)
             << " points, " << withThousands(returns) << " returns, in " << std::fixed
             << std::setprecision(1) << seconds << " s\n";
        out << line.str();
    } catch (const std::exception& e) {
        err << "rangeflow synth: " << e.what() << "\n";
        return 1;
    }
    return 0;
}

} // namespace rf
