/// @file
/// @brief Fuzz target: a MeshAlign .aln file through parseAln(), as transform's `aln:` reads
/// it; what parses is written back with formatAln() when it can be and must parse again.
#include "operators/formats/aln_format.h"
#include "engine/errors.h"

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    std::vector<rf::AlignmentEntry> entries;
    try {
        entries = rf::parseAln(text, "scans.aln");
    } catch (const rf::InputError&) {
        return 0;
    }
    std::string written;
    try {
        written = rf::formatAln(entries);
    } catch (const std::invalid_argument&) {
        return 0;  // a mesh line MeshLab could not read back: formatAln refuses it, as it says
    }
    // The writer's promise: what it writes, the parser reads back to the same matrices.
    const auto again = rf::parseAln(written, "rewritten.aln");
    if (again.size() != entries.size()) std::abort();
    for (std::size_t i = 0; i < entries.size(); ++i)
        if (again[i].matrix != entries[i].matrix || again[i].name != entries[i].name) std::abort();
    return 0;
}
