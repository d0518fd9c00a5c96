/// @file
/// @brief rangeflow-bin-bench: times the bin_to_voxel kernel, binTile(), alone, against the
/// original kernel (bench/bin_tile_reference.cpp). Cuts a range image into tiles of
/// --tile-rows own rows with one halo row each side (as the engine gives bin_to_voxel), then
/// --runs times runs each kernel over every tile, alternating which goes first, and prints per
/// kernel the median points/s, by thread CPU time (the figure to trust on a loaded machine) and
/// by wall time. Every run's output (keys, points, counts, outside points) is hashed; the
/// kernels must agree on every tile, byte for byte (checked on the first run), else exit 1.
/// The image is a PFM (with its sidecar's scanner) or rendered in memory by the synthetic
/// scanner (operators/synth). Holds all tiles in memory.
///
///   rangeflow-bin-bench --pfm /tmp/big/s0.pfm --runs 5
///   rangeflow-bin-bench --height 3200 --first-row 1600 --rows 570 --kernel new
#include "bench/bin_tile_reference.h"
#include "operators/bin_to_voxel.h"
#include "operators/formats/pfm_format.h"
#include "operators/formats/scan_sidecar.h"
#include "operators/synth/scanner.h"
#include "operators/synth/scene.h"

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <exception>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

namespace {

constexpr const char* kUsage =
    "usage: rangeflow-bin-bench [--pfm FILE | --width W --height H [--seed S]] [--first-row R]\n"
    "         [--rows N] [--tile-rows 19] [--runs 5] [--origin X,Y,Z] [--size 4.2]\n"
    "         [--counts NX,NY,NZ] [--overlap 0.05] [--reach 0.1] [--outside]\n"
    "         [--kernel both|new|old]\n"
    "Defaults: the grid of graphs/mesh_full.yaml (origin -60,-52,-0.3, size 4.2, counts 19,19,3,\n"
    "overlap 0.05); a synthetic 18000 x 3200 scan from (-20,-12,1.7), all its rows.\n";

struct Options {
    std::string pfm;
    int width = 18000, height = 3200;
    std::uint64_t seed = 1;
    std::int64_t firstRow = 0, rows = -1;
    int tileRows = 19, runs = 5;
    rf::VoxelGrid grid;
    double reach = rf::kDefaultNormalReach;
    bool outside = false;
    std::string kernel = "both";
};

std::vector<double> numbers(const std::string& text, std::size_t count) {
    std::vector<double> v;
    std::stringstream in(text);
    std::string item;
    while (std::getline(in, item, ',')) v.push_back(std::stod(item));
    if (v.size() != count) throw std::invalid_argument("expected " + std::to_string(count) +
                                                       " numbers, got '" + text + "'");
    return v;
}

Options parse(int argc, char** argv) {
    Options o;
    o.grid.origin = {-60, -52, -0.3};
    o.grid.sizeMeters = 4.2;
    o.grid.counts = {19, 19, 3};
    o.grid.overlapMeters = 0.05;
    for (int k = 1; k < argc; ++k) {
        const std::string flag = argv[k];
        if (flag == "--outside") {
            o.outside = true;
            continue;
        }
        if (flag == "-h" || flag == "--help") {
            std::cout << kUsage;
            std::exit(0);
        }
        if (k + 1 >= argc) throw std::invalid_argument(flag + " needs a value");
        const std::string v = argv[++k];
        if (flag == "--pfm") o.pfm = v;
        else if (flag == "--width") o.width = std::stoi(v);
        else if (flag == "--height") o.height = std::stoi(v);
        else if (flag == "--seed") o.seed = std::stoull(v);
        else if (flag == "--first-row") o.firstRow = std::stoll(v);
        else if (flag == "--rows") o.rows = std::stoll(v);
        else if (flag == "--tile-rows") o.tileRows = std::stoi(v);
        else if (flag == "--runs") o.runs = std::stoi(v);
        else if (flag == "--size") o.grid.sizeMeters = std::stod(v);
        else if (flag == "--overlap") o.grid.overlapMeters = std::stod(v);
        else if (flag == "--reach") o.reach = std::stod(v);
        else if (flag == "--kernel") o.kernel = v;
        else if (flag == "--origin") {
            const auto c = numbers(v, 3);
            o.grid.origin = {c[0], c[1], c[2]};
        } else if (flag == "--counts") {
            const auto c = numbers(v, 3);
            for (std::size_t a = 0; a < 3; ++a) o.grid.counts[a] = static_cast<std::int32_t>(c[a]);
        } else throw std::invalid_argument("unknown flag " + flag);
    }
    if (o.tileRows < 1 || o.runs < 1) throw std::invalid_argument("--tile-rows and --runs >= 1");
    if (o.kernel != "both" && o.kernel != "new" && o.kernel != "old")
        throw std::invalid_argument("--kernel must be both, new or old");
    return o;
}

/// The source of image rows: a PFM file or the synthetic scanner.
class Rows {
public:
    explicit Rows(const Options& o) {
        if (!o.pfm.empty()) {
            mReader = std::make_unique<rf::PfmReader>(o.pfm);
            mScan = std::make_shared<rf::ScanInfo>(rf::readScanSidecar(
                o.pfm, mReader->header().width, mReader->header().height));
        } else {
            mSetup.position = Eigen::Vector3d(-20, -12, 1.7);
            mSetup.width = o.width;
            mSetup.height = o.height;
            mSetup.seed = o.seed;
            auto scan = std::make_shared<rf::ScanInfo>();
            scan->name = "synth";
            scan->width = o.width;
            scan->height = o.height;
            scan->scanner = {-20, -12, 1.7};
            mScan = std::move(scan);
        }
    }
    const std::shared_ptr<const rf::ScanInfo>& scan() const { return mScan; }
    void read(std::int64_t first, int count, float* xyz) const {
        if (mReader) {
            mReader->readRows(first, count, xyz);
            return;
        }
        const auto rowFloats = 3 * static_cast<std::size_t>(mScan->width);
        for (int r = 0; r < count; ++r)
            rf::synth::scanRow(mScene, mSetup, first + r, xyz + static_cast<std::size_t>(r) * rowFloats);
    }

private:
    std::unique_ptr<rf::PfmReader> mReader;
    rf::synth::Scene mScene = rf::synth::Scene::makeDefault();
    rf::synth::ScannerSetup mSetup;
    std::shared_ptr<const rf::ScanInfo> mScan;
};

/// FNV-1a, 64 bits.
struct Checksum {
    std::uint64_t h = 1469598103934665603ull;
    void add(const void* data, std::size_t n) {
        const auto* b = static_cast<const unsigned char*>(data);
        for (std::size_t k = 0; k < n; ++k) h = (h ^ b[k]) * 1099511628211ull;
    }
    template <class T> void add(const T& v) { add(&v, sizeof(v)); }
};

} // namespace

