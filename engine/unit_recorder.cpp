/// @file
/// @brief UnitRecorder: bookkeeping moved under the lock, checkpoints and records written
/// outside it.
#include "engine/unit_recorder.h"

#include <algorithm>
#include <system_error>

namespace rf {

void UnitRecorder::recordEmission(std::size_t node, std::uint32_t stream, std::size_t port,
                                  const std::string& relative, const PayloadPtr& header,
                                  const Payload& payload) {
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
    mLedger.append(mNodes[node].spec->id, *unit, own, port, relative, header, payload);
}

void UnitRecorder::recordOutput(std::size_t node, std::uint32_t stream,
                                const std::filesystem::path& path) {
    std::error_code ec;
    auto absolute = std::filesystem::absolute(path, ec).lexically_normal();
    std::lock_guard lock(mLock);
    if (Unit* unit = mLifecycle.unitOf(node, stream)) unit->outputs.push_back(std::move(absolute));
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
    std::vector<std::filesystem::path> outputs;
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
    FinishedUnit finished = mLedger.finish(n.spec->id, *unit, std::move(outputs),
                                           std::move(substreams), own, n.spec->checkpoint,
                                           n.feedsShards, older);
    // Only a maker that is neither sink nor checkpoint runs again with its record unchanged.
    const bool isMakerOnly = !n.consumers.empty() && !n.spec->checkpoint;
    const UnitRecord* known = isMakerOnly ? mPlan.recordOf(unit->key) : nullptr;
    if (!finished.record.empty() && !(known && UnitLedger::isSameMakerRecord(*known, finished.record)))
        mJournal.append(finished.record);
    if (finished.shards) {
        std::lock_guard lock(mLock);
        mActivation.registerShards(node, *finished.shards, finished.index, true);
    }
}

} // namespace rf
