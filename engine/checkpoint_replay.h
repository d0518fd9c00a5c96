/// @file
/// @brief Replaying a unit's checkpoint: the node sends what it sent then, stream by stream and
/// chunk by chunk in the order it was written, each on its output port, as if it ran again.
#pragma once

#include "engine/chunk.h"
#include "engine/operator.h"
#include "engine/stream_checkpoint.h"

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>

namespace rf {

/// A producer that sends one chunk per produce(). Fills `own` (header, expected counts) from the
/// checkpoint's first record, the unit's own stream. @param maxChunkBytes the room the run's
/// memory budget has for one chunk (its limit): a record declaring more is refused before
/// anything is allocated for it (CheckpointReader). @param heldBytes told what the reader's own
/// buffers hold (CheckpointReader).
/// @throw RuntimeError "PATH: offset N: ..." for a checkpoint that is unreadable, corrupted, or
/// whose first stream is not the unit's own; produce() throws the same for a later record (also
/// one whose chunk is larger than maxChunkBytes), and for a stream on an output port the node
/// does not have.
std::unique_ptr<StreamProducer> makeCheckpointReplay(const std::filesystem::path& path,
                                                     const PayloadCodecs& codecs, StreamInfo& own,
                                                     std::size_t outputPorts,
                                                     std::uint64_t maxChunkBytes,
                                                     BufferBytesSink heldBytes = {});

} // namespace rf
