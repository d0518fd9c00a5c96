/// @file
/// @brief `rangeflow report WORKDIR`: the HTML report of the last run made again from the work
/// directory alone.
#include "engine/cli/cli.h"

#include "engine/errors.h"
#include "engine/run_report_html.h"

#include <filesystem>
#include <ostream>

namespace rf::cli {

static const char* const kReportHelp = R"(Usage: rangeflow report WORKDIR [--out PATH]

Writes the HTML report of the last run in WORKDIR again, from its metrics.json and timeline.json
alone (every run writes both, and report.html, at its end, also after Ctrl-C or a failure). The
page is self-contained: it opens from disk, without a network.

Options:
  --out PATH   where to write it (default WORKDIR/report.html)
)";

int reportCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
    (void)err;
    std::filesystem::path workDir, path;
    for (std::size_t i = 0; i < args.size(); ++i) {
        const std::string& a = args[i];
        if (a == "-h" || a == "--help") {
            out << kReportHelp;
            return kExitOk;
        }
        if (a == "--out") {
            if (i + 1 >= args.size()) throw UsageError("--out needs a file path");
            path = args[++i];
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
    writeRunReport(workDir, path);
    out << "rangeflow report: wrote " << path.string() << "\n";
    return kExitOk;
}

} // namespace rf::cli
