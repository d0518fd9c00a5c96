/// @file
/// @brief `rangeflow report WORKDIR`: the HTML report of the last run made again from the work
/// directory alone.
#include "engine/cli/cli.h"

#include "engine/errors.h"
#include "engine/metrics.h"
#include "engine/run_report_html.h"

#include <filesystem>
#include <optional>
#include <ostream>

namespace rf::cli {

static const char* const kReportHelp = R"(Usage: rangeflow report WORKDIR [--out PATH] [--read-bandwidth MBPS]

Writes the HTML report of the last run in WORKDIR again, from its metrics.json and timeline.json
alone (every run writes both, and report.html, at its end, also after Ctrl-C or a failure). The
page is self-contained: it opens from disk, without a network.

Options:
  --out PATH              where to write it (default WORKDIR/report.html)
  --read-bandwidth MBPS   the work directory's device read bandwidth in MB/s, for the stage
                          table's "of read bw" column (default: what the run recorded from
                          RANGEFLOW_READ_BANDWIDTH; bench/read-bandwidth.sh measures it once)
)";

int reportCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
    (void)err;
    std::filesystem::path workDir, path;
    std::optional<double> readBandwidth;
    for (std::size_t i = 0; i < args.size(); ++i) {
        const std::string& a = args[i];
        if (a == "-h" || a == "--help") {
            out << kReportHelp;
            return kExitOk;
        }
        if (a == "--out") {
            if (i + 1 >= args.size()) throw UsageError("--out needs a file path");
            path = args[++i];
        } else if (a == "--read-bandwidth") {
            if (i + 1 >= args.size()) throw UsageError("--read-bandwidth needs MB/s, e.g. 480");
            const ReadBandwidth given = readBandwidthSetting(args[++i].c_str());
            if (given.mbytesPerSecond <= 0)
                throw UsageError("--read-bandwidth '" + args[i] + "' is not a read bandwidth in "
                                 "MB/s (give e.g. 480 or 480MB/s)");
            readBandwidth = given.mbytesPerSecond;
        } else if (!a.empty() && a[0] == '-') {
            throw UsageError("unknown option '" + a + "' for 'report' (see rangeflow report --help)");
        } else if (workDir.empty()) {
            workDir = a;
        } else {
            throw UsageError("unexpected argument '" + a + "': report takes one WORKDIR");
        }
    }
    if (workDir.empty())
        throw UsageError("report needs a WORKDIR, the --work of a run (see rangeflow report --help)");
    if (!std::filesystem::is_directory(workDir))
        throw RuntimeError(workDir.string() + ": not a directory: give the --work directory of a "
                           "run");
    if (path.empty()) path = workDir / "report.html";
    writeRunReport(workDir, path, readBandwidth);
    out << "rangeflow report: wrote " << path.string() << "\n";
    return kExitOk;
}

} // namespace rf::cli
