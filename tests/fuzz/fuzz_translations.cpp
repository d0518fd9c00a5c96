/// @file
/// @brief Fuzz target: a pre-alignment translation file through parseTranslations(), as
/// transform's `translations:` reads it.
#include "operators/formats/aln_format.h"
#include "engine/errors.h"

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    try {
        rf::parseTranslations(text, "translations.txt");
    } catch (const rf::InputError&) {
    }
    return 0;
}
