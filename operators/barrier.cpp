/// @file
/// @brief `barrier`: gather a whole scan in an engine hold buffer, then emit it in order.
#include "operators/barrier.h"

#include "operators/range_image/range_image.h"

#include <stdexcept>

namespace rf {

OperatorSpec Barrier::spec() {
    return OperatorSpec{
        .op = "barrier",
        .summary = "pass a scan on only once all its tiles have arrived (holds, may spill)",
        .inputs = {{"in", kImageTileKind}},
        .outputs = {{"out", kImageTileKind}},
        .params = {},
        // Serial so that arrival order is sequence order and the hold buffer needs no lock.
        .concurrency = Concurrency::Serial,
    };
}

Barrier::Barrier(const Params& params) { (void)params; }

StreamInfo Barrier::open(const StreamInfo& in, Context& ctx) {
    mHeld = ctx.makeHoldBuffer();
    return in;
}

std::size_t Barrier::heldBytesBound(const StreamInfo& in) const {
    const ScanInfo& scan = scanInfoOf(in);
    const auto width = static_cast<std::size_t>(scan.width);
    const auto height = static_cast<std::size_t>(scan.height);
    return 3 * sizeof(float) * width * height + sizeof(ImageTile) * height;
}

std::size_t Barrier::workingBytes(const Chunk& in) const {
    (void)in;
    return 0;
}

void Barrier::process(const Chunk& in, Emitter& out) {
    (void)out;
    if (!mHeld) throw std::logic_error("barrier: process() outside open()..close()");
    mHeld->push(in.payload);
}

void Barrier::close(Emitter& out) {
    if (!mHeld) return;
    while (PayloadPtr payload = mHeld->pop()) out.emit(std::move(payload));
    // Drained: give back whatever the buffer still owns (its spill file) before the stream ends.
    mHeld.reset();
}

} // namespace rf
