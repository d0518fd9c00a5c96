/// @file
/// @brief Payload codec registry and byte helpers.
#include "engine/chunk.h"

#include "engine/errors.h"

#include <bit>
#include <cstring>
#include <stdexcept>

namespace rf {

static_assert(std::endian::native == std::endian::little,
              "serialization writes native little-endian fields");

void PayloadCodecs::add(ChunkKind kind, PayloadDecoder decoder) {
    if (has(kind)) throw std::logic_error("payload kind registered twice: " + std::string(kind));
    mDecoders.emplace_back(std::string(kind), std::move(decoder));
}

bool PayloadCodecs::has(ChunkKind kind) const {
    for (const auto& [name, decoder] : mDecoders)
        if (name == kind) return true;
    return false;
}

PayloadPtr PayloadCodecs::decode(ChunkKind kind, std::span<const std::byte> bytes) const {
    for (const auto& [name, decoder] : mDecoders)
        if (name == kind) return decoder(bytes);
    throw RuntimeError("no codec for payload kind '" + std::string(kind) + "'");
}

void Chunk::throwWrongType(const char* wanted) const {
    throw std::logic_error(std::string("chunk holds '") +
                           std::string(payload ? payload->kind() : "nothing") +
                           "', not the requested " + wanted);
}

void ByteWriter::raw(const void* data, std::size_t size) {
    const auto* p = static_cast<const std::byte*>(data);
    mOut.insert(mOut.end(), p, p + size);
}
void ByteWriter::u32(std::uint32_t v) { raw(&v, sizeof v); }
void ByteWriter::u64(std::uint64_t v) { raw(&v, sizeof v); }
void ByteWriter::f64(double v) { raw(&v, sizeof v); }
void ByteWriter::str(std::string_view s) {
    u32(static_cast<std::uint32_t>(s.size()));
    raw(s.data(), s.size());
}

void ByteReader::raw(void* data, std::size_t size) {
    if (size > remaining()) throw RuntimeError("truncated payload");
    if (size == 0) return;  // `data` may then be an empty vector's null pointer
    std::memcpy(data, mIn.data() + mPos, size);
    mPos += size;
}
std::uint32_t ByteReader::u32() { std::uint32_t v; raw(&v, sizeof v); return v; }
std::uint64_t ByteReader::u64() { std::uint64_t v; raw(&v, sizeof v); return v; }
double ByteReader::f64() { double v; raw(&v, sizeof v); return v; }
std::string ByteReader::str() {
    std::uint32_t n = u32();
    if (n > remaining()) throw RuntimeError("truncated payload");
    std::string s(n, '\0');
    raw(s.data(), n);
    return s;
}

} // namespace rf
