/// @file
/// @brief RunPart parsing and labels, phases from the graph's structure, slices.
#include "engine/run_part.h"

#include "engine/errors.h"
#include "engine/shard_bucket.h"

#include <algorithm>
#include <charconv>

namespace rf {

std::string_view phaseWord(PartPhase phase) {
    switch (phase) {
    case PartPhase::Inputs: return "scans";
    case PartPhase::Groups: return "voxels";
    case PartPhase::Final: return "final";
    case PartPhase::Whole: break;
    }
    return "";
}

std::string RunPart::label() const {
    if (phase == PartPhase::Final || phase == PartPhase::Whole) return std::string(phaseWord(phase));
    return std::string(phaseWord(phase)) + "-" + std::to_string(index) + "-of-" + std::to_string(count);
}

std::string RunPart::flag() const {
    if (phase == PartPhase::Final || phase == PartPhase::Whole) return std::string(phaseWord(phase));
    return std::string(phaseWord(phase)) + ":" + std::to_string(index) + "/" + std::to_string(count);
}

namespace {

bool parseCount(std::string_view text, int& value) {
    const auto* end = text.data() + text.size();
    const auto [at, ec] = std::from_chars(text.data(), end, value);
    return ec == std::errc() && at == end && value >= 1 && value <= 100000;
}

} // namespace

RunPart parseRunPart(std::string_view text) {
    const std::string usage = "--part takes scans:K/N, voxels:K/N (K-th of N slices, 1 <= K <= N "
                              "<= 100000) or final, got '" + std::string(text) + "'";
    RunPart part;
    if (text == "final") {
        part.phase = PartPhase::Final;
        return part;
    }
    const auto colon = text.find(':');
    const auto slash = text.find('/');
    if (colon == std::string_view::npos || slash == std::string_view::npos || slash < colon)
        throw UsageError(usage);
    const std::string_view word = text.substr(0, colon);
    if (word == phaseWord(PartPhase::Inputs)) part.phase = PartPhase::Inputs;
    else if (word == phaseWord(PartPhase::Groups)) part.phase = PartPhase::Groups;
    else throw UsageError(usage);
    if (!parseCount(text.substr(colon + 1, slash - colon - 1), part.index) ||
        !parseCount(text.substr(slash + 1), part.count) || part.index > part.count)
        throw UsageError(usage);
    if (part.phase == PartPhase::Groups && part.count > static_cast<int>(kShardBuckets))
        throw UsageError("--part " + std::string(text) + ": the voxels phase splits into at most " +
                         std::to_string(kShardBuckets) + " parts (voxels are dealt to parts in " +
                         std::to_string(kShardBuckets) + " hash buckets, so more would hold "
                         "nothing): take N <= " + std::to_string(kShardBuckets));
    return part;
}

std::filesystem::path partRunDir(const std::filesystem::path& workDir, const RunPart& part) {
    return part.isWhole() ? workDir : workDir / "parts" / part.label();
}

bool rangeSliceHolds(std::size_t rank, std::size_t total, int index, int count) {
    const auto n = static_cast<std::uint64_t>(total);
    const auto k = static_cast<std::uint64_t>(index);
    const auto c = static_cast<std::uint64_t>(count);
    return (k - 1) * n / c <= rank && rank < k * n / c;
}

int hashSliceOf(const std::string& name, int count) {
    return bucketSliceOf(shardBucketOf(name), count);
}

int bucketSliceOf(std::uint32_t bucket, int count) {
    return static_cast<int>(bucket % static_cast<std::uint32_t>(count)) + 1;
}

PartPhases::PartPhases(const GraphSpec& graph, const Registry& registry) : mGraph(graph) {
    const std::size_t count = graph.nodes.size();
    mPhase.assign(count, PartPhase::Final);
    mIsCut.assign(count, false);
    std::map<std::string, std::size_t> indexOf;
    for (std::size_t i = 0; i < count; ++i) indexOf[graph.nodes[i].id] = i;
    for (std::size_t i : graph.topologicalOrder()) {
        const NodeSpec& n = graph.nodes[i];
        if (n.inputs.empty()) {
            mPhase[i] = PartPhase::Inputs;
            continue;
        }
        PartPhase above = PartPhase::Inputs;
        for (std::size_t k = 0; k < n.inputs.size(); ++k)
            above = std::max(above, mPhase[indexOf.at(splitInputRef(n.inputs[k]).first)]);
        const OperatorEntry* entry = registry.find(n.op);
        const Gather gather = entry ? entry->spec.gather : Gather::PerStream;
        if (gather == Gather::PerStream) mPhase[i] = above;
        else if (gather == Gather::BySubstreamName && above == PartPhase::Inputs)
            mPhase[i] = PartPhase::Groups;
        else mPhase[i] = PartPhase::Final;
        for (std::size_t k = 0; k < n.inputs.size(); ++k) {
            const std::size_t up = indexOf.at(splitInputRef(n.inputs[k]).first);
            if (mPhase[up] < mPhase[i]) mIsCut[up] = true;
        }
    }
}

bool PartPhases::has(PartPhase phase) const {
    return std::find(mPhase.begin(), mPhase.end(), phase) != mPhase.end();
}

std::vector<std::size_t> PartPhases::cutNodes(PartPhase phase) const {
    std::vector<std::size_t> cuts;
    for (std::size_t i = 0; i < mPhase.size(); ++i)
        if (mPhase[i] == phase && mIsCut[i]) cuts.push_back(i);
    return cuts;
}

void PartPhases::requireSplittable(const RunPart& part) const {
    if (part.isWhole()) return;
    if (!has(part.phase))
        throw GraphError(Location{mGraph.file, 0, 0}, "--part " + part.flag() + ": the graph has no " +
                         std::string(phaseWord(part.phase)) +
                         " phase (no gathering node groups its inputs' sub-streams by name); run "
                         "its scans parts and then --part final");
    for (std::size_t i = 0; i < mPhase.size(); ++i) {
        if (!mIsCut[i] || mGraph.nodes[i].checkpoint) continue;
        const NodeSpec& n = mGraph.nodes[i];
        throw GraphError(n.where, "node '" + n.id + "' (" + n.op +
                         "): a later part reads what it sends, so running the graph as parts "
                         "needs it to keep a checkpoint: add `checkpoint: true` to it");
    }
}

void PartScope::assignInputs(std::size_t node, std::vector<std::string> names) {
    if (mPart.phase != PartPhase::Inputs) return;
    std::sort(names.begin(), names.end());
    std::set<std::string>& held = mHeldInputs[node];
    for (std::size_t r = 0; r < names.size(); ++r)
        if (rangeSliceHolds(r, names.size(), mPart.index, mPart.count)) held.insert(names[r]);
}

bool PartScope::holds(std::size_t top, const std::string& name) const {
    if (mPart.phase == PartPhase::Whole || mPart.phase == PartPhase::Final) return true;
    if (mPhases.phaseOf(top) != mPart.phase) return false;
    if (mPart.phase == PartPhase::Inputs) {
        const auto it = mHeldInputs.find(top);
        return it != mHeldInputs.end() && it->second.count(name) > 0;
    }
    return hashSliceOf(name, mPart.count) == mPart.index;
}

bool PartScope::holdsBucket(std::size_t gather, std::uint32_t bucket) const {
    if (mPart.phase != PartPhase::Groups || mPhases.phaseOf(gather) != PartPhase::Groups)
        return true;
    return bucketSliceOf(bucket, mPart.count) == mPart.index;
}

} // namespace rf
