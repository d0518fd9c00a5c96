/// @file
/// @brief CheckpointReplay: a StreamProducer over a CheckpointReader.
#include "engine/checkpoint_replay.h"

#include "engine/errors.h"
#include "engine/stream_checkpoint.h"

#include <algorithm>
#include <optional>
#include <string>
#include <vector>

namespace rf {

namespace {

/// Sends a unit's checkpointed streams again, one chunk per produce(), each on its port.
class CheckpointReplay final : public StreamProducer {
public:
    CheckpointReplay(const std::filesystem::path& path, const PayloadCodecs& codecs, StreamInfo& own,
                     std::size_t outputPorts, std::uint64_t maxChunkBytes,
                     BufferBytesSink heldBytes)
        : mReader(path, codecs, maxChunkBytes, std::move(heldBytes)), mOutputPorts(outputPorts) {
        std::optional<CheckpointItem> first = mReader.next();
        if (!first || first->type != CheckpointItem::Type::Stream ||
            !first->relativeName.empty() || first->port != 0)
            throw RuntimeError(path.string() + ": offset 8: the unit's own stream is not declared first");
        own.header = first->info.header;
        own.expectedChunks = first->info.expectedChunks;
        own.expectedPoints = first->info.expectedPoints;
        mStreams.push_back({"", first->info.header, 0});
    }
    bool produce(Emitter& out) override {
        while (std::optional<CheckpointItem> item = mReader.next()) {
            if (item->type == CheckpointItem::Type::Stream) {
                if (item->port >= mOutputPorts)
                    throw RuntimeError(mReader.path().string() + ": stream '" + item->relativeName +
                                       "' is on output port " + std::to_string(item->port) +
                                       ", but the node has " + std::to_string(mOutputPorts));
                mStreams.resize(std::max<std::size_t>(mStreams.size(), item->streamIndex + 1));
                mStreams[item->streamIndex] = {item->relativeName, item->info.header, item->port};
                continue;
            }
            const Declared& stream = mStreams.at(item->streamIndex);
            if (stream.name.empty() && stream.port == 0)
                out.emit(std::move(item->payload));
            else
                out.emitToSubstreamOn(stream.port, stream.name, stream.header,
                                      std::move(item->payload));
            return true;
        }
        return false;
    }

private:
    struct Declared {
        std::string name;
        PayloadPtr header;
        std::size_t port = 0;
    };
    CheckpointReader mReader;
    std::size_t mOutputPorts;
    std::vector<Declared> mStreams;
};

} // namespace

std::unique_ptr<StreamProducer> makeCheckpointReplay(const std::filesystem::path& path,
                                                     const PayloadCodecs& codecs, StreamInfo& own,
                                                     std::size_t outputPorts,
                                                     std::uint64_t maxChunkBytes,
                                                     BufferBytesSink heldBytes) {
    return std::make_unique<CheckpointReplay>(path, codecs, own, outputPorts, maxChunkBytes,
                                              std::move(heldBytes));
}

} // namespace rf
