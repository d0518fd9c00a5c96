/// @file
/// @brief Fuzz target: a PLY file through parsePly(), the reader behind readPly().
#include "operators/formats/ply_format.h"
#include "engine/errors.h"

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view bytes(reinterpret_cast<const char*>(data), size);
    try {
        rf::parsePly(bytes, "mesh.ply");
    } catch (const rf::InputError&) {
    }
    return 0;
}
