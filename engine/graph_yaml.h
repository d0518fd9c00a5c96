/// @file
/// @brief YAML → GraphSpec. Variables `${NAME}` in any string are replaced from `vars`; parameters
/// are checked against the op's ParamSpec as they are read. Every error carries file:line:col
/// (1-based) of the YAML node at fault.
///
/// Format:
/// @code
/// settings: { memory: 1GiB, threads: 2, work: /tmp/run, tile_rows: 64, tile_bytes: 4MiB }
/// nodes:
///   - { id: read,  op: read_pfm,  params: { path: "${in}" } }
///   - { id: half,  op: subsample, inputs: [read], params: { step: 2 } }
/// @endcode
#pragma once

#include "engine/graph.h"
#include "engine/registry.h"

#include <map>
#include <string>

namespace rf {

using Variables = std::map<std::string, std::string>;

/// Parses and validates (validateGraph) a graph file. @throw GraphError.
GraphSpec loadGraphFile(const std::string& path, const Variables& vars, const Registry& registry);

/// Same from text; `file` names it in messages.
GraphSpec loadGraphText(const std::string& text, const std::string& file, const Variables& vars,
                        const Registry& registry);

/// Loads `config/defaults.yaml`-style settings (same keys as a graph's `settings:`).
/// @throw GraphError.
RunSettings loadSettingsFile(const std::string& path);

} // namespace rf