int main(int argc, char** argv) {
    try {
        const Options o = parse(argc, argv);
        const Rows source(o);
        const auto& scan = source.scan();
        const std::int64_t height = scan->height;
        const std::int64_t first = std::clamp<std::int64_t>(o.firstRow, 0, height);
        const std::int64_t end = o.rows < 0 ? height : std::min(height, first + o.rows);
        const auto rowFloats = 3 * static_cast<std::size_t>(scan->width);

        const auto t0 = std::chrono::steady_clock::now();
        std::vector<std::shared_ptr<const rf::ImageTile>> tiles;
        for (std::int64_t row = first; row < end; row += o.tileRows) {
            const int own = static_cast<int>(std::min<std::int64_t>(o.tileRows, end - row));
            const int above = row > 0 ? 1 : 0;
            const int below = row + own < height ? 1 : 0;
            const int stored = above + own + below;
            std::vector<float> xyz(rowFloats * static_cast<std::size_t>(stored));
            source.read(row - above, stored, xyz.data());
            tiles.push_back(std::make_shared<const rf::ImageTile>(scan, row, own, above, below,
                                                                  std::move(xyz)));
        }
        const double loadSeconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::cout << "image: " << (o.pfm.empty() ? std::string("synthetic") : o.pfm) << ", "
                  << scan->width << " x " << height << ", rows [" << first << ", " << end
                  << "), " << tiles.size() << " tiles of " << o.tileRows << " rows (loaded in "
                  << loadSeconds << " s)\n";

        struct Kernel {
            const char* name;
            decltype(&rf::binTile) run;
            std::vector<double> cpu, wall;
            std::uint64_t checksum = 0;
        };
        std::vector<Kernel> kernels;
        if (o.kernel != "old") kernels.push_back({"new", &rf::binTile, {}, {}, 0});
        if (o.kernel != "new") kernels.push_back({"old", &rf::bench::binTileOriginal, {}, {}, 0});
        rf::BinCounts total;
        // The first run's output of the first kernel, per tile, to compare the other with.
        std::vector<std::vector<std::pair<rf::VoxelKey, std::vector<rf::ShardPoint>>>> firstPieces;
        std::vector<std::vector<rf::ShardPoint>> firstOutside;
        for (int run = 0; run < o.runs; ++run)
            for (std::size_t turn = 0; turn < kernels.size(); ++turn) {
                // Alternate which kernel goes first, so neither always meets a warm or a cold
                // allocator.
                Kernel& kernel = kernels[(turn + static_cast<std::size_t>(run)) % kernels.size()];
                const bool reference = run == 0 && kernels.size() > 1 && &kernel == &kernels.front();
                const bool compare = run == 0 && &kernel != &kernels.front();
                rf::BinCounts sum;
                Checksum hash;
                double cpu = 0, wall = 0;
                for (std::size_t t = 0; t < tiles.size(); ++t) {
                    rf::BinCounts counts;
                    std::vector<rf::ShardPoint> outside;
                    timespec c0{}, c1{};
                    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
                    const auto w0 = std::chrono::steady_clock::now();
                    auto pieces = kernel.run(*tiles[t], o.grid, &counts, o.reach,
                                             o.outside ? &outside : nullptr);
                    const auto w1 = std::chrono::steady_clock::now();
                    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
                    cpu += static_cast<double>(c1.tv_sec - c0.tv_sec) +
                           1e-9 * static_cast<double>(c1.tv_nsec - c0.tv_nsec);
                    wall += std::chrono::duration<double>(w1 - w0).count();
                    sum.returns += counts.returns;
                    sum.binned += counts.binned;
                    sum.outside += counts.outside;
                    hash.add(counts);
                    hash.add(pieces.size());
                    for (const auto& [key, points] : pieces) {
                        hash.add(key);
                        hash.add(points.size());
                        hash.add(points.data(), points.size() * sizeof(rf::ShardPoint));
                    }
                    hash.add(outside.size());
                    hash.add(outside.data(), outside.size() * sizeof(rf::ShardPoint));
                    if (compare) {
                        bool same = pieces.size() == firstPieces[t].size() &&
                                    outside.size() == firstOutside[t].size() &&
                                    std::memcmp(outside.data(), firstOutside[t].data(),
                                                outside.size() * sizeof(rf::ShardPoint)) == 0;
                        for (std::size_t k = 0; same && k < pieces.size(); ++k) {
                            const auto& a = pieces[k];
                            const auto& b = firstPieces[t][k];
                            same = a.first == b.first && a.second.size() == b.second.size() &&
                                   std::memcmp(a.second.data(), b.second.data(),
                                               a.second.size() * sizeof(rf::ShardPoint)) == 0;
                        }
                        if (!same) {
                            std::cerr << "rangeflow-bin-bench: the kernels differ on tile " << t
                                      << " (rows from " << tiles[t]->firstRow() << ")\n";
                            return 1;
                        }
                    }
                    if (reference) {
                        firstPieces.push_back(std::move(pieces));
                        firstOutside.push_back(std::move(outside));
                    }
                }
                if (compare) {
                    firstPieces.clear();
                    firstOutside.clear();
                }
                if (run > 0 && hash.h != kernel.checksum) {
                    std::cerr << "rangeflow-bin-bench: run " << run + 1 << " of the " << kernel.name
                              << " kernel gave another checksum\n";
                    return 1;
                }
                kernel.checksum = hash.h;
                total = sum;
                kernel.cpu.push_back(cpu);
                kernel.wall.push_back(wall);
                std::printf("run %d %s: cpu %.3f s (%.2f M binned points/s), wall %.3f s\n",
                            run + 1, kernel.name, cpu, static_cast<double>(sum.binned) / cpu / 1e6,
                            wall);
            }
        std::printf("returns %llu, binned points %llu, outside %llu\n",
                    static_cast<unsigned long long>(total.returns),
                    static_cast<unsigned long long>(total.binned),
                    static_cast<unsigned long long>(total.outside));
        const auto median = [](std::vector<double> v) {
            std::sort(v.begin(), v.end());
            return v[v.size() / 2];
        };
        for (const Kernel& kernel : kernels) {
            const double cpu = median(kernel.cpu), wall = median(kernel.wall);
            std::printf("%s kernel, median of %d runs: cpu %.3f s = %.2f M binned points/s "
                        "(%.2f M returns/s); wall %.3f s = %.2f M binned points/s; checksum "
                        "%016llx\n",
                        kernel.name, o.runs, cpu, static_cast<double>(total.binned) / cpu / 1e6,
                        static_cast<double>(total.returns) / cpu / 1e6, wall,
                        static_cast<double>(total.binned) / wall / 1e6,
                        static_cast<unsigned long long>(kernel.checksum));
        }
        if (kernels.size() == 2) {
            if (kernels[0].checksum != kernels[1].checksum) {
                std::cerr << "rangeflow-bin-bench: the kernels' checksums differ\n";
                return 1;
            }
            std::printf("identical output; speed-up (cpu medians) %.2fx\n",
                        median(kernels[1].cpu) / median(kernels[0].cpu));
        }
    } catch (const std::exception& e) {
        std::cerr << "rangeflow-bin-bench: " << e.what() << "\n" << kUsage;
        return 2;
    }
    return 0;
}
