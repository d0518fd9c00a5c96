/// @file
/// @brief UnitLedger: checkpoint file names, emissions into checkpoints, journal records.
#include "engine/unit_ledger.h"

#include "engine/file_identity.h"
#include "engine/held_bytes.h"
#include "engine/spill.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <system_error>

namespace rf {

namespace {

/// A file name for a unit's checkpoint: readable, and distinct for distinct unit names.
std::string checkpointStem(const std::string& unitName) {
    std::string stem;
    for (char c : unitName)
        stem += std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' ? c : '_';
    char tag[16];
    std::snprintf(tag, sizeof tag, "~%08x", crc32c(unitName.data(), unitName.size()));
    return stem + tag;
}

} // namespace

void UnitLedger::start(std::size_t node, const std::string& nodeId, Unit& unit,
                       const StreamInfo& own) const {
    const auto path = unit.key.empty()
                          ? mSpillDir / "shards" / nodeId / (checkpointStem(unit.name) + ".rfck")
                          : mWorkDir / "checkpoints" / nodeId /
                                (checkpointStem(unit.name) + "." + unit.key + ".rfck");
    unit.checkpointHeld = std::make_shared<HeldBytes>(*mBudget, node);
    unit.checkpoint =
        std::make_unique<CheckpointWriter>(path, 1, HeldBytes::sinkOf(unit.checkpointHeld));
    unit.checkpointStreams[{0, ""}] = unit.checkpoint->declareStream("", own);
}

void UnitLedger::append(std::size_t node, const std::string& nodeId, Unit& unit,
                        const StreamInfo& own, std::size_t port, const std::string& relative,
                        const PayloadPtr& header, const Payload& payload,
                        Reservation& room) const {
    if (!unit.checkpoint) start(node, nodeId, unit, own);
    const HeldBytesLoan loan(*unit.checkpointHeld, room);
    auto it = unit.checkpointStreams.find({port, relative});
    if (it == unit.checkpointStreams.end()) {
        StreamInfo info;
        info.name = relative;
        info.header = header;
        const std::uint32_t index =
            unit.checkpoint->declareStream(relative, info, static_cast<std::uint32_t>(port));
        it = unit.checkpointStreams.emplace(std::make_pair(port, relative), index).first;
    }
    unit.checkpoint->append(it->second, payload);
    unit.maxChunkBytes = std::max<std::uint64_t>(unit.maxChunkBytes, payload.bytes());
}

void UnitLedger::noteSubstream(Unit& unit, std::size_t port, const std::string& fullName) {
    const std::string prefix = unit.name + "/";
    if (fullName.compare(0, prefix.size(), prefix) != 0) unit.areSubstreamsNamed = false;
    if (unit.substreams.size() <= port) unit.substreams.resize(port + 1);
    unit.substreams[port].push_back(fullName.substr(prefix.size()));
}

bool UnitLedger::isSameMakerRecord(const UnitRecord& known, const std::string& fresh) {
    const auto parsed = nlohmann::json::parse(fresh, nullptr, false);
    return parsed.is_object() &&
           known.value("node", std::string()) == parsed.value("node", std::string()) &&
           known.value("substreams", nlohmann::json()) == parsed.value("substreams", nlohmann::json());
}

std::string PendingRecord::text() const {
    nlohmann::ordered_json record;
    record["node"] = mNode;
    record["unit"] = mUnit;
    record["key"] = mKey;
    nlohmann::ordered_json list = nlohmann::ordered_json::array();
    for (const auto& output : mOutputs) {
        const FileContent content = output.content ? *output.content : fileContent(output.path);
        list.push_back({{"path", output.path.string()},
                        {"size", content.size},
                        {"crc32c", content.crc32c},
                        {"stamp", fileStamp(output.path)}});
    }
    record["outputs"] = std::move(list);
    if (!mSubstreams.empty()) record["substreams"] = mSubstreams;
    if (mHasCheckpoint)
        record["checkpoint"] = {{"path", mCheckpointPath},
                                {"size", mCheckpointSize},
                                {"max_chunk_bytes", mMaxChunkBytes}};
    return record.dump();
}

std::uint64_t PendingRecord::bytes() const {
    std::uint64_t bytes = sizeof(PendingRecord) + mNode.size() + mUnit.size() + mKey.size() +
                          mCheckpointPath.size();
    for (const auto& output : mOutputs) bytes += sizeof(UnitOutput) + output.path.native().size();
    for (const auto& port : mSubstreams)
        for (const auto& name : port) bytes += sizeof(std::string) + name.size();
    return bytes;
}

FinishedUnit UnitLedger::finish(std::size_t node, const std::string& nodeId, Unit& unit,
                                std::vector<UnitOutput> outputs,
                                std::vector<std::vector<std::string>> substreams,
                                const StreamInfo& own, bool isCheckpointNode, bool keepsShards,
                                const std::vector<std::filesystem::path>& olderCheckpoints) const {
    FinishedUnit finished;
    const bool isJournaled = !unit.key.empty();
    PendingRecord record;
    record.mNode = nodeId;
    record.mUnit = unit.name;
    record.mKey = unit.key;
    record.mOutputs = std::move(outputs);
    record.mSubstreams = std::move(substreams);
    if (isCheckpointNode) {
        if (!unit.checkpoint) start(node, nodeId, unit, own);
        const auto path = unit.checkpoint->finalPath();
        const std::uint64_t size = unit.checkpoint->commit();
        const auto finalPath = std::filesystem::absolute(path).lexically_normal();
        if (keepsShards) {
            finished.index = unit.checkpoint->index();
            finished.shards = ShardSegment{finalPath, unit.name, unit.key, unit.maxChunkBytes};
        }
        unit.checkpoint.reset();
        if (isJournaled) {
            for (const auto& old : olderCheckpoints) {
                std::error_code ec;
                if (old != finalPath) std::filesystem::remove(old, ec);
            }
            record.mHasCheckpoint = true;
            record.mCheckpointPath = finalPath.string();
            record.mCheckpointSize = size;
            record.mMaxChunkBytes = unit.maxChunkBytes;
        }
    }
    if (isJournaled) finished.record = std::move(record);
    return finished;
}

} // namespace rf
