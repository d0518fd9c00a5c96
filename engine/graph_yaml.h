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
///
/// - Top level: `variables` (optional: NAME: default value, used where no --var NAME is given),
///   `settings` (optional), `nodes` (a non-empty list). Settings: `memory` and
///   `tile_bytes` are byte sizes above 0 ("1GiB", "4096"), `threads` and `tile_rows` integers of
///   at least 1, `work` a non-empty path.
/// - A node: `id` ([A-Za-z_][A-Za-z0-9_-]*, unique), `op` (a registered op), `inputs` (a node id
///   or a list of them, one per input port; absent or empty for sources), `params` (a map).
///   An empty `inputs:` or `params:` counts as none.
/// - Unknown or repeated keys are errors everywhere, naming the valid keys.
/// - In every scalar under `params` and `settings`, `${NAME}` is replaced by the variable's value
///   (undefined ones are errors) and `$$` by `$`; a `$` followed by anything else stays as it is.
///   Replaced text is not scanned again. Ids, ops and inputs are taken literally.
/// - A scalar is then read as its parameter's declared type, whether or not it was quoted (so
///   `step: "${k}"` works): Int takes decimal integers, Double also decimals and exponents (finite
///   only), Bool `true`/`false` (any case), Size what parseByteSize takes; a String is any scalar.
///   DoubleList needs a sequence; StringList takes a scalar (a list of one) or a sequence.
///   Absent optional parameters get their defaults; a parameter given with an empty value is an
///   error.
#pragma once

#include "engine/graph.h"
#include "engine/registry.h"

#include <cstddef>
#include <map>
#include <string>

namespace rf {

using Variables = std::map<std::string, std::string>;

/// Deepest nesting of lists and maps accepted in a graph or settings file; deeper is an error
/// at the first collection past it (yaml-cpp would otherwise recurse once per level).
inline constexpr int kMaxYamlNesting = 32;
/// Largest graph or settings text read; larger is an error naming the file.
inline constexpr std::size_t kMaxYamlBytes = 16 << 20;

/// Reads, parses and validates (validateGraph) a graph file; messages name `path` as given.
/// @throw GraphError, also for a file that cannot be read ("path: cannot open graph file: ...")
/// for YAML syntax errors (at the place yaml-cpp reports), for lists and maps nested deeper than
/// kMaxYamlNesting (at the first one too deep) and for a text over kMaxYamlBytes.
GraphSpec loadGraphFile(const std::string& path, const Variables& vars, const Registry& registry);

/// Same from text; `file` names it in messages.
GraphSpec loadGraphText(const std::string& text, const std::string& file, const Variables& vars,
                        const Registry& registry);

/// Loads `config/defaults.yaml`-style settings: a map with the keys of a graph's `settings:` at
/// its top level (an empty file gives empty settings). No variables are defined, so a `${...}`
/// is an error; `$$` is still a `$`. @throw GraphError.
RunSettings loadSettingsFile(const std::string& path);

} // namespace rf
