/// @file
/// @brief Fuzz target: a graph file through loadGraphText() (YAML, variables, settings, every
/// parameter type, validateGraph) as `rangeflow run` loads it, and the same text as a settings
/// file through loadSettingsFile().
#include "engine/errors.h"
#include "engine/graph_yaml.h"
#include "tests/fuzz/fuzz_registry.h"
#include "tests/fuzz/memory_file.h"

#include <cstddef>
#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    // As if given with --var: one defined, others left to the graph's `variables:`.
    const rf::Variables vars = {{"in", "scan.pfm"}, {"k", "3"}};
    try {
        rf::loadGraphText(text, "graph.yaml", vars, rf::fuzz::fuzzRegistry());
    } catch (const rf::GraphError&) {
    }
    const rf::fuzz::MemoryFile file(data, size);
    try {
        rf::loadSettingsFile(file.path());
    } catch (const rf::GraphError&) {
    }
    return 0;
}
