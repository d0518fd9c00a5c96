/// @file
/// @brief rangeflow-pfm2ptx: writes a PFM scan (and its sidecar's scanner position) as a Leica
/// PTX file, so the PTX path can be benchmarked on the synthetic scans. Intensity is made up
/// from the range, as a scanner's falls with distance: 1 − range / 60 m, at least 0.05. Holds
/// the whole image in memory (PTX is column-major, PFM row-major): for bench inputs only.
///
///   rangeflow-pfm2ptx scan.pfm scan.ptx
#include "operators/formats/pfm_format.h"
#include "operators/formats/scan_sidecar.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <iostream>
#include <vector>

int main(int argc, char** argv) {
    if (argc != 3) {
        std::cerr << "usage: rangeflow-pfm2ptx SCAN.pfm OUT.ptx\n";
        return 2;
    }
    try {
        const rf::PfmReader reader(argv[1]);
        const std::int64_t w = reader.header().width, h = reader.header().height;
        std::vector<float> xyz(static_cast<std::size_t>(3 * w * h));
        reader.readRows(0, static_cast<int>(h), xyz.data());
        const rf::ScanInfo scan = rf::readScanSidecar(argv[1], w, h);
        std::FILE* out = std::fopen(argv[2], "w");
        if (!out) {
            std::perror(argv[2]);
            return 1;
        }
        const auto& s = scan.scanner;
        std::fprintf(out, "%lld\n%lld\n%.17g %.17g %.17g\n1 0 0\n0 1 0\n0 0 1\n", (long long)w,
                     (long long)h, s[0], s[1], s[2]);
        std::fprintf(out, "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
        for (std::int64_t c = 0; c < w; ++c)
            for (std::int64_t k = 0; k < h; ++k) {
                const float* p = xyz.data() + 3 * ((h - 1 - k) * w + c);
                if (p[0] == 0 && p[1] == 0 && p[2] == 0) {
                    std::fputs("0 0 0 0.5\n", out);
                    continue;
                }
                const double range = std::sqrt((p[0] - s[0]) * (p[0] - s[0]) +
                                               (p[1] - s[1]) * (p[1] - s[1]) +
                                               (p[2] - s[2]) * (p[2] - s[2]));
                std::fprintf(out, "%.9g %.9g %.9g %.4f\n", p[0], p[1], p[2],
                             std::max(0.05, 1.0 - range / 60.0));
            }
        if (std::fclose(out) != 0) {
            std::perror(argv[2]);
            return 1;
        }
    } catch (const std::exception& e) {
        std::cerr << "rangeflow-pfm2ptx: " << e.what() << "\n";
        return 1;
    }
    return 0;
}
