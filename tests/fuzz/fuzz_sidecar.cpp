/// @file
/// @brief Fuzz target: a scan sidecar's JSON through parseScanSidecar(), as read_pfm reads
/// `<scan>.pfm.json`.
#include "operators/formats/scan_sidecar.h"
#include "engine/errors.h"

#include <cstddef>
#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    try {
        rf::parseScanSidecar(text, "scan.pfm.json", "scan", 4, 3);
    } catch (const rf::InputError&) {
    }
    return 0;
}
