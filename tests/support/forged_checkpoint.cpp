/// @file
/// @brief declareHugeChunk: records walked by their length prefix (stream_checkpoint.h's layout).
#include "tests/support/forged_checkpoint.h"

#include "engine/spill.h"
#include "tests/support/temp_dir.h"

#include <stdexcept>

namespace rf::test {

namespace {

constexpr std::uint64_t kMiB = 1ull << 20;
constexpr std::size_t kFileHeaderBytes = 8;
constexpr std::size_t kRecordPrefixBytes = 1 + 4;  // type, body length
constexpr std::size_t kCrcBytes = 4;

void putU32(std::string& out, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) out += static_cast<char>((v >> (8 * i)) & 0xFF);
}
void putU64(std::string& out, std::uint64_t v) {
    for (int i = 0; i < 8; ++i) out += static_cast<char>((v >> (8 * i)) & 0xFF);
}
std::uint32_t getU32(const std::string& in, std::size_t at) {
    if (at + 4 > in.size()) throw std::runtime_error("checkpoint ends inside a record");
    std::uint32_t v = 0;
    for (std::size_t i = 4; i-- > 0;) v = v << 8 | static_cast<unsigned char>(in[at + i]);
    return v;
}
std::size_t recordBytes(const std::string& in, std::size_t at) {
    return kRecordPrefixBytes + getU32(in, at + 1) + kCrcBytes;
}

} // namespace

std::string rleZstdFrame(std::uint64_t mib) {
    std::string out;
    putU32(out, 0xFD2FB528u);
    out += '\xE0';  // 8-byte content size, single segment, no checksum, no dictionary
    putU64(out, mib * kMiB);
    const std::uint64_t blocks = mib * kMiB / (128u << 10);
    for (std::uint64_t b = 0; b < blocks; ++b) {
        const std::uint32_t header = (128u << 10) << 3 | 1u << 1 | (b + 1 == blocks ? 1u : 0u);
        for (int i = 0; i < 3; ++i) out += static_cast<char>((header >> (8 * i)) & 0xFF);
        out += '\0';
    }
    return out;
}

std::uint64_t declareHugeChunk(const std::filesystem::path& path, std::uint64_t mib) {
    const std::string original = readFileBytes(path);
    const std::size_t afterOwnStream = kFileHeaderBytes + recordBytes(original, kFileHeaderBytes);
    std::size_t chunk = afterOwnStream;
    while (chunk < original.size() && original[chunk] != 'C') chunk += recordBytes(original, chunk);
    if (chunk >= original.size())
        throw std::runtime_error(path.string() + ": no chunk record to take a payload kind from");
    // Chunk body: u32 stream index, u32 kind length, kind, ...
    const std::uint32_t kindBytes = getU32(original, chunk + kRecordPrefixBytes + 4);
    const std::string kind = original.substr(chunk + kRecordPrefixBytes + 8, kindBytes);

    const std::string frame = rleZstdFrame(mib);
    std::string body;
    putU32(body, 0);
    putU32(body, kindBytes);
    body += kind;
    putU64(body, mib * kMiB);
    putU64(body, frame.size());
    body += frame;
    std::string record(1, 'C');
    putU32(record, static_cast<std::uint32_t>(body.size()));
    record += body;
    putU32(record, crc32c(record.data(), record.size()));

    std::string forged = original.substr(0, afterOwnStream) + record;
    if (forged.size() > original.size())
        throw std::runtime_error(path.string() + ": " + std::to_string(original.size()) +
                                 " bytes cannot hold a forged record of " +
                                 std::to_string(record.size()));
    forged.resize(original.size(), '\0');
    writeFileBytes(path, forged);
    return afterOwnStream;
}

} // namespace rf::test
