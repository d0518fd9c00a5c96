/// @file
/// @brief The unit of data that moves between operators: an immutable, typed payload with its
/// stream and sequence number. The engine never looks inside a payload; it only asks its kind,
/// its size (for the memory budget) and how to turn it into bytes and back (for spilling).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace rf {

/// Name of a payload type ("image_tile", later "voxel_shard", "mesh"). Port types are checked by
/// comparing kinds when a graph loads. Kinds are string literals with static storage.
using ChunkKind = std::string_view;

/// Immutable data carried by a chunk. Shared (read-only) between the consumers of an edge, so an
/// implementation must not change after construction.
class Payload {
public:
    virtual ~Payload() = default;

    /// The kind this payload is, equal to a registered codec's kind.
    virtual ChunkKind kind() const = 0;

    /// Heap bytes this payload holds; what the memory budget accounts. Must not change.
    virtual std::size_t bytes() const = 0;

    /// Domain items in this payload, for throughput figures (points for an image tile). 0 if none.
    virtual std::uint64_t points() const { return 0; }

    /// Appends a self-contained encoding of this payload to `out`; `decode` of the same kind must
    /// rebuild an equal payload from exactly those bytes.
    virtual void serialize(std::vector<std::byte>& out) const = 0;
};

using PayloadPtr = std::shared_ptr<const Payload>;

/// Rebuilds a payload from its serialized bytes. @throw RuntimeError when the bytes are malformed.
using PayloadDecoder = std::function<PayloadPtr(std::span<const std::byte>)>;

/// kind → decoder, filled once at start-up (before any run) and read-only afterwards.
class PayloadCodecs {
public:
    /// @throw std::logic_error if the kind is registered twice.
    void add(ChunkKind kind, PayloadDecoder decoder);
    /// @throw RuntimeError if the kind is unknown.
    PayloadPtr decode(ChunkKind kind, std::span<const std::byte> bytes) const;
    bool has(ChunkKind kind) const;

private:
    std::vector<std::pair<std::string, PayloadDecoder>> mDecoders;
};

/// One payload on one edge: which stream (e.g. which scan) it belongs to, and its position in that
/// stream. Sequence numbers on an edge are dense (0, 1, 2, ...) per stream and in delivery order.
struct Chunk {
    std::uint32_t stream = 0;
    std::uint64_t seq = 0;
    PayloadPtr payload;

    std::size_t bytes() const { return payload ? payload->bytes() : 0; }

    /// The payload as its concrete type. @throw std::logic_error if it is another type.
    template <class T>
    const T& as() const {
        auto* typed = dynamic_cast<const T*>(payload.get());
        if (!typed) throwWrongType(typeid(T).name());
        return *typed;
    }

private:
    [[noreturn]] void throwWrongType(const char* wanted) const;
};

/// Little helpers for payload serialization: fixed-width little-endian fields.
class ByteWriter {
public:
    explicit ByteWriter(std::vector<std::byte>& out) : mOut(out) {}
    void u32(std::uint32_t v);
    void u64(std::uint64_t v);
    void f64(double v);
    void str(std::string_view s);
    void raw(const void* data, std::size_t size);

private:
    std::vector<std::byte>& mOut;
};

/// Reads what ByteWriter wrote. Every read checks the remaining size.
/// @throw RuntimeError("truncated payload") when the input is shorter than a read asks for.
class ByteReader {
public:
    explicit ByteReader(std::span<const std::byte> in) : mIn(in) {}
    std::uint32_t u32();
    std::uint64_t u64();
    double f64();
    std::string str();
    void raw(void* data, std::size_t size);
    std::size_t remaining() const { return mIn.size() - mPos; }

private:
    std::span<const std::byte> mIn;
    std::size_t mPos = 0;
};

} // namespace rf
