/// @file
/// @brief UnitRecorder: bookkeeping moved under the lock, checkpoints and records written
/// outside it.
#include "engine/unit_recorder.h"

#include <algorithm>
#include <system_error>

namespace rf {

void UnitRecorder::recordEmission(std::size_t node, std::uint32_t stream, std::size_t port,
                                  const std::string& relative, const PayloadPtr& header,
                                  const Payload& payload, Reservation& room) {
    Unit* unit = nullptr;
    StreamInfo own;
    {
        std::lock_guard lock(mLock);
        unit = mLifecycle.unitOf(node, stream);
        // A unit that is never journaled still keeps its shards in a checkpoint when a gathering
        // node below reads them there.
        if (!unit || unit->role != UnitRole::Run || (unit->key.empty() && !mNodes[node].feedsShards))
            return;
        own = mNodes[node].streams->at(mLifecycle.familyOf(stream)).outInfo;
    }
    // Serial operators emit one call at a time per family, so the writer needs no lock.
    mLedger.append(node, mNodes[node].spec->id, *unit, own, port, relative, header, payload,
                   room);
}

void UnitRecorder::recordOutput(std::size_t node, std::uint32_t stream,
                                const std::filesystem::path& path,
                                std::optional<FileContent> content) {
    std::error_code ec;
    auto absolute = std::filesystem::absolute(path, ec).lexically_normal();
    std::lock_guard lock(mLock);
    if (Unit* unit = mLifecycle.unitOf(node, stream))
        unit->outputs.push_back(UnitOutput{std::move(absolute), content});
}

void UnitRecorder::commitOutput(std::size_t node, std::uint32_t stream,
                                std::unique_ptr<AtomicFile> file) {
    const std::filesystem::path path = file->finalPath();
    const std::optional<FileContent> content = file->content();
    // Queued before the stream closes, so before its unit's record (finish()) is queued.
    mCommits.submit(std::move(file), node);
    recordOutput(node, stream, path, content);
}

void UnitRecorder::finishCommits(RunFailure& failure) {
    try {
        mCommits.drain();
    } catch (const std::exception& e) {
        std::lock_guard lock(mLock);
        failure.note(e.what());
    }
}

void UnitRecorder::finishQueuedUnits() {
    std::vector<UnitAt> finished;
    {
        std::lock_guard lock(mLock);
        finished = mLifecycle.takeFinishedUnits();
    }
    for (const auto& [node, family] : finished) finish(node, family);
}

void UnitRecorder::finish(std::size_t node, std::uint32_t family) {
    const NodeRuntime& n = mNodes[node];
    std::vector<UnitOutput> outputs;
    std::vector<std::vector<std::string>> substreams;
    std::vector<std::filesystem::path> older;
    Unit* unit = nullptr;
    StreamInfo own;
    {
        std::lock_guard lock(mLock);
        unit = &mLifecycle.units().at({node, family});
        outputs = std::move(unit->outputs);
        unit->outputs.clear();
        substreams = std::move(unit->substreams);
        unit->substreams.clear();
        // A maker's record names its sub-streams on every port, none made included, so that a
        // rerun predicts the gathering nodes below it (RerunPlan::membersAt).
        if (n.entry->spec.makesSubstreams)
            substreams.resize(std::max(substreams.size(), n.entry->spec.outputs.size()));
        if (!unit->areSubstreamsNamed) substreams.clear();
        own = std::move(unit->own);
        // The journal names them: listing the folder per unit would cost O(units) each.
        if (!unit->key.empty() && n.spec->checkpoint)
            older = mPlan.checkpointsUnderOtherKeys(node, unit->name, unit->key);
    }
    FinishedUnit finished = mLedger.finish(node, n.spec->id, *unit, std::move(outputs),
                                           std::move(substreams), own, n.spec->checkpoint,
                                           n.feedsShards, older);
    if (finished.record) {
        // Only a maker that is neither sink nor checkpoint runs again with its record unchanged.
        const bool isMakerOnly = !n.consumers.empty() && !n.spec->checkpoint;
        const UnitRecord* known = isMakerOnly ? mPlan.recordOf(unit->key) : nullptr;
        const std::uint64_t bytes = finished.record->bytes();
        // Behind the unit's files in the queue: appended once they are durable.
        mCommits.submitAfterDurable(
            [this, known, record = std::move(*finished.record)] {
                const std::string text = record.text();
                if (!(known && UnitLedger::isSameMakerRecord(*known, text))) mJournal.append(text);
            },
            bytes, node);
    }
    if (finished.shards) {
        std::lock_guard lock(mLock);
        mActivation.registerShards(node, *finished.shards, finished.index, true);
    }
}

} // namespace rf
