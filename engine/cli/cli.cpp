/// @file
/// @brief Command dispatch and the option parsing shared by the graph commands.
#include "engine/cli/cli.h"

#include "engine/cli/synth_command.h"
#include "engine/errors.h"
#include "operators/all_operators.h"

#include <cstdlib>
#include <stdexcept>
#include <ostream>

namespace rf::cli {

namespace {

const char* const kMainHelp = R"(Usage: rangeflow COMMAND [ARGS...]

Streams huge range scans through a pipeline graph in bounded memory.

Commands:
  run GRAPH       run a pipeline graph (YAML)
  validate GRAPH  check a graph without running it
  plan GRAPH      show the resolved graph, parameters and memory bounds
  status GRAPH    what a rerun on the work directory would reuse, redo or do
  submit GRAPH    run a graph as parts on a cluster scheduler (Slurm job arrays)
  report WORKDIR  write the HTML report of the last run in a work directory again
  ops [OP]        list operators with their ports and parameters
  synth           write a synthetic panoramic range scan (PFM + sidecar)

Options:
  -h, --help      show help (also: rangeflow COMMAND --help)
  --version       show the version

Exit codes: 0 ok, 1 runtime failure, 2 bad usage or bad graph.
)";

} // namespace

const char* const kGraphFlagsHelp = R"(  --var NAME=VALUE   replace ${NAME} in the graph's strings (repeatable)
  --memory SIZE      memory budget for the whole process, e.g. 1GiB, 200MiB (default 1GiB)
  --threads N        worker threads (default: all cores)
  --work DIR         work directory: journal, spill files, metrics.json (default rangeflow-work)
  --fresh            run: discard the work directory's journal and redo everything
  --tile-rows N      rows per image tile (default: tiles of about 4 MiB)
  --config FILE      settings file (default $RANGEFLOW_CONFIG, else built-in defaults)
  --progress WHEN    live progress display: auto (on a terminal), always, never, or lines
                     (one line per stage every --progress-every seconds, for logs)
  --progress-every S seconds between --progress lines reports (default 10)
  --report PATH      run: write the HTML report to PATH instead of WORK/report.html
  --part PART        run: one part of a split run, scans:K/N, voxels:K/N or final (README,
                     "Running as parts"); its own journal segment WORK/journal.d/<part>,
                     its metrics and report in WORK/parts/<part>/
  -q, --quiet        no end-of-run table
)";

const Registry& registry() {
    static const Registry instance = [] {
        Registry r;
        registerAllOperators(r);
        return r;
    }();
    return instance;
}

static int parsePositiveInt(const std::string& flag, const std::string& text) {
    try {
        std::size_t used = 0;
        long v = std::stol(text, &used);
        if (used == text.size() && v >= 1 && v <= 1'000'000) return static_cast<int>(v);
    } catch (...) {
    }
    throw UsageError(flag + " must be an integer 1..1000000, got '" + text + "'");
}

GraphOptions parseGraphOptions(const std::vector<std::string>& args, std::string_view command) {
    GraphOptions o;
    auto value = [&](std::size_t& i, const std::string& flag) -> std::string {
        if (i + 1 >= args.size()) throw UsageError(flag + " needs a value");
        return args[++i];
    };
    for (std::size_t i = 0; i < args.size(); ++i) {
        std::string a = args[i];
        std::string inlineValue;
        bool hasInline = false;
        if (a.rfind("--", 0) == 0 && a.find('=') != std::string::npos && a != "--var") {
            inlineValue = a.substr(a.find('=') + 1);
            a = a.substr(0, a.find('='));
            hasInline = true;
        }
        auto next = [&]() { return hasInline ? inlineValue : value(i, a); };
        if (a == "--var") {
            std::string kv = next();
            auto eq = kv.find('=');
            if (eq == std::string::npos || eq == 0)
                throw UsageError("--var takes NAME=VALUE, got '" + kv + "'");
            o.vars[kv.substr(0, eq)] = kv.substr(eq + 1);
        } else if (a == "--memory") {
            std::string v = next();
            auto bytes = parseByteSize(v);
            if (!bytes || *bytes < (1u << 20))
                throw UsageError("--memory must be a size of at least 1MiB such as 1GiB or 200MiB, "
                                 "got '" + v + "'");
            o.memoryBytes = *bytes;
        } else if (a == "--threads") {
            o.threads = parsePositiveInt("--threads", next());
        } else if (a == "--tile-rows") {
            o.tileRows = parsePositiveInt("--tile-rows", next());
        } else if (a == "--work") {
            o.workDir = next();
        } else if (a == "--config") {
            o.configPath = next();
        } else if (a == "--progress") {
            o.progress = next();
            if (o.progress != "auto" && o.progress != "always" && o.progress != "never" &&
                o.progress != "lines")
                throw UsageError("--progress must be auto, always, never or lines, got '" +
                                 o.progress + "'");
        } else if (a == "--progress-every") {
            const std::string v = next();
            try {
                std::size_t used = 0;
                o.progressEverySeconds = std::stod(v, &used);
                if (used != v.size()) throw std::invalid_argument(v);
            } catch (const std::exception&) {
                o.progressEverySeconds = -1;
            }
            if (!(o.progressEverySeconds >= 0.1 && o.progressEverySeconds <= 86400))
                throw UsageError("--progress-every must be seconds between 0.1 and 86400, got '" +
                                 v + "'");
        } else if (a == "--report") {
            o.reportPath = next();
            if (o.reportPath->empty()) throw UsageError("--report needs a file path");
        } else if (a == "--part") {
            o.part = parseRunPart(next());
        } else if (a == "-q" || a == "--quiet") {
            o.isQuiet = true;
        } else if (a == "--fresh") {
            o.isFresh = true;
        } else if (!a.empty() && a[0] == '-') {
            throw UsageError("unknown option '" + args[i] + "' for '" + std::string(command) +
                             "' (see rangeflow " + std::string(command) + " --help)");
        } else if (o.graphPath.empty()) {
            o.graphPath = a;
        } else {
            throw UsageError("unexpected argument '" + a + "': " + std::string(command) +
                             " takes one GRAPH");
        }
    }
    if (o.graphPath.empty())
        throw UsageError(std::string(command) + " needs a GRAPH file (see rangeflow " +
                         std::string(command) + " --help)");
    return o;
}

