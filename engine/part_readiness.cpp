/// @file
/// @brief Phase progress from the journal, and the check a part makes before it starts.
#include "engine/part_readiness.h"

#include "engine/errors.h"
#include "engine/journal_segments.h"

#include <algorithm>
#include <map>

namespace rf {

namespace {

/// The slice (1-based) of `count` holding rank `rank` of `total`.
int rangeSliceOf(std::size_t rank, std::size_t total, int count) {
    for (int k = 1; k <= count; ++k)
        if (rangeSliceHolds(rank, total, k, count)) return k;
    return 0;
}

void addUnitsAtCuts(PhaseProgress& progress, const PartPhases& phases, const RerunPlan& plan,
                    std::size_t top, const std::string& name, const std::string& key, int slice) {
    const UnitDecision d = plan.decide(top, key, name);
    for (std::size_t n : plan.region(top)) {
        if (phases.phaseOf(n) != progress.phase || !phases.isCut(n)) continue;
        const auto k = d.keys.find(n);
        const bool isDone = k != d.keys.end() && plan.isUnitDone(n, k->second);
        progress.units.push_back({n, name, slice, isDone});
    }
}

} // namespace

PhaseProgress phaseProgress(PartPhase phase, int count, const PartPhases& phases,
                            const RerunPlan& plan, const std::vector<RerunPlan::SourceUnit>& scans) {
    PhaseProgress progress;
    progress.phase = phase;
    progress.count = count;
    if (phase == PartPhase::Inputs) {
        std::map<std::size_t, std::vector<std::string>> namesBySource;
        for (const auto& scan : scans) namesBySource[scan.node].push_back(scan.name);
        for (auto& [node, names] : namesBySource) std::sort(names.begin(), names.end());
        for (const auto& scan : scans) {
            const auto& names = namesBySource.at(scan.node);
            const auto rank = static_cast<std::size_t>(
                std::lower_bound(names.begin(), names.end(), scan.name) - names.begin());
            const int slice = count > 0 ? rangeSliceOf(rank, names.size(), count) : 0;
            addUnitsAtCuts(progress, phases, plan, scan.node, scan.name, scan.key, slice);
        }
        return progress;
    }
    const auto predicted = plan.predictGathers(scans);
    std::vector<std::size_t> tops;
    for (const auto& scan : scans)
        for (std::size_t n : plan.region(scan.node))
            if (n != scan.node && plan.isGathering(n) && phases.phaseOf(n) == phase &&
                std::find(tops.begin(), tops.end(), n) == tops.end())
                tops.push_back(n);
    std::sort(tops.begin(), tops.end());
    for (std::size_t top : tops) {
        const auto it = predicted.find(top);
        if (it == predicted.end()) {
            progress.isKnown = false;
            continue;
        }
        for (const auto& [name, key] : it->second)
            addUnitsAtCuts(progress, phases, plan, top, name, key,
                           count > 0 ? hashSliceOf(name, count) : 0);
    }
    return progress;
}

namespace {

/// "node 'bin' has not finished 2 of 6 scans: a (part scans:1/3), b (part scans:3/3)"
std::string missingText(const PhaseProgress& progress, const GraphSpec& graph) {
    std::map<std::size_t, std::vector<const PhaseUnit*>> missing;
    std::map<std::size_t, std::size_t> total;
    for (const PhaseUnit& u : progress.units) {
        total[u.node] += 1;
        if (!u.isDone) missing[u.node].push_back(&u);
    }
    std::string text;
    const std::string word(phaseWord(progress.phase));
    for (const auto& [node, units] : missing) {
        if (!text.empty()) text += "; ";
        text += "node '" + graph.nodes[node].id + "' has not finished " +
                std::to_string(units.size()) + " of " + std::to_string(total.at(node)) + " " +
                word + ": ";
        constexpr std::size_t kNamed = 8;
        for (std::size_t i = 0; i < units.size() && i < kNamed; ++i) {
            text += (i ? ", " : "") + units[i]->name;
            if (units[i]->slice > 0)
                text += " (part " + word + ":" + std::to_string(units[i]->slice) + "/" +
                        std::to_string(progress.count) + ")";
        }
        if (units.size() > kNamed) text += " and " + std::to_string(units.size() - kNamed) + " more";
    }
    return text;
}

} // namespace

void requirePartReady(const RunPart& part, const PartPhases& phases, const RerunPlan& plan,
                      const std::vector<RerunPlan::SourceUnit>& scans,
                      const std::filesystem::path& workDir) {
    if (part.phase != PartPhase::Groups && part.phase != PartPhase::Final) return;
    const std::vector<RunPart> segments = journalSegments(workDir);
    const GraphSpec& graph = phases.graph();
    for (PartPhase before : {PartPhase::Inputs, PartPhase::Groups}) {
        if (before >= part.phase || !phases.has(before)) continue;
        const std::set<int> counts = partCountsOf(segments, before);
        const int count = counts.size() == 1 ? *counts.begin() : 0;
        const PhaseProgress progress = phaseProgress(before, count, phases, plan, scans);
        const std::string word(phaseWord(before));
        if (!progress.isKnown)
            throw RuntimeError("--part " + part.flag() + " cannot start: the " + word +
                               " are not known yet in " + workDir.string() +
                               " (the scans phase has not journaled what it made): run every "
                               "scans part first (rangeflow status shows them)");
        if (std::all_of(progress.units.begin(), progress.units.end(),
                        [](const PhaseUnit& u) { return u.isDone; }))
            continue;
        std::string ran;
        for (const RunPart& s : segments)
            if (s.phase == before) ran += (ran.empty() ? "" : ", ") + s.label();
        throw RuntimeError(
            "--part " + part.flag() + " cannot start: the " + word + " phase is not complete in " +
            workDir.string() + ": " + missingText(progress, graph) +
            ". Run those parts first (" +
            (ran.empty() ? "no " + word + " part has journaled anything yet"
                         : "segments found in journal.d: " + ran) +
            "; rangeflow status shows every part)");
    }
}

} // namespace rf
