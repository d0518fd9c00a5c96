/// @file
/// @brief Fuzz target: a work directory's journal, as a run opens it (Journal: framing, CRCs,
/// cutting a torn tail), as `rangeflow status` reads it (readJournalRecords), and its records'
/// JSON as the rerun plan reads them (RerunPlan). Mutated bytes seldom keep a valid CRC, so the
/// input is also read as one record per line, framed with correct CRCs: that reaches the plan.
#include "engine/errors.h"
#include "engine/graph_yaml.h"
#include "engine/journal.h"
#include "engine/rerun_plan.h"
#include "engine/spill.h"
#include "tests/fuzz/fuzz_registry.h"
#include "tests/fuzz/memory_file.h"

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

namespace {

void appendU32(std::string& out, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) out += static_cast<char>((v >> (8 * i)) & 0xff);
}

/// journal.h's record framing around each line of `text`.
std::string framedLines(std::string_view text) {
    std::string out;
    std::size_t at = 0;
    while (at < text.size()) {
        std::size_t end = text.find('\n', at);
        if (end == std::string_view::npos) end = text.size();
        const std::string_view line = text.substr(at, end - at);
        out += "RFJ1";
        appendU32(out, static_cast<std::uint32_t>(line.size()));
        appendU32(out, rf::crc32c(line.data(), line.size()));
        out += line;
        at = end + 1;
    }
    return out;
}

const rf::GraphSpec& graph() {
    static const rf::GraphSpec spec = rf::loadGraphText(
        "nodes:\n  - { id: read, op: src, params: { path: scan.pfm } }\n"
        "  - { id: half, op: half, inputs: read, params: { step: 3 } }\n"
        "  - { id: write, op: sink, inputs: half, params: { path: out } }\n",
        "fuzz.yaml", {}, rf::fuzz::fuzzRegistry());
    return spec;
}

void readJournal(const std::uint8_t* data, std::size_t size) {
    const rf::fuzz::MemoryFile file(data, size);
    const std::vector<std::string> records = rf::readJournalRecords(file.path());
    const rf::Journal journal(file.path());
    if (journal.records() != records) std::abort();  // the two readers must agree
    const rf::RerunPlan plan(graph(), rf::fuzz::fuzzRegistry(), "fuzz", records);
    (void)plan.sourceKey(0, "scan", "scan.pfm 1 2");
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    readJournal(data, size);
    const std::string framed =
        framedLines(std::string_view(reinterpret_cast<const char*>(data), size));
    readJournal(reinterpret_cast<const std::uint8_t*>(framed.data()), framed.size());
    return 0;
}