RunSettings builtInSettings() {
    RunSettings s;
    s.memoryBytes = 1ull << 30;
    s.workDir = "rangeflow-work";
    s.tileBytes = 4ull << 20;
    return s;
}

static void overlay(RunSettings& base, const RunSettings& top) {
    if (top.memoryBytes) base.memoryBytes = top.memoryBytes;
    if (top.threads) base.threads = top.threads;
    if (top.workDir) base.workDir = top.workDir;
    if (top.tileRows) base.tileRows = top.tileRows;
    if (top.tileBytes) base.tileBytes = top.tileBytes;
}

RunOptions resolveRunOptions(const GraphOptions& options, const GraphSpec& graph) {
    RunSettings s = builtInSettings();
    std::optional<std::string> config = options.configPath;
    if (!config)
        if (const char* env = std::getenv("RANGEFLOW_CONFIG"); env && *env) config = env;
    if (config) overlay(s, loadSettingsFile(*config));
    overlay(s, graph.settings);
    RunSettings flags;
    flags.memoryBytes = options.memoryBytes;
    flags.threads = options.threads;
    flags.workDir = options.workDir;
    flags.tileRows = options.tileRows;
    overlay(s, flags);
    RunOptions r;
    r.memoryBytes = *s.memoryBytes;
    r.threads = s.threads.value_or(0);
    r.workDir = *s.workDir;
    r.tileRows = s.tileRows.value_or(0);
    r.tileBytes = *s.tileBytes;
    return r;
}

int runCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err,
           bool errIsTty) {
    if (args.empty()) {
        err << kMainHelp;
        return kExitUsage;
    }
    const std::string& command = args[0];
    std::vector<std::string> rest(args.begin() + 1, args.end());
    try {
        if (command == "-h" || command == "--help" || command == "help") {
            out << kMainHelp;
            return kExitOk;
        }
        if (command == "--version") {
            out << "rangeflow " << RANGEFLOW_VERSION << "\n";
            return kExitOk;
        }
        if (command == "run") return runCommand(rest, out, err, errIsTty);
        if (command == "validate") return validateCommand(rest, out, err);
        if (command == "plan") return planCommand(rest, out, err);
        if (command == "status") return statusCommand(rest, out, err);
        if (command == "report") return reportCommand(rest, out, err);
        if (command == "submit") return submitCommand(rest, out, err);
        if (command == "ops") return opsCommand(rest, out, err);
        if (command == "synth") return runSynthCommand(rest, out, err);
        err << "rangeflow: unknown command '" << command << "'\n\n" << kMainHelp;
        return kExitUsage;
    } catch (const UsageError& e) {
        err << "rangeflow " << command << ": " << e.what() << "\n";
        return kExitUsage;
    } catch (const GraphError& e) {
        err << e.what() << "\n";
        return kExitUsage;
    } catch (const std::exception& e) {
        err << "rangeflow " << command << ": " << e.what() << "\n";
        return kExitFailure;
    }
}

} // namespace rf::cli
