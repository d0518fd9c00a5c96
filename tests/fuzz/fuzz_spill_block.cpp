/// @file
/// @brief Fuzz target: one spill block through decodeSpillBlock(), the check and decompression
/// SpillFile::read() applies to the bytes it reads back. The engine knows each block's raw size
/// from its ref; here it is taken from the block's own field (up to 1 MiB). Each input is read as
/// given and with its trailing CRC made right, so the fuzzer reaches the zstd frame.
#include "engine/errors.h"
#include "engine/spill.h"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace {

constexpr std::size_t kPrefixBytes = 12;  ///< magic, version, kind length
constexpr std::uint64_t kMaxRaw = 1 << 20;

std::uint64_t load(const std::uint8_t* p, int bytes) {
    std::uint64_t v = 0;
    for (int i = 0; i < bytes; ++i) v |= std::uint64_t{p[i]} << (8 * i);
    return v;
}

void decode(const std::uint8_t* data, std::size_t size) {
    std::uint64_t raw = 0;
    if (size >= kPrefixBytes) {
        const std::uint64_t kindBytes = load(data + 8, 4);
        const std::uint64_t rawAt = kPrefixBytes + kindBytes + 12;
        if (kindBytes <= 64 && rawAt + 8 <= size) raw = load(data + rawAt, 8);
    }
    if (raw > kMaxRaw) raw = 0;
    try {
        rf::decodeSpillBlock(data, size, raw, "fuzz.000000.spill", 0);
    } catch (const rf::SpillCorruption&) {
    }
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    decode(data, size);
    if (size < 4) return 0;
    std::vector<std::uint8_t> fixed(data, data + size);
    const std::uint32_t crc = rf::crc32c(fixed.data(), size - 4);
    for (int i = 0; i < 4; ++i) fixed[size - 4 + std::size_t(i)] = std::uint8_t(crc >> (8 * i));
    decode(fixed.data(), fixed.size());
    return 0;
}
