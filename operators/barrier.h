/// @file
/// @brief `barrier`: pass a scan on only once all of its tiles have arrived. The shape of every
/// gather-then-emit stage, and the simplest way to make a graph hold (and so spill) a whole scan.
#pragma once

#include "engine/operator.h"

#include <memory>

namespace rf {

/// Serial. process() moves each tile into a HoldBuffer (accounted, spillable); close() emits them
/// all in arrival order, which for a Serial operator is sequence order. No tile lives in a member.
class Barrier final : public Operator {
public:
    static OperatorSpec spec();
    explicit Barrier(const Params& params);

    /// Creates the hold buffer. @return `in` unchanged.
    StreamInfo open(const StreamInfo& in, Context& ctx) override;

    /// The whole scan, width * height * 12 bytes, plus one tile header per row (a tile holds at
    /// least one row). @throw RuntimeError if the stream has no ScanInfo header.
    std::size_t heldBytesBound(const StreamInfo& in) const override;

    /// 0: process() only hands the existing payload to the hold buffer.
    std::size_t workingBytes(const Chunk& in) const override;

    /// Holds `in`; emits nothing. @throw std::logic_error if called before open() or after close().
    void process(const Chunk& in, Emitter& out) override;

    /// Emits every held tile, oldest first. @throw RuntimeError if a spilled block is corrupt.
    void close(Emitter& out) override;

private:
    std::unique_ptr<HoldBuffer> mHeld;  ///< from ctx.makeHoldBuffer() in open()
};

} // namespace rf
