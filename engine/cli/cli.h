/// @file
/// @brief The `rangeflow` command line: dispatch to one command per file, shared option parsing,
/// and the exit-code convention (0 ok, 1 runtime failure, 2 bad usage or bad graph).
#pragma once

#include "engine/graph.h"
#include "engine/graph_yaml.h"
#include "engine/registry.h"
#include "engine/scheduler.h"

#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

namespace rf::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

/// Runs `rangeflow ARGS...` (args exclude the program name). `out` gets results, `err` errors and
/// progress. `errIsTty` turns on the live progress display.
int runCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err,
           bool errIsTty = false);

/// The registry with every operator, built once.
const Registry& registry();

/// Options shared by run, validate and plan.
struct GraphOptions {
    std::string graphPath;
    Variables vars;
    std::optional<std::uint64_t> memoryBytes;
    std::optional<int> threads;
    std::optional<std::string> workDir;
    std::optional<int> tileRows;
    std::optional<std::string> configPath;
    bool isQuiet = false;
    bool isFresh = false;            ///< --fresh: reuse nothing from the work directory
    std::string progress = "auto";  ///< auto | always | never | lines
    double progressEverySeconds = 10;  ///< --progress lines: seconds between reports
    std::optional<std::string> reportPath;  ///< --report PATH (run)
    std::optional<RunPart> part;            ///< --part scans:K/N | voxels:K/N | final (run)
};

/// Parses GRAPH and the shared flags. @throw UsageError naming the flag and what is valid.
GraphOptions parseGraphOptions(const std::vector<std::string>& args, std::string_view command);

/// Built-in settings (identical to config/defaults.yaml, which a test checks), then the config
/// file (--config, or $RANGEFLOW_CONFIG), then the graph's settings, then the flags.
RunOptions resolveRunOptions(const GraphOptions& options, const GraphSpec& graph);

/// The built-in defaults on their own.
RunSettings builtInSettings();

int runCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream& err,
               bool errIsTty);
int validateCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);
int planCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);
int opsCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);
int statusCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);
int reportCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);
int submitCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

/// Help text shared by run/validate/plan for the graph flags.
extern const char* const kGraphFlagsHelp;

} // namespace rf::cli
